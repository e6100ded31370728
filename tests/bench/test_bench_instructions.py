"""Bench section 9 (mic_sffr/bench/instructions.py): instructions per control step under callgrind.

The figure is (Ir(n2) - Ir(n1)) / (n2 - n1). It is only a per-step cost if start-up cancels, i.e.
if the total count is affine in the number of steps: the same figure from two different pairs of
step counts. And it is only worth reporting if it repeats: the same run twice gives the same count."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from mic_sffr.paths import build_dir
from mic_sffr.bench import instructions as ins
from mic_sffr.bench import report

REPO = Path(__file__).resolve().parents[2]
BUILD = build_dir()
BENCH = BUILD / "core" / "mic_bench_core"
BASE = REPO / "scenarios" / "base.toml"


@pytest.fixture(scope="module")
def need_valgrind():
    why = ins.valgrind_missing()
    if why:
        pytest.skip(why + " (tools/bootstrap.sh installs it when root)")
    assert BENCH.exists(), f"{BENCH} missing: the firmware build must precede these tests"


def test_step_count_is_affine_in_steps(need_valgrind):
    """Start-up cancels: the per-step figure from steps (40, 120) equals the one from (120, 360)
    within 1 % (Controller<double>::step on the paper's robot)."""
    cmd = ins.controller_cmd(BENCH, BASE, "double")
    a = ins.per_step(cmd, 40, 120)["per_step"]
    b = ins.per_step(cmd, 120, 360)["per_step"]
    print(f"double step: {a:.0f} vs {b:.0f} instructions")
    assert a > 1000, f"implausibly few instructions per step: {a}"
    assert abs(a - b) <= 0.01 * b


def test_count_repeats_exactly(need_valgrind):
    """The same command under callgrind twice: the same total instruction count to 1e-4
    (what makes it the figure machine noise does not move; wall times here vary by 2-10x)."""
    cmd = ins.controller_cmd(BENCH, BASE, "float")(50)
    a, b = ins.total_instructions(cmd), ins.total_instructions(cmd)
    assert abs(a - b) <= 1e-4 * a, (a, b)


def test_fixed_point_step_counts_and_stays_in_range(need_valgrind):
    """Controller<mic::Fixed> runs under the bench with no clock read: it reports its scalar and
    no Q31.32 saturation on the paper robot's initial state, and costs more instructions than
    double (integer 128-bit products in place of FPU multiplies)."""
    import subprocess
    out = subprocess.run(ins.controller_cmd(BENCH, BASE, "fixed")(20), capture_output=True, text=True,
                         check=True, timeout=120).stdout
    r = json.loads(out)
    assert r["scalar"] == "fixed" and r["fixed_saturations"] == 0 and "per_cycle_ns" not in r
    fx = ins.per_step(ins.controller_cmd(BENCH, BASE, "fixed"), 10, 30)["per_step"]
    db = ins.per_step(ins.controller_cmd(BENCH, BASE, "double"), 10, 30)["per_step"]
    print(f"fixed {fx:.0f}, double {db:.0f} instructions per step ({fx / db:.1f}x)")
    assert fx > db


def test_bad_step_pair_is_refused():
    with pytest.raises(ValueError, match="n_small < n_large"):
        ins.per_step(lambda n: ["true"], 10, 10)


def test_failing_command_names_itself(need_valgrind):
    """A command that fails under callgrind is an error naming the command, not a count."""
    with pytest.raises(ins.InstructionCountError, match="mic_bench_core"):
        ins.total_instructions([str(BENCH), "--scenario", str(REPO / "no_such.toml"), "--json"])


def test_report_section_ratios(tmp_path):
    """Section 9 of the report: each row's ratio is its count over the double controller's."""
    r = dict(method="m", steps=[1, 2], scenario="s",
             controller_double=dict(per_step=20000.0, command="a"),
             controller_fixed=dict(per_step=600000.0, command="b"),
             pinocchio_all=dict(per_step=16000.0, command="c"))
    (tmp_path / "instructions.json").write_text(json.dumps(r))
    text = "\n".join(report.section9(tmp_path, None))
    assert "| controller fixed | 600000 | 30.000 |" in text
    assert "| pinocchio all | 16000 | 0.800 |" in text
    (tmp_path / "instructions.json").write_text(json.dumps(dict(measured=False, reason="valgrind not installed")))
    assert "not measured: valgrind not installed" in "\n".join(report.section9(tmp_path, None))
