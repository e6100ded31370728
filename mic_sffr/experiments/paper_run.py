#!/usr/bin/env python3
"""`make paper`: the paper's Sec. 4 cases in every reading, each reading a campaign, then the report.

    python -m mic_sffr.experiments.paper_run [--sets verbatim,unsaturated,governor,sweep,trace] [--runs runs/paper]
                              [--duration S] [--bus auto|vcan0|udp] [--reuse] [--workers N]

Each reading is a campaign file in campaigns/paper/ (the one campaign runner, mic_sffr/experiments/campaign:
lockstep runs over the bus, two at a time on two cores), whose runs are the paper's scenario
files with the keys the reading sets, and whose labels say each run's case:

- ``verbatim``     the paper's cases as printed: fig4_mdes_1, fig4_mdes_0p5, fig4_mdes_0p2,
                   fig5_mdes_0p15, fig5_mdes_1p0 (base thrust 100 N, base torque 20 N m, joints 70 N m);
- ``unsaturated``  the same five with every actuator limit lifted (``*_unsat``: base, joints and the
                   bus range, see scenarios/fig4_mdes_1_unsat.toml);
- ``governor``     the authority governor on with the paper's limits, and on the unsaturated
                   fig4_mdes_1 (must equal the run without it);
- ``sweep``        Fig. 5 with the base torque limit raised: the smallest base torque at which Fig. 5's
                   claims hold, with the paper's other limits and with every other limit lifted;
- ``trace``        experiments that remove a cause of a departure of the unsaturated reading
                   (the report's chain of evidence).

Runs land in RUNS/<reading>/runs/<run>/ with the campaign's table (RUNS/<reading>/results.csv,
report.md); then mic_sffr/report/paper_report.py reads every run's record (case, labels, parameters) and
writes RUNS/report.md and the figures and prints the headline (PASS / DEPART per reading).
``--reuse`` keeps a finished run whose record is the same (scenario, parameters, duration); without
it every run runs again. Exit 1 when a run or the report fails, 2 for a bad campaign file or set
name, 130 when interrupted (run again with --reuse to resume).
"""
from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from mic_sffr.stack import stack
from mic_sffr.experiments.campaign import runner, spec

REPO = Path(__file__).resolve().parents[2]
CAMPAIGNS = REPO / "campaigns" / "paper"
SETS = ("verbatim", "unsaturated", "governor", "sweep", "trace")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sets", default=",".join(SETS), help=f"comma-separated, of {', '.join(SETS)} (default all)")
    ap.add_argument("--runs", default="runs/paper", help="runs root (default runs/paper)")
    ap.add_argument("--duration", type=float, default=None, help="run length [s] (default: the scenario's, 20 s)")
    ap.add_argument("--bus", default="auto")
    ap.add_argument("--workers", type=int, default=None, help="runs at a time (default: cores)")
    ap.add_argument("--reuse", action="store_true", help="keep finished runs of the same record")
    a = ap.parse_args(argv)
    names = [s.strip() for s in a.sets.split(",") if s.strip()]
    bad = [s for s in names if s not in SETS]
    if bad:
        print(f"paper_run: unknown set(s) {', '.join(bad)} (have {', '.join(SETS)})", file=sys.stderr)
        return 2
    try:
        camps = [spec.load(CAMPAIGNS / f"{s}.toml") for s in names]
    except spec.CampaignError as e:
        print(f"paper_run: {e}", file=sys.stderr)
        return 2
    root = Path(a.runs)
    runner.interruptible()
    failed = []
    try:
        for c in camps:
            if a.duration:
                c.duration_s = a.duration
            res, _ = runner.run_and_report(c, root, stack.build_dir(), workers=a.workers, bus=a.bus, reuse=a.reuse)
            failed += [f"{c.name}/{r['run_id']}: {r.get('error')}" for r in res["results"] if r["status"] != "ok"]
            if res["interrupted"]:
                raise KeyboardInterrupt
    except KeyboardInterrupt:
        print("paper_run: interrupted; run again with --reuse to resume", file=sys.stderr)
        return 130
    print("[report] mic_sffr/report/paper_report.py", root, flush=True)
    r = subprocess.run([stack.python(), "-m", "mic_sffr.report.paper_report", str(root)], cwd=REPO)
    if failed:
        print("paper_run: runs failed:\n  " + "\n  ".join(failed), file=sys.stderr)
    return 1 if failed or r.returncode != 0 else 0


if __name__ == "__main__":
    sys.exit(main())
