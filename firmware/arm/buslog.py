"""The replay's measurements from a lockstep run of the stack: the bus log (candump -l of
``mic_bus_logger``) holds every SENSOR_NAV and SENSOR_ARMS frame the controller decoded, so the
measurements of cycle k are those two frames' signals, decoded with the DBC (cantools), in the
order of ``Measurements``, each signal placed by its DBC attribute MicField as the controller's
frame code places it (firmware/app/include/mic/app/frames.hpp, ``Database.fields``), with
the object angle unwrapped as the controller's cycle does on reception (ControlCycle::
unwrap_object_angle, with the core's wrap_angle). The run's CMD_ACTUATORS frames come back as
the commands the running controller sent, for the check that a host replay reproduces them
(to the DBC quantum: CMD_ACTUATORS carries 1e-3 N, N m).

    python -m firmware.arm.buslog RUN_DIR OUT.bin    (RUN_DIR of `make run MODE=lockstep`)
"""
from __future__ import annotations

import json
import math
import struct
import sys
from pathlib import Path

import can
import numpy as np

MEAS_MAGIC = 0x4D43494D   # "MICM", firmware/arm/harness/replay_format.hpp
VERSION = 1


def layout(db) -> dict:
    """The signals of each Measurements part and of the command, from the DBC's MicField."""
    nav, arms, cmd = db.fields("SENSOR_NAV"), db.fields("SENSOR_ARMS"), db.fields("CMD_ACTUATORS")
    ee = arms["ee_force"]
    return dict(base=nav["base_pose"] + nav["base_rate"], joint_angle=arms["joint_angle"],
                joint_rate=arms["joint_rate"], object_pose=nav["object_pose"], object_rate=nav["object_rate"],
                ee_force=[ee[i:i + 3] for i in range(0, len(ee), 3)],
                command=cmd["base_force_body"] + cmd["base_torque"] + cmd["joint_torque"])


class BusLogError(ValueError):
    pass


def wrap_angle(a: float) -> float:
    """firmware/core/include/mic/types.hpp wrap_angle, in the same double operations."""
    two_pi = 2.0 * math.pi
    w = a - two_pi * math.floor((a + math.pi) / two_pi)
    if w <= -math.pi:
        w += two_pi
    return w


def read_run(run_dir: Path) -> dict:
    """Per cycle: the decoded SENSOR_NAV, SENSOR_ARMS and CMD_ACTUATORS of a lockstep run, and
    the run's period (scenario.json's controller rate)."""
    from mic_sffr.bus import Codec
    log = run_dir / "bus.log"
    if not log.exists():
        raise BusLogError(f"{log}: no bus log (a run of mic_sffr/stack/run_stack.py writes one)")
    info = json.loads((run_dir / "run.json").read_text()) if (run_dir / "run.json").exists() else {}
    summary = info.get("controller_summary") or {}
    if summary.get("mode") not in (None, "lockstep"):
        raise BusLogError(f"{run_dir}: a {summary.get('mode')} run; the replay needs lockstep (every cycle complete)")
    from mic_sffr.bus import Database
    # the run's own bus database (a robot beyond the paper's has its own; run_stack keeps it)
    codec = Codec(Database(run_dir / "bus.dbc")) if (run_dir / "bus.dbc").exists() else Codec()
    db = codec.database
    ids = {db.spec(n).frame_id: n for n in ("SENSOR_NAV", "SENSOR_ARMS", "CMD_ACTUATORS")}
    frames: dict[str, dict[int, dict]] = {n: {} for n in ids.values()}
    for m in can.CanutilsLogReader(str(log)):
        name = ids.get(m.arbitration_id)
        if name is None:
            continue
        v = codec.decode_payload(m.arbitration_id, bytes(m.data))
        frames[name].setdefault(int(v["Cycle"]), v)   # a duplicate of a cycle would be a replayed frame
    period = summary.get("period_s")
    if not period:
        scn = json.loads((run_dir / "scenario.json").read_text())
        period = 1.0 / float(scn["controller"]["rate_Hz"])
    return dict(frames=frames, period_s=float(period), layout=layout(db))


def measurements_from_run(run_dir: Path, out: Path, max_cycles: int | None = None) -> dict:
    """Write the replay's measurement file (MICM v1) for cycles 0..n-1 of a lockstep run, n the
    first cycle without both sensor frames (or max_cycles). Returns n, the period and the run's
    commands (n x (3 + joints): base Fx, Fy, torque, the joints in q order, as decoded from
    CMD_ACTUATORS; NaN where a cycle's command is not in the log)."""
    r = read_run(run_dir)
    nav, arms, cmd = r["frames"]["SENSOR_NAV"], r["frames"]["SENSOR_ARMS"], r["frames"]["CMD_ACTUATORS"]
    n = 0
    while n in nav and n in arms and (max_cycles is None or n < max_cycles):
        n += 1
    if n == 0:
        raise BusLogError(f"{run_dir}/bus.log: no cycle 0 with both SENSOR_NAV and SENSOR_ARMS")
    T = r["period_s"]
    L = r["layout"]
    nq, n_manip, cmd_names = 3 + len(L["joint_angle"]), len(L["ee_force"]), L["command"]
    commands = np.full((n, len(cmd_names)), np.nan)
    with open(out, "wb") as f:
        f.write(struct.pack("<6I", MEAS_MAGIC, VERSION, n, nq, n_manip, 0))
        prev = None
        for k in range(n):
            a, b = nav[k], arms[k]
            theta = float(a[L["object_pose"][2]])
            if prev is not None:
                theta = prev + wrap_angle(theta - prev)
            prev = theta
            rec = [float(k) * T, T]   # the controller's lockstep clock: t_k = k T, dt = T
            rec += [float(a[s]) for s in L["base"]]
            rec += [float(b[s]) for s in L["joint_angle"]] + [float(b[s]) for s in L["joint_rate"]]
            rec += [float(a[s]) for s in L["object_pose"][0:2]] + [theta]
            rec += [float(a[s]) for s in L["object_rate"]]
            for e in L["ee_force"]:
                rec += [float(b[s]) for s in e]
            f.write(struct.pack(f"<{len(rec)}d", *rec))
            if k in cmd:
                commands[k] = [float(cmd[k][s]) for s in cmd_names]
    return dict(n_cycles=n, period_s=T, commands=commands, command_names=cmd_names)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2:
        print(__doc__.strip().splitlines()[-1].strip(), file=sys.stderr)
        return 2
    try:
        r = measurements_from_run(Path(argv[0]), Path(argv[1]))
    except (BusLogError, OSError) as e:
        print(f"buslog: {e}", file=sys.stderr)
        return 2
    print(f"buslog: {r['n_cycles']} cycles at {r['period_s']:g} s -> {argv[1]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
