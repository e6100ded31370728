"""Campaigns (mic_sffr/experiments/campaign): the file's validation, seeded expansion, the resolved scenario,
and small campaigns of real lockstep runs on the local executor and on a Dask LocalCluster.

Properties: a bad campaign file is an error naming the file and the key; the same file expands
to the same runs (numbered, seeded by [master seed, run number]) and gives the same table on
either executor and after an interrupted run is resumed; a run with a bad parameter fails with
the scenario validator's message and the others go on."""
from __future__ import annotations

import csv
import json
import math
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest

from mic_sffr.scenario import scenario as sc
from mic_sffr.paths import build_dir
from mic_sffr.stack import stack
from mic_sffr.experiments.campaign import report, runner, spec

REPO = Path(__file__).resolve().parents[2]
PY = REPO / ".venv" / "bin" / "python"
BUILD = build_dir()


def write(tmp_path: Path, text: str, name: str = "c.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


HEAD = '[campaign]\nname = "t"\nscenario = "fig4_mdes_1_unsat"\nseed = 3\n'
RUNS = '[campaign]\nname = "t"\nseed = 3\n'

BAD = [
    ("unknown table", HEAD + "[grids]\n", "grids: unknown table"),
    ("typo in a campaign key", HEAD + "sample = 4\n", "campaign.sample: unknown key (did you mean samples?)"),
    ("missing seed", '[campaign]\nname = "t"\nscenario = "base"\n', "campaign.seed: missing"),
    ("wrong type", HEAD + 'samples = "4"\n', "campaign.samples: wrong type str"),
    ("zero samples", HEAD + "samples = 0\n", "campaign.samples: must be >= 1"),
    ("unknown scenario", '[campaign]\nname = "t"\nscenario = "nope"\nseed = 1\n', "no such scenario file"),
    ("grid key not in the scenario", HEAD + '[grid]\n"controller.desired_mas_kg" = [1.0]\n',
     "'controller.desired_mas_kg': no such key in the scenario (did you mean controller.desired_mass_kg?)"),
    ("grid key is a table", HEAD + '[grid]\n"controller" = [1.0]\n', "'controller': is a table"),
    ("empty grid", HEAD + '[grid]\n"base.mass_kg" = []\n', "a non-empty list"),
    ("index past the array of tables", HEAD + '[grid]\n"appendage[7].link_mass_kg" = [[1.0, 1.0]]\n',
     "'appendage[7].link_mass_kg': no such key"),
    ("unknown distribution", HEAD + '[random]\n"base.mass_kg" = { dist = "cauchy", a = 1 }\n', "want { dist"),
    ("uniform low > high", HEAD + '[random]\n"base.mass_kg" = { dist = "uniform", low = 2, high = 1 }\n',
     "low must be <= high"),
    ("negative std", HEAD + '[random]\n"base.mass_kg" = { dist = "normal", mean = 1, std = -1 }\n', "std must be >= 0"),
    ("missing bound", HEAD + '[random]\n"base.mass_kg" = { dist = "uniform", low = 1 }\n', "missing 'high'"),
    ("grid and random", HEAD + '[grid]\n"base.mass_kg" = [1.0]\n[random]\n"base.mass_kg" = { dist = "normal", mean = 1, std = 1 }\n',
     "also in [grid]"),
    ("bad noise_seed", HEAD + 'noise_seed = "each"\n', "campaign.noise_seed: 'each'"),
    ("no scenario and no run list", '[campaign]\nname = "t"\nseed = 3\n', "campaign.scenario: missing (or a [[run]] list)"),
    ("run without a scenario", RUNS + '[[run]]\nname = "a"\n', "run[0] 'a': scenario: missing"),
    ("typo in a run key", RUNS + '[[run]]\nname = "a"\nscenario = "base"\nlabel = {}\n',
     "run[0] 'a': label: unknown key (did you mean labels?)"),
    ("two runs of one name", RUNS + '[[run]]\nname = "a"\nscenario = "base"\n[[run]]\nname = "a"\nscenario = "base"\n',
     "run[1] 'a': name: a second run of that name"),
    ("run name unfit for a folder", RUNS + '[[run]]\nname = "a/b"\nscenario = "base"\n', "name: letters, digits"),
    ("run sets a key the scenario lacks", RUNS + '[[run]]\nname = "a"\nscenario = "base"\nset = { "obstacle.x" = 1.0 }\n',
     "run 'a': set: 'obstacle.x': no such key in the scenario (did you mean obstacle.x_m?)"),
    ("run list and a scenario axis", RUNS + '[[run]]\nname = "a"\nscenario = "base"\n[grid]\nscenario = ["base"]\n',
     "grid.scenario: not with a [[run]] list"),
    ("run sets a grid key", RUNS + '[[run]]\nname = "a"\nscenario = "base"\nset = { "base.mass_kg" = 1.0 }\n'
     '[grid]\n"base.mass_kg" = [2.0]\n', "run 'a': set: 'base.mass_kg': also in [grid]"),
    ("unknown run option", RUNS + '[[run]]\nname = "a"\nscenario = "base"\noptions = { fault = "x" }\n',
     "options.fault: unknown run option (known: faults, attack, restart_controller_at_s, lockstep_timeout_s) (did you mean faults?)"),
    ("run option of the wrong type", RUNS + '[[run]]\nname = "a"\nscenario = "base"\noptions = { restart_controller_at_s = "4" }\n',
     "options.restart_controller_at_s: wrong type str"),
    ("unknown option axis", HEAD + '[grid]\n"options.atack" = ["x"]\n', "grid: options.atack: unknown run option"),
    ("bad mode", HEAD + 'mode = "fast"\n', "campaign.mode: 'fast': want 'lockstep' or 'realtime'"),
    ("label not a string or number", RUNS + '[labels]\nx = [1]\n[[run]]\nname = "a"\nscenario = "base"\n', "labels: a table"),
]


@pytest.mark.parametrize("text,msg", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_campaign_file_is_an_error_naming_file_and_key(tmp_path, text, msg):
    p = write(tmp_path, text)
    with pytest.raises(spec.CampaignError) as e:
        spec.load(p)
    assert str(p) in str(e.value) and msg in str(e.value), str(e.value)


def test_cli_exits_2_with_the_message(tmp_path):
    p = write(tmp_path, HEAD + "sample = 4\n")
    r = subprocess.run([str(PY), "-m", "mic_sffr.experiments.campaign", str(p), "--check"], cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 2 and "campaign.sample: unknown key" in r.stderr, r.stderr


MC = HEAD + '''samples = 50
[random]
"plant_truth.link_mass_scale" = { dist = "uniform", low = 0.9, high = 1.1 }
"controller.stiffness_N_per_m" = { dist = "uniform", low = -0.1, high = 0.1, relative = true }
"base.mass_kg" = { dist = "normal", mean = 50.0, std = 1.0 }
'''


def test_expansion_is_seeded_and_within_the_distributions(tmp_path):
    """Same file -> the same runs; run i draws from default_rng([seed, i]), so a run does not
    depend on the others; another master seed -> other draws; uniform draws inside their bounds,
    relative draws scale the base value, array keys get one draw per element."""
    c = spec.load(write(tmp_path, MC))
    a, b = spec.expand(c), spec.expand(spec.load(write(tmp_path, MC, "same.toml")))
    assert [(r.params, r.seed) for r in a] == [(r.params, r.seed) for r in b]
    assert len(a) == 50 and len({r.seed for r in a}) == 50
    other = spec.expand(spec.load(write(tmp_path, MC.replace("seed = 3", "seed = 4"), "other.toml")))
    assert all(x.params != y.params for x, y in zip(a, other))
    kp = sc.load("fig4_mdes_1_unsat").controller.stiffness_N_per_m
    for r in a:
        lm = r.params["plant_truth.link_mass_scale"]
        assert len(lm) == 5 and all(0.9 <= v <= 1.1 for v in lm) and len(set(lm)) == 5
        assert 0.9 * kp <= r.params["controller.stiffness_N_per_m"] <= 1.1 * kp
    m = [r.params["base.mass_kg"] for r in a]
    assert 45 < min(m) and max(m) < 55 and abs(sum(m) / len(m) - 50.0) < 1.0
    # a grid point's samples get the same draws whichever subset of the grid is run
    only = spec.expand(c)[7]
    assert only.params == a[7].params and only.key() == a[7].key()


def test_grid_is_a_full_factorial_over_scenarios(tmp_path):
    c = spec.load(write(tmp_path, HEAD + '''samples = 2
[grid]
scenario = ["fig4_mdes_1_unsat", "fig5_mdes_1p0_unsat"]
"controller.desired_mass_kg" = [0.2, 1.0]
"appendage[1].joint_torque_limit_Nm" = [[70.0, 70.0], [140.0, 140.0]]
'''))
    runs = spec.expand(c)
    assert c.n_runs == len(runs) == 16
    combos = {(r.scenario, r.params["controller.desired_mass_kg"], tuple(r.params["appendage[1].joint_torque_limit_Nm"]))
              for r in runs}
    assert len(combos) == 8


RUN_LIST = RUNS + '''duration_s = 2.0
[labels]
reading = "r"
[[run]]
name = "gov"
scenario = "fig4_mdes_1"
set = { "controller.authority_governor" = true }
labels = { case = "fig4_mdes_1" }
[[run]]
name = "cm"
scenario = "fig4_mdes_1_unsat"
description = "the wall on the CM"
set = { "obstacle.x_m" = 2.9, "obstacle.contact_point" = "cm" }
labels = { case = "fig4_mdes_1", reading = "own" }
[[run]]
name = "plain"
scenario = "fig5_mdes_1p0"
'''


def test_a_run_list_names_its_runs_and_records_what_each_is(tmp_path):
    """[[run]]: each run is its entry's base scenario with the entry's keys set, named by the
    entry (its folder); its record carries the campaign's labels overridden by the entry's;
    the resolved scenario is the merged base with those keys, the entry's description, and a
    named run that sets nothing keeps its scenario's description."""
    c = spec.load(write(tmp_path, RUN_LIST))
    runs = spec.expand(c)
    assert [r.run_id for r in runs] == ["gov", "cm", "plain"] and c.n_runs == 3
    assert c.scenarios == ["fig4_mdes_1", "fig4_mdes_1_unsat", "fig5_mdes_1p0"]
    assert runs[1].record(c) == dict(campaign="t", name="cm", entry="cm", entry_set=["obstacle.x_m", "obstacle.contact_point"],
                                     index=1, scenario="fig4_mdes_1_unsat", options={}, mode="lockstep",
                                     params={"obstacle.x_m": 2.9, "obstacle.contact_point": "cm"},
                                     labels={"reading": "own", "case": "fig4_mdes_1"}, seed=runs[1].seed)
    assert runs[0].labels == {"reading": "r", "case": "fig4_mdes_1"} and runs[2].labels == {"reading": "r"}
    d = spec.resolved_scenario(runs[1], c)
    base = spec.base_data("fig4_mdes_1_unsat")
    assert d["obstacle"] == dict(base["obstacle"], x_m=2.9, contact_point="cm")
    assert d["scenario"]["name"] == "cm" and d["scenario"]["description"] == "the wall on the CM"
    assert d["scenario"]["duration_s"] == 2.0
    assert spec.resolved_scenario(runs[0], c)["controller"]["authority_governor"] is True
    assert spec.resolved_scenario(runs[2], c)["scenario"]["description"] == \
        spec.base_data("fig5_mdes_1p0")["scenario"]["description"]


def test_a_run_list_times_a_grid_names_each_point_and_sets_both(tmp_path):
    """A run list with a grid: every entry at every grid point (entry by entry), each run
    named ENTRY.rNNNN by its number, with the entry's keys and the point's."""
    c = spec.load(write(tmp_path, RUN_LIST + '[grid]\n"base.torque_limit_Nm" = [50.0, 100.0]\n'))
    runs = spec.expand(c)
    assert [r.run_id for r in runs] == ["gov.r0000", "gov.r0001", "cm.r0002", "cm.r0003", "plain.r0004", "plain.r0005"]
    assert [r.params.get("base.torque_limit_Nm") for r in runs] == [50.0, 100.0] * 3
    assert all(r.params["obstacle.contact_point"] == "cm" for r in runs[2:4])
    assert spec.resolved_scenario(runs[3], c)["scenario"]["name"] == "cm_r0003"


def test_run_options_become_run_stack_arguments_and_part_of_the_run(tmp_path):
    """Run options (a [[run]]'s, and a grid axis over one): they reach run_stack as its own
    arguments, the record keeps them, and they are part of the run's key (another attack is
    another run); a run without options keeps the key it had before options existed."""
    c = spec.load(write(tmp_path, RUNS + '''[[run]]
name = "restart"
scenario = "fig4_mdes_1"
options = { restart_controller_at_s = 4, lockstep_timeout_s = 0.05 }
[[run]]
name = "plain"
scenario = "fig4_mdes_1"
[grid]
"options.attack" = ["replay:SYNC:1000", "forge-hb"]
'''))
    runs = spec.expand(c)
    assert [r.run_id for r in runs] == ["restart.r0000", "restart.r0001", "plain.r0002", "plain.r0003"]
    assert runs[0].argv() == ["--restart-controller-at", "4.0", "--lockstep-timeout-s", "0.05",
                              "--attack", "replay:SYNC:1000"]
    assert runs[3].argv() == ["--attack", "forge-hb"] and runs[3].params == {}
    assert runs[1].record(c)["options"] == {"restart_controller_at_s": 4, "lockstep_timeout_s": 0.05,
                                            "attack": "forge-hb"}
    assert len({r.key() for r in runs}) == 4
    plain = spec.expand(spec.load(write(tmp_path, RUNS + '[[run]]\nname = "p"\nscenario = "fig4_mdes_1"\n', "p.toml")))[0]
    assert plain.argv() == [] and plain.key() == spec.RunSpec(0, "fig4_mdes_1", {}, plain.seed).key()


def test_the_run_key_changes_with_the_run_length(tmp_path):
    """A finished run is reused only for the same run: the campaign's duration is part of it."""
    a = spec.expand(spec.load(write(tmp_path, RUN_LIST)))[0]
    b = spec.expand(spec.load(write(tmp_path, RUN_LIST.replace("duration_s = 2.0", "duration_s = 3.0"), "b.toml")))[0]
    assert a.params == b.params and a.seed == b.seed and a.key() != b.key()


def test_every_paper_reading_is_a_campaign_whose_runs_name_their_case(tmp_path):
    """make paper's readings (campaigns/paper/*.toml): each run's record names a paper case, its
    reading, and, in the sweep, the base torque it sets; run names are unique across readings
    (they label the report's rows)."""
    from mic_sffr.report import paper_report as pr
    from mic_sffr.experiments import paper_run

    names = []
    for s_ in paper_run.SETS:
        c = spec.load(REPO / "campaigns" / "paper" / f"{s_}.toml")
        for r in spec.expand(c):
            assert r.labels["case"] in pr.CASES and r.labels["reading"] == s_, (s_, r.run_id)
            names.append(r.run_id)
            if s_ == "sweep":
                assert r.labels["limits"] in ("paper", "lifted") and r.params[pr.SWEEP_KEY] > 20.0
    assert len(names) == len(set(names))


def test_resolved_scenario_is_standalone_and_sets_the_parameters(tmp_path):
    import tomli_w

    c = spec.load(write(tmp_path, MC.replace("samples = 50", "samples = 2\nduration_s = 3.5")))
    r = spec.expand(c)[1]
    p = tmp_path / "s.toml"
    p.write_text(tomli_w.dumps(spec.resolved_scenario(r, c)))
    assert "extends" not in p.read_text()
    s = sc.load(p)
    assert s.plant_truth.link_mass_scale == tuple(r.params["plant_truth.link_mass_scale"])
    assert s.controller.stiffness_N_per_m == r.params["controller.stiffness_N_per_m"]
    assert s.base.mass_kg == r.params["base.mass_kg"] and s.scenario.duration_s == 3.5
    assert s.scenario.name == "t_r0001"
    base = sc.load("fig4_mdes_1_unsat")
    assert s.trajectory == base.trajectory and s.obstacle == base.obstacle


def test_thresholds_find_the_smallest_value_from_which_a_claim_holds():
    rows = [dict(scenario="a", status="ok", params={"k": v}, metrics={"pass_contact": p, "pass_eq27": q})
            for v, p, q in ((10, 0, 0), (20, 1, 0), (30, 0, 1), (40, 1, 1), (50, 1, 1))]
    th = report.thresholds(rows, "k")
    assert th["a"]["contact"] == 40 and th["a"]["eq27"] == 30
    rows[-1]["metrics"]["pass_eq27"] = 0
    assert report.thresholds(rows, "k")["a"]["eq27"] == "never"



def test_tolerance_is_the_largest_perturbation_below_the_first_failure(tmp_path):
    """A run's perturbation is the RMS of its draws' relative deviations from the model; a claim's
    tolerated model error is the largest perturbation up to which it holds in every run (a failure
    caps it, whatever passes above); the pass share per third of the runs sorted by it."""
    c = spec.load(write(tmp_path, HEAD + '''samples = 4
[random]
"plant_truth.base_mass_scale" = { dist = "uniform", low = 0.9, high = 1.1 }
"base.mass_kg" = { dist = "uniform", low = -0.1, high = 0.1, relative = true }
'''))
    m0 = sc.load("fig4_mdes_1_unsat").base.mass_kg
    rows = [dict(scenario="fig4_mdes_1_unsat", status="ok", params={"plant_truth.base_mass_scale": 1 + a, "base.mass_kg": m0 * (1 + b)},
                 metrics={"pass_contact": p}) for a, b, p in ((0.01, -0.02, 1), (0.04, 0.0, 1), (0.0, -0.06, 0), (0.08, 0.0, 1))]
    rms = [math.sqrt((0.01 ** 2 + 0.02 ** 2) / 2), 0.04 / math.sqrt(2), 0.06 / math.sqrt(2), 0.08 / math.sqrt(2)]
    assert [report.perturbation(r, c, {}) for r in rows] == pytest.approx(rms)
    t = report.tolerance(rows, c)["contact"]
    assert t["tolerated"] == pytest.approx(rms[1]) and t["first_failure"] == pytest.approx(rms[2]) and t["share"] == 0.75
    assert t["thirds"] == [1.0, 0.0, 1.0]          # numpy splits 4 runs 2 / 1 / 1; the failure is the third


def test_rank_correlation_is_spearmans_rho():
    x = [0.1, 0.5, 0.2, 0.9, 0.3]
    assert report.rank_correlation(x, [v ** 3 for v in x]) == pytest.approx(1.0)     # monotone: +1
    assert report.rank_correlation(x, [-v for v in x]) == pytest.approx(-1.0)
    assert report.rank_correlation(x, [1.0] * 5) is None                             # a constant: undefined
    assert report.rank_correlation([1, 2, 3, 4], [1, 3, 2, 4]) == pytest.approx(0.8)  # 1 - 6*2/(4*15)

# ---------------------------------------------------------------------------------------------
# Real runs: four 1 s lockstep runs, two of them with a bad parameter
# ---------------------------------------------------------------------------------------------

SMALL = '''[campaign]
name = "small"
scenario = "fig4_mdes_1_unsat"
duration_s = 1.0
seed = 11
samples = 2
noise_seed = "per_run"
[grid]
"controller.desired_mass_kg" = [1.0, -1.0]
[random]
"plant_truth.object_mass_scale" = { dist = "uniform", low = 0.9, high = 1.1 }
'''


def netns_ok() -> bool:
    flags = ["-n"] if os.geteuid() == 0 else ["-r", "-n"]
    return shutil.which("unshare") is not None and subprocess.run(["unshare", *flags, "true"]).returncode == 0


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    if not netns_ok():
        pytest.skip("no private network namespace (root or user namespaces needed)")
    assert (BUILD / "app" / "mic_controller").exists(), "the firmware build must precede these tests"
    d = tmp_path_factory.mktemp("campaign")
    return write(d, SMALL, "small.toml")


def table(out: Path) -> list[list[str]]:
    with open(out / "small" / "results.csv") as f:
        return list(csv.reader(f))


def run_cli(camp: Path, out: Path, *args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([str(PY), "-m", "mic_sffr.experiments.campaign", str(camp), "--out", str(out), *args], cwd=REPO,
                          capture_output=True, text=True, timeout=timeout, env=dict(os.environ, MIC_BUILD_DIR=str(BUILD)))


@pytest.fixture(scope="module")
def local_run(small):
    out = small.parent / "local"
    r = run_cli(small, out, "--executor", "local")
    return out, r


def test_local_campaign_reports_failed_runs_and_goes_on(local_run):
    out, r = local_run
    assert r.returncode == 1, r.stdout + r.stderr     # 1: a run failed
    t = table(out)
    head, rows = t[0], t[1:]
    assert [x[:2] for x in rows] == [["r0000", "ok"], ["r0001", "ok"], ["r0002", "failed"], ["r0003", "failed"]]
    err = rows[2][head.index("error")]
    assert "runs/r0002/scenario.toml: controller.desired_mass_kg: must be > 0, got -1.0" in err, err
    for row in rows[:2]:
        m = dict(zip(head, row))
        assert m["final_mode"] == "run" and int(m["claims_total"]) > 0 and m["p:plant.seed"] == m["seed"]
    assert "failed 2" in r.stderr and "ETA" in r.stderr
    rep = (out / "small" / "report.md").read_text()
    assert "## Failed runs" in rep and "make run SCENARIO=" in rep
    # the run's resolved scenario replays it: same file, same seed
    s = sc.load(out / "small" / "runs" / "r0000" / "scenario.toml")
    assert s.plant.seed == int(rows[0][head.index("seed")])
    assert not (out / "small" / "runs" / "r0000" / "telemetry.lcmlog").exists()    # keep_logs = false


def test_dask_local_cluster_gives_the_same_table(small, local_run):
    pytest.importorskip("distributed")
    out = small.parent / "dask"
    r = run_cli(small, out, "--executor", "local:2")
    assert r.returncode == 1, r.stdout + r.stderr
    assert table(out) == table(local_run[0])


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupted_campaign_resumes_to_the_same_table(small, local_run, sig):
    """SIGINT or SIGTERM while the second run is going: exit 130, the finished run kept; the same
    command again runs only the rest, and the table equals the uninterrupted one."""
    out = small.parent / f"resume_{sig.name}"
    # The campaign starts as a background job of a non-interactive shell does (`make compare &`,
    # nohup): with SIGINT inherited ignored, which Python keeps unless told (runner.interruptible)
    p = subprocess.Popen([str(PY), "-m", "mic_sffr.experiments.campaign", str(small), "--out", str(out), "--executor", "serial"],
                         cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env=dict(os.environ, MIC_BUILD_DIR=str(BUILD)),
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    first = out / "small" / "runs" / "r0000" / "result.json"
    second = out / "small" / "runs" / "r0001" / "run_stack.out"
    t0 = time.monotonic()
    while not (first.exists() and second.exists()) and time.monotonic() - t0 < 120 and p.poll() is None:
        time.sleep(0.05)
    assert p.poll() is None, "the campaign ended before it could be interrupted: " + p.communicate()[1]
    p.send_signal(sig)
    so, se = p.communicate(timeout=120)
    assert p.returncode == 130, se
    assert "interrupted" in se
    rows = table(out)[1:]
    assert rows[0][1] == "ok" and rows[1][1] in ("interrupted", "not run") and rows[3][1] == "not run", rows
    r = run_cli(small, out, "--executor", "serial")
    assert "1 finished before, 3 to run" in r.stderr, r.stderr
    assert table(out) == table(local_run[0])


def test_a_run_replays_exactly_from_its_scenario_file(small, local_run, tmp_path):
    """The replay command's inputs (the run's scenario.toml: parameters and noise seed; lockstep;
    the duration) reproduce the run: its metrics equal the campaign table's row."""
    from mic_sffr.experiments.campaign import metrics

    out = local_run[0] / "small" / "runs" / "r0001"
    rd = tmp_path / "replay"
    r = stack.run(out / "scenario.toml", mode="lockstep", duration=1, bus="udp", run_dir=rd, build=BUILD, timeout=300)
    assert r.returncode == 0, r.output[-4000:]
    got = metrics.extract(rd, out / "scenario.toml")
    head, *rows = table(local_run[0])
    row = dict(zip(head, rows[1]))
    for c in metrics.columns():
        if c in report.TIMING or c not in row:
            continue
        assert report._cell(got[c]) == ("" if row[c] == "" else type(report._cell(got[c]))(row[c])), c
    # --again measures a finished run again from its kept logs (the replay kept them): the same metrics
    shutil.copy(out / "scenario.toml", rd / "scenario.toml")
    again = runner.remeasure({"run_id": "r0001", "status": "ok", "run_dir": str(rd)})
    assert again is not None and again["metrics"] == got
    assert json.loads((rd / "result.json").read_text())["metrics"]["claims_total"] == got["claims_total"]


def test_again_runs_again_the_runs_whose_logs_were_not_kept(small, local_run):
    """keep_logs = false: nothing to measure again from, so --again runs every run again, to the same table."""
    out = small.parent / "again"
    shutil.copytree(local_run[0], out)
    r = run_cli(small, out, "--executor", "local", "--again")
    assert "0 finished before, 4 to run" in r.stderr, r.stderr
    assert table(out) == table(local_run[0])


def test_a_partial_grid_gives_no_threshold_and_says_what_did_not_run():
    """A threshold says 'from here on at every larger value': with a grid point missing for a
    scenario there is none, and the report names the values not run; the grid table lists the
    not-run point and a metric a run lacks as '-', never None."""
    rows = [dict(scenario="a", status="ok", params={"k": v}, metrics={"pass_contact": 1, "claims_passed": None})
            for v in (10, 20)]
    th = report.thresholds(rows, "k", [10, 20, 30])
    assert th["a"]["contact"] == "partial grid: not run at 30"
    assert report.thresholds(rows, "k", [10, 20])["a"]["contact"] == 10
    missing = dict(scenario="a", status="not run", params={"k": 30}, metrics=None)
    table = "\n".join(report._grid_table(rows, "k", ["claims_passed"], [missing]))
    assert "| a | 30 | not run |" in table and "None" not in table and "| a | 10 | - |" in table


def test_only_runs_the_asked_runs_again_and_keeps_the_rest_of_the_grid(small, local_run):
    """--only N: run N runs again (never silently reused), every other run keeps its earlier
    result, so the report still covers the whole campaign; a run number the campaign lacks is
    refused, naming the range."""
    out, _ = local_run
    before = table(out)
    r = run_cli(small, out, "--only", "1")
    assert "1 run(s) asked for, run again" in r.stderr, r.stderr
    assert "campaign small: 4 runs, 3 finished before, 1 to run" in r.stderr, r.stderr
    assert table(out) == before, "the same table: run 1 again is the same lockstep run, the others kept"
    bad = run_cli(small, out, "--only", "99")
    assert bad.returncode == 2 and "--only 99: no such run (the campaign has runs 0..3)" in bad.stderr


def _source_copy(dst: Path) -> Path:
    """A clone of this working tree's sources (tracked and not ignored files) at another path,
    with its build folder a link to the tested build (a worker machine would have built its own)."""
    files = subprocess.run(["git", "-C", str(REPO), "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                           capture_output=True, check=True).stdout.decode().split("\0")
    for f in filter(None, files):
        src = REPO / f
        if src.is_file():
            (dst / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst / f)
    (dst / "build").mkdir(exist_ok=True)
    (dst / "build" / "firmware").symlink_to(BUILD)
    return dst


def test_a_real_dask_cluster_of_separate_processes_in_another_clone_gives_the_same_table(small, local_run, tmp_path):
    """Issue 22: a Dask scheduler and two worker processes (mic_sffr/experiments/campaign/cluster.py, `make
    campaign-cluster`), in a private namespace on loopback; the workers run from another clone at
    another path and the campaign client from a third. The table equals the local executor's; each
    run's result names the workers' clone as the one that ran it, is kept in the client's run folder
    too (so a later campaign there resumes from it), and its replay command is relative to the
    repository; the logs stay in the workers' clone."""
    pytest.importorskip("distributed")
    client, worker = _source_copy(tmp_path / "client"), _source_copy(tmp_path / "worker")
    env = {k: v for k, v in os.environ.items() if k != "MIC_BUILD_DIR"}
    env.update(PYTHONPATH=str(client), MIC_BUILD_DIR=str(client / "build" / "firmware"))
    r = subprocess.run([str(PY), "-m", "mic_sffr.experiments.campaign.cluster", str(small), "--workers", "2", "--worker-repo",
                        str(worker), "--port", "18786"], cwd=client, env=env, capture_output=True, text=True,
                       timeout=600)
    out = client / "runs" / "campaigns"
    logs = out / "small" / "cluster"
    why = r.stdout + r.stderr + "".join(f"\n{p.name}:\n{p.read_text()[-1500:]}" for p in sorted(logs.glob("*.log")))
    assert r.returncode == 1, why                         # 1: runs r0002 and r0003 fail by design
    assert f"2 workers from {worker}" in r.stderr, why
    for k in (0, 1):
        assert "Registered to" in (logs / f"worker{k}.log").read_text(), why
    assert table(out) == table(local_run[0])
    for res in json.loads((out / "small" / "results.json").read_text()):
        rid = res["run_id"]
        assert res["repo"] == str(worker), res
        assert res["run_dir"] == f"runs/campaigns/small/runs/{rid}"
        assert res["replay"] == f"make run SCENARIO=runs/campaigns/small/runs/{rid}/scenario.toml MODE=lockstep DURATION=1"
        kept = json.loads((client / res["run_dir"] / "result.json").read_text())
        assert kept["status"] == res["status"] and kept["repo"] == str(worker)
        assert (client / res["run_dir"] / "scenario.toml").is_file()
        assert (worker / res["run_dir"] / "run_stack.out").is_file() or res["status"] == "failed"
        assert not (client / res["run_dir"] / "run_stack.out").exists()
