#!/usr/bin/env python3
"""Plots and key figures of one run, from its telemetry log alone.

    python -m mic_sffr.report.plot_run RUN_DIR [--log NAME] [--contact-threshold N]

Reads only ``RUN_DIR/telemetry.lcmlog`` (through mic_sffr/telemetry/lcmlog.py; no scenario
file, no other file of the run) and writes into RUN_DIR:

- ``errors.png``     the paper's figure panels: left column the object
  (a) position tracking error x, y, (b) error rates, (c) orientation error
  (plant truth, initial angle - angle; the controller's estimate dashed);
  right column the base and end-effector errors X~ (positions, rates, angles)
- ``contact.png``    contact force, estimated (controller, Eq. 28) vs true (plant)
- ``actuators.png``  actuator commands after limiting, the plant's applied
  forces, and the clip level seen in the log (|command| where its saturation
  bit is set; the limits themselves are in the scenario, which this tool
  does not read)
- ``timing.png``     wake-up lateness, execution time and SYNC-to-last-sensor
  histograms, execution time per cycle
- ``summary.json``   key figures (see ``summarize``)

and prints where they are. Exit status 1 with a message naming the file when
the log is missing or has no controller status.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from mic_sffr.telemetry import lcmlog
from mic_sffr.analysis import obstacle_reach
from mic_sffr.analysis import run_analysis as ra
from mic_sffr.telemetry import telemetry_types as tt

LOG_NAME = "telemetry.lcmlog"
AXES = "xy"


def _stat(x, t=None, final_window_s: float = ra.FINAL_WINDOW_S) -> dict:
    x = np.asarray(x, float)
    out = {"max_abs": float(np.max(np.abs(x))), "final": float(x[-1])}
    if t is not None:
        t = np.asarray(t, float)
        fin = t >= t[-1] - final_window_s
        out["final"] = float(np.mean(x[fin]))
    return out


def summarize(rd: ra.RunData, log, threshold_N: float = ra.CONTACT_THRESHOLD_N) -> dict:
    """Key figures of a run, log only (no design values).

    ``final`` values are means over the last ``final_window_s`` (0.5 s);
    ``contact`` from the true contact force (plant truth), threshold
    ``threshold_N``; ``steady_contact`` over the final window (in contact at
    the end only); ``impedance_fit`` per controlled variable (run_analysis.
    impedance_fits); timing from MIC_TASK_TIMING."""
    t = rd.t
    s: dict = {"log": str(log.path), "channels": {c: log[c].n for c in sorted(log.channels)},
               "undecodable": dict(log.undecodable),
               "duration_s": float(t[-1] - t[0]) if len(t) > 1 else 0.0,
               "cycles": ra.cycle_stats(rd.cycle), "final_window_s": ra.FINAL_WINDOW_S,
               "modes": {_mode_name(m): int(np.sum(rd.mode == m)) for m in np.unique(rd.mode)}}
    s["mode_changes"] = mode_changes(rd)
    s["object_error_m"] = {a: _stat(rd.obj_err[:, i], t) for i, a in enumerate(AXES)}
    s["object_error_rate_m_per_s"] = {a: _stat(rd.obj_err_rate[:, i], t) for i, a in enumerate(AXES)}
    s["task_error"] = {n: _stat(rd.task_err[:, i], t) for i, n in ra.task_coordinates(rd)}
    to, eo, src = ra.orientation_error(rd)
    c = None
    if rd.truth is not None:
        c = ra.contact_onset(rd.truth["t"], rd.truth["contact_force_N"], threshold_N)
    s["contact"] = c if c is not None else {"time_s": None, "note": "no MIC_PLANT_TRUTH in the log"}
    tc = c["time_s"] if c else None
    s["orientation_error_rad"] = dict(ra.orientation_stats(to, eo, tc), source=src)
    s["object_y_error_before_after_contact_m"] = ra.error_before_after(t, rd.obj_err[:, 1], tc)
    if rd.truth is not None and rd.truth["in_contact"][-1]:
        ax = "xy".index(c["axis"]) if c and c["axis"] else 0
        f = ra.truth_on(rd, "contact_force_N")[:, ax]
        s["steady_contact"] = dict(ra.steady_contact_force(t, rd.obj_err[:, ax], rd.obj_err_rate[:, ax], f),
                                   axis="xy"[ax],
                                   penetration_m=float(np.mean(rd.truth["contact_penetration_m"][
                                       rd.truth["t"] >= rd.truth["t"][-1] - ra.FINAL_WINDOW_S])))
    else:
        s["steady_contact"] = None
    if rd.truth is not None:
        fc_true = ra.truth_on(rd, "contact_force_N")
        d = rd.fc_est - fc_true
        s["contact_force_estimate_error_N"] = {"rms": np.sqrt(np.mean(d ** 2, axis=0)).tolist(),
                                               "max_abs": np.max(np.abs(d), axis=0).tolist()}
        s["disturbance_onset_s"] = ra.disturbance_onset(rd)
    s["saturation_share"] = {n: float(np.mean((rd.sat_ctrl >> b) & 1))
                             for b, n in enumerate(("Fx", "Fy", "base_torque") + rd.joint_names)}
    if tc is not None:
        after = rd.t >= tc
        s["saturation_share_after_contact"] = {
            name: float(np.mean((rd.sat_ctrl[after] & bits) != 0)) if after.any() else None
            for name, bits in (("thrust", ra.SAT_THRUST), ("base_torque", ra.SAT_BASE_TORQUE),
                               ("joints", ra.SAT_JOINTS))}
    else:
        s["saturation_share_after_contact"] = None
    s["impedance_fit"] = _impedance_summary(rd, threshold_N)
    tm = ra.timing_stats(rd)
    s["timing"] = tm
    for k in ("overruns", "e2e_failures", "sensor_timeouts", "deadline_met_share", "telemetry_overflows"):
        s[k] = tm.get(k)
    return s


def _mode_name(m) -> str:
    names = {v: k for k, v in tt.node_states().items()}
    return names.get(int(m), str(int(m)))


def mode_changes(rd: ra.RunData, limit: int = 20) -> list[dict]:
    """The controller's mode changes, in order: plant time, the new mode by name, the reason
    (REASON_* by name) and, for an entry into safe, the errors of the last cycle before it (the
    object error, the task errors X~ and the base rate of the plant truth): what the supervisor
    judged. At most ``limit`` changes (a bus that flaps between run and hold makes thousands)."""
    reasons = tt.mode_reasons()
    m = np.asarray(rd.mode, int)
    idx = np.flatnonzero(np.diff(m) != 0) + 1
    out = []
    for i in idx[:limit]:
        ch = {"t_s": float(rd.t[i]), "mode": _mode_name(m[i]),
              "reason": reasons.get(int(rd.mode_reason[i]), str(int(rd.mode_reason[i])))
              if rd.mode_reason is not None else None}
        if ch["mode"] == "SAFE":
            ch["before"] = {"object_error_m": [float(v) for v in rd.obj_err[i - 1]],
                            "task_error": [float(v) for v in rd.task_err[i - 1]]}
            if rd.truth is not None and len(rd.truth["t"]):
                k = int(np.clip(np.searchsorted(rd.truth["t"], rd.t[i - 1]), 0, len(rd.truth["t"]) - 1))
                ch["before"]["base_rate_rad_per_s"] = float(rd.truth["qdot"][k][2])
        out.append(ch)
    if len(idx) > limit:
        out.append({"more": int(len(idx) - limit)})
    return out


def _impedance_summary(rd: ra.RunData, threshold_N: float) -> dict:
    """Per controlled variable the fitted omega_n / zeta (run_analysis.impedance_fits); a fit
    that fails is reported as failed (its "failed" key says why) and never takes the run's
    other figures down."""
    keys = ("omega_n_rad_per_s", "zeta", "rel_se_omega", "rel_se_zeta", "t0_s", "t1_s", "r2", "failed")
    try:
        fits = ra.impedance_fits(rd, threshold_N)
    except Exception as ex:  # noqa: BLE001 - any analysis failure is reported, not raised
        return {"failed": f"impedance fits raised {type(ex).__name__}: {ex}"}
    return {k: (None if f is None else {q: f.get(q) for q in keys}) for k, f in fits.items()}


# ---------------------------------------------------------------------------------------------
# Figures
# ---------------------------------------------------------------------------------------------

def is_lockstep(rd: ra.RunData) -> bool:
    """A lockstep run: the controller logs wake-up lateness 0 in every cycle (task_timing_t:
    "lockstep: 0"); a real-time run has clock_nanosleep jitter in some."""
    if rd.timing is None or not len(rd.timing["wake_lateness_ns"]):
        return False
    return bool(np.all(np.asarray(rd.timing["wake_lateness_ns"]) == 0))


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _mark_contact(ax, tc):
    if tc is not None:
        ax.axvline(tc, color="0.5", lw=0.8, ls=":")


def spans(t: np.ndarray, mask: np.ndarray) -> list[tuple[float, float]]:
    """The time spans [t0, t1] where ``mask`` holds (t1: the first sample after the span, or the
    last sample)."""
    m = np.asarray(mask, bool)
    if not m.any():
        return []
    d = np.diff(np.concatenate(([0], m.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return [(float(t[a]), float(t[min(b, len(t) - 1)])) for a, b in zip(starts, ends)]


#: the modes shaded on every time plot, with their colours
SHADED_MODES = (("HOLD", "gold"), ("SAFE", "tab:red"))
SHADE_NOTE = "shaded: hold (yellow), safe (red)"


def _shade_modes(ax, rd: ra.RunData) -> None:
    states = tt.node_states()
    for name, colour in SHADED_MODES:
        for t0, t1 in spans(rd.t, np.asarray(rd.mode) == states[name]):
            ax.axvspan(t0, t1, color=colour, alpha=0.15, lw=0)


def error_panels(axs, rd: ra.RunData, tc, title: str | None = None, subsystems: bool = True):
    """Fill a column (3 axes) with the paper's panels a) b) c) for the object;
    and, when ``axs`` has a second column, the X~ errors beside them."""
    col = axs[:, 0] if axs.ndim == 2 else axs
    t = rd.t
    for i, a in enumerate(AXES):
        col[0].plot(t, rd.obj_err[:, i], label=f"e_{a}")
        col[1].plot(t, rd.obj_err_rate[:, i], label=f"de_{a}/dt")
    to, eo, src = ra.orientation_error(rd)
    col[2].plot(to, eo, label="truth")
    col[2].plot(t, rd.obj_angle_err_est, ls="--", lw=0.8, label="estimate")
    col[0].set_ylabel("object position error [m]")
    col[1].set_ylabel("error rate [m/s]")
    col[2].set_ylabel("orientation error [rad]")
    col[2].set_xlabel("t [s]")
    if title:
        col[0].set_title(title)
    for k, ax in enumerate(col):
        _mark_contact(ax, tc)
        _shade_modes(ax, rd)
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=7, loc="best")
        ax.text(0.01, 0.92, "abc"[k] + ")", transform=ax.transAxes, fontsize=8, va="top")
    if axs.ndim == 2 and axs.shape[1] > 1 and subsystems:
        c2 = axs[:, 1]
        have = dict(ra.task_coordinates(rd))
        for i in (0, 1, 3, 4, 5, 6):
            if i in have:
                c2[0].plot(t, rd.task_err[:, i], lw=0.9, label=have[i])
                c2[1].plot(t, rd.task_err_rate[:, i], lw=0.9, label=have[i])
        for i in (2, 7):
            if i in have:
                c2[2].plot(t, rd.task_err[:, i], lw=0.9, label=have[i])
        c2[0].set_ylabel("base / EE position error [m]")
        c2[1].set_ylabel("rate [m/s]")
        c2[2].set_ylabel("base / antenna angle error [rad]")
        c2[2].set_xlabel("t [s]")
        for ax in c2:
            _mark_contact(ax, tc)
            _shade_modes(ax, rd)
            ax.grid(True, lw=0.3)
            ax.legend(fontsize=6, ncol=3, loc="best")


def plot_all(rd: ra.RunData, s: dict, out: Path) -> list[Path]:
    plt = _plt()
    tc = s["contact"].get("time_s") if s.get("contact") else None
    files = []

    fig, axs = plt.subplots(4, 2, figsize=(12, 11.5), sharex=True)
    error_panels(axs[:3], rd, tc, title="object (controller estimate)")
    axs[0, 1].set_title("base and end-effectors, X~ errors")
    for ax in axs[2]:
        ax.set_xlabel("")
    # the object's position itself: desired, the controller's estimate, and the plant's truth,
    # which goes on where the estimates stop (safe: the law no longer runs)
    for i, a in enumerate(AXES):
        ax = axs[3, i]
        ax.plot(rd.t, rd.obj_des[:, i], lw=0.9, ls="--", label=f"{a}_des")
        ax.plot(rd.t, rd.obj_pos[:, i], lw=0.9, label=f"{a} (estimate)")
        if rd.truth is not None:
            ax.plot(rd.truth["t"], np.asarray(rd.truth["object_position_m"])[:, i], lw=0.7, label=f"{a} (truth)")
        ax.set_ylabel(f"object {a}_G [m]")
        ax.set_xlabel("t [s]")
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=7, loc="best")
        _mark_contact(ax, tc)
        _shade_modes(ax, rd)
    fig.suptitle(f"tracking errors ({out.name}); dotted: contact; {SHADE_NOTE}")
    fig.tight_layout()
    files.append(out / "errors.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)

    fig, axs = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for i, a in enumerate(AXES):
        axs[i].plot(rd.t, rd.fc_est[:, i], lw=0.8, label="estimate (Eq. 28)")
        if rd.truth is not None:
            axs[i].plot(rd.truth["t"], rd.truth["contact_force_N"][:, i], lw=0.8, label="true (plant)")
        axs[i].set_ylabel(f"F_c,{a} [N]")
        axs[i].grid(True, lw=0.3)
        axs[i].legend(fontsize=7)
        _mark_contact(axs[i], tc)
        _shade_modes(axs[i], rd)
    axs[-1].set_xlabel("t [s]")
    fig.suptitle(f"contact force on the object; {SHADE_NOTE}")
    fig.tight_layout()
    files.append(out / "contact.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)

    fig, axs = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    groups = [("base thrust (body) [N]", rd.cmd["base_force_N"], (0, 1), ("Fx", "Fy"), "base_force_applied_N"),
              ("base torque [N m]", rd.cmd["base_torque_Nm"][:, None], (2,), ("tau0",), "base_torque_applied_Nm"),
              ("joint torques [N m]", rd.cmd["joint_torque_Nm"], tuple(3 + j for j in range(len(rd.joint_names))),
               rd.joint_names, "joint_torque_applied_Nm")]
    for ax, (lab, cmd, bits, names, truth_key) in zip(axs, groups):
        for j, (b, n) in enumerate(zip(bits, names)):
            line, = ax.plot(rd.t, cmd[:, j], lw=0.8, label=f"{n} cmd")
            if rd.truth is not None:
                ap = np.asarray(rd.truth[truth_key]).reshape(len(rd.truth["t"]), -1)[:, j]
                ax.plot(rd.truth["t"], ap, lw=0.6, ls="--", color=line.get_color(), label=f"{n} applied")
            clipped = ((rd.sat_ctrl >> b) & 1).astype(bool)
            if clipped.any():
                lim = float(np.max(np.abs(cmd[clipped, j])))
                ax.axhline(lim, color=line.get_color(), lw=0.6, ls=":")
                ax.axhline(-lim, color=line.get_color(), lw=0.6, ls=":")
        group_clipped = np.zeros(len(rd.t), bool)
        for b in bits:
            group_clipped |= ((rd.sat_ctrl >> b) & 1).astype(bool)
        for t0, t1 in spans(rd.t, group_clipped):
            ax.axvspan(t0, t1, color="0.6", alpha=0.25, lw=0)
        _shade_modes(ax, rd)
        ax.set_ylabel(lab)
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=6, ncol=4)
    axs[-1].set_xlabel("t [s]")
    fig.suptitle("actuator commands after limiting; dotted: clip level seen in the log; grey: a command of the "
                 f"group clipped; {SHADE_NOTE}", fontsize=10)
    fig.tight_layout()
    files.append(out / "actuators.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)

    fig, axs = plt.subplots(2, 2, figsize=(11, 7))
    if rd.timing is not None:
        tm = rd.timing
        lockstep = is_lockstep(rd)
        for ax, key, lab in ((axs[0, 0], "wake_lateness_ns", "wake-up lateness [us]"),
                             (axs[0, 1], "execution_ns", "execution time [us]"),
                             (axs[1, 0], "sync_to_last_sensor_ns", "SYNC to last sensor [us]")):
            if lockstep and key != "execution_ns":
                # lockstep: the controller waits for the plant's frames, no wall-clock deadline;
                # these figures measure the host's load, not the loop
                ax.text(0.5, 0.5, f"{lab.split(' [')[0]}: not shown\n(lockstep run: the cycle waits for the\n"
                        "plant, no wall-clock deadline; this\nwould measure the host's load)",
                        ha="center", va="center", transform=ax.transAxes, fontsize=9, color="0.3")
                ax.set_xticks([])
                ax.set_yticks([])
                continue
            x = np.asarray(tm[key], float)
            x = x[x >= 0] * 1e-3
            if x.size:
                ax.hist(x, bins=60, log=True)
            ax.set_xlabel(lab)
            ax.set_ylabel("cycles")
            ax.grid(True, lw=0.3)
        axs[0, 1].axvline(float(tm["period_ns"][0]) * 1e-3, color="r", lw=0.8, label="period")
        axs[0, 1].legend(fontsize=7)
        axs[1, 1].plot(tm["t"], np.asarray(tm["execution_ns"]) * 1e-3, lw=0.5)
        ov = np.asarray(tm["overrun"], bool)
        axs[1, 1].plot(tm["t"][ov], np.asarray(tm["execution_ns"])[ov] * 1e-3, "rx", label="overrun")
        axs[1, 1].set_xlabel("t [s]")
        axs[1, 1].set_ylabel("execution [us]")
        axs[1, 1].legend(fontsize=7)
        axs[1, 1].grid(True, lw=0.3)
        fig.suptitle(("LOCKSTEP run (wall-clock figures are the host's, not the loop's): " if lockstep else "timing: ")
                     + f"overruns {s['overruns']}, E2E failures {s['e2e_failures']}, "
                     f"task deadline (no overrun) met in {100 * (s['deadline_met_share'] or 0):.3f} % of cycles; "
                     f"sensor timeouts {s['sensor_timeouts']}")
    else:
        fig.suptitle("timing: no MIC_TASK_TIMING in the log")
    fig.tight_layout()
    files.append(out / "timing.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)
    return files


def _json_default(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.bool_,)):
        return bool(o)
    raise TypeError(f"not JSON serialisable: {type(o)}")


def run(run_dir, log_name: str = LOG_NAME, threshold_N: float = ra.CONTACT_THRESHOLD_N) -> dict:
    run_dir = Path(run_dir)
    log = lcmlog.read(run_dir / log_name)
    if "MIC_CONTROLLER_STATUS" not in log:
        raise ValueError(f"{run_dir / log_name}: no MIC_CONTROLLER_STATUS messages; nothing to plot")
    rd = ra.extract(log)
    rd.joint_names = ra.joint_names(run_dir) or rd.joint_names
    rd.task_names = ra.task_names(run_dir) or rd.task_names
    s = summarize(rd, log, threshold_N)
    s["past_obstacle"] = obstacle_reach.for_run(run_dir, log["MIC_PLANT_TRUTH"] if "MIC_PLANT_TRUTH" in log else None)
    files = plot_all(rd, s, run_dir)
    s["figures"] = [f.name for f in files]
    (run_dir / "summary.json").write_text(json.dumps(s, indent=2, default=_json_default) + "\n")
    return {"files": files + [run_dir / "summary.json"], "summary": s}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", help="run folder containing telemetry.lcmlog")
    ap.add_argument("--log", default=LOG_NAME, help=f"log file name inside RUN_DIR (default {LOG_NAME})")
    ap.add_argument("--contact-threshold", type=float, default=ra.CONTACT_THRESHOLD_N,
                    help="|true contact force| above which the object is in contact [N]")
    a = ap.parse_args(argv)
    try:
        r = run(a.run_dir, a.log, a.contact_threshold)
    except (FileNotFoundError, ValueError, KeyError) as e:
        print(f"plot_run: {e}", file=sys.stderr)
        return 1
    for f in r["files"]:
        print(f"wrote {f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
