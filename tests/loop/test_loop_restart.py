"""A controller restart does not yank the robot (issue 24): `mic_sffr/stack/run_stack.py
--restart-controller-at 3` ends the controller after 3 s of its time and starts a new one, which
joins the plant under way (its first sensor set has plant time > 0) and re-anchors the desired
trajectory where the plant is (firmware/core/include/mic/controller.hpp, anchor()). Before, the
new controller's trajectory restarted at the scenario's start, 3 s of travel away from the object.
One run in lockstep (deterministic) and one in real time (the plant drifts through the restart's
gap with its actuators zeroed by the watchdog)."""
from __future__ import annotations

import json

import numpy as np
import pytest

SCENARIO = "fig4_mdes_1"   # free motion until the desired path reaches the wall near 7.3 s
DURATION_S, RESTART_S = 6.0, 3.0
#: the free-motion bound of the paper's run after its saturated start (test_loop_lockstep: 1 mm)
FREE_MOTION_ERROR_M = 1e-3


def restarted_run(stack, mode: str, run_dir) -> tuple[dict, np.ndarray]:
    """run.json and the object error of the second controller, |e| per cycle."""
    stack(SCENARIO, mode, DURATION_S, run_dir, extra=("--restart-controller-at", str(RESTART_S)))
    info = json.loads((run_dir / "run.json").read_text())
    from mic_sffr.telemetry import lcmlog
    st = lcmlog.read(run_dir / "telemetry.lcmlog")["MIC_CONTROLLER_STATUS"]
    back = np.where(np.diff(st["utime"]) < 0)[0]
    assert len(back) == 1, "one restart: the second controller's time starts again from 0"
    return info, np.linalg.norm(np.asarray(st["object_error_m"])[int(back[0]) + 1:], axis=1)


def test_a_restarted_controller_joins_in_lockstep_without_a_yank(stack, tmp_path):
    info, err = restarted_run(stack, "lockstep", tmp_path / "lockstep")
    before, after = info["controller_summary_before_restart"], info["controller_summary"]
    assert not before["joined_running_plant"] and before["trajectory_anchors"] == 0
    assert after["joined_running_plant"] and after["trajectory_anchors"] == 1
    assert err.max() < FREE_MOTION_ERROR_M, f"object error after the restart up to {err.max():.3e} m"
    # its first SYNC (Cycle 0) is stale for the plant; the plant's heartbeat says where the cycle
    # sequence stands and the controller sends SYNC LastCycle + 2 at once: no cycle lost
    assert after["final_mode"] == "run" and after["rejoins"] == 1 and after["sensor_timeouts"] == 0
    assert info["plant_summary"]["plant_time_s"] == pytest.approx(DURATION_S, abs=1e-9)
    assert info["plant_summary"]["sync_missing_episodes"] == 1, "the plant saw one controller go silent"


def test_a_restarted_controller_joins_in_real_time_without_a_yank(stack, tmp_path):
    info, err = restarted_run(stack, "realtime", tmp_path / "realtime")
    after = info["controller_summary"]
    assert after["joined_running_plant"] and after["trajectory_anchors"] >= 1 and after["rejoins"] == 1
    # the plant drifted through the gap (watchdog: zero actuators); the new trajectory starts where
    # it is, so the error starts at 0 and stays in free-motion size (a machine stall may add holds:
    # the test judges the yank, not this VM's scheduling)
    assert err.max() < 5 * FREE_MOTION_ERROR_M, f"object error after the restart up to {err.max():.3e} m"
    assert after["final_reason"] != "loss_of_control"
