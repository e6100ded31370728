"""mic_sffr/analysis/compare_runs.py on synthetic records: records are paired by cycle (not by index), the
first differing cycle and field are named, and the truth distance is the largest CM distance of
a pair, with its time."""
from __future__ import annotations

import numpy as np
import pytest

from mic_sffr.analysis import compare_runs as cr
from mic_sffr.telemetry.lcmlog import Channel


def _run(n=20, start=0, shift_at=None, field_delta=None):
    cyc = np.arange(start, start + n)
    obj = np.stack([0.01 * cyc, np.zeros(n)], 1).astype(float)
    if shift_at is not None:
        obj[cyc >= shift_at, 1] += 0.002
    err = np.zeros((n, 2))
    if field_delta is not None:
        err[cyc == field_delta, 0] = 1e-9
    status = Channel("MIC_CONTROLLER_STATUS", "controller_status_t",
                     {"cycle": cyc, "utime": cyc * 1000, "object_error_m": err, "mode": np.ones(n)}, cyc * 1000)
    truth = Channel("MIC_PLANT_TRUTH", "plant_truth_t",
                    {"sync_cycle": cyc, "utime": cyc * 1000, "object_position_m": obj, "q": np.zeros((n, 8))}, cyc * 1000)
    return {"status": status, "truth": truth}


def test_equal_records_are_identical():
    assert cr.status_identity(_run(), _run())["identical"]
    assert cr.truth_distance(_run(), _run())["identical"]


def test_records_are_paired_by_cycle_and_a_difference_is_named_with_its_first_cycle():
    a, b = _run(n=20), _run(n=18, start=2, field_delta=7)    # B starts 2 cycles later
    s = cr.status_identity(a, b)
    assert s["paired"] == 18 and not s["identical"]
    assert s["first_cycle"] == 7 and s["first_fields"] == ["object_error_m"] and s["differing_fields"] == ["object_error_m"]
    t = cr.truth_distance(a, b)
    assert t["identical"] and t["only_a"] == 2 and t["only_b"] == 0, "same positions at the same cycles"


def test_truth_distance_is_the_largest_pair_distance_and_when():
    t = cr.truth_distance(_run(), _run(shift_at=12))
    assert not t["identical"]
    assert t["object_max_m"] == pytest.approx(0.002) and t["object_max_at_s"] == pytest.approx(0.012)
    assert t["object_end_m"] == pytest.approx(0.002) and t["base_max_m"] == 0.0


def test_a_missing_run_folder_or_log_is_named(tmp_path):
    with pytest.raises(cr.CompareError, match="not a run folder"):
        cr.load(tmp_path / "nope")
    with pytest.raises(cr.CompareError, match="telemetry.lcmlog: not found"):
        cr.load(tmp_path)
    assert cr.main([str(tmp_path), str(tmp_path)]) == 2
