"""Disturbances (paper Sec. 4): steps that switch on once the base CM reaches x = 1.5 m."""
import numpy as np
import pytest


def _translating_plant(make_plant, name, speed=1.0):
    """The whole system translating rigidly at `speed` m/s in x (no internal motion)."""
    p = make_plant(name=name)
    v = np.zeros(p.model.nv)
    v[p.qi[0]] = speed
    p.set_velocity(v)
    return p


def test_disturbances_switch_on_when_base_crosses_trigger(make_plant):
    p = _translating_plant(make_plant, "fig5_mdes_0p15")
    x0 = p.scn.derived.base_position_m[0]
    t_cross = (1.5 - x0) / 1.0
    p.step_to(t_cross - 1e-3)
    g = p.ground_truth()
    assert g["q"][0] < 1.5
    assert not g["disturbance"]["base"]["active"] and not g["disturbance"]["arm"]["active"]
    assert np.all(g["disturbance"]["base"]["force_N"] == 0)
    p.step_to(t_cross + 1e-3)
    g = p.ground_truth()
    for k in ("base", "arm"):
        assert g["disturbance"][k]["active"]
        assert g["disturbance"][k]["since_s"] == pytest.approx(t_cross, abs=1.5e-4)   # 1 step
    assert g["disturbance"]["base"]["force_N"] == pytest.approx([50.0, 50.0])
    assert g["disturbance"]["base"]["torque_Nm"] == 50.0


def test_disturbance_wrench_acts_where_specified(make_plant):
    """After the trigger: dP/dt = F_base + F_arm (inertial frame) and dL_cm/dt =
    n_base + (p_base - c) x F_base + (p_arm - c) x F_arm, with p_base the body point (0.5, 0.5)
    and p_arm arm 2's second joint."""
    p = _translating_plant(make_plant, "fig5_mdes_0p15")
    p.step_to(1.6)
    pts = p.points()
    j1 = p.data.site_xpos[p.model.site("arm2_joint1").id][:2].copy()
    g0 = p.ground_truth()
    h = 1e-4
    p.step_to(1.6 + h)
    g1 = p.ground_truth()
    F = np.array([50.0, 50.0])
    assert (g1["linear_momentum_Ns"] - g0["linear_momentum_Ns"]) / h == pytest.approx(2 * F, rel=1e-6)
    c = g0["system_cm_m"]
    cross = lambda r, f: r[0] * f[1] - r[1] * f[0]   # noqa: E731
    pb = pts["base_disturbance_point"]
    pa = pts["arm_disturbance_point"]
    # base body point (0.5, 0.5) in the base frame
    psi = g0["q"][2]
    R = np.array([[np.cos(psi), -np.sin(psi)], [np.sin(psi), np.cos(psi)]])
    assert pb == pytest.approx(g0["q"][:2] + R @ [0.5, 0.5], abs=1e-12)
    # arm 2's second joint: joint 1 + (r + l) along link 1
    arm2 = p.scn.appendage("arm2")
    cm1 = pts["bodies_cm"]["arm2_link1"]
    assert pa == pytest.approx(j1 + (arm2.link_r_m[0] + arm2.link_l_m[0]) / arm2.link_r_m[0] * (cm1 - j1), abs=1e-12)
    dL = 50.0 + cross(pb - c, F) + cross(pa - c, F)
    rate = (g1["angular_momentum_about_cm_Nms"] - g0["angular_momentum_about_cm_Nms"]) / h
    assert rate == pytest.approx(dL, rel=1e-3)


def test_disabled_disturbances_never_switch_on(make_plant):
    p = _translating_plant(make_plant, "fig4_mdes_1")
    p.step_to(1.6)
    g = p.ground_truth()
    assert g["q"][0] > 1.5
    assert not g["disturbance"]["base"]["active"] and not g["disturbance"]["arm"]["active"]
    assert np.linalg.norm(g["linear_momentum_Ns"] - [72.0, 0.0]) < 1e-9


def test_a_torque_past_mujocos_acceleration_bound_is_reported_as_divergence(make_plant):
    """MuJoCo resets a state whose acceleration exceeds 1e10 (mjMAXVAL) to qpos0 and warns;
    Plant.diverged reports it (the native node ends its run there), and a sane torque does not."""
    over = {"disturbance": {"base": {"enabled": True, "torque_Nm": 1e12, "force_N": [0.0, 0.0],
                                     "trigger_base_x_m": -100.0}}}
    p = make_plant(over)
    p.step_to(1e-3)
    assert p.diverged
    sane = make_plant({"disturbance": {"base": {"enabled": True, "torque_Nm": 400.0,
                                                "trigger_base_x_m": -100.0}}})
    sane.step_to(1e-3)
    assert not sane.diverged
