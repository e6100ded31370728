"""Plant-computed forces: obstacle (unilateral spring), RCC (spring-damper), pivot reaction."""

import mujoco
import numpy as np
import pytest

from mic_sffr.scenario import scenario


@pytest.mark.parametrize("pen", [1e-4, 1e-3, 5e-3])
def test_obstacle_force_is_kw_times_penetration(make_plant, pen):
    g2x = scenario.load("base").derived.grasp2_m[0]
    p = make_plant({"obstacle": {"x_m": g2x - pen}})
    gt = p.ground_truth()
    assert gt["contact"]["penetration_m"] == pytest.approx(pen, rel=1e-9)
    assert gt["contact"]["force_on_object_N"] == pytest.approx([-1e5 * pen, 0.0], rel=1e-9)
    # the force acts on the system: dP/dt = F_wall (one 0.1 ms step from rest)
    P0 = gt["linear_momentum_Ns"]
    p.step_to(1e-4)
    dP = (p.ground_truth()["linear_momentum_Ns"] - P0) / 1e-4
    assert dP == pytest.approx([-1e5 * pen, 0.0], rel=2e-3, abs=1e-9)


@pytest.mark.parametrize("gap", [1e-6, 1e-3, 0.5])
def test_obstacle_force_is_zero_apart(make_plant, gap):
    g2x = scenario.load("base").derived.grasp2_m[0]
    p = make_plant({"obstacle": {"x_m": g2x + gap}})
    gt = p.ground_truth()
    assert gt["contact"]["force_on_object_N"][0] == 0.0 and not gt["contact"]["in_contact"]
    p.step_to(1e-3)
    assert np.linalg.norm(p.ground_truth()["linear_momentum_Ns"]) < 1e-20


def _state_with_rcc_motion(make_plant, over=None):
    p = make_plant(over)
    rng = np.random.default_rng(11)
    p.set_velocity(rng.normal(0, 0.3, p.model.nv))
    p.step_to(0.02)
    return p


@pytest.mark.parametrize("over", [None, {"rcc": {"stiffness_N_per_m": [1000.0, 3000.0],
                                                 "damping_Ns_per_m": [100.0, 700.0]}}])
def test_rcc_force_follows_spring_damper_law(make_plant, over):
    """F_on_object = -R (K R^T d + B R^T ddot), d = grasp2 - rcc_centre, R = arm 2 last-link
    frame; d and ddot taken from MuJoCo's site positions and site velocities."""
    p = _state_with_rcc_motion(make_plant, over)
    gt = p.ground_truth()
    m, d = p.model, p.data
    sc, sg = m.site("rcc_centre").id, m.site("object_grasp2").id
    dd = d.site_xpos[sg][:2] - d.site_xpos[sc][:2]
    vc, vg = np.zeros(6), np.zeros(6)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, sc, vc, 0)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, sg, vg, 0)
    ddot = vg[3:5] - vc[3:5]
    R = d.site_xmat[sc].reshape(3, 3)[:2, :2]
    K = np.diag(p.scn.rcc.stiffness_N_per_m)
    B = np.diag(p.scn.rcc.damping_Ns_per_m)
    F = -R @ (K @ R.T @ dd + B @ R.T @ ddot)
    assert np.linalg.norm(dd) > 1e-4 and np.linalg.norm(ddot) > 1e-3       # loaded, moving
    assert gt["rcc"]["force_on_object_N"] == pytest.approx(F, rel=1e-9, abs=1e-9)
    assert gt["rcc"]["deflection_m"] == pytest.approx(dd, abs=1e-15)
    assert gt["ee_force_on_object"][1][:2] == pytest.approx(F, rel=1e-9, abs=1e-9)


def test_rcc_force_by_finite_difference_of_deflection(make_plant):
    """Same law with ddot from a central difference of d over +-1 physics step."""
    p = _state_with_rcc_motion(make_plant)
    t = p.t_s
    d_m = p.ground_truth()["rcc"]["deflection_m"]
    p.step_to(t + 1e-4)
    g = p.ground_truth()
    p.step_to(t + 2e-4)
    d_p = p.ground_truth()["rcc"]["deflection_m"]
    ddot = (d_p - d_m) / 2e-4
    F = -(1200.0 * g["rcc"]["deflection_m"] + 500.0 * ddot)
    assert np.linalg.norm(500.0 * ddot) > 0.1                  # the damping term matters here
    # the central difference's error, O(h^2) times the third derivative, is ~1e-4 N here
    assert g["rcc"]["force_on_object_N"] == pytest.approx(F, abs=1e-3)


def test_ee_forces_balance_object_newton(make_plant):
    """Newton on the object: pivot reaction (EE1 sensor, MuJoCo force sensor) + RCC force (EE2)
    + wall force = (m_obj) a_G, a_G by central difference of the object CM velocity."""
    g2x = scenario.load("base").derived.grasp2_m[0]
    p = make_plant({"obstacle": {"x_m": g2x + 0.002}})
    rng = np.random.default_rng(2)
    p.set_velocity(rng.normal(0, 0.3, p.model.nv) + np.eye(p.model.nv)[0] * 0.5)
    p.step_to(0.01)
    assert p.ground_truth()["contact"]["in_contact"]
    h = 1e-4
    t = p.t_s
    v0 = p.ground_truth()["object_rate"][:2]
    p.step_to(t + h)
    g = p.ground_truth()
    p.step_to(t + 2 * h)
    v2 = p.ground_truth()["object_rate"][:2]
    a = (v2 - v0) / (2 * h)
    f = g["ee_force_on_object"][0][:2] + g["ee_force_on_object"][1][:2] + g["contact"]["force_on_object_N"]
    assert f == pytest.approx(p.scn.object.mass_kg * a, rel=1e-4, abs=1e-4)
    assert abs(g["ee_force_on_object"][0][2]) < 1e-9        # pivot: no torque on the object


def _rotated(make_plant, over, dq=0.3):
    """A plant with the object turned dq about its pivot (so grasp point 2 and the CM differ in
    y as well as x), forward-evaluated; its object wrench row of xfrc_applied and site positions."""
    p = make_plant(over)
    j = mujoco.mj_name2id(p.model, mujoco.mjtObj.mjOBJ_JOINT, "object_pivot")
    p.data.qpos[p.model.jnt_qposadr[j]] += dq
    mujoco.mj_forward(p.model, p.data)
    site = {n: p.data.site(n).xpos[:2].copy() for n in ("object_cm", "object_grasp2")}
    return p, p.data.xfrc_applied[p.model.body("object").id].copy(), site, p.data.xipos[p.model.body("object").id][:2]


@pytest.mark.parametrize("point,site", [("grasp2", "object_grasp2"), ("cm", "object_cm")])
def test_obstacle_acts_at_its_contact_point(make_plant, point, site):
    """obstacle.contact_point picks the object point the wall pushes on: the penetration is that
    point's x past the wall, the force -k_w pen along x, and its moment about the object's CM
    r x F = -(y_point - y_cm) F_x: zero at the CM, nonzero at grasp point 2 once the object is
    turned. Measured as the change of the object's applied wrench against the wall far away
    (same state, so the RCC part cancels)."""
    pen, kw = 2e-3, 1e5
    _, far, s, cm = _rotated(make_plant, {"obstacle": {"x_m": 50.0, "contact_point": point}})
    p, near, s2, _ = _rotated(make_plant, {"obstacle": {"x_m": float(s[site][0]) - pen, "contact_point": point}})
    assert s2[site] == pytest.approx(s[site], abs=1e-12)
    assert p.ground_truth()["contact"]["penetration_m"] == pytest.approx(pen, rel=1e-6)
    d = near - far
    fw = -kw * pen
    assert d[0] == pytest.approx(fw, rel=1e-6) and d[1] == pytest.approx(0.0, abs=1e-9)
    moment = -(s[site][1] - cm[1]) * fw
    assert d[5] == pytest.approx(moment, rel=1e-6, abs=1e-9)
    if point == "grasp2":
        assert abs(moment) > 1e-3 * abs(fw) * 0.2   # the turned object's edge is off the CM in y
    else:
        assert abs(d[5]) < 1e-9


@pytest.mark.parametrize("bodies", ["object", "all"])
def test_the_wall_pushes_every_body_only_with_contact_bodies_all(make_plant, bodies):
    """[obstacle] contact_bodies: "object" (the paper) leaves a link past the wall untouched; "all"
    gives each of its capsule ends (radius LINK_RADIUS_M) past the wall the unilateral spring
    -k (x + r - x_wall) on x, about the link's CM, and the system's linear momentum changes by the
    sum of the wall's forces (dP/dt over one 0.1 ms step from rest). The base's corners likewise."""
    from mic_sffr.plant import model as mdl
    base = scenario.load("cepheus_wheel")
    tip = base.derived.grasp1_m[0]          # arm1's tip (= the payload's CM, which the wall also touches)
    xw = tip - 0.01
    p = make_plant({"obstacle": {"x_m": xw, "contact_bodies": bodies}}, name="cepheus_wheel")
    m, d = p.model, p.data
    mujoco.mj_forward(m, d)
    k = p.scn.obstacle.stiffness_N_per_m
    want = {}
    for site, r in mdl.wall_contact_points(p.scn):
        s = m.site(site).id
        pen = d.site_xpos[s][0] + r - xw
        if pen > 0:
            b = int(m.site_bodyid[s])
            f, n = want.get(b, (0.0, 0.0))
            want[b] = (f - k * pen, n + (d.site_xpos[s][1] - d.xipos[b][1]) * k * pen)
    link2 = m.body("arm1_link2").id
    if bodies == "object":
        assert not mdl.wall_contact_points(p.scn) and not want
        assert d.xfrc_applied[link2][[0, 5]].tolist() == [0.0, 0.0]
        return
    assert link2 in want, "the forearm's tip is past the wall: a contact"
    for b, (f, n) in want.items():
        assert d.xfrc_applied[b][0] == pytest.approx(f, rel=1e-12) and d.xfrc_applied[b][5] == pytest.approx(n, rel=1e-9)
    total = sum(f for f, _ in want.values()) + p.ground_truth()["contact"]["force_on_object_N"][0]
    P0 = p.ground_truth()["linear_momentum_Ns"]
    p.step_to(1e-4)
    dP = (p.ground_truth()["linear_momentum_Ns"] - P0) / 1e-4
    assert dP[0] == pytest.approx(total, rel=5e-3)
