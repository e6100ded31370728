"""The generated MuJoCo model against the scenario and an independent planar kinematics."""
import math

import mujoco
import numpy as np
import pytest

from mic_sffr.scenario import kinematics

from mic_sffr.plant import model as mdl, native

from mic_sffr.scenario import scenario


@pytest.fixture(scope="module", autouse=True)
def plugin():
    """The plant MJCF names the mic.forces engine plugin: load it (the file alone used to pass
    only after another test had loaded it)."""
    native.load_plugin()


@pytest.fixture(scope="module")
def scn():
    return scenario.load("base")


def test_mjcf_is_generated_planar_zero_gravity_rk4(scn):
    xml = mdl.build_mjcf(scn)
    m = mujoco.MjModel.from_xml_string(xml)
    assert np.all(m.opt.gravity == 0)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert m.opt.timestep == pytest.approx(1.0 / scn.plant.physics_rate_Hz)
    assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)
    # planar: hinges about z and slides along x / y only
    for j in range(m.njnt):
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
            assert tuple(m.jnt_axis[j]) == (0, 0, 1)
        else:
            assert m.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE and m.jnt_axis[j][2] == 0


def test_masses_and_planar_inertias_from_scenario(scn):
    m = mdl.build_model(scn)
    b = lambda n: m.body(n).id  # noqa: E731
    assert m.body_mass[b("base")] == scn.base.mass_kg
    assert m.body_inertia[b("base")][2] == scn.base.inertia_kgm2
    for ap in scn.appendages:
        for i in range(ap.n_links):
            k = b(f"{ap.name}_link{i + 1}")
            assert m.body_mass[k] == ap.link_mass_kg[i]
            assert m.body_inertia[k][2] == pytest.approx(ap.link_inertia_kgm2[i])
            assert m.body_ipos[k][0] == ap.link_r_m[i]
    assert m.body_mass[b("object")] == scn.object.mass_kg   # m_s = 0 in the paper's case
    assert m.body_inertia[b("object")][2] == scn.object.inertia_kgm2
    assert m.body_subtreemass[b("base")] == pytest.approx(72.0)



def test_plant_truth_scales_the_plants_inertial_parameters_only():
    """Model error (plant_truth): the plant's body masses and inertias are the model's times
    each scale; the geometry and the initial pose (q0, from the model's values) are unchanged."""
    s = dict(base_mass_scale=1.1, base_inertia_scale=0.9, link_mass_scale=[1.05, 0.95, 1.02, 0.98, 1.2],
             link_inertia_scale=[0.9, 1.1, 1.0, 1.03, 0.8], object_mass_scale=1.07, object_inertia_scale=0.93)
    nom = scenario.load("base")
    err = scenario.load("base", overrides={"plant_truth": s})
    assert nom.plant_truth.exact and not err.plant_truth.exact
    m0, m = mdl.build_model(nom), mdl.build_model(err)
    b = lambda n: m.body(n).id  # noqa: E731
    assert m.body_mass[b("base")] == pytest.approx(nom.base.mass_kg * 1.1)
    assert m.body_inertia[b("base")][2] == pytest.approx(nom.base.inertia_kgm2 * 0.9)
    j = 0
    for ap in nom.appendages:
        for i in range(ap.n_links):
            k = b(f"{ap.name}_link{i + 1}")
            assert m.body_mass[k] == pytest.approx(ap.link_mass_kg[i] * s["link_mass_scale"][j])
            assert m.body_inertia[k][2] == pytest.approx(ap.link_inertia_kgm2[i] * s["link_inertia_scale"][j])
            j += 1
    assert m.body_mass[b("object")] == pytest.approx(nom.object.mass_kg * 1.07)
    assert m.body_inertia[b("object")][2] == pytest.approx(nom.object.inertia_kgm2 * 0.93)
    np.testing.assert_array_equal(m.body_pos, m0.body_pos)
    np.testing.assert_allclose(m.body_ipos, m0.body_ipos, atol=1e-12)   # the object CM: (m c)/m rounds
    assert err.derived.q0 == nom.derived.q0 and err.base == nom.base and err.appendages == nom.appendages

def test_q_layout_contract(scn):
    """q = (x0, y0, psi0, th11, th12, th21, th22, th31): without the object qpos[0:8] = q;
    with it, q_indices() gives the positions (MuJoCo orders dofs depth-first)."""
    m0 = mdl.build_model(scn, with_object=False)
    assert m0.nq == 8 and mdl.q_indices(m0, scn) == list(range(8))
    m1 = mdl.build_model(scn)
    assert m1.nq == 9
    assert mdl.q_indices(m1, scn) == [0, 1, 2, 3, 4, 6, 7, 8] and mdl.object_index(m1) == 5


def test_mujoco_points_match_independent_kinematics(scn):
    """Random configurations: MuJoCo's site and body positions equal the planar forward
    kinematics of mic_sffr.scenario.kinematics (relative joint angles, r/l link convention)."""
    m = mdl.build_model(scn)
    d = mujoco.MjData(m)
    qi, oi = mdl.q_indices(m, scn), mdl.object_index(m)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(-3, 3, 8)
        rel = rng.uniform(-3, 3)
        d.qpos[qi] = q
        d.qpos[oi] = rel
        mujoco.mj_kinematics(m, d)
        theta = q[2] + q[3] + q[4] + rel
        geo = kinematics.configuration(scn.appendages, scn.base, scn.object, q[:2], q[2], q[3:], theta)
        for a, tip in zip(scn.appendages, geo.tips):
            assert d.site(f"{a.name}_tip").xpos[:2] == pytest.approx(tip, abs=1e-12)
        for a, cms in zip(scn.appendages, geo.link_cms):
            for i, c in enumerate(cms):
                assert d.body(f"{a.name}_link{i + 1}").xipos[:2] == pytest.approx(c, abs=1e-12)
        assert d.site("object_cm").xpos[:2] == pytest.approx(geo.object_cm, abs=1e-12)
        assert d.site("object_grasp1").xpos[:2] == pytest.approx(geo.grasp1, abs=1e-12)
        assert d.site("object_grasp2").xpos[:2] == pytest.approx(geo.grasp2, abs=1e-12)
        assert np.all(np.abs(d.xpos[:, 2]) < 1e-15)         # everything stays in the plane


def test_momentum_source_folds_into_object_inertia():
    """m_s at r_s (Eq. 14b, point mass): total mass, CM and inertia about the combined CM by
    the parallel-axis theorem."""
    scn = scenario.load("base", {"object": {"momentum_source": {"mass_kg": 1.0, "offset_m": [0.1, 0.2]}}})
    m, cm, izz = mdl.object_inertial(scn)
    assert m == 4.0
    assert cm == pytest.approx((0.2 + 0.1 / 4, 0.2 / 4))
    d1 = math.hypot(0.2 - cm[0], 0 - cm[1]) ** 2
    d2 = math.hypot(0.3 - cm[0], 0.2 - cm[1]) ** 2
    assert izz == pytest.approx(0.5 + 3 * d1 + 1 * d2)
