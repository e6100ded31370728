"""The JSON contract of mic_bench_core that mic_sffr/bench/scaling.py and run.py rely on (skipped when
the firmware is not built): one line, the tree's DOF, ordered quantiles, errors with exit 2."""
import json
import subprocess
from pathlib import Path

import pytest

from mic_sffr.paths import build_dir
from mic_sffr.bench import scaling

REPO = Path(__file__).resolve().parents[2]
EXE = build_dir() / "core" / "mic_bench_core"
pytestmark = pytest.mark.skipif(not EXE.exists(), reason=f"{EXE} not built (make build)")


@pytest.mark.parametrize("arms", [1, 2, 4, 8])
def test_builtin_trees_have_3_plus_2n_dof(arms):
    """--arms N: N two-joint arms on the planar base -> q has 3 + 2 N entries (the scaling table's DOF)."""
    r = scaling.bench_core(EXE, scaling.BASE, cycles=200, scalar="float", arms=arms)
    assert r["measured"], r.get("reason")
    assert r["dof"] == 3 + 2 * arms and r["arms"] == arms and r["scalar"] == "float"
    s = r["per_cycle_ns"]
    assert s["count"] == 200 and 0 < s["min"] <= s["median"] <= s["p99"] <= s["p999"] <= s["max"]


def test_scenario_tree_is_the_paper_robot():
    """base.toml: two arms of two joints + a one-joint antenna on the base -> 8 DOF, as Pinocchio's nq."""
    p = subprocess.run([str(EXE), "--scenario", str(scaling.BASE), "--cycles", "100", "--json"],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    lines = p.stdout.strip().splitlines()
    assert len(lines) == 1
    r = json.loads(lines[0])
    assert r["dof"] == 8 and r["tree"] == "scenario" and r["scalar"] == "double"


@pytest.mark.parametrize("args", [["--scalar", "half"], ["--arms", "99"], ["--cycles", "0"], ["--bogus"]])
def test_bad_arguments_exit_2_with_a_message(args):
    p = subprocess.run([str(EXE), *args, "--json"], capture_output=True, text=True, timeout=30)
    assert p.returncode == 2 and "mic_bench_core:" in p.stderr and p.stdout == ""


@pytest.mark.parametrize("scalar", ["double", "float", "fixed"])
def test_section_3_runs_measure_the_step_in_run(scalar):
    """Section 3 with make bench's own call counts (mic_sffr/bench/run.py CALLS): the controller stays
    in run for the whole benchmark, so the figure is a full MIC step, and the report cannot say
    "not measured: controller left run" (the supervisor's bounds are lifted, its checks still run)."""
    from mic_sffr.bench import run
    r = scaling.bench_core(EXE, scaling.BASE, cycles=run.core_cycles(scalar), scalar=scalar)
    assert r["measured"], r.get("reason")
    assert r["per_cycle_ns"]["count"] == run.core_cycles(scalar) and r["supervisor"] == "bounds lifted"


@pytest.mark.parametrize("arms", [1, 2, 4, 8])
@pytest.mark.parametrize("scalar", ["double", "float"])
def test_section_6_runs_measure_the_step_in_run(arms, scalar):
    """Section 6 (mic_sffr/bench/scaling.py, --cycles CALLS): every built-in tree is measured."""
    from mic_sffr.bench import run
    r = scaling.bench_core(EXE, scaling.BASE, cycles=run.CALLS, scalar=scalar, arms=arms)
    assert r["measured"], r.get("reason")
    assert r["per_cycle_ns"]["count"] == run.CALLS
