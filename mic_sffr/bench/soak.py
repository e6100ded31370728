"""`make soak`: the stack in real time for a long run (default 10 min at 1 kHz, telemetry on),
then three verdicts from the run's own records:

- **no message lost**: the LCM logger's event count equals what the controller and the plant
  published (their summaries), with no publisher overflow or drop and no logger drop;
- **no memory growth**: each process's resident set (VmRSS) at the end against its value after
  the warm-up (the first sample at or after ``--warmup-s``): growth at most ``--rss-tolerance-kB``;
- **no fd leak**: each process's open file descriptors at the end equal their count after the
  warm-up;
- **real time held**: the controller ends in run, and its share of cycles that missed the sensor
  deadline is at most cyclictest's share of wake-ups later than the same budget (0.6 T) plus
  ``TIMING_MARGIN`` (0.2 point), cyclictest run right after the stack at the controller's priority
  and period for ``--cyclictest-s`` (the machine's own limit in the same soak).

Samples come from ``mic_sffr/stack/run_stack.py --proc-sample-s`` (/proc every 10 s, ``proc.json``).
Writes ``RUN_DIR/soak.json`` and ``RUN_DIR/soak.md``; exit 0 when all three hold, 1 otherwise.

    python -m mic_sffr.bench.soak [--seconds 600] [--scenario fig4_mdes_1] [--run-dir runs/soak]
"""
from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PROCS = ("controller", "plant", "lcm_logger", "bus_logger")
TIMING_MARGIN = 0.002   # the soak's share of missed deadlines may exceed cyclictest's by 0.2 point


def timing_verdict(controller_summary: dict, cyclictest: dict | None, period_us: float = 1000.0) -> dict:
    """Final mode run and misses <= cyclictest's late share + TIMING_MARGIN (see the docstring)."""
    from mic_sffr.bench.plant_rt import DEADLINE_FRAC, late_share
    met = controller_summary.get("deadline_share_met")
    miss = None if met is None else 1.0 - float(met)
    if cyclictest is None or cyclictest.get("measured") is False:
        why = (cyclictest or {}).get("reason", "cyclictest not run")
        return dict(ok=False, miss_share=miss, cyclictest_late_share=None, why=why)
    base = late_share(cyclictest, DEADLINE_FRAC * period_us)
    final = controller_summary.get("final_mode")
    ok = final == "run" and miss is not None and base is not None and miss <= base + TIMING_MARGIN
    return dict(ok=ok, miss_share=miss, cyclictest_late_share=base, budget_us=DEADLINE_FRAC * period_us,
                final_mode=final, cyclictest_p99_us=(cyclictest.get("lateness") or {}).get("p99"))


def logger_events(log_text: str) -> int | None:
    m = re.search(r"mic_lcm_logger: (\d+) events on \d+ channels", log_text)
    return int(m[1]) if m else None


def logger_dropped(log_text: str) -> int:
    """Events the logger counted as dropped (memory bound); 0 when it reported none."""
    m = re.search(r"(\d+) events NOT logged", log_text)
    return int(m[1]) if m else 0


def messages_verdict(info: dict, lcm_log_text: str) -> dict:
    cs, ps = info.get("controller_summary") or {}, info.get("plant_summary") or {}
    ctl_pub = (cs.get("telemetry") or {}).get("published")
    ctl_over = (cs.get("telemetry") or {}).get("overflows")
    plant_pub, plant_drop = ps.get("telemetry_published"), ps.get("telemetry_dropped")
    logged = logger_events(lcm_log_text)
    ok = None not in (ctl_pub, plant_pub, logged) and ctl_over == 0 and plant_drop == 0 and \
        logger_dropped(lcm_log_text) == 0 and logged == ctl_pub + plant_pub
    return dict(ok=bool(ok), controller_published=ctl_pub, controller_overflows=ctl_over,
                plant_published=plant_pub, plant_dropped=plant_drop, logged=logged,
                logger_dropped=logger_dropped(lcm_log_text),
                lost=None if None in (ctl_pub, plant_pub, logged) else ctl_pub + plant_pub - logged)


def growth_verdict(samples: list[dict], warmup_s: float, rss_tol_kB: int) -> dict:
    out = {}
    for name in PROCS:
        s = [x for x in samples if x["child"] == name and x["rss_kB"] is not None]
        after = [x for x in s if x["t_s"] >= warmup_s]
        if len(after) < 2:
            out[name] = dict(ok=False, why=f"fewer than 2 samples after the {warmup_s:g} s warm-up")
            continue
        a, b = after[0], after[-1]
        d_rss, d_fd = b["rss_kB"] - a["rss_kB"], b["fds"] - a["fds"]
        out[name] = dict(ok=d_rss <= rss_tol_kB and d_fd == 0, rss_kB=[a["rss_kB"], b["rss_kB"]],
                         rss_growth_kB=d_rss, fds=[a["fds"], b["fds"]], fd_growth=d_fd,
                         max_rss_kB=max(x["rss_kB"] for x in s), window_s=[a["t_s"], b["t_s"]])
    return out


def evaluate(run_dir: Path, warmup_s: float = 30.0, rss_tol_kB: int = 256) -> dict:
    info = json.loads((run_dir / "run.json").read_text())
    cyc_path = run_dir / "cyclictest.json"
    cyc = json.loads(cyc_path.read_text()) if cyc_path.exists() else None
    samples = json.loads((run_dir / "proc.json").read_text())
    msgs = messages_verdict(info, (run_dir / "lcm-logger.log").read_text(errors="replace"))
    grow = growth_verdict(samples, warmup_s, rss_tol_kB)
    cs = info.get("controller_summary") or {}
    res = dict(run_dir=str(run_dir), duration_s=info.get("duration_s"), messages=msgs, processes=grow,
               exit_codes=info.get("exit_codes"), final_mode=cs.get("final_mode"),
               deadline_share_met=cs.get("deadline_share_met"), cycles=cs.get("cycles"),
               rss_tolerance_kB=rss_tol_kB, warmup_s=warmup_s)
    res["timing"] = timing_verdict(cs, cyc, 1e6 * float(cs.get("period_s") or 1e-3))
    res["ok"] = msgs["ok"] and all(p["ok"] for p in grow.values()) and res["timing"]["ok"] and \
        all(c == 0 for c in (info.get("exit_codes") or {"?": 1}).values())
    return res


def markdown(r: dict) -> str:
    m = r["messages"]
    L = [f"# Soak: {r['duration_s']:g} s real time ({r['run_dir']})", "",
         f"Verdict: **{'PASS' if r['ok'] else 'FAIL'}**. Controller: {r['cycles']} cycles, final mode "
         f"{r['final_mode']}, sensor deadline met in {100 * (r['deadline_share_met'] or 0):.3f} % of the cycles; "
         f"exit codes {r['exit_codes']}.", "",
         "## Real time", "",
         _timing_line(r["timing"]), "",
         "## Messages", "",
         f"- published: controller {m['controller_published']} (overflows {m['controller_overflows']}), plant "
         f"{m['plant_published']} (dropped {m['plant_dropped']});",
         f"- logged: {m['logged']} (logger drops {m['logger_dropped']}); lost: **{m['lost']}**.", "",
         f"## Memory and file descriptors (after the {r['warmup_s']:g} s warm-up; RSS tolerance "
         f"{r['rss_tolerance_kB']} kB)", "",
         "| process | RSS start -> end (kB) | growth (kB) | max RSS (kB) | fds start -> end | verdict |",
         "|---|---|---|---|---|---|"]
    for n, p in r["processes"].items():
        if "rss_kB" not in p:
            L.append(f"| {n} | {p.get('why')} | | | | FAIL |")
            continue
        L.append(f"| {n} | {p['rss_kB'][0]} -> {p['rss_kB'][1]} | {p['rss_growth_kB']} | {p['max_rss_kB']} | "
                 f"{p['fds'][0]} -> {p['fds'][1]} | {'PASS' if p['ok'] else 'FAIL'} |")
    return "\n".join(L) + "\n"


def _timing_line(t: dict) -> str:
    pct = lambda x: "-" if x is None else f"{100 * x:.3f} %"  # noqa: E731
    if t.get("cyclictest_late_share") is None:
        return f"**FAIL**: missed {pct(t.get('miss_share'))}; no baseline ({t.get('why')})."
    return (f"**{'PASS' if t['ok'] else 'FAIL'}**: final mode {t['final_mode']}; sensor deadline missed in "
            f"{pct(t['miss_share'])} of the cycles against cyclictest's {pct(t['cyclictest_late_share'])} of "
            f"wake-ups later than {t['budget_us']:g} us (+ {100 * TIMING_MARGIN:g} point allowed; cyclictest "
            f"p99 {t['cyclictest_p99_us']} us, run right after the stack).")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=600.0)
    ap.add_argument("--scenario", default="fig4_mdes_1")
    ap.add_argument("--run-dir", type=Path, default=REPO / "runs" / "soak")
    ap.add_argument("--sample-s", type=float, default=10.0)
    ap.add_argument("--warmup-s", type=float, default=30.0)
    ap.add_argument("--rss-tolerance-kB", type=int, default=256)
    ap.add_argument("--evaluate-only", action="store_true", help="judge an existing run dir")
    ap.add_argument("--cyclictest-s", type=float, default=120.0,
                    help="the cyclictest baseline after the run (at the controller's priority and period)")
    a = ap.parse_args(argv)
    if a.warmup_s + 2 * a.sample_s > a.seconds and not a.evaluate_only:
        print(f"soak: --seconds {a.seconds:g} leaves fewer than two samples after the warm-up", file=sys.stderr)
        return 2
    if not a.evaluate_only:
        from mic_sffr.stack import stack
        r = stack.run(a.scenario, mode="realtime", duration=a.seconds, bus="auto", run_dir=a.run_dir,
                      options=("--proc-sample-s", a.sample_s), capture=False)
        if r.returncode not in (0, 1):
            print(f"soak: run_stack exited {r.returncode}", file=sys.stderr)
        from mic_sffr.bench import cyclictest as ct
        try:
            cyc = ct.run(80, 1000, min(a.cyclictest_s, a.seconds))
        except Exception as e:  # noqa: BLE001 - reported as the missing baseline, the verdict fails
            cyc = dict(measured=False, reason=f"{type(e).__name__}: {e}")
        (a.run_dir / "cyclictest.json").write_text(json.dumps(cyc, indent=2) + "\n")
    if not (a.run_dir / "proc.json").exists():
        print(f"soak: {a.run_dir}/proc.json missing: the run did not record its processes", file=sys.stderr)
        return 1
    res = evaluate(a.run_dir, a.warmup_s, a.rss_tolerance_kB)
    (a.run_dir / "soak.json").write_text(json.dumps(res, indent=2) + "\n")
    text = markdown(res)
    (a.run_dir / "soak.md").write_text(text)
    print(text)
    return 0 if res["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
