"""`make campaign CAMPAIGN=campaigns/NAME.toml`: sweeps and Monte Carlo over scenarios.

    python -m mic_sffr.experiments.campaign CAMPAIGN [--out runs/campaigns] [--executor local|serial|local:N|tcp://HOST:8786]
                                      [--workers N] [--only 0,3,10-19] [--check] [--again]

The executor defaults to $DASK_SCHEDULER when set (a Dask scheduler address), else ``local``
(one run per core). ``local:N`` starts a Dask LocalCluster of N workers; ``serial`` runs one at
a time. ``--check`` validates the file and lists the runs without running them. ``--again``
measures every finished run again from its kept logs (after a change of the metrics) and runs
again those whose logs were not kept. Exit 0 when
every run finished ok, 1 when a run failed, 2 for a bad campaign file, 130 when interrupted
(SIGINT or SIGTERM, also for a campaign started in the background).
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from mic_sffr.paths import build_dir

from . import runner, spec

REPO = spec.REPO


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mic_sffr.experiments.campaign", description=__doc__.splitlines()[0])
    ap.add_argument("campaign", help="campaign file (campaigns/NAME.toml) or NAME")
    ap.add_argument("--out", type=Path, default=REPO / "runs" / "campaigns")
    ap.add_argument("--executor", default=os.environ.get("DASK_SCHEDULER") or "local")
    ap.add_argument("--workers", type=int, default=None, help="local executor: runs at a time (default: cores)")
    ap.add_argument("--only", default=None, help="run numbers and ranges: 0,3,10-19")
    ap.add_argument("--check", action="store_true", help="validate and list the runs, run nothing")
    ap.add_argument("--again", action="store_true", help="re-measure finished runs from kept logs, rerun the others")
    ap.add_argument("--build-dir", type=Path, default=build_dir())
    a = ap.parse_args(argv)
    try:
        c = spec.load(a.campaign)
        runs = spec.expand(c)
    except spec.CampaignError as e:
        print(f"campaign: {e}", file=sys.stderr)
        return 2
    if a.check:
        print(f"{c.name}: {len(runs)} runs from {', '.join(c.scenarios)}")
        for r in runs:
            print(f"  {r.run_id} {r.scenario} seed {r.seed} {r.params}" + (f" {r.labels}" if r.labels else ""))
        return 0
    only = None
    if a.only:
        try:
            only = []
            for part in a.only.split(","):
                lo, _, hi = part.partition("-")
                only += list(range(int(lo), int(hi) + 1)) if hi else [int(lo)]
        except ValueError:
            print(f"campaign: --only {a.only!r}: comma-separated run numbers or ranges (0,3,10-19)", file=sys.stderr)
            return 2
    runner.interruptible()
    try:
        res, p = runner.run_and_report(c, a.out, a.build_dir.resolve(), executor=a.executor, workers=a.workers,
                                       only=only, again=a.again)
    except spec.CampaignError as e:
        print(f"campaign: {e}", file=sys.stderr)
        return 2
    st = [r["status"] for r in res["results"]]
    print(f"campaign {c.name}: ok {st.count('ok')}, failed {st.count('failed')}, "
          f"not finished {len(st) - st.count('ok') - st.count('failed')}; table {res['out'] / 'results.csv'}, report {p}")
    if res["interrupted"]:
        print(f"campaign: interrupted; run the same command again to resume", file=sys.stderr)
        return 130
    return 1 if "failed" in st else 0


if __name__ == "__main__":
    sys.exit(main())
