"""The law comparison (mic_sffr/experiments/compare.py, campaigns/compare/) and the metrics it adds.

Properties: a paired campaign gives every grid point the same draws for sample j and numbers the
runs sample first; every comparison campaign expands and has the law as a grid axis; the squeeze
force is the internal part of the grasp forces (none for a pure net force, s for a squeeze of s);
contact held and breaks count what the truth shows; the report's tables put the laws in columns
and mark the best, its list of where MIC does not win counts only strict wins of another law, and
its verdicts count a run only when every impedance claim passes."""
from __future__ import annotations

import numpy as np
import pytest

from mic_sffr.experiments import compare
from mic_sffr.experiments.campaign import metrics, spec


def test_paired_campaign_draws_the_same_plant_for_every_law_sample_first(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text('[campaign]\nname = "t"\nscenario = "fig4_mdes_1_unsat"\nseed = 3\nsamples = 3\npaired = true\n'
                 '[grid]\n"controller.law" = ["mic", "oic"]\n'
                 '[random]\n"plant_truth.base_mass_scale" = { dist = "uniform", low = 0.9, high = 1.1 }\n')
    runs = spec.expand(spec.load(p))
    assert [r.params["controller.law"] for r in runs] == ["mic", "oic"] * 3
    for j in range(3):
        a, b = runs[2 * j], runs[2 * j + 1]
        assert a.params["plant_truth.base_mass_scale"] == b.params["plant_truth.base_mass_scale"]
        assert a.seed == b.seed
    assert len({r.params["plant_truth.base_mass_scale"] for r in runs}) == 3
    # unpaired: each run its own draw
    p.write_text(p.read_text().replace("paired = true", "paired = false"))
    un = spec.expand(spec.load(p))
    assert len({r.params["plant_truth.base_mass_scale"] for r in un}) == 6


@pytest.mark.parametrize("name", compare.EXPERIMENTS)
def test_every_comparison_campaign_expands_with_the_four_laws(name):
    c = spec.load(compare.CAMPAIGNS / f"{name}.toml")
    assert c.grid["controller.law"] == list(compare.LAWS)
    runs = spec.expand(c)
    assert len(runs) == c.n_runs
    for law in compare.LAWS:
        assert sum(r.params["controller.law"] == law for r in runs) == c.n_runs // 4


def test_squeeze_is_the_internal_part_of_the_grasp_forces():
    theta = np.array([0.0, 0.7, -2.0])
    u = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    net = np.array([[3.0, -1.0], [0.5, 2.0], [-4.0, 0.0]])
    # a pure net force shared equally: no squeeze
    f = np.stack([net / 2, net / 2], axis=1)
    assert np.allclose(metrics.squeeze_N(f, theta), 0.0)
    # plus a squeeze of s along the grasp line (grasp 1 pushed toward 2, grasp 2 toward 1)
    s = np.array([5.0, -2.0, 1.5])
    f2 = f + np.stack([s[:, None] * u, -s[:, None] * u], axis=1)
    assert np.allclose(metrics.squeeze_N(f2, theta), s)


def test_contact_held_and_breaks_from_the_truth():
    t = np.arange(0, 10, 0.001)
    c = (t >= 2.0) & ~((t >= 4.0) & (t < 4.5)) & ~((t >= 6.0) & (t < 6.25))
    tr = {"t": t, "in_contact": c, "ee_force_true_N": np.zeros((len(t), 2, 2)), "object_angle_rad": np.zeros(len(t)),
          "rcc_deflection_m": np.zeros((len(t), 2)), "base_force_applied_N": np.ones((len(t), 2)) * 3.0,
          "base_torque_applied_Nm": np.full(len(t), -2.0), "joint_torque_applied_Nm": np.zeros((len(t), 5))}
    m = metrics.truth_metrics(tr, 2.0)
    assert m["contact_breaks"] == 2
    assert m["contact_held_share"] == pytest.approx(1 - 0.75 / 7.5, abs=1e-3)
    assert m["rms_base_force_N"] == pytest.approx(3.0 * np.sqrt(2))
    assert m["rms_base_torque_Nm"] == pytest.approx(2.0)
    assert "contact_breaks" not in metrics.truth_metrics(tr, None)
    # the object turns a full turn and a bit through +-pi (unwrapped), its CM 0.3 m past a wall at 3.1 m
    tr["object_angle_rad"] = np.angle(np.exp(1j * np.linspace(0.1, 0.1 + 2 * np.pi + 0.5, len(t))))
    tr["object_position_m"] = np.stack([np.linspace(2.0, 3.4, len(t)), np.zeros(len(t))], axis=1)
    m = metrics.truth_metrics(tr, 2.0, wall_x_m=3.1)
    assert m["object_rotation_max_rad"] == pytest.approx(2 * np.pi + 0.5, rel=1e-6)
    assert m["object_cm_past_wall_m"] == pytest.approx(0.3)


def _run(law, i, scenario="fig4_mdes_1_unsat", **m):
    """A run of the comparison; its labels say its reading and case (as campaigns/compare/ does)."""
    base = {"final_mode": "run", "claims_passed": 5, "claims_total": 12}
    base.update(m)
    unsat = scenario.endswith("_unsat")
    return {"run_id": f"r{i:04d}", "status": "ok", "scenario": scenario, "params": {"controller.law": law},
            "labels": {"reading": "unsaturated" if unsat else "verbatim", "case": scenario[:-6] if unsat else scenario},
            "metrics": base}


def test_a_run_list_variant_is_its_own_grid_point_labelled_by_its_entry():
    """A reading made by a run list's entry (the paper's case with the governor on) is a grid point
    of its own, apart from the case without it (same base scenario, same law), labelled by the
    entry; the keys the entry sets are its reading's, not the point's, while a grid's keys are."""
    def gov(law, i):
        r = _run(law, i, scenario="fig4_mdes_1")
        r["params"] = {"controller.law": law, "controller.authority_governor": True, "controller.rate_Hz": 250.0}
        r["run"] = {"entry": "fig4_mdes_1_gov", "entry_set": ["controller.authority_governor"]}
        return r
    plain = _run("mic", 0, scenario="fig4_mdes_1")
    plain["params"]["controller.rate_Hz"] = 250.0
    pts = compare.by_point([plain, gov("mic", 1), gov("oic", 2)])
    assert sorted(compare.point_label(p) for p in pts) == ["fig4_mdes_1, controller.rate_Hz = 250.0",
                                                           "fig4_mdes_1_gov, controller.rate_Hz = 250.0"]
    assert sorted(len(v) for v in pts.values()) == [1, 2]


def test_where_mic_loses_counts_strict_wins_only():
    cell1 = {l: _run(l, i, rms_base_force_N=v) for i, (l, v) in enumerate(zip(compare.LAWS, (60.0, 30.0, 60.0, 90.0)))}
    cell2 = {l: _run(l, i, rms_base_force_N=v) for i, (l, v) in enumerate(zip(compare.LAWS, (20.0, 20.0, 25.0, 90.0)))}
    lines = compare.where_mic_loses({("a",): cell1, ("b",): cell2})
    force = [ln for ln in lines if "base force RMS" in ln]
    assert force == ["- effort: base force RMS (N): another law better than MIC in 1 of 2 cells (oic 1)"]
    # the best law of a row is bold, MIC's plain in cell 1
    rows = compare.table(cell1, "runs/x")
    row = next(r for r in rows if r.startswith("| effort: base force RMS"))
    assert "**30**" in row and "**60**" not in row


def test_verdicts_count_a_run_only_when_every_impedance_claim_passes():
    ok = {f"pass_{s}": 1 for s in compare.IMPEDANCE}
    one_miss = dict(ok, pass_imp_ee2=0)
    figs = [_run("mic", 0, **ok), _run("oic", 1, **one_miss), _run("mic", 2, scenario="fig4_mdes_1", **ok),
            _run("jt_pd", 3, scenario="fig5_mdes_1p0_unsat", pass_y_before=1, pass_y_after=0, **ok)]
    v = compare.verdicts(figs, [_run("mic", 4, scenario="fig5_mdes_1p0_unsat", pass_y_before=0)])
    assert "| 1/1 runs | 0/1 runs | 0/0 runs | 1/1 runs |" in v[2]   # the limits run is not a reading of the claim
    assert "| 0/1 runs | 0/0 runs | 0/0 runs | 1/1 runs |" in v[3]   # tracking: Fig. 5 and the sweep
    assert "| 0/1 runs | 0/0 runs | 0/0 runs | 0/1 runs |" in v[4]
    # the reading is the record's label, not the name: an unsaturated run whose scenario is named
    # otherwise still counts, a run named *_unsat but labelled another reading does not
    odd = _run("oic", 5, scenario="my_case", **ok)
    odd["labels"] = {"reading": "unsaturated", "case": "fig4_mdes_1"}
    named = _run("mic", 6, **ok)
    named["labels"]["reading"] = "governor"
    assert "| 1/1 runs | 1/2 runs | 0/0 runs | 1/1 runs |" in compare.verdicts(figs + [odd, named], [])[2]


def test_a_run_whose_object_passed_the_wall_is_not_survived():
    assert compare.survived({"final_mode": "run", "contact_held_share": 1.0, "object_cm_past_wall_m": -0.2})
    assert not compare.survived({"final_mode": "run", "contact_held_share": 1.0, "object_cm_past_wall_m": 0.2})
    assert not compare.survived({"final_mode": "safe", "contact_held_share": 1.0})
    assert not compare.survived({"final_mode": "run", "contact_held_share": 0.5})


def test_a_grid_point_keeps_every_grid_axis_but_the_law_and_the_random_plant_errors():
    """The report's cells: runs that differ only in the law share a cell; a plant key on the grid
    (the measurement delay) makes cells of its own; the Monte Carlo's plant_truth draws do not."""
    def run(law, delay, mass):
        return {"status": "ok", "scenario": "fig4_mdes_1", "metrics": {},
                "params": {"controller.law": law, "plant.sensor_delay_cycles": delay,
                           "plant_truth.base_mass_scale": mass}}
    pts = compare.by_point([run("mic", 0, 1.01), run("oic", 0, 0.95), run("mic", 1, 1.01), run("oic", 1, 1.07)])
    assert len(pts) == 2 and all(set(laws) == {"mic", "oic"} for laws in pts.values())
    assert sorted(compare.point_label(p) for p in pts) == ["fig4_mdes_1, plant.sensor_delay_cycles = 0",
                                                          "fig4_mdes_1, plant.sensor_delay_cycles = 1"]
