"""mic_sffr/bench/vcan.py on synthetic input: the figure-(b) rule that decides whether the real-time
loop holds on vcan0 at a rate, and the summary the report reads."""
from __future__ import annotations

import pytest

from mic_sffr.bench import vcan as vb


def _cyclic(bins: dict[int, int], overflows: int = 0) -> dict:
    return {"histogram_us": {str(k): v for k, v in bins.items()}, "lateness": {"overflows": overflows}}


def test_late_share_counts_bins_at_or_over_the_budget_and_overflows():
    """1-us bins: bin k holds [k, k+1) us, so bin 600 is late against a 600 us budget and bin 599
    is not; histogram overflows are later than every bin."""
    c = _cyclic({10: 90, 599: 4, 600: 3, 900: 1}, overflows=2)
    assert vb.late_share(c, 600.0) == pytest.approx((3 + 1 + 2) / 100)
    assert vb.late_share(c, 1000.0) == pytest.approx(2 / 100)
    assert vb.late_share(_cyclic({}), 600.0) is None


def test_holds_allows_cyclictests_share_plus_a_tenth_of_a_point():
    assert vb.holds(0.011, 0.010) is True           # 0.1 point over the baseline: holds
    assert vb.holds(0.0111, 0.010) is False
    assert vb.holds(0.0, None) is None              # no baseline: undecided, not "holds"


def test_summary_reports_the_highest_rate_that_held_and_the_lockstep_ratio():
    raw = {"boot_s": "2.9", "in_uml": True, "kernel": "6.1.176",
           "cyclictest": {"lateness": {"median": 50.0}, "histogram_us": {"50": 10}},
           "python_can": {"send_to_recv": {"median": 80.0}}, "pingpong": {"rtt": {"median": 270.0}},
           "realtime": [{"rate_hz": 1000.0, "holds": True}, {"rate_hz": 2000.0, "holds": False}],
           "lockstep": {"controller_summary": {"controller_time_s": 5.0, "wall_s": 20.0, "realtime_factor": 0.25},
                        "exit_codes": {}}}
    s = vb.summarize(raw, {"real_time_factor": 0.5})
    assert s["highest_rate_holding_hz"] == 1000.0
    assert "histogram_us" not in s["cyclictest"]
    assert s["lockstep"]["ratio_to_host_udp"] == pytest.approx(0.5)
    raw["realtime"] = [{"rate_hz": 1000.0, "holds": False}]
    assert vb.summarize(raw, None)["highest_rate_holding_hz"] is None


def _walk(held_at: set) -> list:
    """The rates the loop tries when exactly the rates in held_at hold."""
    done, tried = [], []
    for r in vb.rates_to_try(vb.DEFAULT_RATES, done):
        tried.append(r)
        done.append({"rate_hz": r, "holds": r in held_at})
    return tried


def test_rates_go_up_while_they_hold():
    assert _walk({1000, 2000, 4000}) == [1000, 2000, 4000]
    assert _walk({1000}) == [1000, 2000], "stops at the first rate that does not hold"


def test_rates_go_down_when_the_first_does_not_hold_until_one_holds():
    """A UML vCPU that cannot hold 1 kHz: the report still names the highest rate that holds."""
    assert _walk({250, 100}) == [1000, 500, 250]
    assert _walk(set()) == [1000, 500, 250, 100], "none down to 100 Hz: every rate tried"


def test_section7_gives_each_rates_cpu_per_cycle_against_the_period(tmp_path):
    """The report's vcan table: the stack's CPU per cycle (all processes, run_stack cpu_load) and
    its share of the guest's one vCPU per period, and the per-process split below it."""
    import json
    from mic_sffr.bench import report
    cpu = {"per_cycle_us": {"plant": 717.5, "controller": 274.7}, "total_per_cycle_us": 992.2,
           "capacity_per_cycle_us": 1000.0, "share_of_capacity": 0.9922, "cpus": 1}
    rt = [{"rate_hz": 1000.0, "sensor_deadline_share_met": 0.34, "deadline_budget_us": 600.0,
           "cyclictest_late_share": 0.0013, "holds": False, "lateness": {"p99": 110.0},
           "sync_to_last_sensor": {"median": 432.0}, "cpu": cpu}]
    (tmp_path / "vcan.json").write_text(json.dumps({"measured": True, "in_uml": True, "realtime": rt}))
    text = "\n".join(report.section7(tmp_path, tmp_path))
    assert "| 1000 Hz | 34.00 % | 600 us | 0.13 % | False | 110.00 us | 432.00 us | 992 us | 99 % |" in text
    assert "1000 Hz: plant 717.5 us, controller 274.7 us" in text
