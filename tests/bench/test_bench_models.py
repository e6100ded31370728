"""mic_sffr/bench/pin_baseline.py (Pinocchio model of the planar tree) and scaling.py (generated
scenarios), and report.py's "not measured" handling."""
from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest

from mic_sffr.bench import pin_baseline as pb
from mic_sffr.bench import report, scaling

pin = pytest.importorskip("pinocchio")


@pytest.fixture(scope="module")
def scn():
    return pb._scenario("base")


def test_pinocchio_crba_equals_mujoco_mass_matrix(scn):
    """Two independent rigid-body codes, same tree: CRBA == mj_fullM to 1e-9 at q0 and random q."""
    cc = pb.crosscheck(scn, n_random=10, seed=4)
    assert cc["configurations"] == 11
    assert cc["max_abs_diff"] <= 1e-9, cc


def test_pinocchio_tree_is_planar_and_consistent(scn):
    """Kinetic energy 1/2 v^T M v equals the sum over bodies of 1/2 m |v_cm|^2 + 1/2 izz w^2
    computed from Pinocchio's own body velocities (mass matrix consistent with the kinematics)."""
    model, tips = pb.build_pin(scn)
    data = model.createData()
    q = np.array(scn.derived.q0)
    v = np.linspace(-0.5, 0.7, model.nv)
    M = pb.crba_full(model, data, q)
    pin.forwardKinematics(model, data, q, v)
    T = 0.0
    for j in range(1, model.njoints):
        I, vel = model.inertias[j], data.v[j]
        T += 0.5 * float(vel.vector @ (I.matrix() @ vel.vector))
    assert 0.5 * v @ M @ v == pytest.approx(T, rel=1e-12)
    assert len(tips) == len(scn.appendages)
    # planar: the Jacobian of every tip has no z-translation, no x/y rotation
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    for f in tips:
        J = pin.getFrameJacobian(model, data, f, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        assert np.abs(J[[2, 3, 4], :]).max() == 0.0


def test_python_timing_shape(scn):
    r = pb.time_python(scn, 50)
    assert set(r) == {"crba", "nle", "jacobians", "all"}
    assert all(v["count"] == 50 and v["median"] > 0 for v in r.values())


def test_model_text_round_trip(scn):
    """The C++ baseline's input lists every joint once and q0 with nq values."""
    t = pb.model_text(scn).splitlines()
    assert sum(1 for l in t if l.startswith("J ")) == len(scn.derived.q0)
    assert sum(1 for l in t if l.startswith("F ")) == len(scn.appendages)
    assert len(t[-1].split()) - 1 == len(scn.derived.q0)


def test_scaling_scenarios(tmp_path):
    """N = 1, 2, 4, 8 are valid mic_sffr scenarios with 3 + 2N + 1 DOF (antenna kept); N = 2 has
    base.toml's appendages; N = 1 holds the object by its pivot alone (one end-effector)."""
    rows = {r["arms"]: r for r in scaling.generate(tmp_path, (1, 2, 4, 8))}
    for n in (1, 2, 4, 8):
        assert rows[n]["valid_for_plant_sim"], rows[n]["error"]
        assert rows[n]["dof"] == 3 + 2 * n + 1
    one = pb._scenario(tmp_path / "arms1.toml")
    assert [a.end_effector for a in one.appendages] == ["pivot", "none"] and one.rcc_arm is None
    base = tomllib.loads(scaling.BASE.read_text())["appendage"]
    two = tomllib.loads((tmp_path / "arms2.toml").read_text())["appendage"]
    assert two == base
    s8 = pb._scenario(tmp_path / "arms8.toml")
    mounts = [a.mount_angle_deg for a in s8.appendages]
    assert len(set(mounts)) == len(mounts), "no two appendages on the same mount"
    # the 8-arm tree still matches MuJoCo's mass matrix
    assert pb.crosscheck(s8, n_random=2)["ok"]


def test_scaling_core_bench_missing_or_placeholder(tmp_path):
    """A missing binary or one that prints no JSON is reported as not measured, with the reason."""
    r = scaling.bench_core(tmp_path / "nope", tmp_path / "x.toml")
    assert r == {"measured": False, "reason": f"{tmp_path / 'nope'} not built"}
    fake = tmp_path / "mic_bench_core"
    fake.write_text("#!/bin/sh\nexit 0\n")
    fake.chmod(0o755)
    r = scaling.bench_core(fake, tmp_path / "x.toml")
    assert not r["measured"] and "does not take a scenario" in r["reason"]


def test_report_marks_missing_sections(tmp_path):
    """Every section without input says 'not measured: <reason>'; a measured one shows numbers."""
    (tmp_path / "lockstep.json").write_text(json.dumps({"measured": False, "reason": "no loop yet"}))
    (tmp_path / "physics.json").write_text(json.dumps({"scenario": "s", "simulated_s": 2.0, "wall_s": 1.0,
                                                       "real_time_factor": 2.0}))
    text = report.build(tmp_path, tmp_path / "report.md")
    for h in ("## 1.", "## 2.", "## 3.", "## 4.", "## 5.", "## 6."):
        assert h in text
    assert "not measured: no loop yet" in text
    assert "| 2.00 | 1.00 | 2.00 |" in text
    assert "not measured: " in text.split("## 5.")[1].split("## 6.")[0]  # busload.json missing


def test_robot_trees_one_row_per_distinct_tree():
    """make bench's per-robot compute rows (section 6): one per distinct tree of scenarios/ (the
    limits and the maneuver do not change the compute): the paper's ten cases and their _unsat
    twins share one, a URDF scenario is its TOML twin's tree and is not repeated, and the
    one-arm Cepheus with its wheel has 3 + 2 + 1 DOF."""
    rows = scaling.robot_trees()
    by_first = {r["scenarios"][0]: r for r in rows}
    paper = next(r for r in rows if "fig4_mdes_1" in r["scenarios"])
    assert {"fig4_mdes_1_unsat", "fig5_mdes_0p15", "fig5_mdes_1p0_unsat"} <= set(paper["scenarios"])
    assert paper["dof"] == 8
    assert not any(n.startswith("urdf_") for r in rows for n in r["scenarios"])
    assert by_first["cepheus_wheel"]["dof"] == 6 and by_first["cepheus_wheel"]["scenarios"] == [
        "cepheus_wheel", "cepheus_wheel_unsat"]
    assert len({r["path"] for r in rows}) == len(rows)
