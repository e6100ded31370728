#!/usr/bin/env python3
"""`make view RUN_DIR=...`: replay a run's ground truth in MuJoCo's viewer (needs a display).

    python -m mic_sffr.live.view_run RUN_DIR [--speed 1.0]

Loads the MJCF that ran (RUN_DIR/plant.xml, with its mic.forces plugin) and sets the model's
state from every MIC_PLANT_TRUTH record of RUN_DIR/telemetry.lcmlog (q and the object's angle),
paced at --speed times real time. Exit 2 naming what is missing (run folder, model, log, display).
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir")
    ap.add_argument("--speed", type=float, default=1.0)
    a = ap.parse_args()
    run = Path(a.run_dir)
    model, log = run / "plant.xml", run / "telemetry.lcmlog"
    for f in (model, log):
        if not f.is_file():
            print(f"view_run: {f}: not found (a run folder of `make run` holds both)", file=sys.stderr)
            return 2
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        print("view_run: MuJoCo's viewer needs a display (DISPLAY is unset); the plots of the run "
              "folder (make run writes them) need none", file=sys.stderr)
        return 2
    import mujoco
    import mujoco.viewer

    from mic_sffr.telemetry import lcmlog
    from mic_sffr.plant.native import load_plugin
    load_plugin()
    m = mujoco.MjModel.from_xml_path(str(model))
    d = mujoco.MjData(m)
    truth = lcmlog.read(log)["MIC_PLANT_TRUTH"]
    from mic_sffr.analysis.obstacle_reach import pose_setter
    set_pose = pose_setter(m)
    with mujoco.viewer.launch_passive(m, d) as v:
        t0 = time.monotonic()
        for k in range(truth.n):
            if not v.is_running():
                break
            set_pose(d, truth["q"][k], truth["object_angle_rad"][k])
            mujoco.mj_forward(m, d)
            v.sync()
            wait = truth["utime"][k] * 1e-6 / a.speed - (time.monotonic() - t0)
            if wait > 0:
                time.sleep(wait)
    return 0


if __name__ == "__main__":
    sys.exit(main())
