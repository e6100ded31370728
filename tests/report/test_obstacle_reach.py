"""mic_sffr/analysis/obstacle_reach.py: which bodies pass the wall that acts on the object's contact point
only. The geometry's largest x against an independent one (the corners of a box, points on a
capsule's surface), the pose of a truth record (the object's CM site at the logged position),
and a body placed past the wall by a known depth found with that depth."""
from __future__ import annotations

import mujoco
import numpy as np
import pytest

from mic_sffr.plant import model as pm
from mic_sffr.scenario import scenario
from mic_sffr.analysis import obstacle_reach as orr


@pytest.fixture(scope="module")
def plant():
    scn = scenario.load("fig4_mdes_1")
    m = pm.build_model(scn)
    return scn, m


def _keyframe_truth(scn, m, n: int, shift_x=0.0):
    """n truth records at the initial state, the base moved by shift_x (a function of the record
    index), as MIC_PLANT_TRUTH columns."""
    d = mujoco.MjData(m)
    d.qpos[:] = pm.initial_qpos(m, scn)
    mujoco.mj_kinematics(m, d)
    q0 = np.array([d.qpos[i] for i in pm.q_indices(m, scn)])
    ten = m.tendon("object_angle").id
    mujoco.mj_forward(m, d)
    angle = float(d.ten_length[ten])
    q = np.tile(q0, (n, 1))
    q[:, 0] += np.array([shift_x(k) for k in range(n)]) if callable(shift_x) else shift_x
    return {"utime": np.arange(n) * 1000, "q": q, "object_angle_rad": np.full(n, angle)}


def _brute_max_x(m, d, g) -> float:
    """The largest x over points of the geom: a box's 8 corners; a capsule as the segment's
    points swept by a sphere of its radius (a fine grid of directions)."""
    R, c, s = d.geom_xmat[g].reshape(3, 3), d.geom_xpos[g], m.geom_size[g]
    if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
        signs = np.array(list(np.ndindex(2, 2, 2))) * 2 - 1
        return float(max((c + R @ (sg * s[:3]))[0] for sg in signs))
    assert m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE
    lat, lon = np.meshgrid(np.linspace(-np.pi / 2, np.pi / 2, 721), np.linspace(0, 2 * np.pi, 1441))
    dirs = np.stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)], -1).reshape(-1, 3)
    seg = [c + R @ np.array([0.0, 0.0, u * s[1]]) for u in np.linspace(-1, 1, 21)]
    return float(max(p[0] + s[0] * dirs[:, 0].max() for p in seg))


def test_geom_max_x_is_the_surfaces_largest_x(plant):
    scn, m = plant
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    for _ in range(3):
        d.qpos[:] = pm.initial_qpos(m, scn)
        d.qpos[:] += rng.uniform(-1.0, 1.0, m.nq)
        mujoco.mj_kinematics(m, d)
        for g in range(m.ngeom):
            if m.geom_bodyid[g] == 0:
                continue
            assert orr.geom_max_x(m, d, g) == pytest.approx(_brute_max_x(m, d, g), abs=2e-4), m.body(m.geom_bodyid[g]).name


def test_a_truth_record_puts_the_object_cm_where_the_plant_logged_it(plant):
    """set_pose: q in the DBC's order and the object's absolute angle give the model's state
    (the CM site of a forward pass from the initial state equals the keyframe's)."""
    scn, m = plant
    d = mujoco.MjData(m)
    d.qpos[:] = pm.initial_qpos(m, scn)
    mujoco.mj_kinematics(m, d)
    want = d.site("object_cm").xpos.copy()
    t = _keyframe_truth(scn, m, 1)
    d2 = mujoco.MjData(m)
    orr.pose_setter(m)(d2, t["q"][0], t["object_angle_rad"][0])
    mujoco.mj_kinematics(m, d2)
    np.testing.assert_allclose(d2.site("object_cm").xpos, want, atol=1e-12)


def test_a_body_moved_past_the_wall_is_found_with_its_depth_and_time(plant):
    """The wall 40 mm left of the rightmost geometry from record 50 on: every body past it is
    reported from t = 50 ms, the deepest by 40 mm; nothing before; the body carrying the contact
    point is marked as the modeled one."""
    scn, m = plant
    t = _keyframe_truth(scn, m, 100)
    d = mujoco.MjData(m)
    orr.pose_setter(m)(d, t["q"][0], t["object_angle_rad"][0])
    mujoco.mj_kinematics(m, d)
    right = max(orr.geom_max_x(m, d, g) for g in range(m.ngeom) if m.geom_bodyid[g] != 0)
    t = _keyframe_truth(scn, m, 100, shift_x=lambda k: 0.0 if k < 50 else 0.5)
    r = orr.reach(m, t, right + 0.5 - 0.040, stride=1)
    assert r["bodies"], r
    assert min(e["first_t_s"] for e in r["bodies"].values()) == pytest.approx(0.050)
    assert max(e["max_m"] for e in r["bodies"].values()) == pytest.approx(0.040, abs=1e-4)
    assert all(e["samples"] == 50 or e["max_m"] < 0.040 for e in r["bodies"].values())
    assert r["modeled_body"] == "object"
    assert orr.reach(m, _keyframe_truth(scn, m, 10), right + 0.01, stride=1)["bodies"] == {}


def test_the_verdict_names_the_unmodeled_bodies_deepest_first():
    r = {"x_wall_m": 3.1, "contact_point": "grasp2", "modeled_body": "object", "bodies": {
        "object": dict(first_t_s=7.4, max_m=0.09, max_at_s=19.9, modeled=True),
        "antenna_link1": dict(first_t_s=13.0, max_m=0.245, max_at_s=14.7, modeled=False),
        "arm2_link1": dict(first_t_s=4.31, max_m=0.823, max_at_s=14.8, modeled=False)}}
    line = orr.verdict_line(r)
    assert line.startswith("past the wall at x = 3.1 m, unopposed: arm2_link1 from t = 4.31 s (up to 823 mm")
    assert line.index("arm2_link1") < line.index("antenna_link1") and "object from" not in line
    assert "acts on the object's grasp2 point only" in line
    r["bodies"] = {"object": r["bodies"]["object"]}
    assert orr.verdict_line(r) is None and orr.verdict_line(None) is None


def test_with_contact_bodies_all_every_body_is_a_modeled_contact_and_the_verdict_says_it_touched():
    """[obstacle] contact_bodies = "all": the wall pushes every body back (plant/plugin/mic_forces.c
    wall_extra_sites), so what passes it is the spring's penetration, not a body going through:
    reach() marks each as modeled, and the verdict names what touched the wall, deepest first."""
    scn = scenario.load("cepheus_wheel")
    m = pm.build_model(scn)
    d = mujoco.MjData(m)
    right = max(orr.geom_max_x(m, d, g) for g in range(m.ngeom) if m.geom_bodyid[g] != 0)
    t = _keyframe_truth(scn, m, 20)
    r = orr.reach(m, t, right - 0.02, stride=1, contact_bodies="all")
    assert r["bodies"] and all(e["modeled"] for e in r["bodies"].values()), r
    line = orr.verdict_line(r)
    assert line.startswith(f"wall at x = {right - 0.02:g} m touched (contact_bodies = all"), line
    assert orr.verdict_line(orr.reach(m, t, right - 0.02, stride=1))   # "object": the same pass is unopposed
