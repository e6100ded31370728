"""The campaign's table and summary report.

- ``results.csv``: one row per run; run id, status, error, base scenario, seed, every varied
  parameter (``p:<dotted key>``; arrays as JSON) and every metric of mic_sffr/experiments/campaign/metrics.py.
  Only what the run's inputs determine, so the same campaign gives the same file.
- ``timing.csv``: per run, what the machine determines (wall time, cycles per second, the
  deadline share, the host).
- ``results.json``: both, plus each run's replay command.
- ``report.md`` with plots: the runs' status, the failed ones with their errors; per numeric
  grid parameter, a robustness map (each selected metric against it, one line per base
  scenario) and, per claim, the smallest value from which the claim holds on the rest of the
  grid (the torque sweep's answer); for random parameters, histograms of the selected metrics
  and each metric against each parameter; the worst runs with their replay command.
"""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from . import metrics as mt
from . import spec as cs

TIMING = ("wall_s", "cycles_per_s", "deadline_share_met", "host")


def _cell(v):
    if v is None:
        return ""
    if isinstance(v, (list, tuple)):
        return json.dumps(v)
    if isinstance(v, float):
        return repr(round(v, 12))
    return v


def param_keys(results: list[dict], field: str = "params") -> list[str]:
    keys: list[str] = []
    for r in results:
        for k in r.get(field) or {}:
            if k not in keys:
                keys.append(k)
    return keys


def _in_repo(out: Path) -> str:
    from .runner import rel
    return rel(out)


def write_tables(out: Path, results: list[dict]) -> None:
    pk, lk = param_keys(results), param_keys(results, "labels")
    cols = [c for c in mt.columns() if c not in TIMING]
    head = ["run_id", "status", "error", "scenario", "seed"] + [f"l:{k}" for k in lk] + [f"p:{k}" for k in pk] + cols
    with open(out / "results.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(head)
        for r in results:
            m = r.get("metrics") or {}
            # paths relative to the campaign folder, whether the run named it absolute or from the repository
            err = (r.get("error") or "").replace(f"{out}/", "").replace(f"{_in_repo(out)}/", "")
            w.writerow([r["run_id"], r["status"], err, r["scenario"], r["seed"]]
                       + [_cell((r.get("labels") or {}).get(k)) for k in lk]
                       + [_cell((r.get("params") or {}).get(k)) for k in pk] + [_cell(m.get(c)) for c in cols])
    with open(out / "timing.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["run_id"] + list(TIMING))
        for r in results:
            m = r.get("metrics") or {}
            w.writerow([r["run_id"], _cell(r.get("wall_s")), _cell(m.get("cycles_per_s")),
                        _cell(m.get("deadline_share_met")), r.get("host", "")])
    (out / "results.json").write_text(json.dumps(results, indent=1, default=float) + "\n")


def _num(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _badness(r: dict) -> tuple:
    m = r.get("metrics") or {}
    devs = [m.get(f"dev_{s}") for s in mt.CLAIM_STEMS]
    return (m.get("claims_passed", -1) - m.get("claims_total", 0),
            -max([d for d in devs if _num(d)] or [0.0]))


def thresholds(results: list[dict], key: str, grid: list | None = None) -> dict[str, dict[str, object]]:
    """{scenario: {claim: the smallest grid value from which the claim holds at every larger
    value ('never' / the smallest value when it always holds)}} for one numeric grid key. With
    `grid` (the key's values), a scenario that lacks a result at any of them gets no threshold but
    'partial grid: not run at ...' (a threshold needs every larger value)."""
    out: dict[str, dict[str, object]] = {}
    for scn in sorted({cs.variant(r) for r in results}):
        rs = sorted((r for r in results if cs.variant(r) == scn and r["status"] == "ok"
                     and _num((r.get("params") or {}).get(key))), key=lambda r: r["params"][key])
        if not rs:
            continue
        missing = sorted(set(grid or []) - {r["params"][key] for r in rs})
        if missing:
            note = "partial grid: not run at " + ", ".join(_fmt(v) for v in missing)
            out[scn] = {s: note for s in mt.CLAIM_STEMS
                        if any((r["metrics"] or {}).get(f"pass_{s}") is not None for r in rs)}
            continue
        row = {}
        for s in mt.CLAIM_STEMS:
            vals = [(r["params"][key], (r["metrics"] or {}).get(f"pass_{s}")) for r in rs]
            if all(p is None for _, p in vals):
                continue
            thr = "never"
            for i in range(len(vals)):
                if all(p == 1 for _, p in vals[i:]):
                    thr = vals[i][0]
                    break
            row[s] = thr
        out[scn] = row
    return out


def perturbation(r: dict, campaign, bases: dict) -> float:
    """The size of a run's random draws: the RMS over every element of every [random] parameter
    of its relative deviation v / base - 1 from the base scenario's value (v - base where base is
    0). One number for a draw of many parameters: the model's overall error in that run."""
    devs = []
    for k in campaign.random:
        base = bases.setdefault((r["scenario"], k), cs._lookup(cs.base_data(r["scenario"]), cs.parse_key(k)))
        vs, bs = (r["params"][k], base) if isinstance(base, list) else ([r["params"][k]], [base])
        devs += [(v / b - 1.0) if b else (v - b) for v, b in zip(vs, bs)]
    return float(np.sqrt(np.mean(np.square(devs)))) if devs else 0.0


def tolerance(results: list[dict], campaign) -> dict[str, dict]:
    """Per claim: the share of runs in which it holds, overall and in each third of the runs
    sorted by perturbation size (smallest third first); the largest perturbation up to which it
    holds in every run (None when it fails in the smallest) and the smallest at which it fails."""
    bases: dict = {}
    ok = [r for r in results if r["status"] == "ok"]
    sized = sorted(((perturbation(r, campaign, bases), r) for r in ok), key=lambda x: x[0])
    out = {}
    for s in mt.CLAIM_STEMS:
        vals = [(e, r["metrics"].get(f"pass_{s}")) for e, r in sized if r["metrics"].get(f"pass_{s}") is not None]
        if not vals:
            continue
        tol = None
        for e, p in vals:
            if p != 1:
                break
            tol = e
        first_fail = next((e for e, p in vals if p != 1), None)
        thirds = [float(np.mean([p == 1 for _, p in part])) if len(part) else None
                  for part in np.array_split(np.array(vals, dtype=object), 3)] if len(vals) >= 3 else []
        out[s] = dict(tolerated=tol, first_failure=first_fail, share=float(np.mean([p == 1 for _, p in vals])),
                      n=len(vals), thirds=thirds,
                      third_bounds=[float(part[-1][0]) for part in np.array_split(np.array(vals, dtype=object), 3)]
                      if len(vals) >= 3 else [])
    return out


def rank_correlation(x, y) -> float | None:
    """Spearman's rho (ranks by argsort; ties are rare in continuous draws)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < 3 or np.all(x == x[0]) or np.all(y == y[0]):
        return None
    rx, ry = np.argsort(np.argsort(x)), np.argsort(np.argsort(y))
    return float(np.corrcoef(rx, ry)[0, 1])


def _plot_map(out: Path, results: list[dict], key: str, metrics: list[str], name: str) -> Path | None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ms = [m for m in metrics if any(_num((r.get("metrics") or {}).get(m)) for r in results)]
    if not ms:
        return None
    fig, axes = plt.subplots(len(ms), 1, figsize=(7, 2.2 * len(ms)), sharex=True, squeeze=False)
    for ax, m in zip(axes[:, 0], ms):
        for scn in sorted({cs.variant(r) for r in results}):
            pts = sorted((r["params"][key], r["metrics"][m]) for r in results if cs.variant(r) == scn
                         and r["status"] == "ok" and _num(r["params"].get(key)) and _num(r["metrics"].get(m)))
            if pts:
                x, y = zip(*pts)
                ax.plot(x, y, "o-", label=scn, ms=4)
        ax.set_ylabel(m, fontsize=8)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    axes[-1, 0].set_xlabel(key)
    if any(_num(r["params"].get(key)) and r["params"][key] > 0 for r in results):
        vals = [r["params"][key] for r in results if _num(r["params"].get(key))]
        if min(vals) > 0 and max(vals) / min(vals) > 20:
            axes[-1, 0].set_xscale("log")
    fig.suptitle(f"{name}: metrics against {key}", fontsize=10)
    fig.tight_layout()
    p = out / f"map_{key.replace('.', '_').replace('[', '_').replace(']', '')}.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


def _plot_random(out: Path, results: list[dict], keys: list[str], metrics: list[str], name: str) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in results if r["status"] == "ok"]
    ms = [m for m in metrics if any(_num(r["metrics"].get(m)) for r in ok)]
    paths = []
    if not ms or not ok:
        return paths
    fig, axes = plt.subplots(1, len(ms), figsize=(3.2 * len(ms), 2.8), squeeze=False)
    for ax, m in zip(axes[0], ms):
        v = [r["metrics"][m] for r in ok if _num(r["metrics"].get(m))]
        ax.hist(v, bins=min(30, max(5, len(v) // 4)))
        ax.set_title(m, fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(f"{name}: {len(ok)} runs", fontsize=10)
    fig.tight_layout()
    p = out / "histograms.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    paths.append(p)
    # each metric against each random parameter (arrays: their mean)
    fig, axes = plt.subplots(len(ms), len(keys), figsize=(2.6 * len(keys), 2.2 * len(ms)), squeeze=False)
    for i, m in enumerate(ms):
        for j, k in enumerate(keys):
            ax = axes[i, j]
            x = [float(np.mean(r["params"][k])) for r in ok if _num(r["metrics"].get(m))]
            y = [r["metrics"][m] for r in ok if _num(r["metrics"].get(m))]
            ax.plot(x, y, ".", ms=4)
            ax.grid(alpha=0.3)
            if i == len(ms) - 1:
                ax.set_xlabel(k.split(".")[-1], fontsize=7)
            if j == 0:
                ax.set_ylabel(m, fontsize=7)
            ax.tick_params(labelsize=6)
    fig.tight_layout()
    p = out / "scatter.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    paths.append(p)
    return paths


def write_report(out: Path, campaign, results: list[dict], info: dict) -> Path:
    write_tables(out, results)
    n = len(results)
    by = {s: [r for r in results if r["status"] == s] for s in ("ok", "failed", "interrupted", "not run")}
    sel = campaign.metrics or ["claims_passed", "contact_time_s", "final_ex_m", "final_ey_m"]
    L = [f"# Campaign {campaign.name}", "", campaign.description, "",
         f"Base scenario{'s' if len(campaign.scenarios) > 1 else ''} {', '.join(campaign.scenarios)}; {n} runs ({campaign.samples} sample(s) per grid point, master seed "
         f"{campaign.seed}); lockstep, {campaign.duration_s or 'the scenario'} s each. "
         f"This invocation ran {info.get('ran', 0)} run(s) in {info.get('wall_s', 0):.0f} s "
         f"on {info.get('executor', 'local')}" + (" and was **interrupted**" if info.get("interrupted") else "") + ".", "",
         f"Status: ok {len(by['ok'])}, failed {len(by['failed'])}, interrupted {len(by['interrupted'])}, "
         f"not run {len(by['not run'])}. Table: results.csv (timing.csv: wall time, cycles/s, deadline share).", ""]
    if by["failed"]:
        L += ["## Failed runs", "", "| run | parameters | error |", "|---|---|---|"]
        for r in by["failed"]:
            L.append(f"| {r['run_id']} | {_params(r)} | {str(r.get('error')).replace('|', '/')[:300]} |")
        L.append("")
    ok = by["ok"]
    grid_num = [k for k, v in campaign.grid.items() if k != "scenario" and all(_num(x) for x in v) and len(v) > 1]
    for k in grid_num:
        p = _plot_map(out, ok, k, sel, campaign.name)
        L += [f"## Robustness map: against {k}", ""]
        if p:
            L += [f"![{k}]({p.name})", ""]
        th = thresholds(ok, k, list(campaign.grid[k]))
        stems = [s for s in mt.CLAIM_STEMS if any(s in row for row in th.values())]
        if th and stems:
            L += [f"Smallest {k} from which each claim holds at every larger value of the grid "
                  f"({', '.join(f'{v:g}' for v in sorted(campaign.grid[k]))}):", "",
                  "| scenario | " + " | ".join(stems) + " |", "|---" * (len(stems) + 1) + "|"]
            for scn, row in th.items():
                L.append(f"| {scn} | " + " | ".join(_fmt(row.get(s, "n/a")) for s in stems) + " |")
            L.append("")
        L += _grid_table(ok, k, sel, by["not run"] + by["failed"] + by["interrupted"])
    if campaign.random and ok:
        paths = _plot_random(out, ok, list(campaign.random), sel, campaign.name)
        L += ["## Monte Carlo", ""]
        for m in sel:
            v = np.array([r["metrics"][m] for r in ok if _num(r["metrics"].get(m))], dtype=float)
            if len(v):
                L.append(f"- {m}: median {np.median(v):.4g}, 5-95 % {np.percentile(v, 5):.4g} .. "
                         f"{np.percentile(v, 95):.4g}, min {v.min():.4g}, max {v.max():.4g} ({len(v)} runs)")
        L.append("")
        allc = [r for r in ok if (r["metrics"] or {}).get("claims_total")]
        if allc:
            L.append("Share of runs in which each claim holds:")
            L.append("")
            for s in mt.CLAIM_STEMS:
                v = [r["metrics"].get(f"pass_{s}") for r in allc if r["metrics"].get(f"pass_{s}") is not None]
                if v:
                    L.append(f"- {s}: {100 * np.mean(v):.0f} % of {len(v)}")
            L.append("")
        tol = tolerance(ok, campaign)
        if tol:
            b = next(iter(tol.values()))["third_bounds"]
            hdr = (f"smallest third (RMS <= {100 * b[0]:.1f} %) | middle (<= {100 * b[1]:.1f} %) | "
                   f"largest (<= {100 * b[2]:.1f} %)") if b else "thirds"
            L += ["Model-error tolerance per claim. A run's perturbation is the RMS of its draws' relative "
                  "deviations from the model; the runs are split into thirds by it. *Tolerated*: the largest "
                  "perturbation up to which the claim holds in every run; *first failure*: the smallest "
                  "perturbation of a run where it does not.", "",
                  f"| claim | holds in | {hdr} | tolerated | first failure |", "|---|---|---|---|---|---|---|"]
            for s_, t in tol.items():
                tl = "-" if t["tolerated"] is None else f"{100 * t['tolerated']:.1f} %"
                ff = "never" if t["first_failure"] is None else f"{100 * t['first_failure']:.1f} %"
                th = " | ".join("-" if x is None else f"{100 * x:.0f} %" for x in t["thirds"]) or "- | - | -"
                L.append(f"| {s_} | {100 * t['share']:.0f} % of {t['n']} | {th} | {tl} | {ff} |")
            L.append("")
        cols = [m for m in sel if any(_num(r["metrics"].get(m)) for r in ok)]
        elems = []
        for k in campaign.random:
            v0 = ok[0]["params"][k]
            elems += [(f"{k}[{i}]", k, i) for i in range(len(v0))] if isinstance(v0, list) else [(k, k, None)]
        if cols and len(ok) >= 3:
            L += ["Rank correlation (Spearman) of each drawn parameter with each metric, over the ok runs:", "",
                  "| parameter | " + " | ".join(cols) + " |", "|---" * (len(cols) + 1) + "|"]
            for name, k, i in elems:
                cells = []
                for m in cols:
                    pts = [((r["params"][k] if i is None else r["params"][k][i]), r["metrics"][m]) for r in ok
                           if _num(r["metrics"].get(m))]
                    rho = rank_correlation(*zip(*pts)) if len(pts) >= 3 else None
                    cells.append("-" if rho is None else f"{rho:+.2f}")
                L.append(f"| {name} | " + " | ".join(cells) + " |")
            L.append("")
        L += [f"![{p.stem}]({p.name})" for p in paths] + [""]
    worst = sorted(ok, key=_badness)[:5]
    if worst:
        L += ["## Worst runs", "", "| run | parameters | claims passed | failed claims | replay |", "|---|---|---|---|---|"]
        for r in worst:
            m = r["metrics"]
            failed = ", ".join(s for s in mt.CLAIM_STEMS if m.get(f"pass_{s}") == 0)
            L.append(f"| {r['run_id']} | {_params(r)} | {m.get('claims_passed')}/{m.get('claims_total')} | "
                     f"{failed or '-'} | `{r['replay']}` |")
        L.append("")
    p = out / "report.md"
    p.write_text("\n".join(L) + "\n")
    return p


def _fmt(v) -> str:
    if isinstance(v, int) and not isinstance(v, bool):
        return str(v)
    return f"{v:g}" if _num(v) else str(v)


def _params(r: dict) -> str:
    ps = r.get("params") or {}
    parts = [cs.variant(r)]
    for k, v in ps.items():
        if isinstance(v, list):
            parts.append(f"{k.split('.')[-1]}=[{', '.join(f'{x:.3g}' for x in v)}]")
        else:
            parts.append(f"{k.split('.')[-1]}={_fmt(v) if not isinstance(v, float) else f'{v:.4g}'}")
    return ", ".join(parts)


def _grid_table(ok: list[dict], key: str, sel: list[str], others: list[dict] = ()) -> list[str]:
    """One row per run against the key; a run without result (not run, failed, interrupted) as a
    row that says so; a metric a run did not measure as '-'."""
    L = [f"| scenario | {key} | " + " | ".join(sel) + " |", "|---" * (len(sel) + 2) + "|"]
    rows = [(r, None) for r in ok] + [(r, r["status"]) for r in others if r.get("params") is not None]
    for r, status in sorted(rows, key=lambda rs: (cs.variant(rs[0]), _num(rs[0]["params"].get(key)) and rs[0]["params"][key] or 0)):
        if status:
            L.append(f"| {cs.variant(r)} | {_fmt(r['params'].get(key))} | {status} |" + " |" * (len(sel) - 1))
            continue
        m = r["metrics"]
        L.append(f"| {cs.variant(r)} | {_fmt(r['params'].get(key))} | "
                 + " | ".join(_fmt(round(m[c], 6)) if _num(m.get(c)) else "-" for c in sel) + " |")
    return L + [""]
