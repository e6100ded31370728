"""Assembles ``runs/bench/report.md`` from the JSON result files of each section; every
figure side by side with its baseline (same run, same machine); a section or side without a
result says "not measured: <reason>".

Input files in ``--dir`` (default runs/bench); any may be missing, or hold
``{"measured": false, "reason": "..."}``:

| section | measured (file)                       | baseline (file)                          |
|---------|---------------------------------------|------------------------------------------|
| 1       | controller lateness (lateness.json, jitter.py output of the 1 kHz task) | cyclictest.json (cyclictest.py) |
| 2       | SYNC->last sensor, SYNC->command (bus_latency.json: {"rows": [{label, summary}], "sync_to_last_sensor": summary, "sync_to_command": summary}; loop.py) | pingpong.json (loop.run_pingpong: {"rtt": summary}, or the tool's raw rtt_us JSON) |
| 3       | core compute per cycle (core.json: mic_bench_core --json, double and float) | pinocchio.json (pin_baseline.py) |
| 4       | lockstep RTF of the paper's 20 s run (lockstep.json: {"real_time_factor": x}) | physics.json (mic_sffr.plant simulate summary) |
| 5       | busload.json (busload.py)             | (analysis: bus load and WCRT vs deadline) |
| 6       | scaling.json (scaling.py, core per N) | Pinocchio per N (scaling.json "pinocchio") |
| 9       | instructions per step (instructions.json: callgrind, core double/float/fixed) | Pinocchio CRBA + NLE + Jacobians, same tree, same run |
| 10      | campaign_rate.json (campaign_rate.py): runs per minute, local executor and Dask LocalCluster | serial, the same campaign in the same run |
| 7       | vcan.json (vcan.py): ping-pong and python-can on vcan0, real-time loop per rate, lockstep speed | cyclictest in the same UML; section 4's host lockstep |

Usage: ``python -m mic_sffr.bench.report [--dir runs/bench] [--out runs/bench/report.md]``
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
STATS = ("median", "p99", "p999", "max", "count")


def _load(d: Path, name: str) -> tuple[dict | None, str | None]:
    p = d / name
    if not p.exists():
        return None, f"{p.relative_to(d.parent) if d.parent in p.parents else p} missing"
    try:
        r = json.loads(p.read_text())
    except json.JSONDecodeError as e:
        return None, f"{p.name}: unreadable JSON ({e})"
    if isinstance(r, dict) and r.get("measured") is False:
        return None, r.get("reason", "no reason given")
    return r, None


def _f(x, nd=2) -> str:
    if x is None:
        return "-"
    if isinstance(x, int):
        return str(x)
    return f"{x:.{nd}f}"


def _row(label: str, s: dict | None, reason: str | None, unit: str = "us") -> str:
    if s is None:
        return f"| {label} | not measured: {reason} |" + " |" * (len(STATS) - 1)
    return f"| {label} ({s.get('unit', unit)}) | " + " | ".join(_f(s.get(k)) for k in STATS) + " |"


def _table(rows: list[str]) -> list[str]:
    return ["| series | median | p99 | p99.9 | max | count |", "|---|---|---|---|---|---|", *rows]


def _ratio_row(label: str, a: dict | None, b: dict | None) -> str | None:
    """'a / b' per statistic (same unit), '-' where either side is missing or b is 0."""
    if not a or not b:
        return None
    if a.get("unit", "us") != b.get("unit", "us"):
        return None

    def r(k):
        x, y = a.get(k), b.get(k)
        return f"{x / y:.2f}x" if isinstance(x, (int, float)) and isinstance(y, (int, float)) and y else "-"
    return f"| {label} | " + " | ".join(r(k) for k in STATS[:-1]) + " | |"


def _img(paths: list[tuple[str, str | None]], out_dir: Path) -> list[str]:
    cells = []
    for cap, p in paths:
        if p and Path(p).exists():
            rel = os.path.relpath(p, out_dir)
            cells.append(f"![{cap}]({rel})")
        else:
            cells.append(f"{cap}: no figure")
    if not any(c.startswith("!") for c in cells):
        return []
    return ["", "| " + " | ".join(c for c, _ in paths) + " |", "|" + "---|" * len(paths),
            "| " + " | ".join(cells) + " |"]


def section1(d: Path, out: Path) -> list[str]:
    ctl, r1 = _load(d, "lateness.json")
    ct, r2 = _load(d, "cyclictest.json")
    L = ["## 1. Wake-up lateness of the 1 kHz task vs cyclictest", ""]
    if ctl:
        cs = ctl.get("controller_summary") or {}
        L.append(f"Controller: {ctl.get('label', 'task')}, period {ctl['period_ns'] / 1e3:g} us, "
                 f"SCHED_FIFO {'yes' if cs.get('sched_fifo') else 'no' if cs else '?'}, mlockall "
                 f"{'yes' if cs.get('mlockall') else 'no' if cs else '?'}; source: {ctl.get('source', '?')} "
                 f"(lateness against the absolute release grid, measured by the task). Run: `{ctl.get('command', '?')}`.")
        L.append("")
        L.append(f"- cycles {ctl.get('cycles', '-')}; overruns (cycle ended after the next release) "
                 f"{ctl.get('overruns', '-')}; skipped releases {ctl.get('skipped_releases', '-')}; missed deadlines "
                 f"(wake-up lateness + execution > period, D = T) {ctl.get('missed_deadlines', '-')}")
        if "sensor_deadline_share_met" in ctl:
            L.append(f"- sensor deadline (both sensor frames of the cycle's SYNC valid by the drain deadline): met in "
                     f"{100 * ctl['sensor_deadline_share_met']:.2f} % of cycles ({ctl.get('sensor_deadline_missed')} missed; "
                     f"controller summary deadline_share_met {cs.get('deadline_share_met', '-')}, final mode "
                     f"{cs.get('final_mode', '-')})")
        L.append("")
    if ct:
        L.append(f"Baseline: `{ct['command']}` ({ct.get('tool', 'cyclictest')}, {ct['policy']}"
                 f"{', fallback: ' + ct['fallback_reason'] if ct.get('fallback_reason') else ''}).")
    rows = [_row("controller lateness", ctl and ctl["lateness"], r1),
            _row("cyclictest lateness", ct and ct["lateness"], r2)]
    rr = _ratio_row("ratio controller / cyclictest", ctl and ctl["lateness"], ct and ct["lateness"])
    if rr:
        rows.append(rr)
    if ctl and ctl.get("exec"):
        rows.append(_row("controller execution time (wake-up to command sent)", ctl["exec"], None))
    L += [""] + _table(rows)
    L += _img([("controller", ctl and ctl.get("histogram_png")), ("cyclictest", ct and ct.get("histogram_png")),
               ("both", ctl and ctl.get("comparison_png"))], out)
    return L


def section2(d: Path, out: Path) -> list[str]:
    bus, r1 = _load(d, "bus_latency.json")
    pp, r2 = _load(d, "pingpong.json")
    L = ["## 2. Bus latency in the loop vs a bare frame ping-pong", ""]
    pps = None
    if pp:
        if "rtt" in pp:
            pps = pp["rtt"]
        else:   # the tool's raw JSON
            src = pp.get("rtt_us", pp)
            pps = dict(unit="us", median=src.get("median"), p99=src.get("p99"), p999=src.get("p999"),
                       max=src.get("max"), count=pp.get("round_trips", pp.get("count")))
        L.append(f"Baseline: `{pp.get('command', 'mic_bus_pingpong')}` on {pp.get('transport', '?')} "
                 f"(round trip between two C++ processes, ping {pp.get('ping_policy', '?')}; lost {pp.get('lost', '-')}).")
    if bus:
        L.append(f"Loop: the real-time run of section 1 (`{bus.get('command', '?')}`). Sources: the controller's "
                 "task_timing_t per cycle (controller clock), and bus.log, the bus logger's kernel receive "
                 "timestamps (a third process on the bus, 1 us resolution), frames tied to their SYNC by Cycle.")
    rows = []
    if bus and bus.get("rows"):
        for r in bus["rows"]:
            rows.append(_row(r["label"], r["summary"], None))
            rr = _ratio_row("  ratio to ping-pong round trip", r["summary"], pps)
            if rr:
                rows.append(rr)
    else:
        rows += [_row("SYNC -> last sensor frame", bus and bus.get("sync_to_last_sensor"), r1),
                 _row("SYNC -> command frame", bus and bus.get("sync_to_command"), r1)]
    rows.append(_row("ping-pong round trip", pps, r2))
    L += [""] + _table(rows)
    if bus and bus.get("rows"):
        inc = [r for r in bus["rows"] if r.get("incomplete_cycles")]
        for r in inc:
            L.append(f"\n{r['incomplete_cycles']} cycles had an incomplete sensor set at the drain deadline "
                     f"(not in the controller's SYNC -> last sensor row; the bus.log row includes late answers).")
        logged = [r for r in bus["rows"] if r.get("source") == "bus.log" and (r.get("summary") or {}).get("median")]
        if logged:
            low = [r for r in logged if pps and pps.get("median") and r["summary"]["median"] < pps["median"]]
            L.append("\nThe bus.log rows are the bus logger's read times: a SCHED_OTHER process that stamps each "
                     "frame when it reads it (at SCHED_FIFO 50 it read every frame on arrival, but the loop's SYNC -> "
                     "last sensor grew by about 25 us in an A/B here, so it stays an ordinary process). Scheduled "
                     "late, it reads frames in batches" + (
                         f": a median below the ping-pong round trip ({', '.join(_f(r['summary']['median']) for r in low)}"
                         f" us here) is that, not the bus." if low else "; the controller-clock row is the loop's figure."))
    return L


def section3(d: Path, out: Path) -> list[str]:
    core, r1 = _load(d, "core.json")
    pin, r2 = _load(d, "pinocchio.json")
    L = ["## 3. Controller compute per cycle vs Pinocchio", ""]
    if core:
        cmd = next((c.get("command") for c in (core.get("double"), core.get("float")) if c and c.get("command")), None)
        L.append(f"Core: `{cmd}` (one full `Controller::step`: model, task-space terms, estimator, MIC law, "
                 "actuator mapping; the core does not time the parts separately), tree of the scenario.")
    rows = []

    def us(st):  # mic_bench_core reports ns
        if not st:
            return None
        return dict(unit="us", count=st.get("count"), **{k: (st[k] / 1e3 if st.get(k) is not None else None)
                                                          for k in ("median", "p99", "p999", "max")})
    for scal in ("double", "float", "fixed"):
        c = core and core.get(scal)
        if scal == "fixed" and core and c is None:
            continue                 # a core.json from before the fixed-point scalar
        why = r1 or (None if c and c.get("measured", True) else (c or {}).get("reason", f"no '{scal}' result"))
        rows.append(_row(f"core {scal}: per cycle", us(c and c.get("per_cycle_ns")), why))
        for part, st in ((c or {}).get("parts_ns") or {}).items():
            rows.append(_row(f"core {scal}: {part}", us(st), "not reported"))
    if pin:
        impl = pin["impl"]
        L.append(f"Baseline: Pinocchio {pin['pinocchio']} ({'C++ headers of the wheel' if impl == 'cpp' else 'Python bindings'}"
                 f"{'; C++ unavailable: ' + pin['cpp_unavailable'][:200] if pin.get('cpp_unavailable') else ''}), "
                 f"scenario {pin['scenario']}, nq {pin['nq']}; CRBA vs MuJoCo mass matrix max |diff| "
                 f"{pin['crosscheck_mujoco'].get('max_abs_diff')} (tolerance 1e-9: "
                 f"{'ok' if pin['crosscheck_mujoco'].get('ok') else 'FAILED'}).")
        for k in ("crba", "nle", "jacobians", "all"):
            rows.append(_row(f"Pinocchio {impl}: {k}", pin[impl][k], None))
        if impl == "cpp" and "python" in pin:
            rows.append(_row("Pinocchio python: all", pin["python"]["all"], None))
        for scal in ("double", "float"):
            c = core and core.get(scal)
            rr = _ratio_row(f"ratio core {scal} / Pinocchio {impl} all", us(c and c.get("per_cycle_ns")),
                            pin[impl]["all"])
            if rr:
                rows.append(rr)
    else:
        rows.append(_row("Pinocchio", None, r2))
    return L + [""] + _table(rows)


def section4(d: Path, out: Path) -> list[str]:
    ls, r1 = _load(d, "lockstep.json")
    ph, r2 = _load(d, "physics.json")
    L = ["## 4. Lockstep real-time factor vs the plant's physics alone", "",
         "| run | simulated (s) | wall (s) | real-time factor |", "|---|---|---|---|"]
    for label, r, why in (("lockstep closed loop (paper's 20 s run)", ls, r1), ("plant physics alone", ph, r2)):
        if r is None:
            L.append(f"| {label} | not measured: {why} | | |")
        else:
            L.append(f"| {label} ({r.get('scenario', '?')}) | {_f(r.get('simulated_s'))} | {_f(r.get('wall_s'))} | "
                     f"{_f(r.get('real_time_factor'))} |")
    if ls and ph and ls.get("real_time_factor") and ph.get("real_time_factor"):
        L.append(f"| ratio closed loop / physics alone | | | {ls['real_time_factor'] / ph['real_time_factor']:.2f}x |")
    if ls:
        L += ["", f"Closed loop: `{ls.get('command', '?')}`; {ls.get('cycles', '-')} cycles, "
                  f"{ls.get('cycles_per_s', '-')} cycles/s, final mode {ls.get('final_mode', '-')}, final object error "
                  f"{_f(ls.get('final_error_norm_m'), 4)} m; source: {ls.get('source', '?')}."]
    if ph:
        L += [f"Physics alone: `{ph.get('command', '?')}`."]
    return L


def section5(d: Path, out: Path) -> list[str]:
    bl, r = _load(d, "busload.json")
    L = ["## 5. Bus load and worst-case response times (physical CAN FD)", ""]
    if bl is None:
        return L + [f"not measured: {r}"]
    from mic_sffr.bench.busload import markdown
    return L + [markdown(bl).rstrip(), "",
                "Method: worst-case stuffing (mic_sffr/bench/busload.py docstring: ISO 11898-1 frame layout, "
                "conservative at the phase boundaries); WCRT by the revised analysis of Davis, Burns, Bril, "
                "Lukkien 2007 (Tindell 1994 column for comparison); queuing jitter "
                + (", ".join(f"{f['name']} {f['J_us']:g} us" for f in bl["frames"] if f["J_us"]) or "0 for every frame") + ".",
                ""] + _rate_lines(bl) + _robot_lines(bl) + _secoc_lines(d)


def _robot_lines(bl: dict) -> list[str]:
    """The same analysis for every robot the scenarios describe, each on its own bus (its DBC from
    python -m mic_sffr.plant dbc) at its own control rate; the paper's robot (mic.dbc) first."""
    rows = bl.get("by_robot") or []
    if not rows:
        return []
    L = ["Every robot the scenarios describe, on its own bus at its own control rate (docs/robots.md):", "",
         "| bus | joints, end-effectors | SENSOR_ARMS, CMD_ACTUATORS | control rate | bus load | control cycle "
         "on the bus | all frames meet D = T | worst WCRT | scenarios |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        w = {k: v for k, v in (r.get("wcrt_us") or {}).items() if v is not None}
        worst = max(w.items(), key=lambda kv: kv[1]) if w else None
        names = r["scenarios"]
        shown = ", ".join(names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")
        L.append(f"| {'mic.dbc' if r['layout'] == 'mic' else 'robot ' + r['layout']} | {r['joints']}, "
                 f"{r['end_effectors']} | {r['sensor_arms_bytes']} B, {r['cmd_bytes']} B | {r['rate_hz']:g} Hz | "
                 f"{r['bus_load_pct']:.2f} % | {r['control_cycle_bus_time_us']:.1f} us | "
                 f"{'yes' if r['all_schedulable'] else 'NO'} | "
                 + (f"{worst[0]} {worst[1]:.1f} us" if worst else "unbounded") + f" | {shown} |")
    return L + [""]


def _rate_lines(bl: dict) -> list[str]:
    """The same analysis with the control frames at the other rates section 8 runs."""
    by = bl.get("by_rate") or {}
    if not by:
        return []
    L = ["| control rate | bus load | control cycle on the bus | all frames meet D = T | worst WCRT |", "|---|---|---|---|---|"]
    for hz, r in sorted(by.items(), key=lambda kv: float(kv[0])):
        w = {k: v for k, v in (r.get("wcrt_us") or {}).items() if v is not None}
        worst = max(w.items(), key=lambda kv: kv[1]) if w else None
        L.append(f"| {hz} Hz | {r['bus_load_pct']:.2f} % | {r['control_cycle_bus_time_us']:.1f} us | "
                 f"{'yes' if r['all_schedulable'] else 'NO'} | "
                 + (f"{worst[0]} {worst[1]:.1f} us" if worst else "unbounded (load > 100 %)"
                    if r["bus_load_pct"] > 100 else "-") + " |")
    over = [hz for hz, r in by.items() if not r["all_schedulable"]]
    if over:
        L += ["", f"At {', '.join(f'{h} Hz' for h in sorted(over, key=float))} the control frames do not fit a physical "
              f"CAN FD bus at {bl['nominal_bps'] / 1e6:g}/{bl['data_bps'] / 1e6:g} Mbit/s (one control cycle needs "
              f"{bl['control_cycle_bus_time_us']:.1f} us of it): udp multicast and vcan have no bit rate, so section "
              "8's runs at those rates test the software, not a bus a robot could carry."]
    return L + [""]


def _secoc_lines(d: Path) -> list[str]:
    """SecOC's cost beside the bus figures: its 8-byte MACs are in the DBC lengths above."""
    r, why = _load(d, "secoc.json")
    if r is None:
        return [f"SecOC cost per frame: not measured: {why}"]
    ins = r.get("instructions_per_sign_and_verify")
    return [f"SecOC (SYNC 12 -> 20 bytes, CMD_ACTUATORS 32 -> 48 with the MAC; the table above includes them): "
            f"sign median {r['sign_ns']['median']:.0f} ns (p99 {r['sign_ns']['p99']:.0f}), verify median "
            f"{r['verify_ns']['median']:.0f} ns (p99 {r['verify_ns']['p99']:.0f}) per frame over {r['frames']} frames"
            + (f"; {ins:.0f} instructions per sign + verify (callgrind)" if ins else "")
            + f" (`{r['command']}`). Per control cycle each node signs or verifies two frames."]


def core_of(row: dict, k: str) -> str:
    """A core timing cell: median / p99 in us, or why it was not measured."""
    c = row.get(k) or {}
    if not c.get("measured"):
        return f"not measured: {c.get('reason', '?')}"
    s = c["per_cycle_ns"]
    return f"{s['median'] / 1e3:.2f} / {s['p99'] / 1e3:.2f}"


def section6(d: Path, out: Path) -> list[str]:
    sc, r = _load(d, "scaling.json")
    L = ["## 6. Compute growth with the number of arms", ""]
    if sc is None:
        return L + [f"not measured: {r}"]
    builtin = sc.get("tree") == "builtin"
    if builtin:
        L += ["Trees: the core's built-in N arms of two joints (`mic_bench_core --arms N`: copies of base.toml's "
              "arm 1, pivot end-effectors, mounted at 2 pi i / N, no antenna); Pinocchio on the same tree "
              "(mic_sffr/bench/scaling.py builtin_tree_scenario). Ratio = core double / Pinocchio (medians).", ""]
        L += ["| arms | DOF | core double median / p99 (us) | core float median / p99 (us) | "
              "Pinocchio CRBA+NLE+Jac median / p99 (us) | ratio core double / Pinocchio |", "|---|---|---|---|---|---|"]
    else:
        L += ["| arms | DOF | mic_sffr valid | core double median / p99 (us) | core float median / p99 (us) | "
              "Pinocchio CRBA+NLE+Jac median / p99 (us) |", "|---|---|---|---|---|---|"]
    for row in sc["runs"]:
        def core(k, row=row):
            return core_of(row, k)
        p = row.get("pinocchio")
        ps = f"{p['all']['median']:.2f} / {p['all']['p99']:.2f} ({p['impl']})" if p and "all" in p else \
            f"not measured: {(p or {}).get('reason', 'no Pinocchio run')}"
        if builtin:
            c = row.get("double") or {}
            ratio = (f"{c['per_cycle_ns']['median'] / 1e3 / p['all']['median']:.2f}x"
                     if c.get("measured") and p and "all" in p and p["all"]["median"] else "-")
            L.append(f"| {row['arms']} | {row['dof']} | {core('double')} | {core('float')} | {ps} | {ratio} |")
            continue
        valid = "yes" if row["valid_for_plant_sim"] else f"no ({str(row.get('error', '')).split(': ')[-1]})"
        L.append(f"| {row['arms']} | {row['dof']} | {valid} | {core('double')} | {core('float')} | {ps} |")
    robots = sc.get("robots") or []
    if robots:
        L += ["", "Every robot of scenarios/ (one row per distinct tree; mic_sffr/bench/scaling.py robot_trees): "
              "the core on its own scenario (`mic_bench_core --scenario`, the whole law), Pinocchio's "
              "CRBA + NLE + frame Jacobians on the same tree.", "",
              "| robot (scenarios) | appendages | DOF | core double median / p99 (us) | core float median / p99 (us) | "
              "Pinocchio median / p99 (us) | ratio core double / Pinocchio |", "|---|---|---|---|---|---|---|"]
        for row in robots:
            p = row.get("pinocchio")
            ps = f"{p['all']['median']:.2f} / {p['all']['p99']:.2f} ({p['impl']})" if p and "all" in p else \
                f"not measured: {(p or {}).get('reason', 'no Pinocchio run')}"
            c = row.get("double") or {}
            ratio = (f"{c['per_cycle_ns']['median'] / 1e3 / p['all']['median']:.2f}x"
                     if c.get("measured") and p and "all" in p and p["all"]["median"] else "-")
            names = row["scenarios"][0] + (f" (+{len(row['scenarios']) - 1})" if len(row["scenarios"]) > 1 else "")
            L.append(f"| {names} | {', '.join(row['appendages'])} | {row['dof']} | {core_of(row, 'double')} | "
                     f"{core_of(row, 'float')} | {ps} | {ratio} |")
    return L


def section7(d: Path, out: Path) -> list[str]:
    """vcan.json (mic_sffr/bench/vcan.py): real SocketCAN vcan0 in user-mode Linux."""
    r, why = _load(d, "vcan.json")
    L = ["## 7. Real vcan0 (user-mode Linux): ping-pong, python-can, closed loop vs cyclictest in the same UML", ""]
    if r is None:
        return L + [f"not measured: {why}"]
    where = "user-mode Linux" if r.get("in_uml") else "this host's kernel"
    L.append(f"Measured in {where} ({r.get('kernel')}, one CPU), boot {r.get('boot_s')} s; UML "
             + (f"SCHED_FIFO {r['host_rt']} on the host." if r.get("host_rt") else "an ordinary host process (SCHED_OTHER)."))
    L.append("")
    ct, pc, pp = (r.get(k) or {} for k in ("cyclictest", "python_can", "pingpong"))
    rows = [_row("cyclictest 1 kHz, FIFO 80, wake-up lateness", ct.get("lateness"), ct.get("reason")),
            _row("mic_bus_pingpong round trip on vcan0", pp.get("rtt"), pp.get("reason")),
            _row("python-can send -> recv() on vcan0", pc.get("send_to_recv"), pc.get("reason"))]
    L += _table(rows) + [""]
    if ct.get("cyclictest_avg_us") is not None:
        L.append(f"cyclictest's own average: {ct['cyclictest_avg_us']} us.")
    rt = r.get("realtime") or []
    if rt:
        L += ["", "| rate | sensor deadline met | budget | cyclictest later than budget | holds (b) | "
                  "lateness p99 | SYNC -> last sensor median | CPU per cycle, all processes | of the period |",
              "|---|---|---|---|---|---|---|---|---|"]
        for x in rt:
            cl = x.get("cyclictest_late_share")
            cpu = x.get("cpu") or {}
            share = cpu.get("share_of_capacity")
            L.append(f"| {x['rate_hz']:g} Hz | {100 * x['sensor_deadline_share_met']:.2f} % | "
                     f"{_f(x.get('deadline_budget_us'), 0)} us | {'-' if cl is None else f'{100 * cl:.2f} %'} | "
                     f"{x.get('holds')} | {_f((x.get('lateness') or {}).get('p99'))} us | "
                     f"{_f((x.get('sync_to_last_sensor') or {}).get('median'))} us | "
                     f"{_f(cpu.get('total_per_cycle_us'), 0)} us | {'-' if share is None else f'{100 * share:.0f} %'} |"
                     if x.get("sensor_deadline_share_met") is not None else
                     f"| {x.get('rate_hz')} Hz | not measured: {x.get('reason') or x.get('telemetry_error')} | | | | | | | |")
        hz = r.get("highest_rate_holding_hz")
        L += ["", f"Highest rate at which the real-time loop holds on vcan0: "
                  f"{f'{hz:g} Hz' if hz else 'none of those tried'}."]
        per = [(x["rate_hz"], (x.get("cpu") or {}).get("per_cycle_us")) for x in rt]
        per = [(hz_, p) for hz_, p in per if p]
        if per:
            L += ["", "CPU per control cycle of each process inside the guest (its rusage over the cycles the "
                      "controller ran, every thread; run_stack `cpu_load`): "
                  + "; ".join(f"{hz_:g} Hz: " + ", ".join(f"{n} {v:g} us" for n, v in p.items()) for hz_, p in per)
                  + ". A sum at or above the period means the one vCPU cannot run every release, whatever the "
                    "scheduling."]
    ls = r.get("lockstep") or {}
    if ls.get("real_time_factor") is not None:
        host = ls.get("host_udp_real_time_factor")
        L.append(f"Lockstep closed loop over vcan0: {ls['real_time_factor']} x real time "
                 f"({ls.get('simulated_s')} s in {ls.get('wall_s')} s)"
                 + (f"; the host over udp (section 4): {host} x, ratio {ls['ratio_to_host_udp']:.2f}." if host else "."))
    else:
        L.append(f"Lockstep over vcan0: not measured: {ls.get('reason')}")
    return L


def build(d: Path, out: Path) -> str:
    head = [f"# Benchmark report", "",
            f"Generated {_dt.datetime.now().isoformat(timespec='seconds')} by mic_sffr/bench/report.py on "
            f"{platform.node()} ({platform.machine()}, {os.cpu_count()} CPUs, kernel {platform.release()}). "
            f"Every figure and its baseline were measured in the same `make bench` run on this machine "
            f"(units: us unless stated). Load average at report time: "
            f"{', '.join(f'{x:.2f}' for x in os.getloadavg())} (a shared machine: tails include other jobs).", ""]
    body = []
    for fn in (section1, section2, section3, section4, section5, section6, section7, section8, section9, section10):
        try:
            body += fn(d, out.parent) + [""]
        except Exception as e:  # noqa: BLE001 - one broken input must not hide the others
            body += [f"## {fn.__name__}", "", f"not measured: report failed on this section's input: "
                     f"{type(e).__name__}: {e}", ""]
    return "\n".join(head + body)


def section8(d: Path, _rel) -> list[str]:
    """Real time with the native plant node: figures a-h (mic_sffr/bench/plant_rt.py)."""
    from mic_sffr.bench import plant_rt
    if not (d / "plant_rt.json").exists():
        return ["## 8. Real time with the native plant node", "", "not measured: plant_rt.json missing"]
    return plant_rt.markdown(d).splitlines()

def section9(d: Path, _rel) -> list[str]:
    """Instructions per control step under callgrind (mic_sffr/bench/instructions.py)."""
    r, why = _load(d, "instructions.json")
    L = ["## 9. Instructions per step (callgrind) vs Pinocchio on the same tree", ""]
    if r is None:
        return L + [f"not measured: {why}"]
    L += [f"Method: {r['method']}, steps {r['steps'][0]} and {r['steps'][1]}; scenario `{r['scenario']}`. "
          "Instruction counts repeat exactly from run to run where this VM's wall times do not; they are "
          "not cycles (no cache, pipeline or divide latency). Pinocchio computes the dynamics terms only "
          "(CRBA, nonlinear effects, tip Jacobians); the controller's step does those and the whole MIC "
          "law (task-space terms, estimator, actuator mapping).", "",
          "| step | instructions | ratio to controller double |", "|---|---|---|"]
    d0 = r["controller_double"]["per_step"]
    for k in ("controller_double", "controller_float", "controller_fixed", "pinocchio_crba", "pinocchio_nle",
              "pinocchio_jacobians", "pinocchio_all"):
        if k in r:
            L.append(f"| {k.replace('_', ' ', 1)} | {r[k]['per_step']:.0f} | {r[k]['per_step'] / d0:.3f} |")
    if "pinocchio_unavailable" in r:
        L.append(f"| Pinocchio | not measured: {r['pinocchio_unavailable'][:300]} | |")
    L += ["", "Commands: " + "; ".join(f"`{r[k]['command']}`" for k in ("controller_fixed", "pinocchio_all") if k in r)]
    return L



def section10(d: Path, _rel) -> list[str]:
    """Campaign throughput: serial, local executor, Dask LocalCluster (mic_sffr/bench/campaign_rate.py)."""
    from mic_sffr.bench import campaign_rate
    r, why = _load(d, "campaign_rate.json")
    if r is None:
        return ["## 10. Campaign throughput (mic_sffr/experiments/campaign)", "", f"not measured: {why}"]
    return campaign_rate.markdown(r)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="assemble runs/bench/report.md")
    ap.add_argument("--dir", type=Path, default=REPO / "runs" / "bench")
    ap.add_argument("--out", type=Path)
    a = ap.parse_args(argv)
    out = a.out or a.dir / "report.md"
    text = build(a.dir, out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())

