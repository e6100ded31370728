"""Terminal telemetry monitor: no display, no curses.

Subscribes to every channel of lcm_types/channels.txt and, every ``--period``
seconds, prints a block: controller mode and reason, object/base/task errors,
forces, commands, task timing (worst of the period), bus health of both nodes,
plant ground truth, message rates, and channels that went silent. On a
terminal the block redraws in place (ANSI home + clear); piped, blocks are
appended. Ctrl-C ends it.

    python -m mic_sffr.live.monitor [--url URL] [--period 0.5] [--duration S]

Must run in the network namespace of the nodes (LCM multicast, ttl=0).
"""
from __future__ import annotations

import argparse
import functools
import math
import select
import signal
import sys
import time

from mic_sffr.analysis.run_analysis import TASK_NAMES, task_names  # X~ of MIC_CONTROLLER_STATUS
from mic_sffr.telemetry import telemetry_types as tt

MODE = {num: name for name, num in tt.node_states().items()}  # the DBC NodeState table


@functools.lru_cache(maxsize=1)
def reason_names() -> dict[int, str]:
    """{number: name} of controller_status_t's REASON_* constants (the generated class, so a new
    reason needs no edit here): REASON_LOSS_OF_CONTROL -> "loss of control", 0 -> "-"."""
    cls = tt.types()["controller_status_t"]
    out = {int(getattr(cls, k)): k[len("REASON_"):].lower().replace("_", " ")
           for k in dir(cls) if k.startswith("REASON_")}
    out[0] = "-"
    return out




def _v(xs, fmt="{:+.3e}"):
    return " ".join(fmt.format(x) for x in xs)


class Monitor:
    def __init__(self, run_dir: str | None = None):
        """run_dir: the running stack's folder (tools/join-stack gives MIC_STACK_RUN_DIR): its
        scenario names the robot's task coordinates; without it, the paper's robot's names."""
        import os
        run_dir = run_dir if run_dir is not None else os.environ.get("MIC_STACK_RUN_DIR")
        self.task_names = (task_names(run_dir) if run_dir else None) or TASK_NAMES
        self.chan = tt.channels()
        self.latest: dict[str, object] = {}
        self.count: dict[str, int] = {c: 0 for c in self.chan}
        self.last_rx: dict[str, float] = {}
        self.undecodable = 0
        self._reset_window()

    def _reset_window(self):
        self.win_count = {c: 0 for c in self.chan}
        self.win_late = self.win_exec = self.win_sync = -math.inf
        self.win_t0 = time.monotonic()

    def on_message(self, channel: str, data: bytes):
        cls = self.chan.get(channel)
        try:
            msg = cls.decode(data)
        except (ValueError, AttributeError):
            self.undecodable += 1
            return
        self.latest[channel] = msg
        self.count[channel] += 1
        self.win_count[channel] += 1
        self.last_rx[channel] = time.monotonic()
        if channel == "MIC_TASK_TIMING":
            self.win_late = max(self.win_late, msg.wake_lateness_ns)
            self.win_exec = max(self.win_exec, msg.execution_ns)
            self.win_sync = max(self.win_sync, msg.sync_to_last_sensor_ns)

    def render(self) -> str:
        now = time.monotonic()
        dt = max(now - self.win_t0, 1e-9)
        out = []
        s = self.latest.get("MIC_CONTROLLER_STATUS")
        if s is not None:
            out.append(f"controller  t={s.utime * 1e-6:10.3f} s  cycle {s.cycle}  mode {MODE.get(s.mode, s.mode)}"
                       f" ({reason_names().get(s.mode_reason, s.mode_reason)})  missed {s.missed_sensor_cycles}"
                       f"  sensor age {(s.utime - s.sensor_plant_utime) * 1e-3 if s.sensor_plant_utime >= 0 else float('nan'):.3f} ms")
            out.append(f"object      err {_v(s.object_error_m)} m   rate {_v(s.object_error_rate_m_per_s)} m/s"
                       f"   angle err {s.object_angle_error_rad:+.3e} rad")
            out.append(f"base        pos {_v(s.base_position_m, '{:+.4f}')} m  psi {s.base_angle_rad:+.4f} rad"
                       f"   desired {_v(s.base_desired_position_m, '{:+.4f}')} m")
            out.append("task e~     " + "  ".join(f"{n} {e:+.2e}" for n, e in zip(self.task_names, s.task_error)
                                                  if math.isfinite(e)))
            out.append(f"forces      Fc est {_v(s.contact_force_est_N, '{:+8.2f}')} N" + "".join(
                f"   EE{i + 1} meas {_v(s.ee_force_measured_N[i], '{:+7.2f}')} req {_v(s.ee_force_required_N[i], '{:+7.2f}')}"
                for i in range(s.n_ee)) + " N")
            out.append(f"commands    F body {_v(s.base_force_cmd_N, '{:+7.2f}')} N  tau0 {s.base_torque_cmd_Nm:+6.2f} N m"
                       f"  joints {_v(s.joint_torque_cmd_Nm, '{:+6.2f}')} N m  saturated 0x{s.saturation_mask & 0xFFFF:02x}")
        else:
            out.append("controller  no status received")
        t = self.latest.get("MIC_TASK_TIMING")
        if t is not None:
            us = lambda ns: "-" if ns == -math.inf else f"{ns / 1e3:.1f}"  # noqa: E731
            out.append(f"timing      worst of {dt:.1f} s: lateness {us(self.win_late)} us  exec {us(self.win_exec)} us"
                       f"  SYNC->last sensor {us(self.win_sync)} us   period {t.period_ns / 1e3:.0f} us")
            out.append(f"counters    overruns {t.overruns_total}  timeouts {t.sensor_timeouts_total}  stale {t.stale_frames_total}"
                       f"  E2E crc {t.e2e_crc_errors_total} repeat {t.e2e_counter_repeated_total}"
                       f" gap {t.e2e_counter_gap_total} length {t.e2e_length_errors_total}"
                       f"  unknown id {t.unknown_id_total}  telemetry overflows {t.telemetry_overflows_total}")
        for ch, who in (("MIC_HEALTH_CONTROLLER", "controller"), ("MIC_HEALTH_PLANT", "plant")):
            h = self.latest.get(ch)
            if h is not None:
                out.append(f"bus {who:10s} state {h.state} faults 0x{h.fault_bits & 0xFFFFFFFF:x}  tx {h.frames_tx} rx {h.frames_rx}"
                           f" rejected {h.frames_rejected} tx err {h.tx_errors}  peer state {h.peer_state}"
                           f" age {h.peer_heartbeat_age_s:.3f} s  load {h.bus_load_percent:.1f} %"
                           f"  tlm pub {h.telemetry_published} drop {h.telemetry_overflows} err {h.telemetry_errors}")
        p = self.latest.get("MIC_PLANT_TRUTH")
        if p is not None:
            out.append(f"plant       t={p.utime * 1e-6:10.3f} s  sync {p.sync_cycle}  object {_v(p.object_position_m, '{:+.4f}')} m"
                       f"  contact {'YES' if p.in_contact else 'no'} {_v(p.contact_force_N, '{:+8.2f}')} N"
                       f"  disturbance {'ON' if p.disturbance_active else 'off'}"
                       f"  watchdog {'TRIPPED' if p.watchdog_tripped else 'ok'}  |p| {math.hypot(*p.linear_momentum_Ns):.3e} N s")
        rates = "  ".join(f"{c} {self.win_count[c] / dt:.0f}/s" for c in self.chan)
        out.append(f"rates       {rates}")
        silent = [c for c in self.chan if c in self.last_rx and now - self.last_rx[c] > 1.0]
        if silent:
            out.append("SILENT > 1 s: " + ", ".join(silent))
        if self.undecodable:
            out.append(f"UNDECODABLE messages: {self.undecodable}")
        self._reset_window()
        return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="terminal telemetry monitor (no display needed)")
    ap.add_argument("--url", default=tt.DEFAULT_URL)
    ap.add_argument("--period", type=float, default=0.5, help="refresh period, s")
    ap.add_argument("--duration", type=float, default=0.0, help="stop after this many s (0: until Ctrl-C)")
    a = ap.parse_args(argv)
    import lcm

    try:
        mon = Monitor()
        lc = lcm.LCM(a.url)
    except (RuntimeError, tt.TelemetryTypesError) as e:
        print(f"monitor: {e} (URL {a.url})", file=sys.stderr)
        return 1
    for ch in mon.chan:
        # LCM's default queue of 30 per subscription drops bursts silently,
        # which the monitor would report as telemetry gaps: no limit.
        lc.subscribe(ch, mon.on_message).set_queue_capacity(0)
    stop = False

    def _stop(*_):
        nonlocal stop
        stop = True

    signal.signal(signal.SIGINT, _stop)
    signal.signal(signal.SIGTERM, _stop)
    tty = sys.stdout.isatty()
    t_end = time.monotonic() + a.duration if a.duration > 0 else math.inf
    next_print = time.monotonic() + a.period
    fd = lc.fileno()
    while not stop and time.monotonic() < t_end:
        timeout = max(0.0, min(next_print, t_end) - time.monotonic())
        try:
            ready, _, _ = select.select([fd], [], [], timeout)
        except InterruptedError:
            continue
        if ready:
            lc.handle()
        if time.monotonic() >= next_print:
            block = mon.render()
            sys.stdout.write(("\x1b[H\x1b[2J" if tty else "---\n") + block + "\n")
            sys.stdout.flush()
            next_print += a.period
    total = sum(mon.count.values())
    print(f"monitor: {total} messages, " + ", ".join(f"{c} {n}" for c, n in mon.count.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
