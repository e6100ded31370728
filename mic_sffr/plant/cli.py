"""Subcommands ``describe`` and ``simulate`` (registered by ``mic_sffr.plant.__main__``)."""
from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from pathlib import Path

import numpy as np


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating,)):
        return float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.bool_,)):
        return bool(x)
    return x


def describe(scn) -> dict:
    """Resolved scenario and the initial state (from the generated MuJoCo model)."""
    from . import model as mdl
    from .plant import Plant
    p = Plant(scn)
    gt = p.ground_truth()
    pts = p.points()
    return _jsonable({
        "scenario": scn.to_dict(),
        "model": {"nq": p.model.nq, "q_names": list(mdl.q_names(scn)), "q_qpos_indices": list(p.qi),
                  "object_qpos_index": p.oi, "timestep_s": p.dt, "integrator": "RK4"},
        "initial_state": {
            "q": gt["q"], "object_pose": gt["object_pose"],
            "bodies_cm_m": pts["bodies_cm"],
            "system_cm_m": gt["system_cm_m"], "total_mass_kg": gt["total_mass_kg"],
            "grasp_points_m": {"grasp1": pts["object_grasp1"], "grasp2": pts["object_grasp2"]},
            "end_effector_points_m": {k[:-4]: v for k, v in pts.items() if k.endswith("_tip")},
            **({"rcc_centre_m": pts["rcc_centre"], "rcc_deflection_m": gt["rcc"]["deflection_m"],
                "rcc_force_on_object_N": gt["rcc"]["force_on_object_N"]} if "rcc_centre" in pts else {}),
            "obstacle_gap_m": scn.obstacle.x_m - pts["object_grasp2"][0],
            "linear_momentum_Ns": gt["linear_momentum_Ns"],
            "angular_momentum_about_cm_Nms": gt["angular_momentum_about_cm_Nms"],
        },
    })


def _cmd_describe(args) -> int:
    from mic_sffr.scenario.scenario import load
    json.dump(describe(load(args.scenario)), sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0


def _cmd_simulate(args) -> int:
    from .plant import Plant
    from mic_sffr.scenario.scenario import load
    scn = load(args.scenario)
    p = Plant(scn, watchdog=False)          # open loop: the command is held for the whole run
    cmd = args.command if args.command is not None else [0.0] * p.model.nu
    if len(cmd) != p.model.nu:
        print(f"mic_sffr: error: --command needs {p.model.nu} values", file=sys.stderr)
        return 2
    applied = p.apply_command(cmd)
    duration = scn.scenario.duration_s if args.duration is None else args.duration
    if not (duration > 0 and math.isfinite(duration)):
        print("mic_sffr: error: --duration must be > 0", file=sys.stderr)
        return 2
    g0 = p.ground_truth()
    n_log = max(1, int(round(duration * args.log_rate)))
    rows = []
    wall = 0.0
    for i in range(1, n_log + 1):
        t0 = time.perf_counter()
        p.step_to(i * duration / n_log)
        wall += time.perf_counter() - t0
        if args.out:
            g = p.ground_truth()
            rows.append([g["t_s"], *g["q"], *g["qdot"], *g["object_pose"], *g["system_cm_m"],
                         *g["linear_momentum_Ns"], g["angular_momentum_about_cm_Nms"],
                         *g["rcc"]["force_on_object_N"], g["contact"]["force_on_object_N"][0],
                         int(g["disturbance"]["base"]["active"]), int(g["disturbance"]["arm"]["active"])])
    g1 = p.ground_truth()
    if args.out:
        from .model import q_names
        names = (["t_s"] + [f"q_{n}" for n in q_names(p.scn)] + [f"qdot_{n}" for n in q_names(p.scn)]
                 + ["xG_m", "yG_m", "theta_rad", "cm_x_m", "cm_y_m", "Px_Ns", "Py_Ns", "L_Nms",
                    "rcc_fx_N", "rcc_fy_N", "wall_fx_N", "dist_base_on", "dist_arm_on"])
        import os
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        with open(args.out, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(names)
            w.writerows(rows)
    P0, P1 = g0["linear_momentum_Ns"], g1["linear_momentum_Ns"]
    summary = {
        "scenario": scn.scenario.name, "simulated_s": p.t_s, "wall_s": wall,
        "real_time_factor": p.t_s / wall if wall > 0 else float("inf"),
        "command_applied": applied, "final_q": g1["q"], "final_object_pose": g1["object_pose"],
        "system_cm_m": g1["system_cm_m"],
        "linear_momentum_change_Ns": P1 - P0,
        "angular_momentum_change_Nms": g1["angular_momentum_about_cm_Nms"] - g0["angular_momentum_about_cm_Nms"],
        "contact": g1["contact"], "disturbance": g1["disturbance"], "out": args.out,
    }
    json.dump(_jsonable(summary), sys.stdout, indent=2)
    sys.stdout.write("\n")
    print(f"mic_sffr: {p.t_s:.3f} s simulated in {wall:.3f} s wall: real-time factor "
          f"{summary['real_time_factor']:.2f}", file=sys.stderr)
    return 0


def _cmd_mjcf(args) -> int:
    """Write the plant's compiled MJCF (the native node's only input), checked by compiling it."""

    import mujoco

    from . import model as mdl
    from .native import NativeLibraryError, load_plugin
    from mic_sffr.scenario.scenario import load
    scn = load(args.scenario)
    xml = mdl.build_mjcf(scn)
    try:
        load_plugin()
        mujoco.MjModel.from_xml_string(xml)
    except NativeLibraryError as e:
        print(f"mic_sffr.plant mjcf: error: {e}", file=sys.stderr)
        return 2
    except ValueError as e:
        print(f"mic_sffr.plant mjcf: error: {scn.source}: the MJCF written from it does not compile: {e}",
              file=sys.stderr)
        return 2
    return _emit(xml, args.out)


def _emit(text: str, out: str) -> int:
    """Write a command's text to the file `out`, or to stdout for '-'."""
    if out == "-":
        sys.stdout.write(text)
    else:
        Path(out).write_text(text)
    return 0


def _scenario_to_file(sub, name: str, func, help_: str, description: str) -> None:
    """A subcommand that takes --scenario and writes one text file (-o, default stdout)."""
    p = sub.add_parser(name, help=help_, description=description)
    p.add_argument("--scenario", required=True, help="scenario name (scenarios/NAME.toml) or path")
    p.add_argument("-o", "--out", default="-", help="output file ('-' = stdout, the default)")
    p.set_defaults(func=func)


def _cmd_resolve(args) -> int:
    from mic_sffr.scenario.scenario import load, resolved_toml
    return _emit(resolved_toml(load(args.scenario)), args.out)


def _cmd_urdf_import(args) -> int:
    import tomli_w

    from mic_sffr.scenario.urdf import UrdfError, read
    try:
        rb = read(args.urdf)
    except UrdfError as e:
        print(f"mic_sffr: error: {e}", file=sys.stderr)
        return 2
    sys.stdout.write(f"# the robot tables of {args.urdf} (python -m mic_sffr.plant urdf-import); a scenario "
                     "takes them with robot = \"...urdf\"\n" + tomli_w.dumps(rb.tables))
    return 0


def _cmd_dbc(args) -> int:
    from mic_sffr.bus.database import DatabaseError
    from mic_sffr.bus.robot_dbc import robot_dbc
    from mic_sffr.scenario.scenario import load
    try:
        text = robot_dbc(load(args.scenario))
    except DatabaseError as e:
        print(f"mic_sffr: error: {e}", file=sys.stderr)
        return 2
    return _emit(text, args.out)


def register(sub: argparse._SubParsersAction) -> None:
    _scenario_to_file(sub, "dbc", _cmd_dbc, "write the bus database (DBC) of the scenario's robot",
                      "Lay out SENSOR_ARMS and CMD_ACTUATORS of firmware/can/mic.dbc for the scenario's "
                      "joints and end-effectors (mic_sffr/bus/robot_dbc.py, docs/robots.md); for the "
                      "paper's robot the result is mic.dbc.")
    _scenario_to_file(sub, "resolve", _cmd_resolve,
                      "write the scenario as one standalone TOML file (extends and robot applied)",
                      "Load and validate the scenario, apply its extends chain and its robot URDF, and "
                      "write the result as one TOML file with no extends and no robot key: what the "
                      "controller's loader reads when the scenario names a URDF (make run does this itself).")
    u = sub.add_parser("urdf-import", help="print the robot tables a planar free-flyer URDF gives, as TOML",
                       description="Read a URDF with MuJoCo's URDF parser as a planar free-flyer "
                                   "(mic_sffr/scenario/urdf.py, docs/robots.md) and print the base and "
                                   "[[appendage]] tables it gives; a bad form is an error naming the "
                                   "file and the link or joint.")
    u.add_argument("urdf", help="the URDF file")
    u.set_defaults(func=_cmd_urdf_import)
    x = sub.add_parser("mjcf", help="write the plant's compiled MJCF (the native plant node's input)",
                       description="Compile the scenario into the plant's one MJCF file: bodies, "
                                   "inertias, actuator ctrlrange, keyframe t0, sensors named after "
                                   "the DBC signals, the mic.forces plugin and its constants.")
    x.add_argument("--scenario", required=True, help="scenario name (scenarios/NAME.toml) or path")
    x.add_argument("-o", "--out", required=True, help="output file ('-' = stdout)")
    x.set_defaults(func=_cmd_mjcf)
    d = sub.add_parser("describe", help="print the resolved scenario and the initial state as JSON",
                       description="Print the resolved scenario (after extends) and the initial "
                                   "state of the generated MuJoCo model as JSON: every body's CM, "
                                   "the system CM, grasp and end-effector points, RCC centre and "
                                   "deflection.")
    d.add_argument("--scenario", required=True, help="scenario name (scenarios/NAME.toml) or path")
    d.set_defaults(func=_cmd_describe)
    s = sub.add_parser("simulate", help="open-loop plant run (zero or constant command)",
                       description="Run the bare plant open loop with a constant command (default "
                                   "zero) and print a JSON summary and the real-time factor.")
    s.add_argument("--scenario", required=True, help="scenario name (scenarios/NAME.toml) or path")
    s.add_argument("--duration", type=float, default=None,
                   help="simulated seconds (default: scenario.duration_s)")
    s.add_argument("--out", default=None, help="write ground truth as CSV to this file")
    s.add_argument("--log-rate", type=float, default=100.0,
                   help="CSV rows per simulated second (default 100)")
    s.add_argument("--command", type=float, nargs=8, default=None,
                   metavar=("FX", "FY", "TAU0", "T11", "T12", "T21", "T22", "T31"),
                   help="constant command: body-frame thrust [N], base torque, 5 joint torques "
                        "[N m]; clipped to the scenario limits")
    s.set_defaults(func=_cmd_simulate)
