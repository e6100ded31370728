"""The closed loop's timing (sections 1, 2, 4 of the benchmark) and the bus ping-pong baseline.

Inputs, all of one ``mic_sffr/stack/run_stack.py`` run directory (plus the ping-pong tool's stdout):

- ``telemetry.lcmlog``, channel ``MIC_TASK_TIMING`` (``task_timing_t``, one message per control
  cycle, read with mic_sffr/telemetry/lcmlog.py): ``wake_lateness_ns`` (actual wake-up - the *absolute*
  scheduled release, measured by the controller's task itself), ``execution_ns`` (wake-up to
  CMD_ACTUATORS sent), ``sync_to_last_sensor_ns`` (SYNC sent to the later sensor frame received,
  controller clock; -1 when the set was incomplete at the drain deadline), ``overrun``,
  ``sensor_frames_received`` / ``sensor_frames_expected``;
- ``bus.log`` (candump -l of ``mic_sffr.bus.logger``, a third process on the bus): each frame's
  receive time in the logger's socket (python-can udp_multicast: kernel SO_TIMESTAMP, 1 us in
  the file) and its bytes; every frame of the DBC carries ``Cycle`` at bit 32, 32 bits little
  endian (SYNC, CMD_ACTUATORS, SENSOR_NAV, SENSOR_ARMS), which ties answers to their SYNC;
- ``run.json``: the controller's ``summary`` line (deadline share met, skipped releases,
  real-time factor, wall time).

Definitions (per cycle k, D = T = the period):
- lateness: ``wake_lateness_ns`` as the task measured it (absolute grid, never the previous
  wake-up; see jitter.py);
- overrun: the task's own flag (its cycle ended after the next release);
- missed deadline: ``lateness + execution > T`` (the command left after the cycle's deadline);
- sensor deadline missed: fewer valid sensor frames than expected by the drain deadline
  (``sensor_frames_received < sensor_frames_expected``); share met = 1 - missed / cycles;
- bus.log SYNC -> last sensor: max(rx SENSOR_NAV(k), rx SENSOR_ARMS(k)) - rx SYNC(k), cycles
  with both answers only (late answers included: they are on the bus even when the controller
  no longer waits); SYNC -> command: rx CMD_ACTUATORS(k) - rx SYNC(k). One receiver's clock
  for both ends, so its own wake-up delay cancels except for queueing between the two frames.

Usage::

    python -m mic_sffr.bench.loop RUN_DIR [--json out.json]     # timing + bus latencies of a run
"""
from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import numpy as np

from mic_sffr.bench import jitter

REPO = Path(__file__).resolve().parents[2]
TIMING_CHANNEL = "MIC_TASK_TIMING"
ID_SYNC, ID_CMD, ID_NAV, ID_ARMS = 0x080, 0x100, 0x180, 0x181
TIMING_FIELDS = ("cycle", "utime", "period_ns", "wake_lateness_ns", "execution_ns", "sync_to_last_sensor_ns",
                 "overrun", "sensor_frames_expected", "sensor_frames_received", "overruns_total",
                 "sensor_timeouts_total")


class LoopError(ValueError):
    pass


# ---------------------------------------------------------------- telemetry (MIC_TASK_TIMING)

def timing_series(log) -> dict[str, np.ndarray]:
    """The MIC_TASK_TIMING arrays of a tools/lcmlog.Log (or a path to a log)."""
    if isinstance(log, (str, Path)):
        from mic_sffr.telemetry import lcmlog
        log = lcmlog.read(log, channels=[TIMING_CHANNEL])
    if TIMING_CHANNEL not in log:
        raise LoopError(f"{getattr(log, 'path', 'log')}: no {TIMING_CHANNEL} messages")
    ch = log[TIMING_CHANNEL]
    out = {k: np.asarray(ch[k]) for k in TIMING_FIELDS if k in ch.fields}
    missing = [k for k in ("cycle", "wake_lateness_ns", "execution_ns", "period_ns") if k not in out]
    if missing:
        raise LoopError(f"{TIMING_CHANNEL}: fields {', '.join(missing)} missing")
    order = np.argsort(out["cycle"], kind="stable")   # the telemetry thread may reorder nothing, but be sure
    return {k: v[order] for k, v in out.items()}


def analyse_timing(s: dict[str, np.ndarray], controller_summary: dict | None = None) -> dict:
    """lateness.json content: statistics of lateness and execution, overruns, missed deadlines."""
    n = int(s["cycle"].size)
    if n == 0:
        raise LoopError("no cycles in the timing series")
    periods = np.unique(s["period_ns"])
    if periods.size != 1:
        raise LoopError(f"period_ns changes during the run: {periods[:5].tolist()}")
    T = int(periods[0])
    late = s["wake_lateness_ns"].astype(np.int64)
    ex = s["execution_ns"].astype(np.int64)
    res = dict(source=f"telemetry {TIMING_CHANNEL} (task_timing_t)", period_ns=T, cycles=n,
               lateness=jitter.summary(late), exec=jitter.summary(ex),
               negative_lateness=int((late < 0).sum()),
               overruns=int(np.asarray(s["overrun"]).astype(bool).sum()) if "overrun" in s else None,
               missed_deadlines=int(((late + ex) > T).sum()), deadline_ns=T)
    d = np.diff(s["cycle"].astype(np.int64))
    res["cycle_gaps_in_log"] = int((d - 1)[d > 1].sum()) if d.size else 0
    if "sensor_frames_received" in s and "sensor_frames_expected" in s:
        miss = s["sensor_frames_received"] < s["sensor_frames_expected"]
        res["sensor_deadline_missed"] = int(miss.sum())
        res["sensor_deadline_share_met"] = float(1.0 - miss.mean())
    if controller_summary:
        cs = controller_summary
        res["controller_summary"] = {k: cs.get(k) for k in (
            "deadline_share_met", "overruns", "skipped_releases", "sensor_timeouts", "sched_fifo", "mlockall",
            "cycles", "realtime_factor", "final_mode")}
        res["skipped_releases"] = cs.get("skipped_releases")
    return res


# ---------------------------------------------------------------- bus.log (candump -l)

_CANDUMP = re.compile(r"^\((\d+)\.(\d+)\)\s+\S+\s+([0-9A-Fa-f]{1,8})(##[0-9A-Fa-f]|#)([0-9A-Fa-f]*)")


def parse_candump(text: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t_ns int64, id int, cycle int64) of every data frame of a candump -l text; ``cycle`` is
    the 32-bit little-endian field at byte 4 (-1 when the frame is shorter than 8 bytes)."""
    t, ids, cyc = [], [], []
    for ln, line in enumerate(text.splitlines(), 1):
        if not line.strip() or line.startswith("#"):
            continue
        m = _CANDUMP.match(line)
        if not m:
            raise LoopError(f"bus.log line {ln}: not candump -l format: {line[:80]!r}")
        sec, frac, hexid, _, data = m.groups()
        t.append(int(sec) * 1_000_000_000 + int(frac.ljust(9, "0")[:9]))
        ids.append(int(hexid, 16))
        b = bytes.fromhex(data) if len(data) % 2 == 0 else b""
        cyc.append(int.from_bytes(b[4:8], "little") if len(b) >= 8 else -1)
    return np.array(t, dtype=np.int64), np.array(ids, dtype=np.int64), np.array(cyc, dtype=np.int64)


NONCAUSAL_MAX = 0.01   # share of cycles whose answer may be logged before its SYNC (see bus_latencies)


def bus_latencies(t_ns, ids, cycles) -> dict[str, np.ndarray]:
    """Per SYNC cycle: last sensor answer - SYNC and CMD_ACTUATORS - SYNC (ns), in one receiver's
    timestamps. A cycle counts when its SYNC and the answer(s) are in the log (first occurrence of
    each (id, cycle)). An answer logged before its question is left out and counted
    (``noncausal_<key>``): on udp multicast loopback the kernel delivers a frame to each listening
    socket in turn, so the plant can receive SYNC k and its answer can reach the logger's socket
    before SYNC k does (seen on this VM: 2-6 of ~8000 cycles a run, by 2-5 us, once 494 us). More
    than NONCAUSAL_MAX of the cycles so is an error: the log itself is wrong, not the delivery."""
    t_ns, ids, cycles = (np.asarray(x, dtype=np.int64) for x in (t_ns, ids, cycles))

    def first(fid):
        sel = ids == fid
        c, idx = np.unique(cycles[sel], return_index=True)
        return dict(zip(c.tolist(), t_ns[sel][idx].tolist()))
    sync, cmd, nav, arms = first(ID_SYNC), first(ID_CMD), first(ID_NAV), first(ID_ARMS)
    s2s = [max(nav[k], arms[k]) - ts for k, ts in sync.items() if k in nav and k in arms]
    s2c = [cmd[k] - ts for k, ts in sync.items() if k in cmd]
    out = dict(sync_to_last_sensor=np.array(s2s, dtype=np.int64), sync_to_command=np.array(s2c, dtype=np.int64),
               syncs=len(sync), both_sensors=len(s2s), commands=len(s2c))
    for k in ("sync_to_last_sensor", "sync_to_command"):
        neg = out[k] < 0
        if neg.sum() > NONCAUSAL_MAX * max(1, len(out[k])):
            raise LoopError(f"bus.log: {k}: {int(neg.sum())} of {len(out[k])} answers logged before their SYNC")
        out[f"noncausal_{k}"] = int(neg.sum())
        out[k] = out[k][~neg]
    return out


def bus_latency_result(series: dict[str, np.ndarray] | None, bus_log: Path | None) -> dict:
    """bus_latency.json: rows (label, source, summary) from the telemetry and from bus.log."""
    rows = []
    if series is not None:
        s2s = series["sync_to_last_sensor_ns"].astype(np.int64)
        ok = s2s >= 0
        rows.append(dict(label="SYNC -> last sensor frame (controller clock, telemetry sync_to_last_sensor_ns)",
                         key="sync_to_last_sensor", source="telemetry",
                         summary=jitter.summary(s2s[ok]), incomplete_cycles=int((~ok).sum())))
        rows.append(dict(label="wake-up -> command frame sent (controller, telemetry execution_ns; "
                               "SYNC is sent first after the wake-up)", key="wake_to_command", source="telemetry",
                         summary=jitter.summary(series["execution_ns"].astype(np.int64))))
    if bus_log is not None and bus_log.exists():
        b = bus_latencies(*parse_candump(bus_log.read_text(errors="replace")))
        rows.append(dict(label="SYNC -> last sensor frame (bus.log, logger's receive stamps)",
                         key="bus_sync_to_last_sensor", source="bus.log", summary=jitter.summary(b["sync_to_last_sensor"]),
                         syncs=b["syncs"], cycles_with_both_sensors=b["both_sensors"],
                         logged_before_sync=b["noncausal_sync_to_last_sensor"]))
        rows.append(dict(label="SYNC -> command frame (bus.log, logger's receive stamps)",
                         key="bus_sync_to_command", source="bus.log", summary=jitter.summary(b["sync_to_command"]),
                         syncs=b["syncs"], cycles_with_command=b["commands"],
                         logged_before_sync=b["noncausal_sync_to_command"]))
    if not rows:
        raise LoopError("neither telemetry nor bus.log available")
    res = dict(rows=rows)
    for r in rows:   # the keys report.py knew first
        if r["key"] == "sync_to_last_sensor":
            res["sync_to_last_sensor"] = r["summary"]
        if r["key"] == "bus_sync_to_command":
            res["sync_to_command"] = r["summary"]
    return res


# ---------------------------------------------------------------- ping-pong baseline

def parse_pingpong(stdout: str) -> dict:
    """The JSON line of ``mic_bus_pingpong ping`` -> jitter.summary()-shaped us statistics."""
    obj = None
    for line in stdout.splitlines():
        line = line.strip()
        if line.startswith("{") and "rtt_us" in line:
            obj = json.loads(line)
    if obj is None:
        raise LoopError(f"mic_bus_pingpong printed no rtt_us JSON line (stdout: {stdout.strip()[:200]!r})")
    r = obj["rtt_us"]
    for k in ("median", "p99", "max"):
        if k not in r:
            raise LoopError(f"mic_bus_pingpong JSON: rtt_us has no {k!r} (keys: {', '.join(r)})")
    if not r["median"] <= r["p99"] <= r["max"]:
        raise LoopError(f"mic_bus_pingpong JSON: quantiles out of order: {r}")
    return dict(transport=obj.get("transport"), lost=obj.get("lost"), cpu_dma_latency_0=obj.get("cpu_dma_latency_0"),
                rtt=dict(unit="us", median=r["median"], p99=r["p99"], p999=r.get("p999"), max=r["max"],
                         min=r.get("min"), count=obj.get("round_trips")))


def run_pingpong(exe: Path, count: int = 20000, priority: int | None = 80, timeout_s: float = 120.0,
                 answers: int = 1, answer_len: int = 0) -> dict:
    """pong (SCHED_OTHER, like the plant) + ping (SCHED_FIFO ``priority`` via chrt when allowed,
    like the controller) on udp_multicast inside a private netns (tools/netns-run). With
    ``answers`` > 1 the pong echoes each SYNC that many times (``answer_len`` bytes each) and the
    round trip ends at the last: the loop's SYNC -> sensor frames exchange without the plant's
    work."""
    import shlex
    import shutil
    import subprocess
    if not exe.exists():
        raise LoopError(f"{exe} not built (make build)")
    chrt = shutil.which("chrt") if priority else None
    ping = [str(exe), "--bus", "udp", "ping", "--count", str(count), "--answers", str(answers)]
    pong_opts = f" --answers {answers}" + (f" --answer-len {answer_len}" if answer_len else "")
    policy = "SCHED_OTHER"
    if chrt and subprocess.run([chrt, "-f", str(priority), "true"], capture_output=True).returncode == 0:
        ping = [chrt, "-f", str(priority)] + ping
        policy = f"SCHED_FIFO {priority}"
    script = (f"{shlex.quote(str(exe))} --bus udp pong --timeout-s 2{pong_opts} & sleep 0.3; "
              f"{' '.join(shlex.quote(x) for x in ping)}; rc=$?; wait; exit $rc")
    cmd = [str(REPO / "tools" / "netns-run"), "bash", "-c", script]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, cwd=REPO)
    if p.returncode != 0:
        raise LoopError(f"ping-pong failed (rc {p.returncode}): {p.stderr.strip()[-300:]}")
    r = parse_pingpong(p.stdout)
    r.update(command=" ".join(ping) + "  (pong: " + f"{exe.name} --bus udp pong{pong_opts}, SCHED_OTHER; tools/netns-run)",
             ping_policy=policy, answers=answers, answer_len=answer_len or None,
             measures="round trip: ping sends SYNC, pong echoes it" + (f" {answers} times" if answers > 1 else "")
             + ", ping's rx time of the last echo - tx time")
    return r


# ---------------------------------------------------------------- the stack (mic_sffr/stack/run_stack.py)

def run_stack(mode: str, scenario: str, duration_s: float, run_dir: Path, timeout_s: float | None = None,
              rate_hz: float | None = None, faults: str | None = None,
              lockstep_timeout_s: float | None = None, bus: str = "udp", attack: str | None = None,
              restart_at: float | None = None) -> dict:
    """One ``mic_sffr/stack/run_stack.py`` run (no plots) on ``bus`` (udp, or vcan0 where the kernel has
    vcan: the UML guest of tools/vcan/with-vcan.sh); returns run.json plus the wall time of the call."""
    from mic_sffr.stack import stack
    opts = []
    if faults:
        opts += ["--faults", faults]
    if attack:
        opts += ["--attack", attack]
    if restart_at is not None:
        opts += ["--restart-controller-at", repr(restart_at)]
    if lockstep_timeout_s is not None:
        opts += ["--lockstep-timeout-s", f"{lockstep_timeout_s:g}"]
    p = stack.run(scenario, mode=mode, duration=duration_s, bus=bus, run_dir=run_dir, rate_hz=rate_hz, options=opts,
                  log=run_dir / "run_stack.out", timeout=timeout_s or (120 + 4 * duration_s))
    cmd, wall = p.command, p.wall_s
    if not p.info:
        raise LoopError(f"run_stack ({mode}) wrote no run.json (rc {p.returncode}): " + p.tail())
    info = p.info
    info["_rc"] = p.returncode
    info["_wall_s"] = wall
    info["_command"] = " ".join(cmd[2:])
    return info


def lockstep_result(info: dict) -> dict:
    """lockstep.json from a lockstep run's run.json (the controller's summary line)."""
    cs = info.get("controller_summary")
    if not cs:
        raise LoopError(f"lockstep run in {info.get('run_dir')}: no controller summary (exit codes "
                        f"{info.get('exit_codes')}, failed child {info.get('failed_child')})")
    ps = info.get("plant_summary") or {}
    return dict(scenario=info.get("scenario"), simulated_s=cs.get("controller_time_s"), wall_s=cs.get("wall_s"),
                real_time_factor=cs.get("realtime_factor"), cycles=cs.get("cycles"),
                cycles_per_s=cs.get("cycles_per_s"), final_mode=cs.get("final_mode"),
                final_error_norm_m=cs.get("final_error_norm_m"), plant_wall_s=ps.get("wall_s"),
                plant_cycle_cpu_us=ps.get("cycle_cpu_us"),
                run_stack_wall_s=info.get("_wall_s"), exit_codes=info.get("exit_codes"),
                command=info.get("_command"), run_dir=info.get("run_dir"),
                source="controller summary line (controller_time_s / wall_s of its loop)")


def histogram_pair(ctl_late_ns, cyclic: dict | None, path: Path) -> Path:
    """The controller's lateness and cyclictest's on one log-count histogram."""
    series = {"controller (telemetry)": np.asarray(ctl_late_ns)}
    if cyclic and cyclic.get("bins"):
        b = cyclic["bins"]
        ks = np.array([int(k) for k in b], dtype=np.int64)
        cs = np.array([int(v) for v in b.values()], dtype=np.int64)
        series[f"{cyclic.get('tool', 'cyclictest')} (1 us bins)"] = np.repeat(ks * 1000, cs)
    return jitter.histogram_png(series, path, "wake-up lateness, 1 kHz")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="timing and bus latencies of one run_stack run directory")
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    try:
        info = json.loads((a.run_dir / "run.json").read_text()) if (a.run_dir / "run.json").exists() else {}
        s = timing_series(a.run_dir / "telemetry.lcmlog")
        res = dict(lateness=analyse_timing(s, info.get("controller_summary")),
                   bus=bus_latency_result(s, a.run_dir / "bus.log"))
    except (LoopError, OSError, KeyError) as e:
        print(f"loop: {e}", file=sys.stderr)
        return 2
    text = json.dumps(res, indent=2)
    print(text)
    if a.json:
        a.json.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
