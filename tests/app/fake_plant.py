"""A stand-in plant for the controller's end-to-end test: answers every SYNC
with SENSOR_NAV and SENSOR_ARMS of one fixed state (Cycle = the SYNC's Cycle,
SampleTime_s = (SYNCs so far - 1) * Period_s, the lockstep rule of
docs/cycle-contract.md), sends HB_PLANT on SYNCs with Cycle % 100 == 0, and
checks what the controller sends: SYNC cycles +1 without gaps, one
CMD_ACTUATORS per SYNC carrying that SYNC's Cycle, every frame E2E-valid.

    python tests/app/fake_plant.py --bus udp [--idle-exit-s 3] [--max-wall-s 60]
        [--drop-cycles A:B] [--stale-cycles A:B] [--out summary.json]

Exits when no SYNC came for --idle-exit-s after the first one (the
controller finished), or on SIGINT/SIGTERM; prints one JSON line (also to
--out). Uses mic_sffr.bus (Codec, open_bus, FrameReceiver): the same DBC and
E2E code as the real plant node, none of its physics.
"""
from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

from mic_sffr.bus import Codec, E2EResult, FrameReceiver, open_bus  # noqa: E402

# The fixed state: the scenario start of scenarios/base.toml (base and object
# at the desired start of [trajectory], the Appendix's joint angles), at rest.
NAV = {"BaseX_m": 0.025, "BaseY_m": -0.03, "BasePsi_rad": 0.0, "BaseVx_m_per_s": 0.0,
       "BaseVy_m_per_s": 0.0, "BaseOmega_rad_per_s": 0.0, "ObjX_m": -0.1791, "ObjY_m": 0.4,
       "ObjTheta_rad": 0.0, "ObjVx_m_per_s": 0.0, "ObjVy_m_per_s": 0.0, "ObjOmega_rad_per_s": 0.0}
ARMS = {"Th11_rad": 2.7, "Th12_rad": -2.7, "Th21_rad": 1.0, "Th22_rad": 2.5, "Th31_rad": 0.0,
        "DTh11_rad_per_s": 0.0, "DTh12_rad_per_s": 0.0, "DTh21_rad_per_s": 0.0,
        "DTh22_rad_per_s": 0.0, "DTh31_rad_per_s": 0.0,
        "Ee1Fx_N": 0.0, "Ee1Fy_N": 0.0, "Ee1Nz_Nm": 0.0, "Ee2Fx_N": 0.0, "Ee2Fy_N": 0.0, "Ee2Nz_Nm": 0.0}
HB = {"State": 1, "CommandTimeout": 0, "E2eError": 0, "BusError": 0, "SensorSaturated": 0,
      "PhysicsError": 0, "ConfigError": 0, "SyncMissing": 0, "E2eRejects": 0}


def span(s: str | None) -> range:
    if not s:
        return range(0)
    a, b = s.split(":")
    return range(int(a), int(b))


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--bus", default="udp")
    ap.add_argument("--idle-exit-s", type=float, default=3.0)
    ap.add_argument("--max-wall-s", type=float, default=120.0)
    ap.add_argument("--drop-cycles", help="A:B: no answer to SYNCs with A <= Cycle < B")
    ap.add_argument("--stale-cycles", help="A:B: answer with Cycle - 1 (stale)")
    ap.add_argument("--out")
    args = ap.parse_args()
    drop, stale = span(args.drop_cycles), span(args.stale_cycles)

    stop = False

    def on_signal(*_):
        nonlocal stop
        stop = True
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)

    codec = Codec()
    bus = open_bus(args.bus)
    rx = FrameReceiver(bus, codec, node="PLANT")
    print("fake_plant: ready", file=sys.stderr, flush=True)
    syncs = 0
    last_sync = None
    first_sync_wall = None
    last_sync_wall = None
    sync_gaps = 0
    cmd_count = 0
    cmd_cycle_mismatch = 0
    cmd_cycles = []
    pending_cmd = None          # Cycle of the last SYNC whose command has not come yet
    missing_cmds = 0
    hb_controller = []
    sync_modes = {}
    lockstep_bits = set()
    periods = set()
    rejected = {}
    t_start = time.monotonic()
    while not stop:
        now = time.monotonic()
        if now - t_start > args.max_wall_s:
            break
        if last_sync_wall is not None and now - last_sync_wall > args.idle_exit_s:
            break
        d = rx.recv(timeout=0.05)
        if d is None:
            continue
        if d.result != E2EResult.OK:
            rejected[d.result.name] = rejected.get(d.result.name, 0) + 1
            continue
        v = d.values
        if d.name == "SYNC":
            k = int(v["Cycle"])
            if last_sync is not None and k != (last_sync + 1) % 2**32:
                sync_gaps += 1
            if pending_cmd is not None:
                missing_cmds += 1
            last_sync = k
            pending_cmd = k
            syncs += 1
            last_sync_wall = time.monotonic()
            first_sync_wall = first_sync_wall or last_sync_wall
            sync_modes[int(v["Mode"])] = sync_modes.get(int(v["Mode"]), 0) + 1
            lockstep_bits.add(int(v["Lockstep"]))
            periods.add(round(float(v["Period_s"]), 9))
            t = (syncs - 1) * float(v["Period_s"])
            if k in drop:
                continue
            answer = k - 1 if k in stale else k
            bus.send(codec.encode("SENSOR_NAV", dict(NAV, Cycle=answer, SampleTime_s=t)))
            bus.send(codec.encode("SENSOR_ARMS", dict(ARMS, Cycle=answer)))
            if k % 100 == 0:
                bus.send(codec.encode("HB_PLANT", dict(HB, LastCycle=k)))
        elif d.name == "CMD_ACTUATORS":
            cmd_count += 1
            c = int(v["Cycle"])
            cmd_cycles.append(c)
            if c != pending_cmd:
                cmd_cycle_mismatch += 1
            pending_cmd = None
        elif d.name == "HB_CONTROLLER":
            hb_controller.append({"sync": last_sync, **{k: int(x) for k, x in v.items()}})
    summary = {
        "syncs": syncs, "first_cycle": None if not cmd_cycles else cmd_cycles[0],
        "last_cycle": last_sync, "sync_gaps": sync_gaps, "commands": cmd_count,
        "command_cycle_mismatch": cmd_cycle_mismatch, "missing_commands": missing_cmds,
        "sync_modes": sync_modes, "lockstep_bits": sorted(lockstep_bits), "periods_s": sorted(periods),
        "hb_controller": hb_controller, "rejected": rejected,
        "sync_wall_s": (last_sync_wall - first_sync_wall) if first_sync_wall else 0.0,
    }
    line = json.dumps(summary)
    print(line, flush=True)
    if args.out:
        Path(args.out).write_text(line + "\n")
    bus.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
