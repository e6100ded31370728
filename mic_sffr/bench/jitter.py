"""Statistics of timing series: wake-up lateness on the absolute grid, execution time,
overruns, missed deadlines, histograms.

Lateness is ``woke_k - (start + k * period)``: measured against the *scheduled* absolute
release of cycle k, never against the previous wake-up (``woke_k - woke_{k-1} - period``,
kept here only as :func:`naive_interval_error` to show the difference). With the absolute
definition a late cycle does not shift the reference of the next one, so jitter is not
mistaken for drift and drift is not hidden as zero jitter.

Per cycle (arrays of equal length, nanoseconds of one clock):
- ``woke_ns``: actual wake-up; ``cycle``: release index k (optional, default 0..n-1; gaps
  are skipped releases); either ``scheduled_ns`` or (``start_ns``, ``period_ns``);
- ``end_ns`` (end of the cycle's work) or ``exec_ns`` (end - woke), optional.
An overrun is ``exec > period``; a missed deadline is ``end > scheduled + deadline``
(deadline = period unless given); skipped releases (gaps in ``cycle``) are counted too.

CLI::

    python -m mic_sffr.bench.jitter timing.csv|timing.npz [--period-ns P] [--start-ns S]
        [--deadline-ns D] [--json out.json] [--png hist.png] [--label NAME]

The CSV has a header with the column names above (``woke_ns`` required).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

PCTS = (50.0, 99.0, 99.9)


class JitterError(ValueError):
    pass


def summary(values_ns, unit: str = "us") -> dict:
    """median, p99, p99.9, max, min, mean, count of a series, in ``unit`` (us default)."""
    v = np.asarray(values_ns, dtype=float)
    div = {"ns": 1.0, "us": 1e3, "ms": 1e6}[unit]
    if v.size == 0:
        return dict(count=0, unit=unit, median=None, p99=None, p999=None, max=None, min=None,
                    mean=None)
    # 'higher': a percentile is a value that occurred (conservative for tail figures)
    p = np.percentile(v, PCTS, method="higher") / div
    return dict(count=int(v.size), unit=unit, median=float(np.median(v) / div), p99=float(p[1]),
                p999=float(p[2]), max=float(v.max() / div), min=float(v.min() / div),
                mean=float(v.mean() / div))


def scheduled_grid(n_or_cycle, start_ns: int, period_ns: int) -> np.ndarray:
    """start + k * period for the release indices k (int64 arithmetic, no float drift)."""
    k = np.arange(n_or_cycle, dtype=np.int64) if np.isscalar(n_or_cycle) else np.asarray(n_or_cycle, dtype=np.int64)
    return np.int64(start_ns) + k * np.int64(period_ns)


def lateness_abs(woke_ns, start_ns: int | None = None, period_ns: int | None = None,
                 cycle=None, scheduled_ns=None) -> np.ndarray:
    """Wake-up lateness against the absolute schedule."""
    w = np.asarray(woke_ns, dtype=np.int64)
    if scheduled_ns is not None:
        s = np.asarray(scheduled_ns, dtype=np.int64)
        if s.shape != w.shape:
            raise JitterError(f"scheduled_ns has {s.size} entries, woke_ns {w.size}")
        return w - s
    if start_ns is None or period_ns is None:
        raise JitterError("need scheduled_ns, or start_ns and period_ns")
    if period_ns <= 0:
        raise JitterError(f"period_ns must be > 0, got {period_ns}")
    k = np.arange(w.size) if cycle is None else np.asarray(cycle)
    if k.shape != w.shape:
        raise JitterError(f"cycle has {k.size} entries, woke_ns {w.size}")
    return w - scheduled_grid(k, start_ns, period_ns)


def naive_interval_error(woke_ns, period_ns: int) -> np.ndarray:
    """(woke_k - woke_{k-1}) - period: NOT lateness. For comparison only."""
    w = np.asarray(woke_ns, dtype=np.int64)
    return np.diff(w) - np.int64(period_ns)


def analyse(woke_ns, *, period_ns: int, start_ns: int | None = None, cycle=None,
            scheduled_ns=None, end_ns=None, exec_ns=None, deadline_ns: int | None = None) -> dict:
    """Everything of one run: lateness and execution statistics, overruns, missed deadlines."""
    w = np.asarray(woke_ns, dtype=np.int64)
    if w.size == 0:
        raise JitterError("empty series")
    if scheduled_ns is None and start_ns is None:
        raise JitterError("need scheduled_ns or start_ns")
    sched = (np.asarray(scheduled_ns, dtype=np.int64) if scheduled_ns is not None
             else scheduled_grid(np.arange(w.size) if cycle is None else cycle, start_ns, period_ns))
    late = lateness_abs(w, scheduled_ns=sched)
    out: dict = dict(period_ns=int(period_ns), lateness=summary(late),
                     negative_lateness=int((late < 0).sum()))
    if exec_ns is None and end_ns is not None:
        exec_ns = np.asarray(end_ns, dtype=np.int64) - w
    if end_ns is None and exec_ns is not None:
        end_ns = w + np.asarray(exec_ns, dtype=np.int64)
    if exec_ns is not None:
        ex = np.asarray(exec_ns, dtype=np.int64)
        dl = int(deadline_ns if deadline_ns is not None else period_ns)
        out["exec"] = summary(ex)
        out["overruns"] = int((ex > period_ns).sum())
        out["deadline_ns"] = dl
        out["missed_deadlines"] = int((np.asarray(end_ns, dtype=np.int64) > sched + dl).sum())
    if cycle is not None:
        c = np.asarray(cycle, dtype=np.int64)
        gaps = np.diff(c) - 1
        if (gaps < 0).any():
            raise JitterError("cycle indices must increase")
        out["skipped_releases"] = int(gaps.sum())
    return out


def histogram_png(series: dict[str, np.ndarray], path: Path, title: str, unit: str = "us",
                  bins: int = 100) -> Path:
    """One PNG, a log-count histogram per named series (ns in, ``unit`` on the axis)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scale = {"ns": 1.0, "us": 1e-3, "ms": 1e-6}[unit]
    fig, ax = plt.subplots(figsize=(7, 4))
    allv = np.concatenate([np.asarray(v, float) * scale for v in series.values() if len(v)]) \
        if any(len(v) for v in series.values()) else np.zeros(1)
    edges = np.linspace(min(0.0, allv.min()), max(allv.max(), 1e-9), bins + 1)
    for name, v in series.items():
        v = np.asarray(v, float) * scale
        if v.size:
            ax.hist(v, bins=edges, histtype="step", log=True, label=f"{name} (n={v.size})")
    ax.set_xlabel(f"lateness ({unit})")
    ax.set_ylabel("cycles")
    ax.set_title(title)
    ax.legend()
    ax.grid(alpha=0.3)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def load_series(path: Path) -> dict[str, np.ndarray]:
    if path.suffix == ".npz":
        with np.load(path) as z:
            return {k: z[k] for k in z.files}
    if path.suffix == ".csv":
        import csv
        with path.open() as f:
            rows = list(csv.DictReader(f))
        if not rows:
            raise JitterError(f"{path}: no rows")
        return {k: np.array([int(float(r[k])) for r in rows], dtype=np.int64) for k in rows[0]}
    raise JitterError(f"{path}: expected .csv or .npz")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="timing statistics of a periodic task (absolute lateness)")
    ap.add_argument("series", type=Path)
    ap.add_argument("--period-ns", type=int)
    ap.add_argument("--start-ns", type=int)
    ap.add_argument("--deadline-ns", type=int)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--png", type=Path)
    ap.add_argument("--label", default="task")
    a = ap.parse_args(argv)
    try:
        s = load_series(a.series)
        if "woke_ns" not in s:
            raise JitterError(f"{a.series}: no woke_ns column (have {', '.join(s)})")
        period = a.period_ns or (int(s["period_ns"][0]) if "period_ns" in s else None)
        if not period:
            raise JitterError("--period-ns missing (no period_ns column)")
        res = analyse(s["woke_ns"], period_ns=period, start_ns=a.start_ns, cycle=s.get("cycle"),
                      scheduled_ns=s.get("scheduled_ns"), end_ns=s.get("end_ns"),
                      exec_ns=s.get("exec_ns"), deadline_ns=a.deadline_ns)
    except (JitterError, OSError, KeyError, ValueError) as e:
        print(f"jitter: {e}", file=sys.stderr)
        return 2
    res["label"] = a.label
    if a.png:
        sched = s.get("scheduled_ns")
        late = (lateness_abs(s["woke_ns"], scheduled_ns=sched) if sched is not None else
                lateness_abs(s["woke_ns"], a.start_ns, period, s.get("cycle")))
        res["histogram_png"] = str(histogram_png({a.label: late}, a.png, f"{a.label}: wake-up lateness"))
    text = json.dumps(res, indent=2)
    print(text)
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
