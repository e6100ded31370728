"""`make bench`: runs every section, writes its JSON into runs/bench/
(``{"measured": false, "reason": ...}`` for the parts that cannot), then the report.

    python -m mic_sffr.bench.run [--out runs/bench] [--seconds 10] [--physics-seconds 20]
        [--lockstep-seconds 20] [--scenario fig4_mdes_1] [--priority 80] [--period-us 1000]
        [--calls 20000] [--pingpong-count 20000] [--build-dir build/firmware]

Order (one thing at a time, so no measurement shares the CPUs with another of this run):
1. the closed loop in real time (mic_sffr/stack/run_stack.py, ``--seconds``, SCHED_FIFO 80 from the
   controller's defaults) -> lateness.json (section 1) and bus_latency.json (section 2), run
   dir ``runs/bench/loop_realtime``; then cyclictest at the same priority, period and length;
2. mic_bus_pingpong in a private netns (``--pingpong-count`` round trips);
3. mic_bench_core on scenarios/base.toml (double, float) and Pinocchio (C++ built the first
   time, about 2 min);
4. the closed loop in lockstep for ``--lockstep-seconds`` (the paper's 20 s run), run dir
   ``runs/bench/loop_lockstep``; the plant's physics alone (``--physics-seconds``);
5. bus load and WCRT from the DBC;
6. mic_bench_core --arms 1/2/4/8 and Pinocchio on the same trees;
9. instructions per step under callgrind (mic_sffr/bench/instructions.py, after section 3): the core
   in double, float and fixed, Pinocchio's CRBA/NLE/Jacobians on the same tree (~3 min);
7. real vcan0 in user-mode Linux (mic_sffr/bench/vcan.py): cyclictest, python-can, ping-pong, the
   real-time loop at 1/2/4 kHz while it holds, lockstep speed (one boot, 3-8 min here).
About 2.5 min plus the two loop runs (``--seconds`` + 20 s, each with ~5 s start-up) here.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from mic_sffr.paths import build_dir

REPO = Path(__file__).resolve().parents[2]


CALLS = 20000   # Controller::step calls per mic_bench_core run (sections 3 and 6); fixed: a tenth


def core_cycles(scalar: str, calls: int = CALLS) -> int:
    """Section 3's call count per scalar: fixed costs ~20x a step, so a tenth of the calls."""
    return calls if scalar != "fixed" else max(1, calls // 10)


def _write(out: Path, name: str, obj: dict) -> None:
    (out / name).write_text(json.dumps(obj, indent=2) + "\n")


def _not(reason: str) -> dict:
    return dict(measured=False, reason=reason)


def _step(title: str, fn):
    t0 = time.monotonic()
    print(f"bench: {title} ...", flush=True)
    try:
        fn()
    except Exception as e:  # noqa: BLE001 - a failed section is reported, the others still run
        print(f"bench: {title} FAILED: {type(e).__name__}: {e}", file=sys.stderr)
        return f"{type(e).__name__}: {e}"
    print(f"bench: {title} done in {time.monotonic() - t0:.1f} s", flush=True)
    return None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="run the benchmark sections that exist, then the report")
    ap.add_argument("--out", type=Path, default=REPO / "runs" / "bench")
    ap.add_argument("--seconds", type=float, default=10.0,
                    help="real-time loop run and cyclictest length (issue: 60)")
    ap.add_argument("--lockstep-seconds", type=float, default=20.0, help="lockstep run (the paper's 20 s)")
    ap.add_argument("--pingpong-count", type=int, default=20000)
    ap.add_argument("--physics-seconds", type=float, default=20.0)
    ap.add_argument("--scenario", default="fig4_mdes_1")
    ap.add_argument("--priority", type=int, default=80)
    ap.add_argument("--period-us", type=int, default=1000)
    ap.add_argument("--calls", type=int, default=CALLS)
    ap.add_argument("--vcan-host-rt", type=int, default=None,
                    help="section 7: run UML SCHED_FIFO PRIO on the host (default: SCHED_OTHER)")
    ap.add_argument("--build-dir", type=Path, default=build_dir())
    ap.add_argument("--campaign-runs", type=int, default=8, help="section 10: runs per executor")
    a = ap.parse_args(argv)
    out = a.out
    out.mkdir(parents=True, exist_ok=True)
    py = sys.executable
    failed = {}
    t_start = time.time()

    # 5. bus load + WCRT
    def busload():
        from mic_sffr.bench import busload as bl
        res = bl.analyse_dbc(bl.DEFAULT_DBC, 1e6, 5e6)
        # the control frames at 2 and 4 kHz (the rates section 8 runs): load, cycle time, WCRT <= T
        res["by_rate"] = {f"{hz:g}": bl.rate_summary(bl.DEFAULT_DBC, 1e6, 5e6, hz) for hz in (2000.0, 4000.0)}
        # every robot the scenarios describe, on its own bus at its own control rate (docs/robots.md)
        res["by_robot"] = bl.robots_summary(out)
        _write(out, "busload.json", bl._finite(res))
        print(bl.markdown(res), end="")
    failed["busload"] = _step("5 bus load and WCRT (busload.py)", busload)

    # 5b. SecOC per frame: wall time of sign / verify, and instructions (callgrind)
    def secoc():
        exe = a.build_dir / "bus" / "mic_secoc_bench"
        p = subprocess.run([str(exe), "100000"], capture_output=True, text=True, timeout=300, check=True)
        res = dict(command=f"{exe} 100000", **json.loads(p.stdout))
        from mic_sffr.bench import instructions as ins
        if ins.valgrind_missing() is None:
            res["instructions_per_sign_and_verify"] = ins.per_step(
                lambda n: [str(exe), str(n), "--no-timing"], 1000, 3000)["per_step"]
        _write(out, "secoc.json", res)
        print(f"bench: SecOC sign median {res['sign_ns']['median']} ns, verify {res['verify_ns']['median']} ns")
    failed["secoc"] = _step("5 SecOC cost per frame (mic_secoc_bench)", secoc)

    from mic_sffr.bench import loop
    rt = {}

    # 1 + 2. the closed loop in real time: the controller's own per-cycle timing telemetry
    def realtime():
        info = loop.run_stack("realtime", a.scenario, a.seconds, out / "loop_realtime")
        rt["info"] = info
        if not (Path(info["run_dir"]) / "telemetry.lcmlog").exists():
            raise RuntimeError(f"no telemetry.lcmlog in {info['run_dir']} (exit codes {info.get('exit_codes')})")
        s = loop.timing_series(Path(info["run_dir"]) / "telemetry.lcmlog")
        rt["series"] = s
        res = loop.analyse_timing(s, info.get("controller_summary"))
        res.update(label=f"mic_controller realtime, {a.scenario}, {a.seconds:g} s, plant in the loop (mic_plant)",
                   command=info["_command"], run_dir=info["run_dir"], exit_codes=info.get("exit_codes"))
        res["histogram_png"] = str(loop.jitter.histogram_png(
            {"controller": s["wake_lateness_ns"]}, out / "lateness_hist.png", "mic_controller: wake-up lateness"))
        _write(out, "lateness.json", res)
        bus = loop.bus_latency_result(s, Path(info["run_dir"]) / "bus.log")
        bus.update(command=info["_command"], run_dir=info["run_dir"])
        _write(out, "bus_latency.json", bus)
        L = res["lateness"]
        print(f"bench: controller lateness median {L['median']:.1f} us, p99 {L['p99']:.1f} us, max {L['max']:.1f} us; "
              f"deadline share met {res.get('sensor_deadline_share_met', float('nan')):.4f}")
    failed["realtime"] = _step(f"1+2 closed loop, real time ({a.seconds:g} s)", realtime)

    # 1. cyclictest baseline, same priority, period and length, after the loop run
    def cyclic():
        from mic_sffr.bench import cyclictest as ct
        res = ct.run(a.priority, a.period_us, a.seconds)
        res["histogram_png"] = str(ct.histogram_png(res, out / "cyclictest_hist.png"))
        _write(out, "cyclictest.json", res)
        s = res["lateness"]
        print(f"bench: cyclictest {res['policy']}: median {s['median']} us, p99 {s['p99']} us, max {s['max']} us")
        if "series" in rt:
            png = loop.histogram_pair(rt["series"]["wake_lateness_ns"], res, out / "lateness_vs_cyclictest.png")
            lj = json.loads((out / "lateness.json").read_text())
            lj["comparison_png"] = str(png)
            _write(out, "lateness.json", lj)
    failed["cyclictest"] = _step(f"1 cyclictest baseline ({a.seconds:g} s)", cyclic)

    # 2. baseline: bare frame ping-pong between two C++ processes on the same transport
    def pingpong():
        res = loop.run_pingpong(a.build_dir / "bus" / "mic_bus_pingpong", a.pingpong_count, a.priority)
        _write(out, "pingpong.json", res)
        r = res["rtt"]
        print(f"bench: ping-pong RTT median {r['median']} us, p99 {r['p99']} us, max {r['max']} us ({res['ping_policy']})")
    failed["pingpong"] = _step(f"2 ping-pong baseline ({a.pingpong_count} round trips)", pingpong)

    # 2b. the loop's exchange without the plant's work: one SYNC in, two 64-byte echoes out
    def pingpong_sensors():
        res = loop.run_pingpong(a.build_dir / "bus" / "mic_bus_pingpong", a.pingpong_count, a.priority,
                                answers=2, answer_len=64)
        _write(out, "pingpong_sensors.json", res)
        r = res["rtt"]
        print(f"bench: SYNC -> 2 x 64 B echoes median {r['median']} us, p99 {r['p99']} us")
    failed["pingpong_sensors"] = _step("2 the SYNC -> sensor frames exchange without the plant (ping-pong, 2 answers)",
                                       pingpong_sensors)

    # 3. compute: core bench (when its CLI exists) and Pinocchio
    def core():
        from mic_sffr.bench.scaling import bench_core
        exe = a.build_dir / "core" / "mic_bench_core"
        scn = REPO / "scenarios" / "base.toml"
        r = {s: bench_core(exe, scn, core_cycles(s, a.calls), s) for s in ("double", "float", "fixed")}
        if not any(v["measured"] for v in r.values()):
            _write(out, "core.json", _not(r["double"]["reason"]))
        else:
            _write(out, "core.json", r)
    failed["core"] = _step("3 core compute (mic_bench_core)", core)

    def pinb():
        from mic_sffr.bench import pin_baseline as pb
        res = pb.run("base", a.calls, "auto")
        _write(out, "pinocchio.json", res)
        h = res["headline"]
        print(f"bench: Pinocchio {res['impl']}: " + ", ".join(
            f"{k} {h[k]['median']:.2f}/{h[k]['p99']:.2f} us" for k in ("crba", "nle", "jacobians", "all")))
    failed["pinocchio"] = _step("3 Pinocchio baseline", pinb)

    # 9. instructions per step (callgrind): double, float, fixed and Pinocchio on the same tree
    def instructions():
        from mic_sffr.bench import instructions as ins
        res = ins.run("base", a.build_dir)
        _write(out, "instructions.json", res)
        if res.get("measured") is False:
            raise RuntimeError(res["reason"])
        print("bench: instructions per step: " + ", ".join(
            f"{k[len('controller_'):]} {res[k]['per_step']:.0f}" for k in res if k.startswith("controller_") and isinstance(res[k], dict))
            + (f"; Pinocchio all {res['pinocchio_all']['per_step']:.0f}" if "pinocchio_all" in res else ""))
    failed["instructions"] = _step("9 instructions per step (callgrind)", instructions)

    # 4. lockstep RTF of the paper's run vs the plant's physics alone
    def lockstep():
        info = loop.run_stack("lockstep", a.scenario, a.lockstep_seconds, out / "loop_lockstep")
        res = loop.lockstep_result(info)
        _write(out, "lockstep.json", res)
        print(f"bench: lockstep RTF {res['real_time_factor']} ({res['simulated_s']} s in {res['wall_s']} s)")
    failed["lockstep"] = _step(f"4 closed loop, lockstep ({a.lockstep_seconds:g} s)", lockstep)

    def physics():
        p = subprocess.run([py, "-m", "mic_sffr.plant", "simulate", "--scenario", a.scenario,
                            "--duration", str(a.physics_seconds)], capture_output=True, text=True,
                           cwd=REPO, timeout=60 + 5 * a.physics_seconds)
        if p.returncode != 0:
            raise RuntimeError(p.stderr.strip()[-500:])
        r = json.loads(p.stdout)
        _write(out, "physics.json", dict(scenario=r["scenario"], simulated_s=r["simulated_s"], wall_s=r["wall_s"],
                                         real_time_factor=r["real_time_factor"],
                                         command="python -m mic_sffr.plant simulate --scenario "
                                                 f"{a.scenario} --duration {a.physics_seconds:g}"))
        print(f"bench: physics alone RTF {r['real_time_factor']:.2f}")
    failed["physics"] = _step(f"4 plant physics alone ({a.physics_seconds:g} s simulated)", physics)

    # 7. real vcan0 in user-mode Linux (natively where the kernel has vcan), after section 4
    def vcan():
        from mic_sffr.bench import vcan as vb
        res = vb.run(out, a.seconds, vb.DEFAULT_RATES, "fig4_mdes_1", 5000, 2000, 5.0, a.vcan_host_rt,
                     a.build_dir, a.priority)
        _write(out, "vcan.json", res)
        if not res.get("measured", True):
            raise RuntimeError(res.get("reason"))
        print(f"bench: vcan boot {res.get('boot_s')} s, highest rate holding {res.get('highest_rate_holding_hz')}")
    failed["vcan"] = _step("7 real vcan0 in user-mode Linux", vcan)

    # 6. scaling
    def scaling():
        from mic_sffr.bench import scaling as sc
        sc.main(["--out", str(out / "scaling_scenarios"), "--bench", str(a.build_dir / "core" / "mic_bench_core"),
                 "--cycles", str(a.calls), "--json", str(out / "scaling.json")])
    failed["scaling"] = _step("6 scaling scenarios", scaling)

    # 8. real time with the native plant: figures a-h (plant_rt.py)
    def plant_rt():
        from mic_sffr.bench import plant_rt as pr
        res = {"rates": {}}
        if "info" in rt and (out / "cyclictest.json").exists():   # 1 kHz: section 1's run and cyclictest
            info, cyc = rt["info"], json.loads((out / "cyclictest.json").read_text())
            res["rates"]["1000"] = pr.point(1000.0, a.seconds, info, cyc)
        for rate in (2000.0, 4000.0):
            res["rates"][f"{rate:g}"] = pr.rt_point(a.scenario, min(a.seconds, 10.0), rate,
                                                    out / f"loop_rt_{rate:g}", a.priority)
        res["stress"] = pr.rt_point(a.scenario, a.seconds, 1000.0, out / "loop_rt_stress", a.priority, load=True)
        run1 = Path(res["rates"].get("1000", {}).get("run_dir") or res["rates"]["2000"]["run_dir"])
        res["plant_bench"] = pr.plant_bench(a.build_dir, run1)
        # the same physics without the bus at each loop's rate (figure a's baseline per rate)
        res["plant_bench_by_rate"] = {
            f"{r:g}": pr.plant_bench(a.build_dir, run1, rate_hz=r) for r in (2000.0, 4000.0)}
        # figure a's noise-free half: the node's instructions per cycle in the loop at each rate
        res["loop_instructions"] = {f"{r:g}": pr.loop_instructions(a.build_dir, run1, REPO / "scenarios" /
                                                                    f"{a.scenario}.toml", r)
                                    for r in (1000.0, 2000.0, 4000.0)}
        res["fig4"] = pr.fig4_agreement(out / "fig4_agreement", 20.0)
        _write(out, "plant_rt.json", res)
        for row in pr.figures(out)["rows"]:
            print("bench: " + " | ".join(row))
    failed["plant_rt"] = _step("8 real time with the native plant (figures a-h)", plant_rt)

    # 10. campaign throughput: serial vs the local executor vs a Dask LocalCluster (mic_sffr/experiments/campaign)
    def campaign_rate():
        from mic_sffr.bench import campaign_rate as cr
        res = cr.run(out / "campaign_rate", a.campaign_runs, 4.0, a.build_dir.resolve())
        _write(out, "campaign_rate.json", res)
        print(f"bench: campaign speed-up {res['speedup_local_vs_serial']}x, Dask overhead "
              f"{100 * res['dask_overhead_vs_local']:+.1f} %")
    failed["campaign_rate"] = _step("10 campaign throughput", campaign_rate)

    for k, why in failed.items():
        if why:
            files = {"busload": ["busload.json"], "cyclictest": ["cyclictest.json"], "core": ["core.json"],
                     "pinocchio": ["pinocchio.json"], "physics": ["physics.json"], "scaling": ["scaling.json"],
                     "realtime": ["lateness.json", "bus_latency.json"], "pingpong": ["pingpong.json"],
                     "pingpong_sensors": ["pingpong_sensors.json"],
                     "lockstep": ["lockstep.json"], "plant_rt": ["plant_rt.json"], "vcan": ["vcan.json"],
                     "instructions": ["instructions.json"], "secoc": ["secoc.json"],
                     "campaign_rate": ["campaign_rate.json"]}[k]
            for f in files:   # a file this run already wrote before the failure stays
                if not (out / f).exists() or (out / f).stat().st_mtime < t_start:
                    _write(out, f, _not(f"the bench step failed: {why}"))
    from mic_sffr.bench import report
    report.main(["--dir", str(out)])
    return 0


if __name__ == "__main__":
    sys.exit(main())
