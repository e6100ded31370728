"""make run's end-of-run verdict (tools/run_stack.py realtime_verdict): a real-time run whose
sensor frames missed the deadline in more than 10 % of the cycles says so, with the measured
figures and what to do; a run that kept the deadline, or a lockstep run, says nothing. Every run
ends with one verdict line (run_verdict): final mode and its reason, deadline share, final object
error, clipped sensor frames."""
from tools.run_stack import DEADLINE_SHARE_OK, realtime_verdict, run_verdict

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
