"""make run's end-of-run verdict (mic_sffr/stack/run_stack.py realtime_verdict): a real-time run whose
sensor frames missed the deadline in more than 10 % of the cycles says so, with the measured
figures and what to do; a run that kept the deadline, or a lockstep run, says nothing. Every run
ends with one verdict line (run_verdict): final mode and its reason, deadline share, final object
error, clipped sensor frames; then the control lines (control_lines): contact, Eq. 27 at rest,
clipping after contact, the object's attitude, and each entry into safe with the bound it crossed."""
import pytest

from mic_sffr.stack.run_stack import DEADLINE_SHARE_OK, control_lines, cpu_load, realtime_verdict, run_verdict

CTL = {"deadline_share_met": 0.185, "final_mode": "safe", "overruns": 7119, "sensor_timeouts": 9993,
       "period_s": 0.001, "lateness_us": {"p50": 115, "p99": 1247},
       "sync_to_last_sensor_us": {"p50": 1008, "p99": 2402}}
PLANT = {"cpu_per_sync_ms": 1.09, "sync_to_sensors_us": {"p50": 61, "p99": 98}, "realtime_lag_max_ms": 6.7}


def test_missed_deadline_is_reported_with_its_figures():
    lines = realtime_verdict("realtime", CTL, PLANT)
    text = "\n".join(lines)
    assert lines[0].startswith("WARNING") and "18.5%" in lines[0] and "final mode safe" in lines[0]
    assert "115/1247 us" in text and "1008/2402 us" in text and "1.090 ms per SYNC" in text
    assert "61/98 us" in text and "6.7 ms" in text      # the plant node's own figures
    assert "MODE=lockstep" in text


def test_every_run_ends_with_a_verdict_naming_mode_reason_share_error_and_clipping():
    line = run_verdict(dict(CTL, final_reason="loss_of_control", cycles=20000, final_error_m=[6.2, -0.05],
                            saturated_sensor_frames=12))
    assert line.startswith("verdict: final mode safe (loss_of_control)")
    assert "18.50% of 20000 cycles" in line and "(+6.2, -0.05) m" in line and "clipped sensor frames 12" in line
    assert "no controller summary" in run_verdict(None)


def test_kept_deadline_or_lockstep_says_nothing():
    assert realtime_verdict("realtime", dict(CTL, deadline_share_met=DEADLINE_SHARE_OK), PLANT) == []
    assert realtime_verdict("lockstep", CTL, PLANT) == []
    assert realtime_verdict("realtime", None, PLANT) == []          # the controller died early
    assert realtime_verdict("realtime", CTL, None)[0].startswith("WARNING")   # no plant summary


SCN = {"controller": {"stiffness_N_per_m": 100.0, "damping_Ns_per_m": 20.0},
       "supervisor": {"object_error_max_m": 2.0, "task_position_error_max_m": 2.0,
                      "task_angle_error_max_rad": 1.5708, "base_rate_max_rad_per_s": 1.0}}


def test_the_control_line_gives_contact_eq27_clipping_and_attitude():
    summary = {"contact": {"time_s": 7.344, "axis": "x"},
               "steady_contact": {"force_N": -84.0, "error_m": 0.84, "error_rate_m_per_s": 0.01},
               "saturation_share_after_contact": {"thrust": 0.0, "base_torque": 0.526, "joints": 0.0},
               "orientation_error_rad": {"max_abs": 1.66}, "mode_changes": [{"t_s": 0.001, "mode": "RUN"}]}
    lines = control_lines(summary, SCN)
    assert len(lines) == 1, lines
    line = lines[0]
    assert line.startswith("control: contact at 7.344 s on x")
    # Eq. 27 at rest: F_c = -(Kp e + Kd e') = -(100 * 0.84 + 20 * 0.01) = -84.2 N
    assert "F_c = -84.0 N against -(Kp e + Kd e') = -84.2 N" in line
    assert "base torque 52.6%" in line and "object attitude changed by at most 1.66 rad" in line
    assert control_lines(None, SCN) == []
    assert control_lines(dict(summary, contact={"time_s": None}), SCN)[0].startswith("control: no contact")


@pytest.mark.parametrize("before, named", [
    ({"object_error_m": [2.1, 0.0], "task_error": [0.0] * 8}, "object e_x +2.100 m beyond 2"),
    ({"object_error_m": [0.1, 0.0], "task_error": [0, 0, -1.6, 0, 0, 0, 0, 0]}, "X~ psi0 -1.600 rad beyond 1.5708"),
    ({"object_error_m": [0.1, 0.0], "task_error": [0.0] * 8, "base_rate_rad_per_s": 1.093},
     "base rate +1.093 rad/s beyond 1"),
])
def test_an_entry_into_safe_names_its_time_reason_and_the_bound_it_crossed(before, named):
    summary = {"contact": {"time_s": None}, "mode_changes": [
        {"t_s": 13.826, "mode": "SAFE", "reason": "loss_of_control", "before": before}]}
    line = control_lines(summary, SCN)[1]
    assert line.startswith("safe at t = 13.826 s (loss_of_control): in its last run cycle ")
    assert named in line and line.count("beyond") == 1, line


def test_cpu_per_cycle_is_each_childs_cpu_over_the_cycles_against_period_times_cpus():
    """cpu_load: per cycle = (user + system) / cycles; capacity = period x CPUs; a child that was
    not reaped by run_stack (no rusage) is left out, not counted as 0."""
    cpu = {"plant": {"user_s": 5.0, "system_s": 1.53}, "controller": {"user_s": 2.0, "system_s": 0.5},
           "bus_logger": None}
    load = cpu_load(cpu, 9101, 0.001, 1)
    assert load["per_cycle_us"] == {"plant": pytest.approx(717.5, abs=0.1), "controller": pytest.approx(274.7, abs=0.1)}
    assert load["total_per_cycle_us"] == pytest.approx(992.2, abs=0.1)
    assert load["capacity_per_cycle_us"] == 1000.0 and load["share_of_capacity"] == pytest.approx(0.9922)
    assert cpu_load(cpu, 9101, 0.001, 2)["share_of_capacity"] == pytest.approx(0.4961)
    assert cpu_load(cpu, 0, 0.001, 1)["per_cycle_us"] is None          # no cycle ran
    text = "\n".join(realtime_verdict("realtime", CTL, PLANT, load))
    assert "plant 717.5, controller 274.7 us; 992.2 us in all of the 1000 us" in text
    assert "needs more CPU than this machine has" in text
    assert "needs more CPU" not in "\n".join(realtime_verdict("realtime", CTL, PLANT, cpu_load(cpu, 9101, 0.001, 2)))
