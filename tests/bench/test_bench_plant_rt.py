"""Figure h of bench section 8 (tools/bench/plant_rt.py compare_runs): the real-time run agrees
with the lockstep run when the object positions at the SAME SYNC cycle (= plant time) are within
5 mm at the lockstep run's first contact and at the last common cycle, and the real-time
controller never reported HOLD, SAFE or FAULT."""
from __future__ import annotations

import numpy as np

from tools.bench import plant_rt as pr
from tools import telemetry_types as tt

MODES = tt.node_states()


def run(n=1000, contact_from=600, offset_m=(0.0, 0.0), first_cycle=0, modes=None):
    cyc = np.arange(first_cycle, n)
    x = 0.001 * cyc                                    # 1 mm per cycle: an index slip shows at once
    pos = np.stack([x + offset_m[0], np.zeros_like(x) + offset_m[1]], axis=1)
    contact = cyc >= contact_from
    mode = np.full(n - first_cycle, MODES["RUN"]) if modes is None else np.asarray(modes)
    return dict(cycle=cyc, pos=pos, contact=contact, mode=mode)


def test_identical_runs_agree():
    r = pr.compare_runs(run(), run(), MODES)
    assert r["ok"] and r["contact_mm"] == 0.0 and r["end_mm"] == 0.0
    assert r["contact_cycle"] == 600 and r["end_cycle"] == 999


def test_positions_are_compared_by_cycle_not_by_record_index():
    """The real-time log may start later (its first truth records lost to start-up): cycle 600 of
    one run is compared with cycle 600 of the other, not with its 600th record."""
    r = pr.compare_runs(run(), run(first_cycle=37), MODES)
    assert r["ok"] and r["contact_mm"] == 0.0 and r["common_cycles"] == 1000 - 37


def test_an_offset_beyond_5_mm_is_a_miss_and_is_measured():
    r = pr.compare_runs(run(), run(offset_m=(0.003, 0.0051)), MODES)
    assert not r["ok"]
    assert abs(r["end_mm"] - 1e3 * np.hypot(0.003, 0.0051)) < 1e-9


def test_within_5_mm_passes():
    r = pr.compare_runs(run(), run(offset_m=(0.003, 0.0039)), MODES)
    assert r["ok"] and r["end_mm"] < pr.AGREE_MM


def test_a_hold_in_the_real_time_run_fails_even_when_positions_agree():
    modes = np.full(1000, MODES["RUN"])
    modes[500] = MODES["HOLD"]
    r = pr.compare_runs(run(), run(modes=modes), MODES)
    assert not r["ok"] and r["rt_hold_safe_records"] == 1


def test_no_contact_in_lockstep_is_no_verdict_of_agreement():
    r = pr.compare_runs(run(contact_from=10**6), run(), MODES)
    assert not r["ok"] and r["contact_mm"] is None and "contact" in r["why"]
