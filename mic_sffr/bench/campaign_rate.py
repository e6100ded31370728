"""Bench section 10: campaign throughput (mic_sffr/experiments/campaign), runs per minute of the same campaign
on three executors in one bench run: serial (one run at a time, the baseline), the local
executor (one run per core) and a Dask LocalCluster with as many single-threaded workers.

Targets (issue 13): local / serial speed-up >= 1.7 on 2 cores; the Dask LocalCluster's
overhead against the local executor <= 10 % (wall time). Each executor runs the same N
lockstep runs of fig4_mdes_1_unsat (noise seed per run) into its own folder, so nothing is
reused; the three tables must be identical (the same runs), which the section checks.

    python -m mic_sffr.bench.campaign_rate [--runs 8] [--duration 4] [--out runs/bench/campaign_rate]
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import time
from pathlib import Path

from mic_sffr.paths import build_dir

REPO = Path(__file__).resolve().parents[2]

CAMPAIGN = '''[campaign]
name = "throughput"
description = "bench section 10: the same runs on each executor"
scenario = "fig4_mdes_1_unsat"
duration_s = {duration}
seed = 10
samples = {runs}
noise_seed = "per_run"
'''


def run(out: Path, runs: int, duration: float, build_dir: Path, workers: int | None = None) -> dict:
    from mic_sffr.experiments.campaign import report, runner, spec

    workers = workers or os.cpu_count() or 1
    out.mkdir(parents=True, exist_ok=True)
    cf = out / "throughput.toml"
    cf.write_text(CAMPAIGN.format(duration=duration, runs=runs))
    c = spec.load(cf)
    res: dict = dict(runs=runs, duration_s=duration, workers=workers, scenario=c.scenario, executors={})
    tables = {}
    for name, ex in (("serial", "serial"), ("local", "local"), ("dask_local_cluster", f"local:{workers}")):
        d = out / name
        shutil.rmtree(d, ignore_errors=True)
        t0 = time.monotonic()
        r = runner.run_campaign(c, d, build_dir, ex, workers)
        wall = time.monotonic() - t0
        report.write_tables(r["out"], r["results"])
        ok = sum(x["status"] == "ok" for x in r["results"])
        tables[name] = (r["out"] / "results.csv").read_text()
        res["executors"][name] = dict(executor=ex, wall_s=round(wall, 2), ok=ok,
                                      runs_per_min=round(60.0 * ok / wall, 3) if wall > 0 else None,
                                      run_wall_s_median=sorted(x.get("wall_s", 0) for x in r["results"])[len(r["results"]) // 2])
    e = res["executors"]
    res["speedup_local_vs_serial"] = round(e["serial"]["wall_s"] / e["local"]["wall_s"], 3)
    res["dask_overhead_vs_local"] = round(e["dask_local_cluster"]["wall_s"] / e["local"]["wall_s"] - 1.0, 3)
    res["tables_identical"] = len(set(tables.values())) == 1
    res["all_ok"] = all(v["ok"] == runs for v in e.values())
    return res


def markdown(r: dict) -> list[str]:
    L = ["## 10. Campaign throughput (mic_sffr/experiments/campaign)", ""]
    if r.get("measured") is False:
        return L + [f"not measured: {r.get('reason')}"]
    e = r["executors"]
    L += [f"{r['runs']} lockstep runs of `{r['scenario']}`, {r['duration_s']:g} s each, noise seed per run; "
          f"the same campaign on each executor, {r['workers']} at a time where parallel. Baseline: serial, same bench run.", "",
          "| executor | wall (s) | runs ok | runs per minute | median run wall (s) |", "|---|---|---|---|---|"]
    for k, v in e.items():
        L.append(f"| {k} (`{v['executor']}`) | {v['wall_s']:.1f} | {v['ok']} | {v['runs_per_min']:.2f} | {v['run_wall_s_median']:.2f} |")
    sp, ov = r["speedup_local_vs_serial"], r["dask_overhead_vs_local"]
    L += ["", f"- local / serial speed-up: **{sp:.2f}x** (target >= 1.7): **{'PASS' if sp >= 1.7 else 'MISS'}**",
          f"- Dask LocalCluster overhead against local: **{100 * ov:+.1f} %** (target <= 10 %): "
          f"**{'PASS' if ov <= 0.10 else 'MISS'}**",
          f"- the three tables identical (the same runs, whatever the executor): **{r['tables_identical']}**"]
    return L


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--duration", type=float, default=4.0)
    ap.add_argument("--out", type=Path, default=REPO / "runs" / "bench" / "campaign_rate")
    ap.add_argument("--build-dir", type=Path, default=build_dir())
    a = ap.parse_args(argv)
    r = run(a.out, a.runs, a.duration, a.build_dir.resolve())
    (a.out / "campaign_rate.json").write_text(json.dumps(r, indent=2) + "\n")
    print("\n".join(markdown(r)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
