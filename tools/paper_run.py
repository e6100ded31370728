#!/usr/bin/env python3
"""`make paper`: the paper's Sec. 4 cases in every reading, one lockstep run each, then the report.

    python -m tools.paper_run [--sets verbatim,unsaturated,governor,sweep] [--runs runs/paper]
                              [--duration S] [--bus auto|vcan0|udp] [--reuse]

Readings (each a set of scenario files in scenarios/, one run folder per scenario under
RUNS/<reading>/<scenario>/):

- ``verbatim``     the paper's case as printed: fig4_mdes_1, fig4_mdes_0p5, fig4_mdes_0p2,
                   fig5_mdes_0p15, fig5_mdes_1p0 (base thrust 100 N, base torque 20 N m, joints 70 N m);
- ``unsaturated``  the same five with every actuator limit lifted (``*_unsat``: base, joints and the
                   bus range, see scenarios/fig4_mdes_1_unsat.toml);
- ``governor``     the authority governor on with the paper's limits (``*_gov``), and on the
                   unsaturated fig4_mdes_1 (``fig4_mdes_1_unsat_gov``: must equal the run without it);
- ``sweep``        Fig. 5 with the base torque limit raised (``fig5_mdes_*_tq*``): the smallest base
                   torque at which Fig. 5's claims hold, with the paper's other limits and
                   (``*_free``) with every other limit lifted;
- ``trace``        experiments that remove a cause of a departure of the unsaturated reading
                   (``*_trace_*`` scenarios; see the report's chain of evidence).

Prints one progress line per run (``[2/5] fig4_mdes_0p2``), then runs tools/paper_report.py on
RUNS, which writes RUNS/report.md and the figures and prints the headline (PASS / DEPART per
reading). ``--reuse`` keeps a run folder whose run.json names the same scenario and whose
controller exited 0 (re-running the report only). Exit 1 when a run or the report fails.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from tools import stack

REPO = Path(__file__).resolve().parents[1]

PAPER = ("fig4_mdes_1", "fig4_mdes_0p5", "fig4_mdes_0p2", "fig5_mdes_0p15", "fig5_mdes_1p0")
#: Fig. 5 base torque sweep [N m] (each with both M_des of Fig. 5)
SWEEP_TORQUES_NM = (50, 100, 200, 1000)

SETS = {
    "verbatim": [("verbatim", c) for c in PAPER],
    "unsaturated": [("unsaturated", f"{c}_unsat") for c in PAPER],
    "governor": [("governor", f"{c}_gov") for c in PAPER] + [("governor", "fig4_mdes_1_unsat_gov")],
    "sweep": [("sweep", f"fig5_mdes_{m}_tq{t}{free}") for free in ("", "_free") for t in SWEEP_TORQUES_NM
              for m in ("0p15", "1p0")],
    "trace": [("trace", p.stem) for p in sorted((REPO / "scenarios").glob("*_trace_*.toml"))],
}
DEFAULT_SETS = "verbatim,unsaturated,governor,sweep,trace"


def reusable(run_dir: Path, scenario: str) -> bool:
    rj = run_dir / "run.json"
    if not (rj.is_file() and (run_dir / "telemetry.lcmlog").is_file()):
        return False
    try:
        info = json.loads(rj.read_text())
    except ValueError:
        return False
    return info.get("scenario") == scenario and info.get("failed_child") in (None, "") \
        and not info.get("interrupted")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sets", default=DEFAULT_SETS, help=f"comma-separated, of {', '.join(SETS)} (default all)")
    ap.add_argument("--runs", default="runs/paper", help="runs root (default runs/paper)")
    ap.add_argument("--duration", type=float, default=None, help="run length [s] (default: the scenario's, 20 s)")
    ap.add_argument("--bus", default="auto")
    ap.add_argument("--reuse", action="store_true", help="keep finished runs of the same scenario")
    a = ap.parse_args(argv)
    names = [s.strip() for s in a.sets.split(",") if s.strip()]
    bad = [s for s in names if s not in SETS]
    if bad:
        print(f"paper_run: unknown set(s) {', '.join(bad)} (have {', '.join(SETS)})", file=sys.stderr)
        return 2
    jobs = [j for s in names for j in SETS[s]]
    for _, scn in jobs:
        if not (REPO / "scenarios" / f"{scn}.toml").is_file():
            print(f"paper_run: scenarios/{scn}.toml: no such scenario file", file=sys.stderr)
            return 2
    root = Path(a.runs)
    failed = []
    for i, (reading, scn) in enumerate(jobs, 1):
        rd = root / reading / scn
        tag = f"[{i}/{len(jobs)}] {scn} ({reading})"
        if a.reuse and reusable(rd, scn):
            print(f"{tag}: reused {rd}", flush=True)
            continue
        print(f"{tag} ...", flush=True)
        t0 = time.monotonic()
        r = stack.run(scn, mode="lockstep", bus=a.bus, run_dir=rd, duration=a.duration or None,
                      log=rd / "paper_run.log")
        dt = time.monotonic() - t0
        print(f"{tag}: {'ok' if r.returncode == 0 else f'FAILED (exit {r.returncode}, see {rd}/paper_run.log)'}"
              f" in {dt:.0f} s", flush=True)
        if r.returncode != 0:
            failed.append(scn)
    print("[report] tools/paper_report.py", root, flush=True)
    r = subprocess.run([stack.python(), "-m", "tools.paper_report", str(root)], cwd=REPO)
    if failed:
        print(f"paper_run: runs failed: {', '.join(failed)}", file=sys.stderr)
    return 1 if failed or r.returncode != 0 else 0


if __name__ == "__main__":
    sys.exit(main())
