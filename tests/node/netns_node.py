"""Scenarios of the plant node's tests, run INSIDE a private network namespace by
tests/node/test_node_*.py (never outside one: udp multicast and LCM). Each prints one JSON
object with what it observed; the tests judge it.

    python -m tests.node.netns_node loop [--cycles N]     # lockstep, stand-in in process
    python -m tests.node.netns_node kill                  # kill -9 / restart of a stand-in process
"""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import can

from mic_sffr.bus import UDP_GROUP, UDP_PORT
from mic_sffr.stack.standin_controller import CMD_SIGNALS, StandIn, pattern_command

REPO = Path(__file__).resolve().parents[2]

PY = sys.executable
SCENARIO = "fig5_mdes_0p15"
T = 1e-3


def start_node(*args: str, bus: str = "udp") -> subprocess.Popen:
    """The native plant node on SCENARIO's compiled MJCF (in a temporary run folder)."""
    import tempfile

    from mic_sffr.plant.launch import READY, plant_command
    out = Path(tempfile.mkdtemp(prefix="mic-node-"))
    p = subprocess.Popen(plant_command(SCENARIO, out, bus=bus, extra=args),
                         cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = p.stderr.readline()          # printed once model, LCM and bus are open
    if READY not in line:
        raise RuntimeError(f"node did not start: {line!r} {p.stderr.read()}")
    time.sleep(0.1)
    return p


def node_summary(p: subprocess.Popen, timeout=30.0) -> tuple[int, dict, str]:
    out, err = p.communicate(timeout=timeout)
    s = [ln for ln in out.splitlines() if ln.startswith("summary ")]
    return p.returncode, (json.loads(s[-1][8:]) if s else {}), err[-2000:]


class LcmCollector:
    """MIC_PLANT_TRUTH and MIC_HEALTH_PLANT messages, decoded, in a thread."""

    def __init__(self):
        import lcm
        from mic_sffr.telemetry import telemetry_types as tt
        self.lc = lcm.LCM(tt.DEFAULT_URL)
        ch = tt.channels()
        self.truth, self.health = [], []
        # no queue limit: LCM's default of 30 drops bursts silently
        for name, out in (("MIC_PLANT_TRUTH", self.truth), ("MIC_HEALTH_PLANT", self.health)):
            self.lc.subscribe(name, lambda c, d, out=out: out.append(ch[c].decode(d))
                              ).set_queue_capacity(0)
        self.stop = False
        self.th = threading.Thread(target=self._run, daemon=True)
        self.th.start()

    def _run(self):
        while not self.stop:
            self.lc.handle_timeout(50)


def hb_bits(v: dict) -> dict:
    return {k: int(v[k]) for k in ("State", "CommandTimeout", "E2eError", "SyncMissing", "E2eRejects")}


def loop(cycles: int = 300, cmd_until: int = 200, inject_at: int = 50, pause_at: tuple = (),
         node_args: tuple = (), replay_at: tuple = (), secoc: bool = False, forge_at: tuple = (),
         forger_has_key: bool = False, silent_replay: int = 0) -> dict:
    """Lockstep: pattern commands for k < cmd_until, none after; bad frames at inject_at; a wall
    pause of PAUSE_S after the command of each cycle in pause_at (a late controller).
    secoc: the node and the stand-in share a fresh SecOC key (bus "udp+secoc=KEY"). forge_at: at
    each of these cycles a rogue node sends, before the stand-in's command, a CMD_ACTUATORS of
    the current cycle with full torques and the E2E alive counter the real one will carry (the
    worst case: it predicts the counter), signed with the key only when forger_has_key.
    silent_replay: after the last cycle the stand-in falls silent for 0.3 s (SyncMissing), then a
    rogue replays the SYNC and CMD_ACTUATORS it captured of cycles 100 .. 100 + silent_replay - 1;
    the node (given 50 cycles more than the stand-in runs) is then stopped by SIGINT."""
    import tempfile
    bus = "udp"
    key = None
    if secoc:
        from mic_sffr.bus.secoc import load_key_file, write_key_file
        kf = write_key_file(Path(tempfile.mkdtemp(prefix="mic-secoc-")) / "secoc.key")
        key = load_key_file(kf)
        bus = f"udp+secoc={kf}"
    node_cycles = cycles + (50 if silent_replay else 0)
    node = start_node("--mode", "lockstep", "--duration", f"{node_cycles * T:.6f}", *node_args, bus=bus)
    lcmc = LcmCollector()
    time.sleep(0.2)
    rec: list = []
    s = StandIn(bus, 1 / T, True, "pattern", lockstep_timeout_s=2.0, record=rec)
    from mic_sffr.bus import Codec
    forger = Codec(secoc_key=key if forger_has_key else None)
    forged = 0
    sent_by_cycle: dict[int, list] = {}       # every frame the stand-in sent, by cycle (replays)
    bus_send, cur = s.bus.send, [0]

    def send(msg, *a, **kw):
        sent_by_cycle.setdefault(cur[0], []).append(can.Message(
            arbitration_id=msg.arbitration_id, is_extended_id=False, is_fd=True, bitrate_switch=True,
            data=bytes(msg.data)))
        return bus_send(msg, *a, **kw)
    s.bus.send = send
    replayed = 0
    sent_cmd = {}
    injected = []
    t0 = time.perf_counter()
    for k in range(cycles):
        cur[0] = k
        s.run_cycle(k, send_cmd=False)
        if k == inject_at:
            c = s.codec
            # SYNC of wrong length (a truncated copy; the counter is not consumed)
            good = c.encode("SYNC", {"Cycle": k + 1, "Mode": 1, "Lockstep": 1, "Period_s": T})
            c.protector.counters[good.arbitration_id] = (c.protector.counters[good.arbitration_id] - 1) & 0xFF
            s.bus.send(can.Message(arbitration_id=good.arbitration_id, is_extended_id=False, is_fd=True,
                                   data=bytes(good.data)[:8]))
            # CMD with a bad CRC (a copy of the next valid one, one bit flipped)
            v = {n: 0.0 for n in CMD_SIGNALS}
            nxt = c.encode("CMD_ACTUATORS", {"Cycle": k, **v})
            c.protector.counters[nxt.arbitration_id] = (c.protector.counters[nxt.arbitration_id] - 1) & 0xFF
            bad = bytearray(nxt.data)
            bad[10] ^= 0x01
            s.bus.send(can.Message(arbitration_id=nxt.arbitration_id, is_extended_id=False, is_fd=True, data=bad))
            # unknown ID
            s.bus.send(can.Message(arbitration_id=0x123, is_extended_id=False, is_fd=True, data=bytes(12)))
            # garbage datagram on the bus's group and port
            g = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            g.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 0)
            g.sendto(b"\xde\xad\xbe\xef garbage", (UDP_GROUP, UDP_PORT))
            g.close()
            injected = ["SYNC:WRONG_LENGTH", "CMD_ACTUATORS:BAD_CRC", "?:UNKNOWN_ID", "?:MALFORMED"]
        if k in forge_at and k < cmd_until:
            cid = forger.database.spec("CMD_ACTUATORS").frame_id
            forger.protector.counters[cid] = s.codec.protector.counters.get(cid, 0)
            s.bus.send(forger.encode("CMD_ACTUATORS", {"Cycle": k, **{n: 60.0 for n in CMD_SIGNALS}}))
            forged += 1
        if k < cmd_until:
            v = pattern_command(k, s.last_nav)
            msg = s.codec.encode("CMD_ACTUATORS", {"Cycle": k, **v})
            s.bus.send(msg)
            sent_cmd[k] = s.codec.decode_payload(msg.arbitration_id, bytes(msg.data))
            if k == inject_at:
                s.bus.send(msg)                                    # repeated counter
                injected.append("CMD_ACTUATORS:REPEATED")
            if k == inject_at + 1:
                pass
        if k in pause_at:
            time.sleep(PAUSE_S)
        if k in replay_at:
            # a rogue node replays valid frames captured earlier: the SYNC and the CMD of cycle
            # k - 10, two consecutive old commands, and this cycle's own SYNC again
            old = [m for c in (k - 10, k - 9) for m in sent_by_cycle.get(c, [])]
            for m in old + [m for m in sent_by_cycle.get(k, []) if m.arbitration_id == 0x080]:
                bus_send(m)
                replayed += 1
        if k == inject_at + 2 and k < cmd_until:
            c = s.codec                                            # skipped counter (next CMD)
            c.protector.counters[msg.arbitration_id] = (c.protector.counters[msg.arbitration_id] + 1) & 0xFF
            injected.append("CMD_ACTUATORS:SKIPPED(next)")
    wall = time.perf_counter() - t0
    # after the last cycle: drain for the final heartbeat
    s.drain(-1, time.perf_counter() + 1.0 if not silent_replay else time.perf_counter() + 0.3)
    if silent_replay:
        for c in range(100, 100 + silent_replay):
            for m in sent_by_cycle.get(c, []):
                if m.arbitration_id in (0x080, 0x100):        # SYNC, then its CMD_ACTUATORS
                    bus_send(m)
                    replayed += 1
                    time.sleep(0.005)
        time.sleep(0.2)
        node.send_signal(signal.SIGINT)
    rc, summ, err = node_summary(node)
    time.sleep(0.2)
    lcmc.stop = True
    s.close()
    plant = [{"name": r["name"], "cycle": r["cycle"], "hex": r["hex"], "k": r["k"],
              "st_us": (round(r["values"]["SampleTime_s"] * 1e6) if "SampleTime_s" in r["values"] else None),
              **({"hb": hb_bits(r["values"])} if r["name"] == "HB_PLANT" else {})}
             for r in rec if r["name"] in ("SENSOR_NAV", "SENSOR_ARMS", "HB_PLANT")]
    truth = [{"cycle": m.sync_cycle, "utime": m.utime,
              "applied": list(m.base_force_applied_N) + [m.base_torque_applied_Nm] + list(m.joint_torque_applied_Nm),
              "wd": bool(m.watchdog_tripped), "P": list(m.linear_momentum_Ns)} for m in lcmc.truth]
    health = [{"utime": m.utime, "state": m.state, "fault_bits": m.fault_bits,
               "frames_rejected": m.frames_rejected} for m in lcmc.health]
    return {"cycles": cycles, "cmd_until": cmd_until, "inject_at": inject_at, "injected": injected,
            "standin": {"missed": s.missed, "stale": s.stale, "e2e": s.e2e, "wall_s": wall,
                        "cycles_per_s": cycles / wall},
            "node_rc": rc, "node": summ, "node_stderr": err, "plant_frames": plant, "replayed": replayed,
            "forged": forged,
            "sent_cmd": {str(k): [v[n] for n in CMD_SIGNALS] for k, v in sent_cmd.items()},
            "truth": truth, "health": health}


# longer than plant.command_timeout_s (20 ms: the lockstep wall watchdog trips), shorter than
# the node's SYNC_MISSING_S (100 ms: no wall-timed SyncMissing heartbeat)
PAUSE_S = 0.06


def kill() -> dict:
    """kill -9 of a stand-in process mid-run, then a new one."""
    node = start_node("--mode", "lockstep", "--duration", "600", "--no-telemetry")
    obs = can.Bus(interface="udp_multicast", channel=UDP_GROUP, port=UDP_PORT, hop_limit=0, fd=True)
    from mic_sffr.bus import Codec, FrameReceiver
    codec = Codec()
    rx = FrameReceiver(obs, codec, node="CONTROLLER")      # observer: sees the plant's frames
    sa = [PY, "-m", "mic_sffr.stack.standin_controller", "--scenario", SCENARIO, "--bus", "udp", "--mode", "lockstep",
          "--status-period-s", "100"]
    c1 = subprocess.Popen(sa + ["--cycles", "1000000"], cwd=REPO, stdout=subprocess.PIPE, text=True)
    nav = 0
    end = time.monotonic() + 60
    while nav < 300 and time.monotonic() < end:
        d = rx.recv(0.5)
        if d is not None and d.result.name == "OK" and d.name == "SENSOR_NAV":
            nav += 1
    os.kill(c1.pid, signal.SIGKILL)
    c1.wait()
    t_kill = time.perf_counter()
    hbs = []
    while time.perf_counter() - t_kill < 0.8:
        d = rx.recv(0.05)
        if d is not None and d.result.name == "OK" and d.name == "HB_PLANT":
            hbs.append({"dt": time.perf_counter() - t_kill, **hb_bits(d.values)})
        elif d is not None and d.result.name == "OK" and d.name.startswith("SENSOR"):
            pass
    alive_after_kill = node.poll() is None
    c2 = subprocess.run(sa + ["--cycles", "200"], cwd=REPO, capture_output=True, text=True, timeout=120)
    s2 = [ln for ln in c2.stdout.splitlines() if ln.startswith("summary ")]
    alive_after_restart = node.poll() is None
    node.send_signal(signal.SIGINT)
    rc, summ, err = node_summary(node)
    obs.shutdown()
    return {"nav_before_kill": nav, "hb_after_kill": hbs, "alive_after_kill": alive_after_kill,
            "restart_rc": c2.returncode, "restart": json.loads(s2[-1][8:]) if s2 else None,
            "alive_after_restart": alive_after_restart, "node_rc": rc, "node": summ, "node_stderr": err}


if __name__ == "__main__":
    what = sys.argv[1]
    if what == "loop":
        n = int(sys.argv[sys.argv.index("--cycles") + 1]) if "--cycles" in sys.argv else 300
        pauses = tuple(int(x) for x in sys.argv[sys.argv.index("--pause-at") + 1].split(",")) \
            if "--pause-at" in sys.argv else ()
        replays = tuple(int(x) for x in sys.argv[sys.argv.index("--replay-at") + 1].split(",")) \
            if "--replay-at" in sys.argv else ()
        forges = tuple(int(x) for x in sys.argv[sys.argv.index("--forge-at") + 1].split(",")) \
            if "--forge-at" in sys.argv else ()
        silent = int(sys.argv[sys.argv.index("--silent-replay") + 1]) if "--silent-replay" in sys.argv else 0
        out = loop(n, pause_at=pauses, replay_at=replays, secoc="--secoc" in sys.argv, forge_at=forges,
                   forger_has_key="--forger-has-key" in sys.argv, silent_replay=silent)
    elif what == "kill":
        out = kill()
    else:
        raise SystemExit(f"unknown scenario {what}")
    print(json.dumps(out))
