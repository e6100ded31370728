"""Analysis of one run's telemetry against the paper's Sec. 4 claims (pure numpy).

Every function here takes plain arrays (time in seconds, signals in SI units)
and returns plain numbers / dicts, so the same code serves ``plot_run.py``
(log only, no design values) and ``paper_report.py`` (adds the scenario's
design values). ``extract(log)`` turns a ``lcmlog.Log`` into a ``RunData`` of
aligned arrays; nothing else reads files.

Time axis. All signals are put on the plant's simulated time, the physical
time the samples refer to: controller status rows at ``sensor_plant_utime``
(the plant time of the sensor sample the controller used; rows with -1, i.e.
hold/safe, fall back to the controller clock), plant truth rows at their
``utime``, timing rows at the controller clock. In lockstep the two clocks
coincide; in real-time mode they differ by the start-up offset only.

Sign conventions (the project's, lcm_types/README.md): errors are
``desired - actual`` (the paper's e = X_des - X). The contact force is the
force of the obstacle on the object (negative x when pushing the object back).
At rest in contact Eq. 27 reads ``Kp e + F_c = 0``.

Orientation error: from the plant truth (exact, independent of the
controller's estimator), ``theta_des - theta`` with ``theta_des`` the object's
initial angle (the first truth sample; the scenario sets 0). The object's
orientation is not controlled (pivoted grasps), so this is not an impedance
error; the controller's own ``object_angle_error_rad`` uses the same sign.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: names of the eight controlled variables X~ (lcm_types/README.md)
TASK_NAMES = ("x0", "y0", "psi0", "xE1", "yE1", "xE2", "yE2", "phi3")
#: subsystem -> indices into X~ (Eq. 22: one M_des, Kp, Kd block each)
SUBSYSTEMS = {"base": (0, 1, 2), "ee1": (3, 4), "ee2": (5, 6), "antenna": (7,)}
from mic_sffr.telemetry import telemetry_types as _tt

#: controller_status_t mode RUN (the DBC NodeState numbers)
MODE_RUN = _tt.node_states()["RUN"]
#: default threshold on |true contact force| for "in contact" [N]
CONTACT_THRESHOLD_N = 1.0
#: default averaging window for "final" and "steady" figures [s]
FINAL_WINDOW_S = 0.5
#: bounds of the output-error fit of ``fit_second_order`` (omega_n [rad/s], zeta): far outside
#: any designed impedance (omega_n 10-26 rad/s, zeta 0.8-2.6 here); a fit that ends on one is failed
FIT_OMEGA_BOUNDS = (1e-2, 1e4)
FIT_ZETA_BOUNDS = (1e-3, 1e3)


# ---------------------------------------------------------------------------------------------
# Data extraction (the only function that knows the telemetry types)
# ---------------------------------------------------------------------------------------------

@dataclass
class RunData:
    """Aligned arrays of one run. ``t`` arrays in seconds of plant time."""
    t: np.ndarray                      # controller status rows
    cycle: np.ndarray
    mode: np.ndarray
    obj_err: np.ndarray                # (n, 2) e = X_des - X [m]
    obj_err_rate: np.ndarray           # (n, 2) [m/s]
    obj_pos: np.ndarray                # (n, 2) estimate [m]
    obj_des: np.ndarray                # (n, 2) [m]
    obj_angle_err_est: np.ndarray      # (n,) controller's estimate [rad]
    task_err: np.ndarray               # (n, 8)
    task_err_rate: np.ndarray          # (n, 8)
    fc_est: np.ndarray                 # (n, 2) [N]
    sat_ctrl: np.ndarray               # (n,) int mask
    cmd: dict[str, np.ndarray]         # actuator commands after limiting
    mode_reason: np.ndarray | None = None   # (n,) REASON_* of the last mode change
    truth: dict[str, np.ndarray] | None = None      # plant truth fields + "t"
    timing: dict[str, np.ndarray] | None = None     # task timing fields + "t"
    health: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    #: q names of the robot's joints (th<a><k>, mic_sffr.plant.model.joint_tags); the paper's until
    #: the run's scenario says otherwise (joint_names)
    joint_names: tuple[str, ...] = ("th11", "th12", "th21", "th22", "th31")
    #: names of the X~ rows (task_names_of); the paper's until the run's scenario says otherwise
    task_names: tuple[str, ...] = TASK_NAMES


def task_names_of(appendages) -> tuple[str, ...]:
    """Names of the X~ rows of a robot (the controller's order, model.hpp): x0, y0, psi0, then per
    appendage in order a manipulator's xE<e>, yE<e> (e = its place among the manipulators), an
    antenna's phi<a> and a reaction wheel's rw<a> (a = its place on the base, from 1). The
    paper's robot gives TASK_NAMES. ``appendages``: anything with ``role`` (dataclasses or dicts)."""
    out, e = ["x0", "y0", "psi0"], 0
    for a, ap in enumerate(appendages, start=1):
        role = ap["role"] if isinstance(ap, dict) else ap.role
        if role == "manipulator":
            e += 1
            out += [f"xE{e}", f"yE{e}"]
        else:
            out.append(f"{'rw' if role == 'wheel' else 'phi'}{a}")
    return tuple(out)


def _run_appendages(run_dir) -> list[dict] | None:
    """The appendages of the run's resolved scenario (RUN_DIR/scenario.json); None without it."""
    import json
    p = Path(run_dir) / "scenario.json"
    return json.loads(p.read_text())["appendages"] if p.exists() else None


def task_names(run_dir) -> tuple[str, ...] | None:
    """task_names_of the run's robot (RUN_DIR/scenario.json); None without the file."""
    apps = _run_appendages(run_dir)
    return None if apps is None else task_names_of(apps)


def joint_names(run_dir) -> tuple[str, ...] | None:
    """The joints' q names of the run's robot, from its resolved scenario (RUN_DIR/scenario.json)
    by the one naming rule (mic_sffr.plant.model.joint_tags); None without the file."""
    from types import SimpleNamespace

    from mic_sffr.plant.model import joint_tags
    apps = _run_appendages(run_dir)
    if apps is None:
        return None
    robot = SimpleNamespace(appendages=[SimpleNamespace(name=a["name"], n_links=len(a["link_r_m"])) for a in apps])
    return tuple(f"th{tag}" for tag, _, _ in joint_tags(robot))


def extract(log) -> RunData:
    """RunData from a ``lcmlog.Log``; needs MIC_CONTROLLER_STATUS, uses the other
    channels when present."""
    st = log["MIC_CONTROLLER_STATUS"]
    spu = st["sensor_plant_utime"].astype(float)
    t = np.where(spu >= 0, spu, st["utime"].astype(float)) * 1e-6
    rd = RunData(
        t=t, cycle=st["cycle"], mode=st["mode"],
        obj_err=st["object_error_m"], obj_err_rate=st["object_error_rate_m_per_s"],
        obj_pos=st["object_position_m"], obj_des=st["object_desired_m"],
        obj_angle_err_est=st["object_angle_error_rad"],
        task_err=st["task_error"], task_err_rate=st["task_error_rate"],
        fc_est=st["contact_force_est_N"], sat_ctrl=st["saturation_mask"].astype(int),
        cmd={"base_force_N": st["base_force_cmd_N"], "base_torque_Nm": st["base_torque_cmd_Nm"],
             "joint_torque_Nm": st["joint_torque_cmd_Nm"]},
        mode_reason=st["mode_reason"])
    if "MIC_PLANT_TRUTH" in log:
        pt = log["MIC_PLANT_TRUTH"]
        rd.truth = dict(pt.fields)
        rd.truth["t"] = pt["utime"] * 1e-6
    if "MIC_TASK_TIMING" in log:
        tm = log["MIC_TASK_TIMING"]
        rd.timing = dict(tm.fields)
        rd.timing["t"] = tm["utime"] * 1e-6
    for ch in ("MIC_HEALTH_CONTROLLER", "MIC_HEALTH_PLANT"):
        if ch in log:
            rd.health[ch] = dict(log[ch].fields)
    return rd


#: controller saturation-mask bits (controller_status_t.saturation_mask): thrust x, y; base
#: torque; the joints from bit 3 on
SAT_THRUST, SAT_BASE_TORQUE, SAT_JOINTS = 0b011, 0b100, ~0b111


def clipped_share(sat: np.ndarray, bits: int, where: np.ndarray | None = None) -> float | None:
    """Share of the status rows (those of ``where``, default all) with any of ``bits`` set in
    the saturation mask; None when no row is selected."""
    s = np.asarray(sat, dtype=int) if where is None else np.asarray(sat, dtype=int)[where]
    return float(np.mean((s & bits) != 0)) if s.size else None


def disturbance_onset(rd: RunData) -> float | None:
    """Plant time [s] of the first truth row with a disturbance active; None without one."""
    on = np.flatnonzero(rd.truth["disturbance_active"])
    return float(rd.truth["t"][on[0]]) if on.size else None


def truth_on(rd: RunData, name: str, t: np.ndarray | None = None) -> np.ndarray:
    """A plant-truth field sampled at times ``t`` (default: the status times),
    zero-order hold (the value of the last truth sample at or before t)."""
    if rd.truth is None:
        raise KeyError("the log has no MIC_PLANT_TRUTH messages (needed for ground truth)")
    t = rd.t if t is None else t
    tt = rd.truth["t"]
    i = np.clip(np.searchsorted(tt, t, side="right") - 1, 0, len(tt) - 1)
    return rd.truth[name][i]


def rcc_deflection_in_error(t, e_ee2, e_obj, deflection, t0: float, t1: float) -> dict:
    """How much of end-effector 2's error is the RCC's deflection, over [t0, t1].

    End-effector 2 holds the object's grasp point 2 through the RCC (a spring-damper), so
    x_E2 = x_grasp2 + delta and, the desired points being rigidly offset, e_E2 = e_grasp2 + delta
    (e = desired - actual; with the object's orientation nearly constant e_grasp2 = e_G). Returns
    the peaks of |delta|, |e_G| and of the residual |e_E2 - e_G - delta| (what the deflection
    does not explain) in the window."""
    t = np.asarray(t, float)
    m = (t >= t0) & (t <= t1)
    if not m.any():
        raise ValueError(f"no sample in the window {t0}-{t1} s")
    d = np.asarray(deflection, float)[m]
    diff = np.asarray(e_ee2, float)[m] - np.asarray(e_obj, float)[m]
    return {"deflection_peak_m": float(np.max(np.abs(d))),
            "object_error_peak_m": float(np.max(np.abs(np.asarray(e_obj, float)[m]))),
            "residual_peak_m": float(np.max(np.abs(diff - d)))}


def orientation_error(rd: RunData) -> tuple[np.ndarray, np.ndarray, str]:
    """(t, theta_des - theta, source). Plant truth when logged, with theta_des
    the initial (first) truth angle; else the controller's estimate."""
    if rd.truth is not None:
        th = rd.truth["object_angle_rad"]
        return rd.truth["t"], th[0] - th, "plant truth (initial angle - angle)"
    return rd.t, rd.obj_angle_err_est, "controller estimate (initial angle - angle)"


# ---------------------------------------------------------------------------------------------
# Claims of Sec. 4
# ---------------------------------------------------------------------------------------------

def contact_onset(t, force, threshold_N: float = CONTACT_THRESHOLD_N) -> dict:
    """Contact time and axis (Sec. 4: "the contact occurs at t ~ 7.5 s along
    x-direction, so that no contact force does affect the object motion in the
    y-direction").

    ``force``: (n, 2) true contact force on the object (plant truth). Contact
    starts at the first sample whose |f_x| or |f_y| exceeds ``threshold_N``;
    the axis is the component with the larger magnitude there.
    ``other_axis_max_N`` is the largest magnitude of the other component over
    the whole run (x only: below the threshold). Returns time None when the
    force never exceeds the threshold."""
    t = np.asarray(t, float)
    f = np.asarray(force, float).reshape(len(t), -1)
    over = np.abs(f) > threshold_N
    hit = np.flatnonzero(over.any(axis=1))
    if hit.size == 0:
        return {"time_s": None, "axis": None, "index": None, "threshold_N": threshold_N,
                "other_axis_max_N": None, "peak_N": float(np.max(np.abs(f))) if f.size else 0.0}
    k = int(hit[0])
    ax = int(np.argmax(np.abs(f[k])))
    other = 1 - ax
    return {"time_s": float(t[k]), "axis": "xy"[ax], "index": k, "threshold_N": threshold_N,
            "other_axis_max_N": float(np.max(np.abs(f[:, other]))),
            "peak_N": float(np.max(np.abs(f[:, ax])))}


def error_before_after(t, e, t_contact: float | None, final_window_s: float = FINAL_WINDOW_S) -> dict:
    """An error component before and after contact (Sec. 4: "the y-component of
    the object position tracking error remains very close to zero before the
    contact, and eventually vanishes after that").

    ``max_abs_before``: max |e| for t < t_contact (the whole run without
    contact); ``max_abs_after``: max |e| for t >= t_contact; ``final``: mean of
    e over the last ``final_window_s``; ``final_abs_max``: max |e| there."""
    t = np.asarray(t, float)
    e = np.asarray(e, float)
    before = t < t_contact if t_contact is not None else np.ones_like(t, bool)
    fin = t >= t[-1] - final_window_s
    return {"max_abs_before": float(np.max(np.abs(e[before]))) if before.any() else None,
            "max_abs_after": float(np.max(np.abs(e[~before]))) if (~before).any() else None,
            "final": float(np.mean(e[fin])), "final_abs_max": float(np.max(np.abs(e[fin]))),
            "final_window_s": final_window_s}


def final_x_error_vs_obstacle(t, e_x, x_des, x_wall_m: float, edge_offset_m: float,
                              penetration_m=None, final_window_s: float = FINAL_WINDOW_S,
                              x_des_final_m: float | None = None) -> dict:
    """Final x error against the distance from the final desired x to the
    obstacle (Sec. 4: "this error smoothly converges to the distance between
    the final desired x-position and the obstacle x-position").

    Two readings of the claim, both returned:
    - ``literal``: e_x -> x_des - x_w (the object CM at the wall);
    - ``edge``: the obstacle is touched by the object's right grasp edge,
      ``edge_offset_m`` (0.2 m) right of the CM, which penetrates the wall by
      p >= 0, so the CM rests at x_w - edge_offset + p and
      e_x -> x_des - (x_w - edge_offset + p).
    ``x_des`` is the desired x over the run; "final desired x" is its value at
    the end of the run (mean over the final window; the trajectory is still
    moving there) and, if given, ``x_des_final_m`` (its t -> inf limit) is
    reported for the literal reading too."""
    t = np.asarray(t, float)
    fin = t >= t[-1] - final_window_s
    e_fin = float(np.mean(np.asarray(e_x, float)[fin]))
    xd = float(np.mean(np.asarray(x_des, float)[fin]))
    p = float(np.mean(np.asarray(penetration_m, float)[fin])) if penetration_m is not None else 0.0
    out = {"final_error_m": e_fin, "x_des_end_m": xd, "penetration_m": p,
           "literal_expected_m": xd - x_wall_m,
           "edge_expected_m": xd - (x_wall_m - edge_offset_m + p),
           "final_window_s": final_window_s}
    if x_des_final_m is not None:
        out["literal_expected_asymptote_m"] = x_des_final_m - x_wall_m
        out["edge_expected_asymptote_m"] = x_des_final_m - (x_wall_m - edge_offset_m + p)
    return out


def steady_contact_force(t, e, e_rate, force, kp: float | None = None, kd: float | None = None,
                         final_window_s: float = FINAL_WINDOW_S) -> dict:
    """Steady contact force against Kp times the steady error (Eq. 27 at rest:
    M_des e'' + Kd e' + Kp e + F_c = 0 with e'' = e' = 0 gives Kp e = -F_c).

    Means over the last ``final_window_s`` of the error e, its rate and the
    true contact force component (same axis). ``stiffness_N_per_m`` = -F_c / e
    is the measured stiffness, log only (compare with Kp). With ``kp``:
    ``kp_e_N``, ``ratio`` = -F_c / (Kp e) (1 at rest), and with ``kd`` the
    residual of Eq. 27 without the acceleration term, Kp e + Kd e' + F_c (the
    desired trajectory still moves at the end of the run)."""
    t = np.asarray(t, float)
    fin = t >= t[-1] - final_window_s
    em = float(np.mean(np.asarray(e, float)[fin]))
    er = float(np.mean(np.asarray(e_rate, float)[fin]))
    fm = float(np.mean(np.asarray(force, float)[fin]))
    out = {"error_m": em, "error_rate_m_per_s": er, "force_N": fm,
           "stiffness_N_per_m": (-fm / em) if em != 0 else None, "final_window_s": final_window_s}
    if kp is not None:
        out["kp_e_N"] = kp * em
        out["ratio"] = (-fm / (kp * em)) if em != 0 else None
        if kd is not None:
            out["eq27_residual_N"] = kp * em + kd * er + fm
    return out


def disturbance_error(t, e, t_on: float, t_end: float | None = None, pre_s: float = 0.05,
                      t_ref=None, e_ref=None) -> dict:
    """Disturbance-driven error (Eq. 39: M_des e~'' + Kd e~' + Kp e~ + U F_c =
    -M_des H~^-1 Q~_dist; at quasi-steady state e~ = -M_des H~^-1 Q~_dist / Kp,
    i.e. proportional to M_des, so two runs' ratio is the ratio of their M_des).

    ``e``: (n,) or (n, k) error. Over [t_on, t_end) (t_end: contact, or the end),
    ``peak_delta`` = max |e(t) - e(t_on-)| per component (e(t_on-): mean over
    ``pre_s`` before the onset) and ``peak_delta_norm`` of the vector; with an
    undisturbed twin run (``t_ref``, ``e_ref``, same trajectory and M_des),
    also ``peak_twin`` = max |e - e_ref| (e_ref interpolated to t)."""
    t = np.asarray(t, float)
    e = np.asarray(e, float).reshape(len(t), -1)
    t_end = t[-1] + 1.0 if t_end is None else t_end
    win = (t >= t_on) & (t < t_end)
    pre = (t >= t_on - pre_s) & (t < t_on)
    if not win.any() or not pre.any():
        raise ValueError(f"disturbance window [{t_on}, {t_end}) or the {pre_s} s before it has no samples")
    d = e[win] - e[pre].mean(axis=0)
    out = {"t_on_s": float(t_on), "t_end_s": float(min(t_end, t[-1])),
           "peak_delta": np.max(np.abs(d), axis=0).tolist(),
           "peak_delta_norm": float(np.max(np.linalg.norm(d, axis=1)))}
    if t_ref is not None and e_ref is not None:
        er = np.asarray(e_ref, float).reshape(len(t_ref), -1)
        ri = np.column_stack([np.interp(t[win], t_ref, er[:, j]) for j in range(er.shape[1])])
        dd = e[win] - ri
        out["peak_twin"] = np.max(np.abs(dd), axis=0).tolist()
        out["peak_twin_norm"] = float(np.max(np.linalg.norm(dd, axis=1)))
    return out


def orientation_stats(t, err, t_contact: float | None, final_window_s: float = 1.0) -> dict:
    """Orientation error growth and final value (Sec. 4: "The orientation error
    starting from zero grows to some amount until contact occurs and then, it
    converges to a final limited value").

    ``initial``: first sample; ``at_contact``: at the contact time;
    ``max_abs_before_contact``; ``final``: mean over the last
    ``final_window_s``; ``final_drift_rad_per_s``: slope of a line fitted over
    that window (converged: ~0)."""
    t = np.asarray(t, float)
    err = np.asarray(err, float)
    fin = t >= t[-1] - final_window_s
    out = {"initial": float(err[0]), "max_abs": float(np.max(np.abs(err))),
           "final": float(np.mean(err[fin])),
           "final_drift_rad_per_s": float(np.polyfit(t[fin], err[fin], 1)[0]) if fin.sum() > 2 else None,
           "final_window_s": final_window_s, "at_contact": None, "max_abs_before_contact": None}
    if t_contact is not None:
        k = int(np.clip(np.searchsorted(t, t_contact), 0, len(t) - 1))
        out["at_contact"] = float(err[k])
        out["max_abs_before_contact"] = float(np.max(np.abs(err[: k + 1])))
    return out


# ---------------------------------------------------------------------------------------------
# Designed impedance: fit of a second-order model (Eq. 27)
# ---------------------------------------------------------------------------------------------

def designed_impedance(m_des: float, kp: float, kd: float) -> dict:
    """Eq. 27 per axis, M_des e'' + Kd e' + Kp e = 0: omega_n = sqrt(Kp/M_des),
    zeta = Kd / (2 sqrt(Kp M_des))."""
    return {"omega_n_rad_per_s": float(np.sqrt(kp / m_des)), "zeta": float(kd / (2.0 * np.sqrt(kp * m_des)))}


def second_order_response(tau, omega_n: float, zeta: float, e0: float, v0: float, c: float = 0.0):
    """(e, e') of e'' + 2 zeta omega_n e' + omega_n^2 e = c from e(0) = e0,
    e'(0) = v0, at times ``tau`` >= 0 (closed form, any zeta > 0).

    Real arithmetic in each regime (no complex powers), and the overdamped
    roots in their cancellation-free form r1 = -omega_n / (zeta + sqrt(zeta^2 - 1)),
    r2 = -omega_n (zeta + sqrt(zeta^2 - 1)), so a large zeta gives a finite
    (slow, single-exponential) response instead of an overflow. Non-finite or
    non-positive omega_n / zeta raise ValueError."""
    tau = np.asarray(tau, float)
    if not (np.isfinite(omega_n) and np.isfinite(zeta) and omega_n > 0 and zeta > 0):
        raise ValueError(f"second_order_response: need finite omega_n > 0 and zeta > 0, got {omega_n}, {zeta}")
    w2 = omega_n * omega_n
    ess = c / w2
    x0 = e0 - ess
    if abs(zeta - 1.0) < 1e-12:                         # critically damped
        a = v0 + omega_n * x0
        ex = np.exp(-omega_n * tau)
        return ess + ex * (x0 + a * tau), ex * (a - omega_n * (x0 + a * tau))
    if zeta < 1.0:                                      # underdamped
        wd = omega_n * np.sqrt(1.0 - zeta * zeta)
        s = zeta * omega_n
        ex = np.exp(-s * tau)
        cs, sn = np.cos(wd * tau), np.sin(wd * tau)
        b = (v0 + s * x0) / wd
        e = ex * (x0 * cs + b * sn)
        v = ex * ((b * wd - s * x0) * cs - (x0 * wd + s * b) * sn)
        return ess + e, v
    q = zeta * (1.0 + np.sqrt((1.0 - 1.0 / zeta) * (1.0 + 1.0 / zeta)))   # overdamped: zeta + sqrt(zeta^2 - 1)
    r1, r2 = -omega_n / q, -omega_n * q
    B = (v0 - r1 * x0) / (r2 - r1)
    A = x0 - B
    E1, E2 = np.exp(r1 * tau), np.exp(r2 * tau)
    return ess + A * E1 + B * E2, A * r1 * E1 + B * r2 * E2


def _noise_std(x) -> float:
    """White-noise level of a smooth signal from its second differences."""
    d2 = np.diff(np.asarray(x, float), 2)
    return float(np.median(np.abs(d2)) / 0.6745 / np.sqrt(6.0)) if d2.size else 0.0


def _equation_error_fit(t, e, v, with_constant):
    dt = np.diff(t)
    integ = np.concatenate([[0.0], np.cumsum(0.5 * (e[1:] + e[:-1]) * dt)])
    cols = [e - e[0], integ] + ([t - t[0]] if with_constant else []) + [np.ones_like(t)]
    A = np.column_stack(cols)
    scale = np.max(np.abs(A), axis=0)
    scale[scale == 0] = 1.0
    sol, *_ = np.linalg.lstsq(A / scale, v - v[0], rcond=None)
    coef = sol / scale
    return coef[0], coef[1], (coef[2] if with_constant else 0.0)


def fit_second_order(t, e, e_rate, with_constant: bool = True) -> dict:
    """Fit the second-order model e'' + 2 zeta omega_n e' + omega_n^2 e = c
    (Eq. 27 per axis: omega_n^2 = Kp/M_des, 2 zeta omega_n = Kd/M_des) to one
    window of an error signal e and its rate e'.

    Method, two stages:
    1. equation error, linear: integrating the model from the window's first
       sample t0, e'(t) - e'(t0) = a1 (e(t) - e(t0)) + a0 int_t0^t e dt
       + c (t - t0) (+ an intercept for the noise of the samples at t0), by
       least squares; omega_n = sqrt(-a0), zeta = -a1 / (2 omega_n). No
       differentiation of measured data, but noise in the regressors biases it
       when a mode is weakly excited.
    2. output error, from stage 1: the closed-form response
       (``second_order_response``) with free (omega_n, zeta, e(t0), e'(t0), c)
       fitted to e and e' jointly by nonlinear least squares, each weighted by
       its white-noise level (from second differences). Unbiased under white
       measurement noise; this is the reported estimate.
    ``c`` absorbs a constant forcing (a step disturbance, Eq. 39); turn it
    off with ``with_constant=False``.

    Validity: the model is Eq. 27 with F_c = 0, so the window must have no
    contact, no actuator saturation, no change of disturbance and the law
    active (``free_response_mask``), and it must excite both modes: an
    overdamped response reduced to its slow exponential does not determine
    omega_n and zeta separately. ``rel_se_omega`` / ``rel_se_zeta`` are the
    output-error fit's standard errors relative to the estimates (from the
    Jacobian and the residual level): a conditioning figure, large when the
    window does not determine the parameters. ``r2``: fraction of the
    variance of e explained."""
    from scipy.optimize import least_squares

    t = np.asarray(t, float)
    e = np.asarray(e, float)
    v = np.asarray(e_rate, float)
    n = len(t)
    if n < 10:
        raise ValueError(f"fit window has {n} samples; need at least 10")
    a1, a0, c = _equation_error_fit(t, e, v, with_constant)
    out = {"a1": float(a1), "a0": float(a0), "c": float(c), "n": int(n),
           "t0_s": float(t[0]), "t1_s": float(t[-1]), "r2": None, "method": "output_error",
           "omega_n_rad_per_s": None, "zeta": None, "rel_se_omega": None, "rel_se_zeta": None,
           "equation_error": None, "failed": None}
    if a0 < 0 and a1 < 0:
        w_ee = float(np.sqrt(-a0))
        out["equation_error"] = {"omega_n_rad_per_s": w_ee, "zeta": float(-a1 / (2 * w_ee))}
        w_init, z_init = w_ee, float(-a1 / (2 * w_ee))
    else:
        # stage 1 failed (noise-dominated window): a generic start (not zeta = 1 exactly, where
        # the closed form's critical branch has no zeta derivative)
        w_init, z_init = 10.0, 0.7
    tau = t - t[0]
    se = max(_noise_std(e), 1e-12 * max(np.ptp(e), 1e-300))
    sv = max(_noise_std(v), 1e-12 * max(np.ptp(v), 1e-300))

    def unpack(p):
        w, z = np.exp(p[0]), np.exp(p[1])
        return w, z, p[2], p[3], (p[4] if with_constant else 0.0)

    def resid(p):
        w, z, e0, v0, cc = unpack(p)
        em, vm = second_order_response(tau, w, z, e0, v0, cc)
        return np.concatenate([(em - e) / se, (vm - v) / sv])

    lo = [np.log(FIT_OMEGA_BOUNDS[0]), np.log(FIT_ZETA_BOUNDS[0]), -np.inf, -np.inf] + ([-np.inf] if with_constant else [])
    hi = [np.log(FIT_OMEGA_BOUNDS[1]), np.log(FIT_ZETA_BOUNDS[1]), np.inf, np.inf] + ([np.inf] if with_constant else [])
    p0 = [float(np.clip(np.log(w_init), lo[0] + 1e-9, hi[0] - 1e-9)),
          float(np.clip(np.log(max(z_init, 1e-3)), lo[1] + 1e-9, hi[1] - 1e-9)), e[0], v[0]] \
        + ([c] if with_constant else [])
    try:
        with np.errstate(over="raise"):
            sol = least_squares(resid, p0, bounds=(lo, hi), method="trf", x_scale="jac", max_nfev=2000)
    except (ValueError, FloatingPointError, OverflowError, ZeroDivisionError, np.linalg.LinAlgError) as ex:
        out["failed"] = f"output-error fit raised {type(ex).__name__}: {ex}"
        return out
    if not sol.success and sol.status <= 0:
        out["failed"] = f"output-error fit did not converge: {sol.message}"
        return out
    if not np.all(np.isfinite(sol.x)):
        out["failed"] = "output-error fit returned non-finite parameters"
        return out
    for k, (name, b) in enumerate((("omega_n", FIT_OMEGA_BOUNDS), ("zeta", FIT_ZETA_BOUNDS))):
        if min(abs(sol.x[k] - lo[k]), abs(sol.x[k] - hi[k])) < 1e-6:
            out["failed"] = (f"output-error fit ran to the bound of {name} ({b[0]:g}..{b[1]:g}): "
                             "the window does not determine it")
            return out
    w, z, *_ = unpack(sol.x)
    out["omega_n_rad_per_s"], out["zeta"] = float(w), float(z)
    em, _ = second_order_response(tau, *unpack(sol.x))
    tss = float(((e - e.mean()) ** 2).sum())
    out["r2"] = 1.0 - float(((e - em) ** 2).sum()) / tss if tss > 0 else None
    dof = 2 * n - len(p0)
    try:
        J = sol.jac
        s2 = float(sol.fun @ sol.fun) / dof
        cov = np.linalg.inv(J.T @ J) * s2
        # log-parameters: their standard errors are relative errors
        out["rel_se_omega"] = float(np.sqrt(max(cov[0, 0], 0.0)))
        out["rel_se_zeta"] = float(np.sqrt(max(cov[1, 1], 0.0)))
    except np.linalg.LinAlgError:
        pass
    return out


def free_windows(t, ok, min_len_s: float = 0.2) -> list[tuple[int, int]]:
    """Index ranges [i0, i1) of contiguous samples where ``ok`` holds for at
    least ``min_len_s``: the candidate windows of ``fit_second_order``."""
    ok = np.asarray(ok, bool)
    t = np.asarray(t, float)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(int), [0]])))
    out = []
    for i0, i1 in zip(edges[::2], edges[1::2]):
        if t[i1 - 1] - t[i0] >= min_len_s:
            out.append((int(i0), int(i1)))
    return out


def free_response_mask(rd: RunData, threshold_N: float = CONTACT_THRESHOLD_N) -> np.ndarray:
    """Samples (status rows) where the error should obey the homogeneous Eq. 27
    (or Eq. 39 with a constant right-hand side): mode RUN, no actuator clipped
    (controller's and plant's saturation bits), no contact so far (true force
    below ``threshold_N`` and before the first contact: the wall's spring is
    part of the dynamics afterwards), watchdog not tripped. A change of the
    disturbance state splits the mask (the sample at the change is excluded)."""
    ok = (rd.mode == MODE_RUN) & (rd.sat_ctrl == 0)
    if rd.truth is not None:
        ok &= truth_on(rd, "saturation_mask").astype(int) == 0
        ok &= ~truth_on(rd, "watchdog_tripped").astype(bool)
        f = truth_on(rd, "contact_force_N")
        c = contact_onset(rd.t, f, threshold_N)
        if c["time_s"] is not None:
            ok &= rd.t < c["time_s"]
        dist = truth_on(rd, "disturbance_active").astype(int)
        change = np.concatenate([[False], np.diff(dist) != 0])
        ok &= ~change
    return ok


def fit_signal(t, e, e_rate, ok, min_len_s: float = 0.2, max_len_s: float = 1.5,
               min_excitation: float = 0.0) -> dict | None:
    """Fit ``fit_second_order`` over each free window (first ``max_len_s`` of
    it) and return the best-conditioned fit (smallest rel_se_omega + rel_se_zeta)
    with its candidates count, or None when no window qualifies. Windows whose
    peak-to-peak error is below ``min_excitation`` are skipped (noise only)."""
    t = np.asarray(t, float)
    best = None
    n_win = 0
    n_failed = 0
    last_failure = None
    for i0, i1 in free_windows(t, ok, min_len_s):
        i1 = int(min(i1, np.searchsorted(t, t[i0] + max_len_s, side="right")))
        if np.ptp(e[i0:i1]) <= min_excitation:
            continue
        n_win += 1
        f = fit_second_order(t[i0:i1], e[i0:i1], e_rate[i0:i1])
        if f.get("failed"):
            n_failed += 1
            last_failure = f["failed"]
            continue
        if f["omega_n_rad_per_s"] is None or f["rel_se_omega"] is None or f["rel_se_zeta"] is None:
            continue
        score = f["rel_se_omega"] + f["rel_se_zeta"]
        if best is None or score < best[0]:
            best = (score, f)
    if best is None:
        if n_failed:
            return {"failed": f"every fit failed ({n_failed} of {n_win} windows); last: {last_failure}",
                    "omega_n_rad_per_s": None, "zeta": None, "rel_se_omega": None, "rel_se_zeta": None,
                    "t0_s": None, "t1_s": None, "r2": None, "windows_tried": n_win}
        return None
    best[1]["windows_tried"] = n_win
    best[1]["windows_failed"] = n_failed
    return best[1]


def task_coordinates(rd: RunData) -> list[tuple[int, str]]:
    """(column, name) of the task coordinates this robot has: controller_status_t holds 8, and
    a robot with fewer sends NaN in the others (firmware/app/include/mic/app/cycle.hpp)."""
    return [(i, n) for i, n in enumerate(rd.task_names) if np.isfinite(rd.task_err[:, i]).any()]


def impedance_fits(rd: RunData, threshold_N: float = CONTACT_THRESHOLD_N, **kw) -> dict:
    """Per controlled variable (object x, y and the eight X~), the fitted
    omega_n and zeta of ``fit_signal`` over the free-response windows of
    ``free_response_mask``. Keys: "object_x", "object_y", TASK_NAMES."""
    ok = free_response_mask(rd, threshold_N)
    out = {}
    sig = {"object_x": (rd.obj_err[:, 0], rd.obj_err_rate[:, 0]),
           "object_y": (rd.obj_err[:, 1], rd.obj_err_rate[:, 1])}
    for i, n in task_coordinates(rd):
        if not n.startswith("rw"):      # a reaction wheel has no impedance (law.hpp task_errors)
            sig[n] = (rd.task_err[:, i], rd.task_err_rate[:, i])
    for n, (e, v) in sig.items():
        try:
            out[n] = fit_signal(rd.t, e, v, ok, **kw)
        except (ValueError, FloatingPointError, OverflowError, ZeroDivisionError, np.linalg.LinAlgError) as ex:
            # one signal's failed fit is that signal's result, never the run's
            out[n] = {"failed": f"{type(ex).__name__}: {ex}", "omega_n_rad_per_s": None, "zeta": None,
                      "rel_se_omega": None, "rel_se_zeta": None, "t0_s": None, "t1_s": None, "r2": None}
    return out


# ---------------------------------------------------------------------------------------------
# Run health
# ---------------------------------------------------------------------------------------------

def timing_stats(rd: RunData) -> dict:
    """Timing and bus-error figures of the run (task_timing_t): lateness,
    execution time, SYNC-to-last-sensor latency (mean, p99, max, ns),
    overruns, sensor timeouts, E2E failures (sum of the kinds, last cumulative
    value) and the deadline share (cycles without overrun / cycles; and the
    execution time as a share of the period)."""
    if rd.timing is None:
        return {"available": False}
    tm = rd.timing

    def st(x):
        x = np.asarray(x, float)
        x = x[x >= 0]
        if x.size == 0:
            return None
        return {"mean": float(x.mean()), "p99": float(np.percentile(x, 99)), "max": float(x.max())}

    n = len(tm["cycle"])
    last = lambda k: int(tm[k][-1]) if n else 0  # noqa: E731
    e2e_kinds = ("e2e_crc_errors_total", "e2e_counter_repeated_total", "e2e_length_errors_total",
                 "not_receiver_total")
    period = np.asarray(tm["period_ns"], float)
    share = np.asarray(tm["execution_ns"], float) / np.where(period > 0, period, np.nan)
    over = np.asarray(tm["overrun"], bool)
    return {"available": True, "cycles": n,
            "wake_lateness_ns": st(tm["wake_lateness_ns"]), "execution_ns": st(tm["execution_ns"]),
            "sync_to_last_sensor_ns": st(tm["sync_to_last_sensor_ns"]),
            "overruns": last("overruns_total"), "overrun_cycles": int(over.sum()),
            "sensor_timeouts": last("sensor_timeouts_total"), "stale_frames": last("stale_frames_total"),
            "e2e_failures": int(sum(last(k) for k in e2e_kinds)),
            "e2e_by_kind": {k: last(k) for k in e2e_kinds},
            "counter_gap": last("e2e_counter_gap_total"),
            "unknown_ids": last("unknown_id_total"),
            "telemetry_overflows": last("telemetry_overflows_total"),
            "deadline_met_share": float(1.0 - over.mean()) if n else None,
            "execution_share_of_period": st(share[np.isfinite(share)])}


def cycle_stats(cycle) -> dict:
    """Cycle counter: count, first/last, gaps (steps > 1) and non-increasing steps."""
    c = np.asarray(cycle, np.int64)
    d = np.diff(c)
    return {"cycles": int(c.size), "first": int(c[0]) if c.size else None,
            "last": int(c[-1]) if c.size else None,
            "gaps": int(np.sum(d > 1)), "non_increasing": int(np.sum(d < 1))}
