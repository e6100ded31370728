"""A tiny stand-in for mic_controller (Python, mic_sffr/bus): drives the plant node over the bus
per docs/cycle-contract.md, for the node's tests and for `make run` before the C++ controller
exists. Not a controller of the paper: its command is a deterministic function of the cycle and
of the sensor values it received (so lockstep runs test determinism end to end).

    python -m mic_sffr.stack.standin_controller --scenario NAME [--bus udp] [--mode lockstep|realtime]
        [--duration S | --cycles N] [--start-cycle K] [--command zero|pattern] [--stop-commands-at K]
        [--record FILE.jsonl] [--status-period-s S]

Prints `status ...` lines and a final `summary {json}` like the controller (contract, "Status
line"). Only inside a private network namespace (udp multicast).
"""
from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

CMD_SIGNALS = ("BaseFx_N", "BaseFy_N", "BaseTau_Nm", "TauTh11_Nm", "TauTh12_Nm", "TauTh21_Nm",
               "TauTh22_Nm", "TauTh31_Nm")


def pattern_command(k: int, nav: dict | None) -> dict:
    """Deterministic: a slow sine on every channel plus a position feedback on the base."""
    s = math.sin(2 * math.pi * k / 250.0)
    fb = 0.0 if nav is None else -50.0 * (nav["BaseY_m"] + 0.0295)
    return {"BaseFx_N": 5.0 * s, "BaseFy_N": 2.0 * s + fb, "BaseTau_Nm": 0.5 * s,
            "TauTh11_Nm": 0.3 * s, "TauTh12_Nm": -0.3 * s, "TauTh21_Nm": 0.2 * s,
            "TauTh22_Nm": -0.2 * s, "TauTh31_Nm": 0.1 * s}


class StandIn:
    def __init__(self, bus_spec="udp", rate_hz=1000.0, lockstep=True, command="zero",
                 lockstep_timeout_s=2.0, record=None, scenario=None):
        from mic_sffr.bus import Codec, FrameReceiver, open_bus
        from mic_sffr.bus.secoc import load_key_file
        bus_spec, _, key = bus_spec.partition("+secoc=")   # run_stack's per-run SecOC key
        self.codec = Codec(secoc_key=load_key_file(key) if key else None)
        self.bus = open_bus(bus_spec)
        self.rx = FrameReceiver(self.bus, self.codec, node="CONTROLLER")
        self.T = 1.0 / rate_hz
        self.lockstep = lockstep
        self.command = command
        self.timeout = lockstep_timeout_s
        self.record = record            # list to append plant frames to, or None
        self.traj = None
        if scenario is not None:
            tr = scenario.trajectory
            self.traj = (tr.object_start_m, tr.object_travel_m, tr.object_rate_per_s)
        self.stop = False
        self.missed = self.stale = self.e2e = self.cycles = 0
        self.offset = 0   # bus Cycle = k + offset: a rejoin moves it on (the plant's LastCycle)
        self.rejoins = 0
        self.last_nav = None
        self.err = (float("nan"), float("nan"))
        _wrap_raw(self)

    def send(self, name: str, values: dict, **kw):
        self.bus.send(self.codec.encode(name, values, **kw))

    def sync(self, k: int) -> None:
        self.send("SYNC", {"Cycle": k & 0xFFFFFFFF, "Mode": 1, "Lockstep": int(self.lockstep),
                           "Period_s": self.T})

    def cmd(self, k: int, values: dict | None = None) -> None:
        v = values if values is not None else (
            pattern_command(k, self.last_nav) if self.command == "pattern"
            else {n: 0.0 for n in CMD_SIGNALS})
        self.send("CMD_ACTUATORS", {"Cycle": k & 0xFFFFFFFF, **v})

    def heartbeat(self) -> None:
        self.send("HB_CONTROLLER", {"State": 1, "SensorMissing": 0, "SensorStale": 0, "E2eError": 0,
                                    "Overrun": 0, "CommandLimited": 0, "BusError": 0, "ConfigError": 0,
                                    "TelemetryDropped": 0, "E2eRejects": 0})

    def drain(self, k: int, deadline: float) -> dict:
        """Frames until both sensor frames of cycle k arrived or the deadline (perf_counter);
        k < 0: no cycle of ours (a final drain), nothing to rejoin."""
        from mic_sffr.bus.e2e import later
        got = {}
        while not self.stop:
            left = deadline - time.perf_counter()
            if left <= 0:
                break
            cyc = k & 0xFFFFFFFF
            d = self.rx.recv(left, fresh=lambda spec, v, last: v == cyc if spec.name.startswith("SENSOR_")
                             else later(v, last))
            if d is None:
                break
            if d.result.name == "STALE" and d.name.startswith("SENSOR_"):
                self.stale += 1
                continue
            if d.result.name != "OK":
                self.e2e += 1
                continue
            if self.record is not None:
                self.record.append({"name": d.name, "cycle": d.values.get("Cycle"),
                                    "hex": bytes(self._last_data(d)).hex(), "values": d.values,
                                    "k": k})
            if d.name in ("SENSOR_NAV", "SENSOR_ARMS"):
                got[d.name] = d.values
                if len(got) == 2:
                    break
            elif d.name == "HB_PLANT" and k >= 0 and later(int(d.values["LastCycle"]), cyc):
                # the plant accepted a later SYNC than ours (we restarted while it ran on): continue
                # from its LastCycle + 2 at once, as mic_controller does (docs/cycle-contract.md)
                new = (int(d.values["LastCycle"]) + 2) & 0xFFFFFFFF
                self.offset = (new - (k - self.offset)) & 0xFFFFFFFF
                self.rejoins += 1
                k = cyc = new                    # this cycle goes on with SYNC LastCycle + 2
                self.sync(k)
        return got

    def _last_data(self, d):
        return self._raw.get(d.frame_id, b"")

    def run_cycle(self, k: int, send_cmd: bool = True, deadline_frac: float = 0.6) -> dict:
        t_wake = time.perf_counter()
        own_k, k = k, (k + self.offset) & 0xFFFFFFFF
        self.sync(k)
        if own_k % 100 == 0:
            self.heartbeat()
        dl = t_wake + (self.timeout if self.lockstep else deadline_frac * self.T)
        got = self.drain(k, dl)
        k = (own_k + self.offset) & 0xFFFFFFFF   # a rejoin in the drain moved the Cycle on
        if len(got) < 2:
            self.missed += 1
        if "SENSOR_NAV" in got:
            self.last_nav = got["SENSOR_NAV"]
            if self.traj is not None:
                t = own_k * self.T
                st, tv, r = self.traj
                xd = [st[i] + tv[i] * (1 - math.exp(-r * t)) for i in range(2)]
                self.err = (self.last_nav["ObjX_m"] - xd[0], self.last_nav["ObjY_m"] - xd[1])
        if send_cmd:
            self.cmd(k)
        self.cycles += 1
        return got

    def close(self):
        self.bus.shutdown()


def _wrap_raw(standin: StandIn) -> None:
    """Keep the raw bytes of each received frame (for payload comparisons)."""
    standin._raw = {}
    orig = standin.codec.check

    def check(msg, fresh=None):
        standin._raw[msg.arbitration_id] = bytes(msg.data)
        return orig(msg, fresh)
    standin.codec.check = check


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="base")
    ap.add_argument("--bus", default="udp")
    ap.add_argument("--mode", choices=("realtime", "lockstep"), default="realtime")
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--cycles", type=int, default=None)
    ap.add_argument("--start-cycle", type=int, default=0)
    ap.add_argument("--rate-hz", type=float, default=None)
    ap.add_argument("--command", choices=("zero", "pattern"), default="pattern")
    ap.add_argument("--stop-commands-at", type=int, default=None)
    ap.add_argument("--record", default=None, help="JSON lines of every plant frame received")
    ap.add_argument("--status-period-s", type=float, default=0.2)
    ap.add_argument("--lcm-url", default=None, help="accepted for command-line compatibility; unused")
    ap.add_argument("--no-rt", action="store_true", help="accepted; unused")
    a = ap.parse_args(argv)
    from mic_sffr.scenario.scenario import ScenarioError, load
    try:
        scn = load(a.scenario)
    except ScenarioError as e:
        print(f"standin: error: {e}", file=sys.stderr)
        return 2
    rate = a.rate_hz or scn.controller.rate_Hz
    n = a.cycles if a.cycles is not None else int(round((a.duration or scn.scenario.duration_s) * rate))
    rec = [] if a.record else None
    try:
        s = StandIn(a.bus, rate, a.mode == "lockstep", a.command, record=rec, scenario=scn)
    except OSError as e:
        print(f"standin: error: cannot open bus {a.bus!r}: {e}", file=sys.stderr)
        return 2
    def on_sig(*_):
        s.stop = True
    signal.signal(signal.SIGINT, on_sig)
    signal.signal(signal.SIGTERM, on_sig)
    t0 = time.perf_counter()
    next_status = t0
    overruns = 0
    for i in range(n):
        if s.stop:
            break
        k = a.start_cycle + i
        if not s.lockstep:
            wake = t0 + i * s.T
            while True:
                left = wake - time.perf_counter()
                if left <= 0:
                    break
                time.sleep(left)
            if time.perf_counter() - wake > s.T:
                overruns += 1
        s.run_cycle(k, send_cmd=a.stop_commands_at is None or k < a.stop_commands_at)
        now = time.perf_counter()
        if now >= next_status:
            print(f"status t={k * s.T:.3f} cycle={k} mode=run ex={s.err[0]:+.5f} ey={s.err[1]:+.5f} "
                  f"overruns={overruns} missed={s.missed} e2e={s.e2e} late_p99_us=0", flush=True)
            next_status = now + a.status_period_s
    wall = time.perf_counter() - t0
    s.close()
    if rec is not None:
        with open(a.record, "w") as f:
            for r in rec:
                f.write(json.dumps({k: v for k, v in r.items() if k != "values"}) + "\n")
    print("summary " + json.dumps({"cycles": s.cycles, "missed": s.missed, "stale": s.stale, "e2e": s.e2e,
                                   "rejoins": s.rejoins,
                                   "overruns": overruns, "wall_s": wall,
                                   "cycles_per_s": s.cycles / wall if wall > 0 else None,
                                   "final_errors": list(s.err)}), flush=True)
    return 130 if s.stop else 0


if __name__ == "__main__":
    sys.exit(main())
