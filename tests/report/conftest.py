"""Fixtures of the report tests: the generated LCM Python types (from the build,
else generated here by the pinned wheel's lcm-gen into a temporary folder, so
these tests need no firmware build and no network) and synthetic runs."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _ensure_types(tmp_root: Path) -> None:
    from mic_sffr.telemetry import telemetry_types as tt
    try:
        tt.module()
        return
    except tt.TelemetryTypesError:
        pass
    out = tmp_root / "python"
    out.mkdir(parents=True, exist_ok=True)
    gen = Path(sys.executable).parent / "lcm-gen"
    lcm_files = sorted(str(p) for p in (REPO / "lcm_types").glob("*.lcm"))
    r = subprocess.run([str(gen), "--python", "--ppath", str(out), *lcm_files], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.fail(f"lcm-gen failed ({gen}): {r.stderr}")
    os.environ["MIC_LCM_PYTHON_DIR"] = str(out)
    tt.module()


@pytest.fixture(scope="session", autouse=True)
def lcm_types(tmp_path_factory):
    _ensure_types(tmp_path_factory.mktemp("lcm_types"))


@pytest.fixture(scope="session")
def synth_runs(tmp_path_factory, lcm_types):
    """The five cases as synthetic runs (ideal closed loop, report_synth), 12 s each,
    in RUNS_ROOT/<case>/ with run.json naming the scenario. Returns (root, answers)."""
    import json

    from . import report_synth as rs
    from mic_sffr.scenario import scenario

    root = tmp_path_factory.mktemp("paper")
    answers = {}
    for name in ("fig4_mdes_1", "fig4_mdes_0p5", "fig4_mdes_0p2", "fig5_mdes_0p15", "fig5_mdes_1p0"):
        scn = scenario.load(name)
        c = scn.controller
        cfg = rs.SynthCfg(m_des=c.desired_mass_kg, kp=c.stiffness_N_per_m, kd=c.damping_Ns_per_m,
                          duration_s=12.0, sat_s=0.02, disturbance=scn.disturbance.base.enabled,
                          x_wall_m=scn.obstacle.x_m, k_wall_N_per_m=scn.obstacle.stiffness_N_per_m,
                          edge_m=scn.object.grasp_offset_m[1])
        d = root / f"run_{name}"
        answers[name] = rs.write_run(d / "telemetry.lcmlog", cfg)
        (d / "run.json").write_text(json.dumps({"scenario": name}))
    return root, answers
