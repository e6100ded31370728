"""Synthetic telemetry logs with known answers, for the report tests.

``write_run(path, cfg)`` writes a ``telemetry.lcmlog`` (lcm.EventLog, no
network) whose signals come from the paper's ideal closed loop, per axis:

    M_des e'' + Kd e' + Kp e + U F_c = M_des d(t)          (Eq. 27 / Eq. 39)

- object x: the true contact force is the wall's spring on the object's right
  grasp edge, F_c = -k_w max(0, x + edge - x_w), x = x_des(t) - e (paper
  trajectory); integrated by RK4 at 10 kHz (pure Python floats);
- the other axes (object y, the eight X~): the same linear impedance with
  their own initial error and rate; the x axes of the base and both
  end-effectors are also driven by F_c (U_fc feeds f_x to them); solved
  exactly (free response in closed form + ZOH-discretised forced response);
- disturbance (cfg.disturbance): a step d_i on every axis once the desired
  base x reaches 1.5 m (the scenario's trigger, taken on the desired path);
- orientation: theta(t) = theta_f (1 - exp(-t / tau)), the controller's
  estimate carries a known bias so a test can tell the sources apart;
- saturation bit 0 set for the first ``sat_s`` seconds; timing with known
  overruns and E2E errors.

Returns a dict of the known answers (contact time on the fine grid, design
omega_n and zeta, and the arrays used).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.signal import cont2discrete, lfilter

from mic_sffr.telemetry import telemetry_types as tt

N_TASK = 8


@dataclass
class SynthCfg:
    m_des: float = 0.5
    kp: float = 100.0
    kd: float = 20.0
    duration_s: float = 12.0
    rate_Hz: float = 1000.0
    sub: int = 10                       # fine steps per control cycle
    x_wall_m: float = 3.1
    edge_m: float = 0.2
    k_wall_N_per_m: float = 1.0e5
    x0_obj: tuple = (-0.1791, 4.0, 0.2)   # start, travel, rate (paper Sec. 4)
    y_obj_m: float = 0.4
    x0_base: tuple = (0.025, 3.0, 0.2)
    y_base_m: float = -0.03
    trigger_base_x_m: float = 1.5
    disturbance: bool = False
    # Eq. 39 right-hand side divided by M_des, per axis [m/s^2]: (object x, object y, X~ 0..7)
    dist_accel: tuple = (-2.0, 1.5, -1.0, 0.8, 0.3, -0.6, 0.5, -0.4, 0.7, 0.2)
    # initial error and rate per axis (object x, object y, X~ 0..7)
    e0: tuple = (0.0048, 0.001, 0.0043, 0.0005, 0.0, 0.002, -0.001, 0.003, 0.0015, 0.0)
    v0: tuple = (0.8, 0.0, 0.6, 0.0, 0.0, 0.8, 0.02, 0.8, -0.02, 0.01)
    theta_final_rad: float = -0.05
    theta_tau_s: float = 3.0
    angle_est_bias_rad: float = 1.0e-3
    noise_err_m: float = 1.0e-5
    noise_rate_m_per_s: float = 1.0e-5
    sat_s: float = 0.2
    overrun_cycles: tuple = (100, 2000, 5000)
    crc_error_cycles: tuple = (3000, 3001)
    seed: int = 1
    # object y replaced by a record that drove the unbounded impedance fit's zeta to overflow:
    # e = 1 mm sin(t) + white noise, its rate independent white noise (rate and position disagree,
    # as on a loaded real-time run); None = off, else the noise seed
    fit_trap_seed: int | None = None
    extra: dict = field(default_factory=dict)


def _free(m, kp, kd, e0, v0, t):
    """Closed-form free response of m e'' + kd e' + kp e = 0: (e, e')."""
    w = math.sqrt(kp / m)
    z = kd / (2.0 * math.sqrt(kp * m))
    if abs(z - 1.0) < 1e-12:
        a = v0 + w * e0
        ex = np.exp(-w * t)
        return ex * (e0 + a * t), ex * (a - w * (e0 + a * t))
    if z < 1.0:
        wd = w * math.sqrt(1 - z * z)
        b = (v0 + z * w * e0) / wd
        ex = np.exp(-z * w * t)
        c, s = np.cos(wd * t), np.sin(wd * t)
        e = ex * (e0 * c + b * s)
        return e, -z * w * e + ex * (-e0 * wd * s + b * wd * c)
    r1 = -w * (z - math.sqrt(z * z - 1))
    r2 = -w * (z + math.sqrt(z * z - 1))
    B = (v0 - r1 * e0) / (r2 - r1)
    A = e0 - B
    return A * np.exp(r1 * t) + B * np.exp(r2 * t), A * r1 * np.exp(r1 * t) + B * r2 * np.exp(r2 * t)


def _forced(m, kp, kd, u, dt):
    """Zero-initial response (e, e') of m e'' + kd e' + kp e = m u(t), u held over each step."""
    den = [1.0, kd / m, kp / m]
    ne, de, _ = cont2discrete(([1.0], den), dt, method="zoh")
    nv, dv, _ = cont2discrete(([1.0, 0.0], den), dt, method="zoh")
    return lfilter(np.ravel(ne), de, u), lfilter(np.ravel(nv), dv, u)


def simulate(cfg: SynthCfg) -> dict:
    """The ideal closed loop on the fine grid; returns arrays at the control rate and the answers."""
    dtc = 1.0 / cfg.rate_Hz
    dt = dtc / cfg.sub
    n_f = int(round(cfg.duration_s / dt)) + 1
    tf = np.arange(n_f) * dt
    m, kp, kd = cfg.m_des, cfg.kp, cfg.kd
    xs, xa, xr = cfg.x0_obj
    bs, ba, br = cfg.x0_base
    xb_des = bs + ba * (1 - np.exp(-br * tf))
    t_on = None
    if cfg.disturbance:
        t_on = float(tf[np.argmax(xb_des >= cfg.trigger_base_x_m)])
    d_on = (tf >= t_on) if t_on is not None else np.zeros(n_f, bool)
    # object x with the wall: RK4, floats
    d_x = cfg.dist_accel[0]
    kw, xw, edge = cfg.k_wall_N_per_m, cfg.x_wall_m, cfg.edge_m

    def acc(t, e, v, d):
        x = xs + xa * (1 - math.exp(-xr * t)) - e
        p = x + edge - xw
        fc = -kw * p if p > 0 else 0.0
        return -(kd * v + kp * e + fc) / m + d, fc

    e, v = cfg.e0[0], cfg.v0[0]
    ex = np.empty(n_f)
    vx = np.empty(n_f)
    fcx = np.empty(n_f)
    for k in range(n_f):
        t = k * dt
        d = d_x if (t_on is not None and t >= t_on - 1e-12) else 0.0
        a1, fc = acc(t, e, v, d)
        ex[k], vx[k], fcx[k] = e, v, fc
        k1e, k1v = v, a1
        k2e, k2v = v + 0.5 * dt * k1v, acc(t + 0.5 * dt, e + 0.5 * dt * k1e, v + 0.5 * dt * k1v, d)[0]
        k3e, k3v = v + 0.5 * dt * k2v, acc(t + 0.5 * dt, e + 0.5 * dt * k2e, v + 0.5 * dt * k2v, d)[0]
        k4e, k4v = v + dt * k3v, acc(t + dt, e + dt * k3e, v + dt * k3v, d)[0]
        e += dt / 6 * (k1e + 2 * k2e + 2 * k3e + k4e)
        v += dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    # linear axes: object y, X~ 0..7
    lin_e = np.empty((n_f, 1 + N_TASK))
    lin_v = np.empty((n_f, 1 + N_TASK))
    contact_driven = {1 + 0, 1 + 3, 1 + 5}   # x0, xE1, xE2 (f_x of U_fc)
    for j in range(1 + N_TASK):
        fe, fv = _free(m, kp, kd, cfg.e0[1 + j], cfg.v0[1 + j], tf)
        u = cfg.dist_accel[1 + j] * d_on
        if j in contact_driven:
            u = u - fcx / m
        ge, gv = _forced(m, kp, kd, u, dt)
        lin_e[:, j], lin_v[:, j] = fe + ge, fv + gv
    over = np.abs(fcx) > 1.0
    t_contact_fine = float(tf[np.argmax(over)]) if over.any() else None
    idx = np.arange(0, n_f, cfg.sub)
    th = cfg.theta_final_rad * (1 - np.exp(-tf / cfg.theta_tau_s))
    return {"t": tf[idx], "ex": ex[idx], "vx": vx[idx], "fcx": fcx[idx], "lin_e": lin_e[idx],
            "lin_v": lin_v[idx], "theta": th[idx], "t_on": t_on, "t_contact_fine": t_contact_fine,
            "x_des": xs + xa * (1 - np.exp(-xr * tf[idx])),
            "xb_des": xb_des[idx], "d_on": d_on[idx],
            "omega_n": math.sqrt(kp / m), "zeta": kd / (2 * math.sqrt(kp * m))}


def fit_trap_record(t, seed: int):
    """(e, e') that made the unbounded output-error fit overflow (OverflowError: complex
    exponentiation, zeta -> inf): a slow 1 mm sine with white noise 1e-6, and a rate that is
    independent white noise 1e-6 (inconsistent with e)."""
    rng = np.random.default_rng(seed)
    t = np.asarray(t, float)
    return 1e-3 * np.sin(t) + rng.normal(0, 1e-6, t.size), rng.normal(0, 1e-6, t.size)


def write_run(path, cfg: SynthCfg) -> dict:
    """Simulate and write ``path`` (a .lcmlog). Returns the answers of ``simulate``."""
    import lcm

    s = simulate(cfg)
    ts = tt.types()
    rng = np.random.default_rng(cfg.seed)
    n = len(s["t"])
    noise_e = rng.normal(0, cfg.noise_err_m, (n, 1 + 1 + N_TASK))
    noise_v = rng.normal(0, cfg.noise_rate_m_per_s, (n, 1 + 1 + N_TASK))
    e_all = np.column_stack([s["ex"], s["lin_e"]]) + noise_e
    v_all = np.column_stack([s["vx"], s["lin_v"]]) + noise_v
    if cfg.fit_trap_seed is not None:
        e_all[:, 1], v_all[:, 1] = fit_trap_record(s["t"], cfg.fit_trap_seed)
    sat = (s["t"] < cfg.sat_s).astype(int)     # bit 0: base Fx clipped
    pen = np.maximum(-s["fcx"] / cfg.k_wall_N_per_m, 0.0)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    log = lcm.EventLog(str(path), "w", overwrite=True)
    over_total = crc_total = 0
    period_us = int(round(1e6 / cfg.rate_Hz))
    for k in range(n):
        tus = k * period_us
        st = ts["controller_status_t"]()
        st.utime, st.cycle, st.sensor_plant_utime = tus, k, tus
        st.mode = 0 if k == 0 else 1
        st.mode_reason = 1 if k == 0 else 0
        xd = (s["x_des"][k], cfg.y_obj_m)
        st.object_desired_m = list(xd)
        st.object_error_m = [float(e_all[k, 0]), float(e_all[k, 1])]
        st.object_error_rate_m_per_s = [float(v_all[k, 0]), float(v_all[k, 1])]
        st.object_position_m = [xd[0] - st.object_error_m[0], xd[1] - st.object_error_m[1]]
        st.object_angle_rad = float(s["theta"][k] + cfg.angle_est_bias_rad)
        st.object_angle_error_rad = -st.object_angle_rad
        st.base_desired_position_m = [float(s["xb_des"][k]), cfg.y_base_m]
        st.base_position_m = [float(s["xb_des"][k] - e_all[k, 2]), cfg.y_base_m - float(e_all[k, 3])]
        st.base_angle_rad = -float(e_all[k, 4])
        st.n_task, st.n_ee, st.n_joints = 8, 2, 5      # the paper's robot (robot-sized arrays)
        st.task_error = [float(x) for x in e_all[k, 2:]]
        st.task_error_rate = [float(x) for x in v_all[k, 2:]]
        fprev = s["fcx"][k - 1] if k else 0.0      # the estimate lags one cycle (finite difference)
        st.contact_force_est_N = [float(fprev), 0.0]
        st.ee_force_measured_N = [[1.0, 0.5], [-1.0, -0.5]]
        st.ee_force_required_N = [[1.1, 0.5], [-1.1, -0.5]]
        fx = float(np.clip(-500.0 * v_all[k, 2], -100.0, 100.0)) if sat[k] else 10.0
        st.base_force_cmd_N = [fx, 1.0]
        st.base_torque_cmd_Nm = 0.5
        st.joint_torque_cmd_Nm = [1.0, -1.0, 2.0, -2.0, 0.1]
        st.saturation_mask = int(sat[k])
        log.write_event(tus + 50, "MIC_CONTROLLER_STATUS", st.encode())

        tm = ts["task_timing_t"]()
        tm.utime, tm.cycle, tm.period_ns = tus, k, period_us * 1000
        tm.wake_lateness_ns = int(rng.exponential(20000))
        tm.execution_ns = int(1.2e6) if k in cfg.overrun_cycles else int(abs(rng.normal(150000, 20000)))
        tm.sync_to_last_sensor_ns = int(abs(rng.normal(80000, 5000)))
        tm.sensor_frames_expected = tm.sensor_frames_received = 6
        tm.overrun = k in cfg.overrun_cycles
        over_total += int(tm.overrun)
        crc_total += int(k in cfg.crc_error_cycles)
        tm.overruns_total, tm.e2e_crc_errors_total = over_total, crc_total
        log.write_event(tus + 60, "MIC_TASK_TIMING", tm.encode())

        pt = ts["plant_truth_t"]()
        pt.utime, pt.sync_cycle = tus, k
        q = [0.0] * 8
        q[0] = float(s["xb_des"][k] - s["lin_e"][k, 1])
        q[1] = cfg.y_base_m - float(s["lin_e"][k, 2])
        pt.n_q, pt.q, pt.qdot = 8, q, [0.0] * 8
        pt.n_joints, pt.joint_torque_applied_Nm = 5, [0.0] * 5
        pt.n_ee, pt.ee_force_true_N = 2, [[0.0, 0.0], [0.0, 0.0]]
        pt.object_position_m = [float(xd[0] - s["ex"][k]), float(xd[1] - s["lin_e"][k, 0])]
        pt.object_angle_rad = float(s["theta"][k])
        pt.saturation_mask = int(sat[k])
        pt.in_contact = bool(pen[k] > 0)
        pt.contact_force_N = [float(s["fcx"][k]), 0.0]
        pt.contact_penetration_m = float(pen[k])
        pt.disturbance_active = bool(s["d_on"][k])
        pt.base_force_applied_N = [fx, 1.0]
        log.write_event(tus + 40, "MIC_PLANT_TRUTH", pt.encode())
        if k % 100 == 0:
            for ch, node in (("MIC_HEALTH_CONTROLLER", 1), ("MIC_HEALTH_PLANT", 2)):
                h = ts["node_health_t"]()
                h.utime, h.node, h.peer_state, h.bus_load_percent = tus, node, 1, 12.5
                log.write_event(tus + 70, ch, h.encode())
    log.close()
    s.update({"n": n, "e_all": e_all, "v_all": v_all, "penetration": pen, "overruns": over_total,
              "crc_errors": crc_total, "sat_s": cfg.sat_s})
    return s
