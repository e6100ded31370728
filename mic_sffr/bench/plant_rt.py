"""Section 8 of `make bench`: does real time hold with the native plant node? Figures a-h, each beside
its baseline measured in the same `make bench` run.

| figure | measured | baseline (same run) | target |
|---|---|---|---|
| a. plant CPU per cycle, at 1, 2 and 4 kHz | mic_plant summary cycle_cpu_us of each real-time loop | mic_plant_bench on the run's MJCF at the same rate (the same physics, no bus) | median <= 1.25x, p99 <= 2x |
| a'. plant instructions per cycle, at 1, 2 and 4 kHz | callgrind of the node in a lockstep loop (two lengths: start-up cancels; loop_instructions) | callgrind of mic_plant_bench at the same rate | reported: the node's own code beyond the physics, which machine noise does not move |
| c'. SYNC to last sensor frame, median | as c | the same exchange with nothing between (ping-pong with 2 answers of 64 B) | reported |
| b. share of cycles missing the sensor deadline, at 1, 2 and 4 kHz | 1 - the controller's deadline_share_met | cyclictest's share of wake-ups later than the deadline budget (0.6 T), same priority and period | <= baseline + 0.1 point |
| c. SYNC to last sensor frame, median | bus_latency.json | ping-pong round trip median | <= 1.5x |
| d. controller wake-up lateness p99, at 1, 2 and 4 kHz | lateness.json (1 kHz), each loop's controller summary | cyclictest p99 at the same period | <= 1.25x |
| e. lockstep wall time per cycle | lockstep.json | physics per cycle (mic_plant_bench median) + Controller::step (core.json, double median) + 2 ping-pong round trips (median) | <= 1.2x |
| f. highest of 1, 2, 4 kHz where (b) holds | real-time loops at 2 and 4 kHz | cyclictest at each period | reported |
| g. (b) with `stress-ng --cpu 1` loading the other core | the 1 kHz loop | cyclictest under the same load | <= baseline + 0.1 point |
| h. fig4_mdes_1, 20 s in real time | object position at contact and at the end; hold/safe cycles | the lockstep run of the same scenario, same seed | <= 5 mm at both, no hold or safe |
"""
from __future__ import annotations

import json
import math
import shutil
import subprocess
import time
from pathlib import Path

from mic_sffr.bench import cyclictest as ct
from mic_sffr.bench import loop

REPO = Path(__file__).resolve().parents[2]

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
        cyc = ct.run(priority, int(round(1e6 / rate_hz)), seconds)
    finally:
        if stress is not None:
            stress.terminate()
            stress.wait(10)
    return dict(point(rate_hz, seconds, info, cyc), load="stress-ng --cpu 1" if load else None)


def point(rate_hz: float, seconds: float, info: dict, cyc: dict) -> dict:
    """One rate's figures from a real-time run (run_stack info) and cyclictest at its period."""
    cs = info.get("controller_summary") or {}
    ps = info.get("plant_summary") or {}
    period_us = 1e6 / rate_hz
    share_met = cs.get("deadline_share_met")
    miss = None if share_met is None else 1.0 - float(share_met)
    base = late_share(cyc, DEADLINE_FRAC * period_us)
    return dict(rate_hz=rate_hz, seconds=seconds, run_dir=info["run_dir"], miss_share=miss,
                cyclictest_late_share=base, budget_us=DEADLINE_FRAC * period_us,
                holds=(miss is not None and base is not None and miss <= base + 0.001),
                final_mode=cs.get("final_mode"), plant_cycle_cpu_us=ps.get("cycle_cpu_us"),
                plant_sync_to_sensors_us=ps.get("sync_to_sensors_us"), plant_steps=ps.get("steps"),
                plant_wakeups=ps.get("wakeups"),
                controller_lateness_us=cs.get("lateness_us"), cyclictest=dict(
                    (k, cyc.get("lateness", {}).get(k)) for k in ("median", "p99", "max")))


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
    from mic_sffr.telemetry import lcmlog
    from mic_sffr.telemetry import telemetry_types as tt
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


LOOP_INSTRUCTIONS_SCRIPT = r"""
# inside a private netns: the plant node under callgrind in lockstep, the controller at RATE
valgrind --tool=callgrind --callgrind-out-file=/dev/null "$PLANT" --model "$MODEL" --bus udp --mode lockstep \
    --duration "$DUR" --no-telemetry > "$LOG" 2>&1 &
P=$!
for i in $(seq 1 300); do grep -q listening "$LOG" && break; sleep 0.1; done
"$CTL" --scenario "$SCN" --bus udp --mode lockstep --duration "$DUR" --rate-hz "$RATE" --lockstep-timeout-s 5 \
    > "$LOG.controller" 2>&1
wait $P
"""


def loop_instructions(build: Path, run_dir: Path, scenario: Path, rate_hz: float,
                      seconds: tuple[float, float] = (0.3, 0.6)) -> dict:
    """The plant node's instructions per cycle in the closed loop (lockstep over udp, callgrind):
    the difference of two runs of different length, so start-up cancels. Beside the physics alone
    (plant_bench's instructions per cycle at the same rate) it says what the bus, the sample and
    the truth cost in instructions, which no machine noise moves: the part of figure a that is
    the node's own code."""
    import os
    from mic_sffr.bench import instructions as ins
    why = ins.valgrind_missing()
    if why:
        return {"measured": False, "reason": why}
    irs = []
    for dur in seconds:
        log = run_dir / f"loop_instructions_{rate_hz:g}_{dur:g}.log"
        env = dict(os.environ, PLANT=str(build / "plant" / "mic_plant"), CTL=str(build / "app" / "mic_controller"),
                   MODEL=str(run_dir / "plant.xml"), SCN=str(scenario), RATE=f"{rate_hz:g}", DUR=f"{dur:g}",
                   LOG=str(log))
        p = subprocess.run([str(REPO / "tools" / "netns-run"), "bash", "-c", LOOP_INSTRUCTIONS_SCRIPT],
                           env=env, capture_output=True, text=True, timeout=900)
        text = log.read_text(errors="replace") if log.exists() else ""
        m = ins._COLLECTED.search(text)
        if p.returncode != 0 or not m:
            return {"measured": False, "reason": f"callgrind loop at {rate_hz:g} Hz, {dur:g} s: exit {p.returncode}, "
                                                 f"{(p.stderr or text)[-300:]}"}
        irs.append(int(m.group(1)))
    cycles = (seconds[1] - seconds[0]) * rate_hz
    return {"measured": True, "rate_hz": rate_hz, "seconds": list(seconds), "instructions": irs,
            "per_cycle": (irs[1] - irs[0]) / cycles}


def plant_bench(build: Path, run_dir: Path, cycles: int = 5000, rate_hz: float = 1000.0,
                instructions: bool = True) -> dict:
    """mic_plant_bench on the run's MJCF at rate_hz: CPU per cycle without the bus; callgrind
    instructions per cycle (the difference of two runs, so start-up cancels) when valgrind exists."""
    exe, lib, model = build / "plant" / "mic_plant_bench", build / "plant" / "libmic_forces.so", run_dir / "plant.xml"
    base = [str(exe), "--model", str(model), "--plugin", str(lib), "--rate-hz", f"{rate_hz:g}"]
    r = json.loads(subprocess.run(base + ["--cycles", str(cycles)], capture_output=True, text=True,
                                  check=True, timeout=600).stdout)
    out = dict(command=" ".join(base + ["--cycles", str(cycles)]), cpu_us=r["cpu_us"])
    from mic_sffr.bench import instructions as ins
    if instructions and ins.valgrind_missing() is None:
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
    rates = pr.get("rates") or {}
    # the physics without the bus per rate: plant_bench at 1 kHz (with its instruction count), the
    # other rates in plant_bench_by_rate
    benches = {"1000": pr.get("plant_bench") or {}, **(pr.get("plant_bench_by_rate") or {})}
    for key, p in sorted(rates.items(), key=lambda kv: float(kv[0])):
        if not isinstance(p, dict) or p.get("rate_hz") is None:
            continue
        hz = f"{float(key):g} Hz"
        rows.append(plant_cpu_row(hz, p.get("plant_cycle_cpu_us") or {}, benches.get(key) or {}))
        li, bi = (pr.get("loop_instructions") or {}).get(key) or {}, (benches.get(key) or {}).get("instructions_per_cycle")
        if li.get("measured") and bi:
            rows.append((f"a'. plant instructions per cycle, {hz} (callgrind, lockstep loop)",
                         f"loop: {li['per_cycle'] / 1e6:.3f} M", f"no bus: {bi / 1e6:.3f} M", "report",
                         f"{li['per_cycle'] / bi:.3f}x: the node's own code beyond the physics"))
        rows.append((f"b. cycles missing the sensor deadline, {hz}", _pct(p.get("miss_share")),
                     f"cyclictest later than {p.get('budget_us'):g} us: {_pct(p.get('cyclictest_late_share'))}",
                     "<= baseline + 0.1 pt", "PASS" if p.get("holds") else "MISS"))
        l99 = (p.get("controller_lateness_us") or {}).get("p99")
        c99 = (p.get("cyclictest") or {}).get("p99")
        if key == "1000" and lat and cyc:   # section 1's telemetry and cyclictest at 1 kHz
            l99, c99 = (lat.get("lateness") or {}).get("p99"), (cyc.get("lateness") or {}).get("p99")
        rows.append(ratio_row(f"d. controller wake-up lateness p99, {hz} (us)", l99, c99, "cyclictest p99", 1.25))
    if ls and ls.get("plant_cycle_cpu_us"):
        # the same node and per-cycle work (10 steps, forward, sampler, the same frames) without
        # sleeping between events: what the real-time rows cost beyond it is the waking
        rows.append(plant_cpu_row("lockstep", ls["plant_cycle_cpu_us"], benches.get("1000") or {}))
    if bus and pp:
        s2s = (bus.get("sync_to_last_sensor") or {}).get("median")
        rtt = (pp.get("rtt") or {}).get("median")
        rows.append(ratio_row("c. SYNC -> last sensor, median (us)", s2s, rtt, "ping-pong RTT median", 1.5))
        floor = (load("pingpong_sensors.json") or {}).get("rtt") or {}
        if floor.get("median") and s2s is not None:
            # the same exchange on the bus with nothing in between: what of c is the bus's own
            rows.append(("c'. SYNC -> last sensor against the exchange without the plant (us)", _n(s2s),
                         f"SYNC -> 2 x 64 B echoes median {_n(floor['median'])} (ping-pong RTT x "
                         f"{floor['median'] / rtt:.2f})" if rtt else f"SYNC -> 2 x 64 B echoes median {_n(floor['median'])}",
                         "report", f"{s2s / floor['median']:.2f}x; the plant's share {_n(s2s - floor['median'])}"))
    if ls:
        rows.append(lockstep_row(ls, benches.get("1000") or {}, load("core.json") or {}, pp or {}, ph or {}))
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
                     f"cyclictest under the same load later than {st.get('budget_us'):g} us: "
                     f"{_pct(st.get('cyclictest_late_share'))}", "<= baseline + 0.1 pt",
                     "PASS" if st.get("holds") else "MISS"))
    elif st.get("measured") is False:
        rows.append(("g. (b) under stress-ng --cpu 1, 1 kHz", f"not measured: {st.get('reason')}", "-", "-", "-"))
    return dict(rows=rows)


def ratio_row(label: str, x, base, base_label: str, limit: float) -> tuple:
    """A figure against its baseline: PASS when x <= limit * base, with the ratio."""
    ok = x is not None and base and x <= limit * base
    return (label, _n(x), f"{base_label} {_n(base)}", f"<= {limit:g}x",
            ("PASS" if ok else "MISS") + (f" ({x / base:.2f}x)" if x is not None and base else ""))


def plant_cpu_row(hz: str, loop_cpu: dict, bench: dict) -> tuple:
    """Figure a at one rate: the loop's CPU per cycle against the same physics without the bus."""
    b = bench.get("cpu_us") or {}
    m, p99, bm, bp99 = loop_cpu.get("p50"), loop_cpu.get("p99"), b.get("median"), b.get("p99")
    ok = None not in (m, p99) and bool(bm) and bool(bp99) and m <= 1.25 * bm and p99 <= 2.0 * bp99
    ins = bench.get("instructions_per_cycle")
    ratios = f" ({m / bm:.2f}x, {p99 / bp99:.2f}x)" if None not in (m, p99) and bm and bp99 else ""
    return (f"a. plant CPU per cycle, {hz} (us)", f"loop: median {_n(m)}, p99 {_n(p99)}",
            f"no bus: median {_n(bm)}, p99 {_n(bp99)}" + (f"; {ins / 1e6:.2f} M instructions/cycle" if ins else ""),
            "median <= 1.25x, p99 <= 2x", ("PASS" if ok else "MISS") + ratios)


def lockstep_row(ls: dict, bench: dict, core: dict, pp: dict, ph: dict) -> tuple:
    """Figure e: lockstep wall time per cycle against what one cycle needs at least: the plant's
    physics per cycle, one Controller::step and two bus round trips (SYNC -> sensors, command)."""
    cycles = ls.get("cycles")
    per = 1e6 * ls["wall_s"] / cycles if cycles and ls.get("wall_s") else None
    phys = (bench.get("cpu_us") or {}).get("median")
    step_ns = ((core.get("double") or {}).get("per_cycle_ns") or {}).get("median")
    rtt = (pp.get("rtt") or {}).get("median")
    floor = phys + step_ns * 1e-3 + 2 * rtt if None not in (phys, step_ns, rtt) else None
    row = ratio_row("e. lockstep wall time per cycle (us)", per, floor, "physics + step + 2 RTT", 1.2)
    rtf = ls.get("real_time_factor")
    extra = f"; {_n(rtf)}x real time (physics alone {_n(ph.get('real_time_factor'))}x)" if rtf else ""
    parts = f" = {_n(phys)} + {_n(None if step_ns is None else step_ns * 1e-3)} + 2 x {_n(rtt)}" if floor else ""
    return (row[0], row[1] + extra, row[2] + parts, row[3], row[4])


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
