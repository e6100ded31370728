"""The vcan section of the benchmark: real SocketCAN vcan0 where the host's kernel has none, in
user-mode Linux (tools/vcan/run-in-uml.sh; on a host with vcan the same steps run natively,
tools/vcan/with-vcan.sh). One boot runs every measurement, one after the other:

1. cyclictest ``-m -p 80 -i 1000`` inside the same UML (the wake-up baseline of everything below);
2. python-can send -> recv() on vcan0, two processes (tests/vcan/timed_exchange.py: CAN FD
   64 bytes + BRS, one frame per ``--timed-period-ms``);
3. ``mic_bus_pingpong --bus vcan0``: ping at SCHED_FIFO 80 (like the controller), pong at
   SCHED_OTHER (like the plant), ``--pingpong-count`` round trips;
4. the real-time closed loop (``mic_sffr/stack/run_stack.py --mode realtime --bus vcan0 --rate-hz R``, the
   controller SCHED_FIFO 80) at R = 1, 2, 4 kHz, each after cyclictest at the same period and
   length; the next rate runs only while the loop holds at this one;
5. the lockstep closed loop over vcan0 (``--vcan-lockstep-seconds`` plant seconds): its speed,
   beside section 4's lockstep run on the host over udp when that ran.

"Holds" at rate R (the bench's figure b, the real-time gate): the share of cycles missing the sensor deadline (both
sensor frames of the cycle's SYNC by the controller's drain deadline, ``sensor_deadline_frac``
of T) is at most cyclictest's share of wake-ups later than that same budget, + 0.1 point.

Usage (from the repo root)::

    python -m mic_sffr.bench.vcan [--out runs/bench] [--seconds 10] [--rates 1000,2000,4000]
        [--scenario fig4_mdes_1] [--pingpong-count 5000] [--timed-count 2000]
        [--vcan-lockstep-seconds 5] [--host-rt PRIO]

writes ``OUT/vcan.json`` (``{"measured": false, "reason": ...}`` when UML cannot run) and the
raw files under ``OUT/vcan/``. ``--host-rt PRIO`` runs UML itself SCHED_FIFO PRIO on the host
(VCAN_UML_RT): without it UML is an ordinary host process and other host load delays it.
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import os
import shlex
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from mic_sffr.paths import build_dir
from mic_sffr.bench import jitter

REPO = Path(__file__).resolve().parents[2]
PY = REPO / ".venv" / "bin" / "python"
DEFAULT_RATES = (1000, 2000, 4000)
DOWN_RATES = (500, 250, 100)   # tried when the first rate does not hold, until one does


def rates_to_try(rates, done: list):
    """The closed-loop rates in order: up through `rates` while each holds; when the first does not
    hold, down through DOWN_RATES until one holds, so the report names the highest rate that holds
    (or that none down to 100 Hz does). `done` is the list of results so far (``holds`` each),
    appended to by the caller between two rates."""
    for r in rates:
        yield r
        if not (done and done[-1].get("holds")):
            break
    if done and not any(x.get("holds") for x in done):
        for r in DOWN_RATES:
            if r >= min(rates):
                continue
            yield r
            if done[-1].get("holds"):
                break
HOLD_MARGIN = 0.001          # 0.1 point (figure b)


class VcanBenchError(RuntimeError):
    pass


def _timed_exchange():
    """tests/vcan/timed_exchange.py (sender, receiver and its analysis), loaded by path."""
    spec = importlib.util.spec_from_file_location("timed_exchange", REPO / "tests" / "vcan" / "timed_exchange.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("timed_exchange", mod)   # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


def late_share(cyclic: dict, budget_us: float) -> float | None:
    """Share of cyclictest's wake-ups later than ``budget_us`` (1 us histogram bins: bin k holds
    [k, k+1) us, so bins k >= budget count; overflows are later than every bin)."""
    bins = cyclic.get("histogram_us") or {}
    over = int((cyclic.get("lateness") or {}).get("overflows") or 0)
    total = sum(int(v) for v in bins.values()) + over
    if total == 0:
        return None
    late = sum(int(v) for k, v in bins.items() if int(k) >= budget_us) + over
    return late / total


def holds(missed_share: float, cyclic_late_share: float | None) -> bool | None:
    """Figure b: missed share <= cyclictest's late share + 0.1 point (None: no baseline)."""
    if cyclic_late_share is None:
        return None
    return missed_share <= cyclic_late_share + HOLD_MARGIN


# ---------------------------------------------------------------- inside UML

def _log(msg: str) -> None:
    print(f"bench vcan: {msg}", flush=True)


def _cyclictest(prio: int, period_us: int, seconds: float) -> dict:
    from mic_sffr.bench import cyclictest as ct
    return ct.run(prio, period_us, seconds)


def _python_can(out: Path, count: int, period_ms: float) -> dict:
    tx = _timed_exchange()
    script = REPO / "tests" / "vcan" / "timed_exchange.py"
    ready, rx, txf = out / "timed_ready", out / "timed_rx.jsonl", out / "timed_tx.json"
    ready.unlink(missing_ok=True)
    recv = subprocess.Popen([str(PY), str(script), "recv", "--channel", "vcan0", "--count", str(count),
                             "--ready", str(ready), "--out", str(rx)])
    t0 = time.monotonic()
    while not ready.exists():
        if recv.poll() is not None or time.monotonic() - t0 > 120:
            recv.kill()
            raise VcanBenchError(f"python-can receiver did not get ready (rc {recv.poll()})")
        time.sleep(0.1)
    s = subprocess.run([str(PY), str(script), "send", "--channel", "vcan0", "--count", str(count),
                        "--period-ms", f"{period_ms:g}", "--out", str(txf)], timeout=120 + count * period_ms / 1e3)
    recv.wait(timeout=60)
    if s.returncode or recv.returncode:
        raise VcanBenchError(f"python-can exchange: sender rc {s.returncode}, receiver rc {recv.returncode}")
    recs = [json.loads(line) for line in rx.read_text().splitlines()]
    a = tx.analyse(recs, count, 10**9)
    return dict(frames=count, received=a.received, period_ms=period_ms, violations=a.violations[:5],
                send_to_recv=jitter.summary(np.asarray(a.latency_user_ns, dtype=np.int64)),
                send_to_kernel_stamp=jitter.summary(np.asarray(a.latency_kernel_ns, dtype=np.int64)),
                late_sends=json.loads(txf.read_text()).get("late_sends"),
                command=f"tests/vcan/timed_exchange.py recv|send --channel vcan0 --count {count} "
                        f"--period-ms {period_ms:g} (SCHED_OTHER, two processes)")


def _pingpong(exe: Path, count: int, prio: int) -> dict:
    from mic_sffr.bench import loop
    if not exe.exists():
        raise VcanBenchError(f"{exe} not built (make build)")
    ping = ["chrt", "-f", str(prio), str(exe), "--bus", "vcan0", "ping", "--count", str(count)]
    script = (f"{shlex.quote(str(exe))} --bus vcan0 pong --timeout-s 2 & sleep 0.5; "
              f"{' '.join(shlex.quote(x) for x in ping)}; rc=$?; wait; exit $rc")
    p = subprocess.run(["bash", "-c", script], capture_output=True, text=True, timeout=120 + count / 100)
    if p.returncode != 0:
        raise VcanBenchError(f"ping-pong on vcan0 failed (rc {p.returncode}): {p.stderr.strip()[-300:]}")
    r = loop.parse_pingpong(p.stdout)
    r.update(command=" ".join(ping[3:]) + f"  (SCHED_FIFO {prio}; pong: {exe.name} --bus vcan0 pong, SCHED_OTHER)")
    return r


def _stack(mode: str, scenario: str, seconds: float, run_dir: Path, rate_hz: float | None = None) -> dict:
    from mic_sffr.stack import stack
    p = stack.run(scenario, mode=mode, duration=seconds, bus="vcan0", run_dir=run_dir, rate_hz=rate_hz or None,
                  log=run_dir / "run_stack.out", timeout=600 + 20 * seconds)
    if not p.info:
        raise VcanBenchError(f"run_stack ({mode}, vcan0) wrote no run.json (rc {p.returncode}): " + p.tail())
    info = p.info
    info.update(_rc=p.returncode, _wall_s=p.wall_s, _command=" ".join(p.command[1:]))
    return info


def _realtime(info: dict, cyclic: dict, rate_hz: float) -> dict:
    from mic_sffr.bench import loop
    run_dir = Path(info["run_dir"])
    cs = info.get("controller_summary") or {}
    res = dict(rate_hz=rate_hz, run_dir=str(run_dir), command=info["_command"], exit_codes=info.get("exit_codes"),
               cpu=info.get("cpu"),   # run_stack's per-child CPU per cycle against period x CPUs
               controller_summary={k: cs.get(k) for k in ("deadline_share_met", "sensor_deadline_frac", "cycles",
                                                          "overruns", "skipped_releases", "final_mode",
                                                          "sched_fifo", "realtime_factor")})
    try:
        s = loop.timing_series(run_dir / "telemetry.lcmlog")
        t = loop.analyse_timing(s, cs)
        res.update(lateness=t["lateness"], exec=t["exec"], cycles=t["cycles"],
                   sensor_deadline_missed=t.get("sensor_deadline_missed"),
                   sensor_deadline_share_met=t.get("sensor_deadline_share_met"))
        ok = s["sync_to_last_sensor_ns"] >= 0
        res["sync_to_last_sensor"] = jitter.summary(s["sync_to_last_sensor_ns"][ok].astype(np.int64))
    except Exception as e:  # noqa: BLE001 - a run without telemetry still has its summary line
        res["telemetry_error"] = f"{type(e).__name__}: {e}"
    share = res.get("sensor_deadline_share_met", cs.get("deadline_share_met"))
    if share is None:
        res.update(holds=False, reason="no sensor deadline share (no telemetry, no summary)")
        return res
    frac = float(cs.get("sensor_deadline_frac") or 0.6)
    budget_us = frac * 1e6 / rate_hz
    base = late_share(cyclic, budget_us)
    res.update(sensor_deadline_share_met=float(share), deadline_budget_us=budget_us,
               cyclictest_late_share=base, cyclictest_lateness=cyclic.get("lateness"),
               cyclictest_command=cyclic.get("command"), holds=holds(1.0 - float(share), base))
    return res


def inside(a) -> int:
    """Every measurement, in UML (or natively with vcan0); writes OUT/raw.json step by step."""
    out = a.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    raw: dict = dict(boot_s=os.environ.get("VCAN_BOOT_S"), in_uml=os.environ.get("VCAN_UML") == "1",
                     kernel=os.uname().release, cpus=os.cpu_count())
    save = lambda: (out / "raw.json").write_text(json.dumps(raw, indent=2, default=float) + "\n")  # noqa: E731

    def step(name, fn):
        t0 = time.monotonic()
        _log(f"{name} ...")
        try:
            raw[name] = fn()
            _log(f"{name} done in {time.monotonic() - t0:.1f} s")
        except Exception as e:  # noqa: BLE001 - reported; the other steps still run
            raw[name] = dict(measured=False, reason=f"{type(e).__name__}: {e}")
            _log(f"{name} FAILED: {raw[name]['reason']}")
        save()
        return raw[name]

    step("cyclictest", lambda: _cyclictest(a.priority, 1000, a.seconds))
    step("python_can", lambda: _python_can(out, a.timed_count, a.timed_period_ms))
    step("pingpong", lambda: _pingpong(a.build_dir / "bus" / "mic_bus_pingpong", a.pingpong_count, a.priority))
    raw["realtime"] = []
    for r in rates_to_try(a.rates, raw["realtime"]):
        period_us = int(round(1e6 / r))
        cyc = raw["cyclictest"] if r == 1000 and "histogram_us" in raw["cyclictest"] else \
            step(f"cyclictest_{r:g}", lambda: _cyclictest(a.priority, period_us, a.seconds))
        if "histogram_us" not in cyc:
            break
        res = step(f"realtime_{r:g}", lambda: _realtime(
            _stack("realtime", a.scenario, a.seconds, out / f"loop_realtime_{r:g}", r), cyc, r))
        raw["realtime"].append(res)
        save()
    step("lockstep", lambda: _stack("lockstep", a.scenario, a.lockstep_seconds, out / "loop_lockstep"))
    return 0


# ---------------------------------------------------------------- on the host

def summarize(raw: dict, host_lockstep: dict | None) -> dict:
    """vcan.json from the inside run's raw.json (plus section 4's host lockstep result)."""
    res = dict(measured=True, boot_s=raw.get("boot_s"), in_uml=raw.get("in_uml"), kernel=raw.get("kernel"))
    for k in ("cyclictest", "python_can", "pingpong"):
        res[k] = raw.get(k) or dict(measured=False, reason="not run")
    if isinstance(res["cyclictest"], dict):
        res["cyclictest"] = {k: v for k, v in res["cyclictest"].items() if k not in ("histogram_us", "stderr")}
    rt = [{k: v for k, v in r.items()} for r in raw.get("realtime", [])]
    res["realtime"] = rt
    held = [r["rate_hz"] for r in rt if r.get("holds")]
    res["highest_rate_holding_hz"] = max(held) if held else None
    ls = raw.get("lockstep") or {}
    cs = ls.get("controller_summary") if isinstance(ls, dict) else None
    if cs:
        res["lockstep"] = dict(simulated_s=cs.get("controller_time_s"), wall_s=cs.get("wall_s"),
                               real_time_factor=cs.get("realtime_factor"), cycles_per_s=cs.get("cycles_per_s"),
                               final_mode=cs.get("final_mode"), exit_codes=ls.get("exit_codes"),
                               command=ls.get("_command"), run_dir=ls.get("run_dir"))
    else:
        res["lockstep"] = dict(measured=False, reason=(ls.get("reason") if isinstance(ls, dict) else None)
                               or f"no controller summary (exit codes {ls.get('exit_codes')})")
    if host_lockstep and host_lockstep.get("real_time_factor") and res["lockstep"].get("real_time_factor"):
        res["lockstep"]["host_udp_real_time_factor"] = host_lockstep["real_time_factor"]
        res["lockstep"]["ratio_to_host_udp"] = res["lockstep"]["real_time_factor"] / host_lockstep["real_time_factor"]
    return res


def run(out: Path, seconds: float, rates, scenario: str, pingpong_count: int, timed_count: int,
        lockstep_seconds: float, host_rt: int | None, build_dir: Path, priority: int = 80) -> dict:
    vout = out / "vcan"
    vout.mkdir(parents=True, exist_ok=True)
    (vout / "raw.json").unlink(missing_ok=True)
    cmd = [str(REPO / "tools" / "vcan" / "with-vcan.sh"), str(PY), "-m", "mic_sffr.bench.vcan", "--inside",
           "--out", str(vout), "--seconds", f"{seconds:g}", "--rates", ",".join(f"{r:g}" for r in rates),
           "--scenario", scenario, "--pingpong-count", str(pingpong_count), "--timed-count", str(timed_count),
           "--vcan-lockstep-seconds", f"{lockstep_seconds:g}", "--priority", str(priority),
           "--build-dir", str(build_dir)]
    env = dict(os.environ, MIC_BUILD_DIR=str(build_dir))
    if host_rt:
        env["VCAN_UML_RT"] = str(host_rt)
    t0 = time.monotonic()
    with open(vout / "run.out", "w") as f:
        p = subprocess.run(cmd, cwd=REPO, env=env, stdout=f, stderr=subprocess.STDOUT)
    wall = time.monotonic() - t0
    text = (vout / "run.out").read_text(errors="replace")
    if p.returncode == 2 and "with-vcan:" in text:
        return dict(measured=False, reason=text.strip().splitlines()[-1])
    if not (vout / "raw.json").exists():
        return dict(measured=False, reason=f"the vcan run wrote no raw.json (exit {p.returncode}): "
                                           + " | ".join(text.strip().splitlines()[-4:]))
    raw = json.loads((vout / "raw.json").read_text())
    lj = out / "lockstep.json"
    host_ls = json.loads(lj.read_text()) if lj.exists() else None
    res = summarize(raw, host_ls if host_ls and host_ls.get("real_time_factor") else None)
    res.update(wall_s=wall, host_rt=host_rt, command=" ".join(cmd[1:3]) + " ... (tools/vcan/with-vcan.sh)",
               exit_code=p.returncode)
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="vcan0 in user-mode Linux: ping-pong, python-can, cyclictest, "
                                             "real-time and lockstep closed loops")
    ap.add_argument("--out", type=Path, default=REPO / "runs" / "bench")
    ap.add_argument("--seconds", type=float, default=10.0, help="cyclictest and each real-time loop run")
    ap.add_argument("--rates", default=",".join(str(r) for r in DEFAULT_RATES),
                    help="control rates (Hz) tried in order while the loop holds")
    ap.add_argument("--scenario", default="fig4_mdes_1")
    ap.add_argument("--pingpong-count", type=int, default=5000)
    ap.add_argument("--timed-count", type=int, default=2000)
    ap.add_argument("--timed-period-ms", type=float, default=2.0)
    ap.add_argument("--vcan-lockstep-seconds", dest="lockstep_seconds", type=float, default=5.0)
    ap.add_argument("--priority", type=int, default=80)
    ap.add_argument("--host-rt", type=int, default=None, help="run UML SCHED_FIFO PRIO on the host")
    ap.add_argument("--build-dir", type=Path,
                    default=build_dir())
    ap.add_argument("--inside", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    try:
        a.rates = [float(x) for x in a.rates.split(",") if x.strip()]
    except ValueError:
        ap.error(f"--rates {a.rates!r}: expected comma-separated numbers (Hz)")
    if a.inside:
        return inside(a)
    res = run(a.out, a.seconds, a.rates, a.scenario, a.pingpong_count, a.timed_count, a.lockstep_seconds,
              a.host_rt, a.build_dir, a.priority)
    (a.out / "vcan.json").write_text(json.dumps(res, indent=2, default=float) + "\n")
    print(json.dumps({k: res.get(k) for k in ("measured", "reason", "boot_s", "highest_rate_holding_hz")}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
