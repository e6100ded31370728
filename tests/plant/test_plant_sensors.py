"""Sensors: configured noise statistics, bias, quantisation; deterministic seeded noise."""
import numpy as np
import pytest

N = 4000


def _noisy(std, bias, quantum):
    z3 = [0.0, 0.0, 0.0]
    z5 = [0.0] * 5
    return {"sensors": {
        "base_pose": {"noise_std": std, "bias": bias, "quantum": quantum},
        "base_rate": {"noise_std": z3, "bias": z3, "quantum": z3},
        "joint_angle": {"noise_std": z5, "bias": z5, "quantum": z5},
        "joint_rate": {"noise_std": z5, "bias": z5, "quantum": z5},
        "object_pose": {"noise_std": z3, "bias": z3, "quantum": z3},
        "object_rate": {"noise_std": z3, "bias": z3, "quantum": z3},
        "ee_force": {"noise_std": std, "bias": bias, "quantum": quantum},
    }}


def test_noise_mean_and_std_match_configuration(make_plant):
    std, bias = [0.01, 0.02, 0.005], [0.003, -0.004, 0.0]
    p = make_plant(_noisy(std, bias, [0.0, 0.0, 0.0]))
    true = p.ground_truth()["q"][:3]
    x = np.array([p.sample().base_pose for _ in range(N)])
    f = np.array([p.sample().ee_force[0] for _ in range(N)])
    for data, tv in ((x, true), (f, p.ground_truth()["ee_force_on_object"][0])):
        err = data - tv
        # mean: within 5 standard errors of the bias; std: within 5 sigma of chi-square (1/sqrt(2N))
        assert np.all(np.abs(err.mean(0) - bias) < 5 * np.array(std) / np.sqrt(N))
        assert np.all(np.abs(err.std(0, ddof=1) / std - 1) < 5 / np.sqrt(2 * N))
    # noise-free channels are exact
    assert p.sample().object_pose == pytest.approx(tuple(p.ground_truth()["object_pose"]), abs=0)


def test_quantisation_steps(make_plant):
    q = [1e-3, 2e-3, 5e-4]
    p = make_plant(_noisy([0.0] * 3, [0.0] * 3, q))
    s = p.sample().base_pose
    true = p.ground_truth()["q"][:3]
    for v, tv, qq in zip(s, true, q):
        assert abs(v / qq - round(v / qq)) < 1e-9          # a multiple of the step
        assert abs(v - tv) <= qq / 2 + 1e-15                 # rounding, not truncation


def test_quantised_noisy_values_stay_on_the_grid(make_plant):
    q = [1e-3, 1e-3, 1e-3]
    p = make_plant(_noisy([0.01] * 3, [0.0] * 3, q))
    x = np.array([p.sample().base_pose for _ in range(500)])
    assert np.all(np.abs(x / 1e-3 - np.round(x / 1e-3)) < 1e-6)
    assert len(np.unique(np.round(x[:, 0] / 1e-3))) > 10


def test_noise_is_deterministic_per_seed(make_plant):
    a = [make_plant().sample() for _ in range(2)]
    assert a[0] == a[1]
    b = make_plant({"plant": {"seed": 2}}).sample()
    assert b.base_rate != a[0].base_rate


def test_reset_restores_state_and_noise_sequence(make_plant):
    p = make_plant()
    p.apply_command([10, 0, 0, 5, 0, 0, 0, 0])
    s1 = [p.sample(0.005 * k) for k in range(1, 4)]
    p.reset()
    p.apply_command([10, 0, 0, 5, 0, 0, 0, 0])
    s2 = [p.sample(0.005 * k) for k in range(1, 4)]
    assert s1 == s2


def test_default_sensor_sample_shape(make_plant):
    s = make_plant().sample(0.001)
    assert s.t_s == pytest.approx(0.001)
    assert len(s.joint_angle) == 5 and len(s.joint_rate) == 5
    assert len(s.ee_force) == 2 and all(len(f) == 3 for f in s.ee_force)


def test_sample_is_quantise_true_plus_bias_plus_noise_in_dbc_order(make_plant):
    """sensor_values() = quantise(true + bias + std * z) signal by signal in DBC order, z the
    seeded generator's standard normals in that order: recomputed here from ground_truth() and a
    second sampler with the same seed (its normal() stream), for the scenario's bias, std and
    quantum per signal."""
    from mic_sffr.plant.native import Sampler
    std, bias, q = [0.01, 0.02, 0.005], [0.003, -0.004, 0.001], [1e-3, 0.0, 2e-3]
    p = make_plant(_noisy(std, bias, q))
    twin = Sampler(p.model, p.data, p.signals, p.scn.plant.seed)
    g = p.ground_truth()
    S = p.scn.sensors
    by_group = {"base_pose": g["q"][0:3], "base_rate": g["qdot"][0:3], "joint_angle": g["q"][3:],
                "joint_rate": g["qdot"][3:], "object_pose": g["object_pose"],
                "object_rate": g["object_rate"], "ee1": g["ee_force_on_object"][0],
                "ee2": g["ee_force_on_object"][1]}
    true, b, sd, qn = {}, {}, {}, {}
    for grp, names in p._groups.items():
        spec = S["ee_force" if grp.startswith("ee") else grp]
        for i, n in enumerate(names):
            true[n], b[n], sd[n], qn[n] = by_group[grp][i], spec.bias[i], spec.noise_std[i], spec.quantum[i]
    assert sorted(true) == sorted(p.signals)
    for _ in range(300):
        got = p.sensor_values()
        for k, n in enumerate(p.signals):
            v = true[n] + b[n] + twin.normal() * sd[n]
            v = np.round(v / qn[n]) * qn[n] if qn[n] > 0 else v
            assert got[k] == pytest.approx(v, rel=0, abs=1e-9), n


def test_sampler_normals_are_standard(make_plant):
    """The portable generator's normals (PCG32 + Box-Muller): mean 0 and variance 1 within 5
    standard errors over 20000 draws, and uncorrelated pairs (the two halves of Box-Muller)."""
    from mic_sffr.plant.native import Sampler
    p = make_plant()
    s = Sampler(p.model, p.data, p.signals, 7)
    z = np.array([s.normal() for _ in range(20000)])
    n = len(z)
    assert abs(z.mean()) < 5 / np.sqrt(n)
    assert abs(z.var(ddof=1) - 1) < 5 * np.sqrt(2 / n)
    assert abs(np.corrcoef(z[0::2], z[1::2])[0, 1]) < 5 / np.sqrt(n / 2)
