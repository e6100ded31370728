"""Instruction counts per control step (callgrind): the figure machine noise does not move.

Wall times on this 2-core VM swing with its neighbours; valgrind's instruction count of the same
binary on the same input is the same in every run. A step's count is the difference of two
runs with different step counts divided by the difference of the counts, so start-up (loading
the scenario, configuring, the model build) cancels:

    per_step = (Ir(n_large) - Ir(n_small)) / (n_large - n_small)

Measured, on the scenario's tree (the paper's robot, 8 dof):
- ``controller_<scalar>``: one ``Controller<S>::step`` (model, task-space terms, estimator, MIC
  law, actuator mapping), S = double, float, mic::Fixed (Q31.32), from ``mic_bench_core
  --no-timing`` (no clock read in the loop);
- ``pinocchio_<part>``: Pinocchio's CRBA, nonlinear effects (RNEA), the tip Jacobians, and the
  three together, on the same planar tree (``mic_sffr/bench/pin_baseline.py`` builds it from the
  scenario), from ``pin_bench --count-only`` (C++ against the wheel's headers). Pinocchio
  computes the dynamics terms only; the controller's step does those and the whole law, so the
  ratio is an upper bound of the overhead, not a like-for-like comparison.

    python -m mic_sffr.bench.instructions [--scenario base] [--build-dir build/firmware] [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Callable

REPO = Path(__file__).resolve().parents[2]
SCALARS = ("double", "float", "fixed")
PIN_PARTS = ("crba", "nle", "jacobians", "all")
_COLLECTED = re.compile(r"Collected\s*:\s*(\d+)")


class InstructionCountError(RuntimeError):
    pass


def valgrind_missing() -> str | None:
    return None if shutil.which("valgrind") else "valgrind not installed (Debian package valgrind)"


def total_instructions(cmd: list[str], env: dict | None = None, timeout: float = 900) -> int:
    """Ir of one whole run of cmd under callgrind; the command must exit 0."""
    p = subprocess.run(["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", *cmd],
                       capture_output=True, text=True, timeout=timeout, env=env)
    if p.returncode != 0:
        raise InstructionCountError(f"{' '.join(cmd)} under callgrind: exit {p.returncode}: {p.stderr[-1500:]}")
    m = _COLLECTED.findall(p.stderr)
    if not m:
        raise InstructionCountError(f"{' '.join(cmd)}: callgrind printed no 'Collected' line: {p.stderr[-800:]}")
    return int(m[-1])


def per_step(cmd_for: Callable[[int], list[str]], n_small: int, n_large: int, env: dict | None = None) -> dict:
    """Instructions per step from two runs (n_small, n_large steps): start-up cancels."""
    if not 0 < n_small < n_large:
        raise ValueError(f"need 0 < n_small < n_large, got {n_small}, {n_large}")
    a, b = total_instructions(cmd_for(n_small), env), total_instructions(cmd_for(n_large), env)
    return dict(per_step=(b - a) / (n_large - n_small), runs={str(n_small): a, str(n_large): b},
                command=" ".join(cmd_for(n_large)))


def controller_cmd(exe: Path, scenario: Path, scalar: str) -> Callable[[int], list[str]]:
    return lambda n: [str(exe), "--scenario", str(scenario), "--scalar", scalar, "--cycles", str(n),
                      "--no-timing", "--json"]


def run(scenario: str = "base", build_dir: Path = REPO / "build" / "firmware", n_small: int = 200,
        n_large: int = 600, pinocchio: bool = True) -> dict:
    why = valgrind_missing()
    if why:
        return dict(measured=False, reason=why)
    from mic_sffr.scenario import scenario as scn_mod
    scn_path = scn_mod.resolve_path(scenario)
    exe = build_dir / "core" / "mic_bench_core"
    if not exe.exists():
        raise InstructionCountError(f"{exe} missing (make build)")
    res: dict = dict(tool="mic_sffr/bench/instructions.py", scenario=str(scn_path), steps=[n_small, n_large],
                     method="callgrind Ir: (Ir(n_large) - Ir(n_small)) / (n_large - n_small)")
    for s in SCALARS:
        res[f"controller_{s}"] = per_step(controller_cmd(exe, scn_path, s), n_small, n_large)
    if pinocchio:
        from mic_sffr.bench import pin_baseline as pb
        try:
            pin_exe = pb.build_cpp()
            scn = scn_mod.load(scenario)
            mf = REPO / "build" / "bench" / f"pin_model_{scn.scenario.name}.txt"
            mf.parent.mkdir(parents=True, exist_ok=True)
            mf.write_text(pb.model_text(scn))
            env = dict(os.environ)
            prefix = pb.cmeel_prefix()
            if prefix:
                env["LD_LIBRARY_PATH"] = f"{prefix / 'lib'}:{env.get('LD_LIBRARY_PATH', '')}"
            for part in PIN_PARTS:
                res[f"pinocchio_{part}"] = per_step(
                    lambda n, part=part: [str(pin_exe), str(mf), str(n), "--count-only", part],
                    n_small, n_large, env)
        except (pb.PinBaselineError, InstructionCountError, subprocess.TimeoutExpired) as e:
            res["pinocchio_unavailable"] = str(e)[-1500:]
    d = res["controller_double"]["per_step"]
    res["ratios_to_double"] = {s: res[f"controller_{s}"]["per_step"] / d for s in SCALARS}
    if "pinocchio_all" in res:
        res["controller_double_over_pinocchio_all"] = d / res["pinocchio_all"]["per_step"]
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="base")
    ap.add_argument("--build-dir", type=Path, default=REPO / "build" / "firmware")
    ap.add_argument("--steps", type=int, nargs=2, default=(200, 600), metavar=("SMALL", "LARGE"))
    ap.add_argument("--no-pinocchio", action="store_true")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    try:
        r = run(a.scenario, a.build_dir, a.steps[0], a.steps[1], pinocchio=not a.no_pinocchio)
    except (InstructionCountError, ValueError) as e:
        print(f"instructions: {e}", file=sys.stderr)
        return 2
    text = json.dumps(r, indent=2)
    if a.json:
        a.json.write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
