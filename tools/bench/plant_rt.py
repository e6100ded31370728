"""Section 8 of `make bench`: does real time hold with the native plant node? Figures a-h, each beside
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
| h. fig4_mdes_1, 20 s in real time | object position at contact and at the end; hold/safe cycles | the lockstep run of the same scenario, same seed | <= 5 mm at both, no hold or safe |
"""
from __future__ import annotations

import json
import math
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


AGREE_MM = 5.0                # figure h: real time within 5 mm of lockstep, at contact and at the end


def compare_runs(ls: dict, rt: dict, modes: dict[str, int]) -> dict:
    """Figure h from two runs' plant truth and controller modes. Each run: ``cycle`` (SYNC cycle of
    each truth record), ``pos`` (n, 2) object position [m], ``contact`` (n,) in_contact, ``mode``
    (the controller's mode per status record). Contact: the lockstep run's first cycle in contact;
    end: the last cycle both runs have. Positions are compared at the same cycle (= plant time)."""
    def by_cycle(r):
        return {int(c): i for i, c in enumerate(r["cycle"])}
    il, ir = by_cycle(ls), by_cycle(rt)
    common = sorted(set(il) & set(ir))
    out = dict(common_cycles=len(common), contact_cycle=None, contact_mm=None, end_cycle=None, end_mm=None)
    if not common:
        return dict(out, ok=False, why="no cycle in both runs")

    def dist_mm(c):
        a, b = ls["pos"][il[c]], rt["pos"][ir[c]]
        return 1e3 * math.hypot(float(a[0]) - float(b[0]), float(a[1]) - float(b[1]))
    in_contact = [int(c) for c, k in zip(ls["cycle"], ls["contact"]) if k]
    if in_contact and in_contact[0] in ir:
        out.update(contact_cycle=in_contact[0], contact_mm=dist_mm(in_contact[0]))
    out.update(end_cycle=common[-1], end_mm=dist_mm(common[-1]))
    bad = {modes[n] for n in ("HOLD", "SAFE", "FAULT")}
    out["rt_hold_safe_records"] = int(sum(1 for m in rt["mode"] if int(m) in bad))
    out["ls_hold_safe_records"] = int(sum(1 for m in ls["mode"] if int(m) in bad))
    out["ok"] = (out["contact_mm"] is not None and out["contact_mm"] <= AGREE_MM and out["end_mm"] <= AGREE_MM
                 and out["rt_hold_safe_records"] == 0)
    if out["contact_mm"] is None:
        out["why"] = "the lockstep run never reached contact, or the real-time run lacks that cycle"
    return out


def fig4_agreement(out: Path, seconds: float = 20.0, scenario: str = "fig4_mdes_1") -> dict:
    """Figure h: the scenario in lockstep and in real time (udp, same seed), compared."""
    from tools import lcmlog
    from tools import telemetry_types as tt
    runs = {}
    for mode in ("lockstep", "realtime"):
        info = loop.run_stack(mode, scenario, seconds, out / f"fig4_{mode}")
        log = lcmlog.read(Path(info["run_dir"]) / "telemetry.lcmlog")
        t, st = log["MIC_PLANT_TRUTH"], log["MIC_CONTROLLER_STATUS"]
        runs[mode] = dict(cycle=t["sync_cycle"], pos=t["object_position_m"], contact=t["in_contact"],
                          mode=st["mode"], run_dir=info["run_dir"], summary=info.get("controller_summary") or {})
    res = compare_runs(runs["lockstep"], runs["realtime"], tt.node_states())
    cs = runs["realtime"]["summary"]
    # what the holds were: one-cycle holds on a missed sensor deadline (the contract), beside the
    # stalls of the host (the controller's own worst lateness and execution, both FIFO 80)
    res["rt_controller"] = {k: cs.get(k) for k in ("sensor_timeouts", "overruns", "deadline_share_met",
                                                    "lateness_us", "execution_us", "recoveries")}
    return dict(res, scenario=scenario, seconds=seconds,
                run_dirs={m: r["run_dir"] for m, r in runs.items()},
                final_modes={m: r["summary"].get("final_mode") for m, r in runs.items()})


def plant_bench(build: Path, run_dir: Path, cycles: int = 5000) -> dict:
    """mic_plant_bench on the run's MJCF: CPU per cycle without the bus; callgrind instructions per
    cycle (the difference of two runs, so start-up cancels) when valgrind exists."""
    exe, lib, model = build / "plant" / "mic_plant_bench", build / "plant" / "libmic_forces.so", run_dir / "plant.xml"
    base = [str(exe), "--model", str(model), "--plugin", str(lib)]
    r = json.loads(subprocess.run(base + ["--cycles", str(cycles)], capture_output=True, text=True,
                                  check=True, timeout=600).stdout)
    out = dict(command=" ".join(base + ["--cycles", str(cycles)]), cpu_us=r["cpu_us"])
    from tools.bench import instructions as ins
    if ins.valgrind_missing() is None:
        try:
            out["instructions_per_cycle"] = ins.per_step(lambda n: base + ["--cycles", str(n)], 100, 300)["per_step"]
        except (ins.InstructionCountError, subprocess.TimeoutExpired) as e:
            out["instructions_unavailable"] = str(e)[-500:]
    return out


def figures(d: Path) -> dict:
    """The a-h table from the section files in d (runs/bench)."""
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
    h = pr.get("fig4") or {}
    if h.get("end_cycle") is not None:
        rows.append((f"h. {h.get('scenario')} {h.get('seconds', 0):g} s real time vs lockstep (mm)",
                     f"contact (cycle {h.get('contact_cycle')}): {_n(h.get('contact_mm'))}; end: {_n(h.get('end_mm'))}; "
                     f"hold/safe records {h.get('rt_hold_safe_records')} (sensor timeouts "
                     f"{(h.get('rt_controller') or {}).get('sensor_timeouts')}, controller lateness max "
                     f"{((h.get('rt_controller') or {}).get('lateness_us') or {}).get('max')} us)",
                     "the lockstep run, same seed", f"<= {AGREE_MM:g} mm, no hold/safe",
                     "PASS" if h.get("ok") else "MISS"))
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
    lines = ["## 8. Real time with the native plant node (figures a-h)", "",
             "| figure | measured | baseline (same run) | target | verdict |", "|---|---|---|---|---|"]
    lines += [f"| {a} | {b} | {c} | {t} | {v} |" for a, b, c, t, v in f["rows"]]
    return "\n".join(lines) + "\n"
