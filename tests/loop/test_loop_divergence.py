"""A simulation that diverges ends the run with a named fault (plant/node: MuJoCo's NaN / Inf /
huge-state warning resets the state to qpos0, so nothing after it is the robot's): a base torque
of 1e12 N m from the first cycle makes the base's acceleration exceed MuJoCo's 1e10 bound in its
first physics step. The plant sends no sample of the reset state, says physics_error in HB_PLANT,
exits 3 naming the plant time; run_stack's verdict and run.json carry that time, and a campaign
run measured from it is not one the law survived."""
from __future__ import annotations

import json

from .conftest import REPO

SCENARIO = REPO / "scenarios" / "fig4_mdes_1_unsat.toml"


def test_a_diverged_simulation_ends_the_run_with_its_plant_time(stack, tmp_path):
    scn = tmp_path / "diverge.toml"
    scn.write_text(f'extends = "{SCENARIO}"\n[disturbance.base]\nenabled = true\ntorque_Nm = 1e12\n'
                   'force_N = [0.0, 0.0]\ntrigger_base_x_m = -100.0\n')
    run_dir = stack(str(scn), "lockstep", 2.0, tmp_path / "run", expect_ok=False)
    out = (run_dir / "run_stack.out").read_text()
    info = json.loads((run_dir / "run.json").read_text())
    assert info["exit_codes"]["plant"] == 3, out[-2000:]
    assert out.startswith("exit 1\n"), "run_stack fails the run"
    t = info["plant_summary"]["physics_diverged_at_s"]
    assert t is not None and 0.0 < t < 0.01, t      # the trigger is met at t = 0
    assert info["plant_summary"]["plant_time_s"] < 0.01, "the plant stepped no further"
    assert f"simulation diverged at plant time {t:.4f} s" in out        # the plant's stderr line
    assert "verdict: the plant's simulation diverged at t = " in out
    from mic_sffr.experiments import compare
    from mic_sffr.experiments.campaign import metrics
    m = metrics.extract(run_dir, scn)
    assert m["physics_diverged_at_s"] == t
    assert not compare.survived(m)
