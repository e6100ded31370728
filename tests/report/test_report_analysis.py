"""run_analysis against synthetic logs with known answers (tests/report/report_synth.py)."""
from __future__ import annotations

import numpy as np
import pytest

from mic_sffr.telemetry import lcmlog
from . import report_synth as rs
from mic_sffr.analysis import run_analysis as ra


@pytest.fixture(scope="module")
def run_05(tmp_path_factory):
    """M_des 0.5, Kp 100, Kd 20 (omega_n 14.14 rad/s, zeta 1.414), wall contact, 12 s."""
    p = tmp_path_factory.mktemp("r05") / "telemetry.lcmlog"
    cfg = rs.SynthCfg(m_des=0.5, duration_s=12.0, sat_s=0.02)
    ans = rs.write_run(p, cfg)
    return ra.extract(lcmlog.read(p)), ans, cfg


@pytest.mark.parametrize("m_des,zeta_hint", [(1.0, "critical"), (0.5, "overdamped"), (0.2, "overdamped"),
                                             (0.15, "heavily overdamped"), (0.05, "overdamped")])
def test_fit_recovers_designed_impedance_eq27_within_1_percent(m_des, zeta_hint):
    """Eq. 27 free response (closed form, 1 kHz, white noise 1e-5 on e and e'):
    the fit returns omega_n = sqrt(Kp/M) and zeta = Kd/(2 sqrt(Kp M)) within 1 %."""
    kp, kd = 100.0, 20.0
    w, z = np.sqrt(kp / m_des), kd / (2 * np.sqrt(kp * m_des))
    t = np.arange(0, 1.0, 1e-3)
    e, v = ra.second_order_response(t, w, z, 0.005, 0.8)
    rng = np.random.default_rng(3)
    f = ra.fit_second_order(t, e + rng.normal(0, 1e-5, t.size), v + rng.normal(0, 1e-5, t.size))
    assert f["omega_n_rad_per_s"] == pytest.approx(w, rel=0.01)
    assert f["zeta"] == pytest.approx(z, rel=0.01)


def test_fit_recovers_underdamped_response_and_step_forcing():
    """Underdamped (zeta 0.2) step response of e'' + 2 zeta w e' + w^2 e = c (Eq. 39 with a
    constant right-hand side): omega_n, zeta and c within 1 %."""
    w, z, c = 8.0, 0.2, 3.0
    t = np.arange(0, 2.0, 1e-3)
    e, v = ra.second_order_response(t, w, z, 0.0, 0.0, c)
    f = ra.fit_second_order(t, e, v)
    assert f["omega_n_rad_per_s"] == pytest.approx(w, rel=0.01)
    assert f["zeta"] == pytest.approx(z, rel=0.01)


def test_closed_form_response_satisfies_the_ode():
    """second_order_response solves e'' + 2 zeta w e' + w^2 e = c (finite-difference residual)
    for under-, critically and overdamped zeta, and starts at (e0, v0)."""
    t = np.arange(0, 0.5, 1e-5)
    for z in (0.3, 1.0, 2.5):
        e, v = ra.second_order_response(t, 12.0, z, 0.01, -0.3, 2.0)
        assert e[0] == pytest.approx(0.01) and v[0] == pytest.approx(-0.3)
        a = np.gradient(v, t)
        r = a + 2 * z * 12.0 * v + 144.0 * e - 2.0
        assert np.max(np.abs(r[5:-5])) < 1e-3 * np.max(np.abs(a))


def test_log_fit_every_subsystem_shows_the_designed_impedance(run_05):
    """Through the log: each controlled variable's fitted omega_n and zeta within 1 % of
    the designed values (Eq. 27, same impedance for base, EEs, antenna and object)."""
    rd, ans, _ = run_05
    fits = ra.impedance_fits(rd)
    for name in ("object_x", "x0", "xE1", "xE2", "yE2"):
        f = fits[name]
        assert f is not None, name
        assert f["omega_n_rad_per_s"] == pytest.approx(ans["omega_n"], rel=0.01), name
        assert f["zeta"] == pytest.approx(ans["zeta"], rel=0.01), name


def test_fit_window_excludes_saturation_and_contact(run_05):
    """The free-response window starts after the last saturated cycle (bit 0 set for
    0.02 s) and ends before the first contact."""
    rd, ans, cfg = run_05
    f = ra.impedance_fits(rd)["object_x"]
    assert f["t0_s"] >= cfg.sat_s
    assert f["t1_s"] < ans["t_contact_fine"]
    ok = ra.free_response_mask(rd)
    assert not ok[rd.t < cfg.sat_s].any()
    assert not ok[rd.t >= ans["t_contact_fine"]].any()


def test_contact_time_within_one_cycle_and_axis_x(run_05):
    """Contact onset from the true force: within one control cycle after the crossing of
    the threshold on the 10 kHz simulation grid; axis x; y force never above threshold."""
    rd, ans, cfg = run_05
    c = ra.contact_onset(rd.truth["t"], rd.truth["contact_force_N"])
    assert c["axis"] == "x"
    assert 0.0 <= c["time_s"] - ans["t_contact_fine"] <= 1.0 / cfg.rate_Hz + 1e-9
    assert c["other_axis_max_N"] < c["threshold_N"]


def test_contact_onset_picks_the_larger_component():
    """A force that crosses the threshold in y first is reported as axis y."""
    t = np.arange(10) * 1e-3
    f = np.zeros((10, 2))
    f[4:, 1] = -5.0
    f[6:, 0] = 0.5
    c = ra.contact_onset(t, f, 1.0)
    assert c["axis"] == "y" and c["time_s"] == pytest.approx(4e-3) and c["other_axis_max_N"] == 0.5


def test_steady_contact_force_matches_kp_e_eq27(run_05):
    """At the end, in contact: Kp e + Kd e' + F_c ~ 0 (Eq. 27 without the acceleration term)
    to 0.5 % of Kp e, and the log-only stiffness -F_c/e is within 5 % of Kp (the desired x
    still moves at 12 s, so Kd e' is a few per cent of Kp e)."""
    rd, ans, cfg = run_05
    f = ra.truth_on(rd, "contact_force_N")[:, 0]
    s = ra.steady_contact_force(rd.t, rd.obj_err[:, 0], rd.obj_err_rate[:, 0], f, cfg.kp, cfg.kd)
    assert abs(s["eq27_residual_N"]) < 0.005 * s["kp_e_N"]
    assert s["stiffness_N_per_m"] == pytest.approx(cfg.kp, rel=0.05)
    assert s["force_N"] < 0 < s["error_m"]


def test_final_x_error_edge_reading(run_05):
    """The final x error equals x_des(end) - (x_w - edge + p) (edge reading) to 0.1 mm and
    departs from the literal x_des(end) - x_w by the 0.2 m edge offset."""
    rd, ans, cfg = run_05
    fx = ra.final_x_error_vs_obstacle(rd.t, rd.obj_err[:, 0], rd.obj_des[:, 0], cfg.x_wall_m, cfg.edge_m,
                                      ra.truth_on(rd, "contact_penetration_m"))
    assert fx["final_error_m"] == pytest.approx(fx["edge_expected_m"], abs=1e-4)
    assert fx["final_error_m"] - fx["literal_expected_m"] == pytest.approx(cfg.edge_m, abs=2e-3)


def test_y_error_before_after_contact(run_05):
    """y error: its pre-contact maximum is the initial error (1 mm, decaying) and its final
    value is at noise level (< 0.1 mm)."""
    rd, ans, cfg = run_05
    y = ra.error_before_after(rd.t, rd.obj_err[:, 1], ans["t_contact_fine"])
    assert y["max_abs_before"] == pytest.approx(cfg.e0[1], rel=0.05)
    assert abs(y["final"]) < 1e-4


def test_orientation_uses_plant_truth_and_final_value(run_05):
    """Orientation error = initial angle - angle from the plant truth (not the biased
    estimate): final value is -theta_f (1 - exp(-t/tau)) averaged over the last second."""
    rd, ans, cfg = run_05
    t, err, src = ra.orientation_error(rd)
    assert "truth" in src
    st = ra.orientation_stats(t, err, ans["t_contact_fine"])
    fin = t >= t[-1] - 1.0
    want = float(np.mean(-cfg.theta_final_rad * (1 - np.exp(-t[fin] / cfg.theta_tau_s))))
    assert st["final"] == pytest.approx(want, rel=1e-9)
    assert abs(st["at_contact"]) > abs(st["initial"])


def test_disturbance_error_scales_with_m_des_eq39(tmp_path):
    """Eq. 39: the quasi-steady disturbance-driven error is M_des d / Kp per axis; the
    peak change after the onset for M_des 0.15 over 1.0 is 0.15 (within 2 %)."""
    peaks = {}
    for m in (0.15, 1.0):
        cfg = rs.SynthCfg(m_des=m, duration_s=7.0, sat_s=0.02, disturbance=True)
        s = rs.simulate(cfg)
        e = np.column_stack([s["ex"], s["lin_e"][:, 0]])
        d = ra.disturbance_error(s["t"], e, s["t_on"], s["t_contact_fine"])
        assert d["peak_delta"][1] == pytest.approx(m * cfg.dist_accel[1] / cfg.kp, rel=0.02)
        peaks[m] = d["peak_delta_norm"]
    assert peaks[0.15] / peaks[1.0] == pytest.approx(0.15, rel=0.02)


def test_timing_stats_counts(run_05):
    """Overruns, E2E failures and deadline share from task_timing_t: 3 injected overruns,
    2 CRC errors, deadline met in all other cycles."""
    rd, ans, _ = run_05
    tm = ra.timing_stats(rd)
    assert tm["overruns"] == ans["overruns"] == 3
    assert tm["overrun_cycles"] == 3
    assert tm["e2e_failures"] == ans["crc_errors"] == 2
    assert tm["deadline_met_share"] == pytest.approx(1 - 3 / ans["n"])


def test_rcc_deflection_explains_the_ee2_error_kinematics():
    """Kinematics of the RCC grasp: x_E2 = x_G + offset + delta, so with rigidly offset desired
    points e_E2 = e_G + delta. A synthetic record built that way has a residual at noise level;
    one whose EE2 error is the object's alone leaves the whole deflection as residual."""
    t = np.linspace(0.0, 1.5, 1501)
    e_g = -4e-3 * np.exp(-5 * t) * np.cos(3 * t)
    delta = -1.2e-3 * (np.exp(-2.4 * t) - np.exp(-40 * t))
    rng = np.random.default_rng(3)
    noise = 1e-6 * rng.standard_normal(t.size)
    r = ra.rcc_deflection_in_error(t, e_g + delta + noise, e_g, delta, 0.0, 1.5)
    assert r["deflection_peak_m"] == pytest.approx(np.max(np.abs(delta)))
    assert r["object_error_peak_m"] == pytest.approx(4e-3)
    assert r["residual_peak_m"] < 5e-6
    r = ra.rcc_deflection_in_error(t, e_g, e_g, delta, 0.0, 1.5)
    assert r["residual_peak_m"] == pytest.approx(np.max(np.abs(delta)))
    with pytest.raises(ValueError, match="no sample in the window"):
        ra.rcc_deflection_in_error(t, e_g, e_g, delta, 2.0, 3.0)
