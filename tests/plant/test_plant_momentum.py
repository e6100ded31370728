"""Free floating (no actuation, no external force): linear momentum and angular momentum about
the system CM are conserved, and the system CM moves on a straight line at constant speed.
Everything internal stays active: the pivot, the RCC spring-damper (with damping)."""
import mujoco
import numpy as np
import pytest

T_S = 10.0
REL_TOL = 1e-8


@pytest.fixture(scope="module")
def free_run():
    from mic_sffr.scenario import scenario
    from mic_sffr.plant.plant import Plant
    scn = scenario.load("base", {"obstacle": {"x_m": 1.0e3}})      # wall far away
    p = Plant(scn)
    rng = np.random.default_rng(20240611)
    qvel = rng.normal(0.0, 0.3, p.model.nv)                        # incl. the object's pivot dof
    p.set_velocity(qvel)
    g0 = p.ground_truth()
    track = []
    for k in range(1, 101):
        p.step_to(k * T_S / 100)
        g = p.ground_truth()
        track.append((g["t_s"], g["system_cm_m"].copy(), np.linalg.norm(g["rcc"]["force_on_object_N"])))
    return p, g0, g, track


def test_linear_momentum_conserved(free_run):
    _, g0, g1, _ = free_run
    P0, P1 = g0["linear_momentum_Ns"], g1["linear_momentum_Ns"]
    assert np.linalg.norm(P0) > 0.1                   # the test means something
    assert np.linalg.norm(P1 - P0) / np.linalg.norm(P0) < REL_TOL


def test_angular_momentum_about_cm_conserved(free_run):
    _, g0, g1, _ = free_run
    L0, L1 = g0["angular_momentum_about_cm_Nms"], g1["angular_momentum_about_cm_Nms"]
    assert abs(L0) > 0.1
    assert abs(L1 - L0) / abs(L0) < REL_TOL


def test_rcc_was_loaded_during_the_run(free_run):
    """The conservation above is not trivial: the RCC carried force (internal)."""
    _, _, _, track = free_run
    assert max(f for _, _, f in track) > 0.2       # N; compare with the 1e-8 tolerance


def test_cm_moves_on_a_straight_line(free_run):
    _, g0, _, track = free_run
    v = g0["cm_velocity_m_per_s"]
    c0 = g0["system_cm_m"]
    for t, c, _ in track:
        assert np.linalg.norm(c - (c0 + v * t)) < 1e-9 * max(1.0, np.linalg.norm(v) * t)


def test_momentum_matches_mujoco_subtree_quantities(free_run):
    """Our body-by-body momentum equals MuJoCo's subtree linear velocity x mass and subtree
    angular momentum (about the subtree CM) for the whole system."""
    p, _, _, _ = free_run
    m, d = p.model, p.data
    mujoco.mj_forward(m, d)
    mujoco.mj_subtreeVel(m, d)
    b = m.body("base").id
    g = p.ground_truth()
    assert g["linear_momentum_Ns"] == pytest.approx(m.body_subtreemass[b] * d.subtree_linvel[b][:2], rel=1e-12, abs=1e-12)
    assert g["angular_momentum_about_cm_Nms"] == pytest.approx(d.subtree_angmom[b][2], rel=1e-12, abs=1e-12)
