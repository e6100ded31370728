"""Section 8 of `make bench`: does real time hold with the native plant node? Figures a-f, each beside
its baseline measured in the same `make bench` run (and the Python plant's figure from before the
native node, quoted: it no longer exists to be measured).

| figure | measured | baseline (same run) | target |
|---|---|---|---|
| a. plant CPU per cycle at 1 kHz | mic_plant summary cycle_cpu_us of the real-time loop; mic_plant_bench (no bus); callgrind instructions per cycle | the Python node: ~750 us (quoted) | median <= 150 us, p99 <= 300 us |
| b. share of cycles missing the sensor deadline | 1 - the controller's deadline_share_met | cyclictest's share of wake-ups later than the deadline budget (0.6 T), same priority and period | <= baseline + 0.1 point |
| c. SYNC to last sensor frame, median | bus_latency.json | ping-pong round trip median | <= 3x |
| d. controller wake-up lateness p99 | lateness.json | cyclictest p99 | <= 1.25x |
| e. lockstep closed-loop speed | lockstep.json | physics alone (physics.json) | >= 0.7x |
| f. highest of 1, 2, 4 kHz where (b) holds | real-time loops at 2 and 4 kHz | cyclictest at each period | reported |
| g. (b) with `stress-ng --cpu 1` loading the other core | the 1 kHz loop | cyclictest under the same load | reported, no gate |
"""
from __future__ import annotations

import json
import shutil
import subprocess
import time
from pathlib import Path

from tools.bench import cyclictest as ct
from tools.bench import loop

PYTHON_PLANT_CPU_US = 750.0   # the Python node's CPU per 1 kHz cycle, measured before the native node
DEADLINE_FRAC = 0.6           # mic_controller's default sensor deadline, a fraction of T


def late_share(cyc: dict, budget_us: float) -> float | None:
    """cyclictest's share of wake-ups later than budget_us (its histogram, 1 us bins)."""
    bins = cyc.get("histogram_us") or cyc.get("bins") or {}   # cyclictest.run(): histogram_us
    total = sum(int(v) for v in bins.values()) + int(cyc.get("overflows", 0) or 0)
    if not total:
        return None
    late = sum(int(v) for k, v in bins.items() if float(k) > budget_us) + int(cyc.get("overflows", 0) or 0)
    return late / total


def rt_point(scenario: str, seconds: float, rate_hz: float, out: Path, priority: int, load: bool = False) -> dict:
    """One real-time loop at rate_hz and cyclictest at the same period and priority (under the same
    stress-ng load when `load`)."""
    stress = None
    if load:
        if shutil.which("stress-ng") is None:
            return dict(measured=False, reason="stress-ng not installed (Debian stress-ng)")
        stress = subprocess.Popen(["stress-ng", "--cpu", "1", "--timeout", f"{int(2 * seconds + 60)}s"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(1.0)
    try:
        info = loop.run_stack("realtime", scenario, seconds, out, rate_hz=rate_hz)
        cs = info.get("controller_summary") or {}
        ps = info.get("plant_summary") or {}
        period_us = int(round(1e6 / rate_hz))
        cyc = ct.run(priority, period_us, seconds)
    finally:
        if stress is not None:
            stress.terminate()
            stress.wait(10)
    share_met = cs.get("deadline_share_met")
    miss = None if share_met is None else 1.0 - float(share_met)
    base = late_share(cyc, DEADLINE_FRAC * period_us)
    return dict(rate_hz=rate_hz, seconds=seconds, run_dir=info["run_dir"], miss_share=miss,
                cyclictest_late_share=base, budget_us=DEADLINE_FRAC * period_us,
                holds=(miss is not None and base is not None and miss <= base + 0.001),
                final_mode=cs.get("final_mode"), plant_cycle_cpu_us=ps.get("cycle_cpu_us"),
                plant_sync_to_sensors_us=ps.get("sync_to_sensors_us"),
                controller_lateness_us=cs.get("lateness_us"), cyclictest=dict(
                    (k, cyc.get("lateness", {}).get(k)) for k in ("median", "p99", "max")),
                load="stress-ng --cpu 1" if load else None)


def plant_bench(build: Path, run_dir: Path, cycles: int = 5000) -> dict:
    """mic_plant_bench on the run's MJCF: CPU per cycle without the bus; callgrind instructions per
    cycle (the difference of two runs, so start-up cancels) when valgrind exists."""
    exe, lib, model = build / "plant" / "mic_plant_bench", build / "plant" / "libmic_forces.so", run_dir / "plant.xml"
    base = [str(exe), "--model", str(model), "--plugin", str(lib)]
    r = json.loads(subprocess.run(base + ["--cycles", str(cycles)], capture_output=True, text=True,
                                  check=True, timeout=600).stdout)
    out = dict(command=" ".join(base + ["--cycles", str(cycles)]), cpu_us=r["cpu_us"])
    if shutil.which("valgrind"):
        counts = {}
        for n in (100, 300):
            p = subprocess.run(["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null"] + base +
                               ["--cycles", str(n)], capture_output=True, text=True, timeout=900)
            for line in p.stderr.splitlines():
                if "Collected" in line:
                    counts[n] = int(line.split(":")[-1].strip())
        if len(counts) == 2:
            out["instructions_per_cycle"] = (counts[300] - counts[100]) / 200
    return out


def figures(d: Path) -> dict:
    """The a-f table from the section files in d (runs/bench)."""
    def load(name):
        p = d / name
        if not p.exists():
            return None
        r = json.loads(p.read_text())
        return None if isinstance(r, dict) and r.get("measured") is False else r
    lat, cyc, bus, pp = load("lateness.json"), load("cyclictest.json"), load("bus_latency.json"), load("pingpong.json")
    ls, ph, pr = load("lockstep.json"), load("physics.json"), load("plant_rt.json") or {}
    rows = []
    p1 = (pr.get("rates") or {}).get("1000") or {}
    cc = p1.get("plant_cycle_cpu_us") or {}
    pb = pr.get("plant_bench") or {}
    a_ok = bool(cc) and cc.get("p50", 1e9) <= 150 and cc.get("p99", 1e9) <= 300
    rows.append(("a. plant CPU per cycle, 1 kHz (us)",
                 f"loop: median {cc.get('p50')}, p99 {cc.get('p99')}; no bus: median "
                 f"{(pb.get('cpu_us') or {}).get('median')}, p99 {(pb.get('cpu_us') or {}).get('p99')}; "
                 f"{pb.get('instructions_per_cycle', 0) / 1e6:.2f} M instructions/cycle",
                 f"Python node ~{PYTHON_PLANT_CPU_US:g} (quoted)", "median <= 150, p99 <= 300",
                 "PASS" if a_ok else "MISS"))
    if p1:
        rows.append(("b. cycles missing the sensor deadline, 1 kHz", _pct(p1.get("miss_share")),
                     f"cyclictest later than {p1.get('budget_us'):g} us: {_pct(p1.get('cyclictest_late_share'))}",
                     "<= baseline + 0.1 pt", "PASS" if p1.get("holds") else "MISS"))
    if bus and pp:
        s2s = (bus.get("sync_to_last_sensor") or {}).get("median")
        rtt = (pp.get("rtt") or {}).get("median")
        ok = s2s is not None and rtt and s2s <= 3 * rtt
        rows.append(("c. SYNC -> last sensor, median (us)", _n(s2s), f"ping-pong RTT median {_n(rtt)}",
                     "<= 3x", ("PASS" if ok else "MISS") + (f" ({s2s / rtt:.2f}x)" if s2s and rtt else "")))
    if lat and cyc:
        l99, c99 = (lat.get("lateness") or {}).get("p99"), (cyc.get("lateness") or {}).get("p99")
        ok = l99 is not None and c99 and l99 <= 1.25 * c99
        rows.append(("d. controller wake-up lateness p99 (us)", _n(l99), f"cyclictest p99 {_n(c99)}", "<= 1.25x",
                     ("PASS" if ok else "MISS") + (f" ({l99 / c99:.2f}x)" if l99 and c99 else "")))
    if ls and ph:
        a, b = ls.get("real_time_factor"), ph.get("real_time_factor")
        ok = a is not None and b and a >= 0.7 * b
        rows.append(("e. lockstep closed loop speed (x real time)", _n(a), f"physics alone {_n(b)}", ">= 0.7x",
                     ("PASS" if ok else "MISS") + (f" ({a / b:.2f}x)" if a and b else "")))
    rates = pr.get("rates") or {}
    held = [int(float(k)) for k, v in rates.items() if isinstance(v, dict) and v.get("holds")]
    rows.append(("f. highest control rate where (b) holds (Hz)", str(max(held)) if held else "none",
                 ", ".join(f"{k} Hz: miss {_pct(v.get('miss_share'))} vs {_pct(v.get('cyclictest_late_share'))}"
                           for k, v in sorted(rates.items(), key=lambda kv: float(kv[0])) if isinstance(v, dict)),
                 "report", "-"))
    st = pr.get("stress") or {}
    if st.get("rate_hz"):
        rows.append(("g. (b) under stress-ng --cpu 1, 1 kHz", _pct(st.get("miss_share")),
                     f"cyclictest under the same load: {_pct(st.get('cyclictest_late_share'))}", "report", "-"))
    return dict(rows=rows)


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.2f} %"


def _n(x) -> str:
    return "-" if x is None else (f"{x:.1f}" if isinstance(x, float) else str(x))


def markdown(d: Path) -> str:
    f = figures(d)
    lines = ["## 8. Real time with the native plant node (figures a-g)", "",
             "| figure | measured | baseline (same run) | target | verdict |", "|---|---|---|---|---|"]
    lines += [f"| {a} | {b} | {c} | {t} | {v} |" for a, b, c, t, v in f["rows"]]
    return "\n".join(lines) + "\n"
