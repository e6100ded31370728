"""Baseline wake-up lateness of this machine: Debian rt-tests' ``cyclictest`` at the
controller's priority, period and length, in the statistics of mic_sffr/bench/jitter.py.

cyclictest measures what the controller's task measures: one thread sleeps with
``clock_nanosleep(TIMER_ABSTIME)`` on an absolute grid (next += interval) and records
``now - next``, the lateness against the scheduled release. Its histogram has 1 us bins
(bin k holds latencies in [k, k+1) us); percentiles here are bin values ('higher'
method), the max is cyclictest's exact max. Latencies beyond the histogram range are
overflows and count as larger than every bin.

Usage::

    python -m mic_sffr.bench.cyclictest [--priority 80] [--period-us 1000] [--duration-s 60]
        [--hist-us 10000] [--json out.json] [--png out.png]

Runs ``cyclictest -m -p PRIO -i PERIOD -l N -h HIST -q`` (N = duration / period). When the
kernel refuses SCHED_FIFO (no CAP_SYS_NICE / RLIMIT_RTPRIO) it says so (result keys
``policy``, ``fallback_reason``, ``tool``, and stderr) and falls back:
1. ``cyclictest -p 0`` (SCHED_OTHER). rt-tests 2.40 still puts its main thread in
   SCHED_FIFO 1 and exits ("Unable to change scheduling policy!"), so on Debian 12 this
   normally fails too; then
2. the same measurement in this process: ``clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)``
   through ctypes on the grid start + k * period, lateness = now - scheduled, SCHED_OTHER
   (``tool`` = "python-abs-sleep"; Python adds a few us of its own to every sample).
"""
from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from mic_sffr.bench import jitter


class CyclictestError(RuntimeError):
    pass


_HIST = re.compile(r"^(\d{6,})\s+(\d+)\s*$")
_FIELD = re.compile(r"^#\s*(Total|Min Latencies|Avg Latencies|Max Latencies|Histogram Overflows):\s*(.*)$")


def parse_output(text: str) -> dict:
    """Histogram and summary lines of ``cyclictest -h H -q`` (one thread)."""
    bins: dict[int, int] = {}
    fields: dict[str, int] = {}
    for line in text.splitlines():
        m = _HIST.match(line)
        if m:
            c = int(m.group(2))
            if c:
                bins[int(m.group(1))] = c
            continue
        m = _FIELD.match(line)
        if m:
            nums = re.findall(r"\d+", m.group(2))
            if nums:
                fields[m.group(1)] = int(nums[0])
    if "Total" not in fields:
        raise CyclictestError("no '# Total:' line in cyclictest output (was -h given?)")
    return dict(bins=bins, total=fields["Total"], min_us=fields.get("Min Latencies"),
                avg_us=fields.get("Avg Latencies"), max_us=fields.get("Max Latencies"),
                overflows=fields.get("Histogram Overflows", 0))


def hist_summary(bins: dict[int, int], overflows: int = 0, max_us: float | None = None,
                 min_us: float | None = None) -> dict:
    """jitter.summary()-shaped statistics (us) from 1-us bins. A percentile that falls into
    the overflows is reported as None (beyond the histogram) with ``*_beyond_hist`` True."""
    ks = np.array(sorted(bins), dtype=float)
    cs = np.array([bins[int(k)] for k in ks], dtype=np.int64)
    n = int(cs.sum()) + int(overflows)
    out = dict(count=n, unit="us", resolution_us=1.0, overflows=int(overflows))
    if n == 0:
        return dict(out, median=None, p99=None, p999=None, max=None, min=None, mean=None)
    cum = np.cumsum(cs)

    def pct(p: float):
        # the smallest bin value v with at least ceil(p/100 * n) samples <= v
        need = int(np.ceil(p / 100.0 * n))
        i = int(np.searchsorted(cum, max(need, 1)))
        return None if i >= len(ks) else float(ks[i])

    med = pct(50.0)
    out.update(median=med, p99=pct(99.0), p999=pct(99.9),
               max=float(max_us) if max_us is not None else (None if overflows else float(ks[-1])),
               min=float(min_us) if min_us is not None else float(ks[0]),
               mean=float((ks * cs).sum() / cs.sum()) if cs.sum() else None)
    for k in ("median", "p99", "p999"):
        if out[k] is None:
            out[k + "_beyond_hist"] = True
    return out


def _cmd(exe: str, prio: int, period_us: int, loops: int, hist_us: int) -> list[str]:
    return [exe, "-m", "-p", str(prio), "-i", str(period_us), "-l", str(loops), "-h", str(hist_us), "-q"]


_REFUSED = re.compile(r"(Operation not permitted|Permission denied|unable to change scheduling|"
                      r"sched_setscheduler|Invalid argument.*policy|failed to set.*priority)", re.I)


def run(priority: int = 80, period_us: int = 1000, duration_s: float = 60.0, hist_us: int = 10000,
        exe: str | None = None, timeout_margin_s: float = 30.0) -> dict:
    exe = exe or shutil.which("cyclictest")
    if not exe:
        raise CyclictestError("cyclictest not found (Debian package rt-tests)")
    loops = max(1, int(round(duration_s * 1e6 / period_us)))
    cmd = _cmd(exe, priority, period_us, loops, hist_us)
    timeout = duration_s + timeout_margin_s
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    policy, reason = ("SCHED_FIFO" if priority > 0 else "SCHED_OTHER"), None
    tool = "cyclictest"
    if p.returncode != 0 or (priority > 0 and _REFUSED.search(p.stderr or "")):
        if priority > 0:
            msg = " ".join((p.stderr or p.stdout).strip().splitlines()[:2]) or "no message"
            reason = f"cyclictest -p {priority} failed (rc {p.returncode}): {msg}"
            print(f"cyclictest: SCHED_FIFO refused, falling back to SCHED_OTHER: {reason}", file=sys.stderr)
            cmd = _cmd(exe, 0, period_us, loops, hist_us)
            p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
            policy = "SCHED_OTHER"
            if p.returncode != 0:
                msg = " ".join((p.stderr or p.stdout).strip().splitlines()[:2]) or "no message"
                reason += (f"; cyclictest -p 0 failed too (rc {p.returncode}: {msg}); measured by "
                           f"python-abs-sleep (clock_nanosleep TIMER_ABSTIME via ctypes, SCHED_OTHER)")
                print(f"cyclictest: -p 0 refused too, measuring with python-abs-sleep", file=sys.stderr)
                late = python_abs_sleep(period_us, loops)
                bins: dict[int, int] = {}
                us = np.floor_divide(late, 1000)
                over = int((us >= hist_us).sum())
                for k, c in zip(*np.unique(us[(us >= 0) & (us < hist_us)], return_counts=True)):
                    bins[int(k)] = int(c)
                neg = int((us < 0).sum())
                if neg:
                    bins[0] = bins.get(0, 0) + neg
                stats = hist_summary(bins, over, float(late.max()) / 1e3, float(late.min()) / 1e3)
                return dict(tool="python-abs-sleep", command=f"python_abs_sleep({period_us} us, {loops})",
                            policy=policy, priority=0, requested_priority=priority, fallback_reason=reason,
                            period_us=period_us, duration_s=loops * period_us / 1e6, loops=loops,
                            lateness=stats, histogram_us={str(k): v for k, v in sorted(bins.items())},
                            cyclictest_avg_us=None, stderr="")
            reason += " -> cyclictest -p 0 (SCHED_OTHER)"
        if p.returncode != 0:
            raise CyclictestError(f"{' '.join(cmd)} failed (rc {p.returncode}): {p.stderr.strip()}")
    parsed = parse_output(p.stdout)
    stats = hist_summary(parsed["bins"], parsed["overflows"], parsed["max_us"], parsed["min_us"])
    return dict(tool=tool, command=" ".join(cmd), policy=policy, priority=priority if policy == "SCHED_FIFO" else 0,
                requested_priority=priority, fallback_reason=reason, period_us=period_us,
                duration_s=loops * period_us / 1e6, loops=loops, lateness=stats,
                histogram_us={str(k): v for k, v in sorted(parsed["bins"].items())},
                cyclictest_avg_us=parsed["avg_us"], stderr=p.stderr.strip()[-2000:])


def python_abs_sleep(period_us: int, loops: int) -> np.ndarray:
    """Lateness (ns) of ``loops`` absolute-time sleeps on CLOCK_MONOTONIC, period ``period_us``;
    the fallback when cyclictest cannot run. Same definition as cyclictest and the controller."""
    import ctypes

    class Timespec(ctypes.Structure):
        _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]

    libc = ctypes.CDLL("libc.so.6", use_errno=True)
    CLOCK_MONOTONIC, TIMER_ABSTIME = 1, 1
    period = period_us * 1000
    late = np.empty(loops, dtype=np.int64)
    ts = Timespec()
    nxt = time.monotonic_ns() + period
    for k in range(loops):
        ts.tv_sec, ts.tv_nsec = divmod(nxt, 1_000_000_000)
        while libc.clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, ctypes.byref(ts), None) == 4:  # EINTR
            pass
        late[k] = time.monotonic_ns() - nxt
        nxt += period
    return late


def histogram_png(res: dict, path: Path) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ks = np.array([int(k) for k in res["histogram_us"]])
    cs = np.array(list(res["histogram_us"].values()))
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.step(ks, cs, where="post", label=f"{res['tool']} {res['policy']} p{res['priority']} (n={res['lateness']['count']})")
    ax.set_yscale("log")
    ax.set_xlabel("lateness (us)")
    ax.set_ylabel("cycles")
    ax.set_title(f"cyclictest, period {res['period_us']} us, {res['duration_s']:g} s")
    ax.legend()
    ax.grid(alpha=0.3)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="cyclictest baseline in jitter.py's statistics")
    ap.add_argument("--priority", type=int, default=80)
    ap.add_argument("--period-us", type=int, default=1000)
    ap.add_argument("--duration-s", type=float, default=60.0)
    ap.add_argument("--hist-us", type=int, default=10000)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--png", type=Path)
    a = ap.parse_args(argv)
    if a.period_us <= 0 or a.duration_s <= 0 or a.hist_us <= 0 or not 0 <= a.priority <= 99:
        print("cyclictest: --period-us, --duration-s, --hist-us must be > 0, --priority 0..99", file=sys.stderr)
        return 2
    try:
        res = run(a.priority, a.period_us, a.duration_s, a.hist_us)
    except (CyclictestError, subprocess.TimeoutExpired) as e:
        print(f"cyclictest: {e}", file=sys.stderr)
        return 2
    if a.png:
        res["histogram_png"] = str(histogram_png(res, a.png))
    text = json.dumps(res, indent=2)
    s = res["lateness"]
    print(f"{res['tool']} {res['policy']} prio {res['priority']}, {res['period_us']} us x {res['loops']}: "
          f"lateness median {s['median']} us, p99 {s['p99']} us, p99.9 {s['p999']} us, max {s['max']} us")
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
