"""Issue 6 timing test (structural, not a speed target): a 5 s real-time run of the real
controller and plant produces the timing telemetry for every cycle and a lateness histogram, and
the task's lateness is measured against its absolute release grid."""
from __future__ import annotations

import numpy as np
import pytest

# 250 Hz: the properties are structural (no speed target) and concern the controller's task (the
# timing record of every cycle, the release grid), whether or not the plant keeps up
RATE_HZ = 250
PERIOD_US = 4000


@pytest.fixture(scope="module")
def rt_run(stack, tmp_path_factory):
    return stack("fig4_mdes_1", "realtime", 5.0, tmp_path_factory.mktemp("rt") / "run", rate_hz=RATE_HZ)


def test_timing_telemetry_for_every_cycle(rt_run):
    """One MIC_TASK_TIMING record per executed cycle: cycle counter 0..n-1 without gaps, the same
    cycles as MIC_CONTROLLER_STATUS, and about 5 s worth of them (releases skipped after an
    overrun are counted, not executed)."""
    from mic_sffr.telemetry import lcmlog
    log = lcmlog.read(rt_run / "telemetry.lcmlog", strict=True)
    tt, st = log["MIC_TASK_TIMING"], log["MIC_CONTROLLER_STATUS"]
    assert tt["cycle"][0] == 0 and np.all(np.diff(tt["cycle"]) == 1)
    assert np.array_equal(tt["cycle"], st["cycle"])
    skipped = (np.diff(tt["utime"]) // PERIOD_US - 1).sum()
    assert tt.n + skipped >= 0.98 * 5.0 * RATE_HZ, f"{tt.n} cycles + {skipped} skipped releases in 5 s"


def test_lateness_is_against_the_absolute_release_grid(rt_run):
    """Each cycle's scheduled wake-up (utime) lies on the grid start + k * period, so lateness
    (woke - scheduled) cannot accumulate: a late cycle does not shift later releases, and after
    an overrun the task skips whole periods and stays on the grid."""
    from mic_sffr.telemetry import lcmlog
    tt = lcmlog.read(rt_run / "telemetry.lcmlog", strict=True)["MIC_TASK_TIMING"]
    u = tt["utime"] - tt["utime"][0]
    assert np.all(u % PERIOD_US == 0), "scheduled wake-ups off the period grid"
    assert np.all(np.diff(u) >= PERIOD_US)
    late = tt["wake_lateness_ns"]
    assert np.all(late >= 0), "woke before the scheduled time"
    # lateness against the previous wake-up would give period + delta_lateness per cycle; the
    # absolute figure is small for most cycles on any machine
    assert np.median(late) < 0.5 * PERIOD_US * 1000


def test_lateness_histogram_is_produced(rt_run, tmp_path):
    """The lateness series of the log alone gives its statistics and a histogram PNG
    (mic_sffr/bench/jitter.py, the code `make bench` uses)."""
    from mic_sffr.telemetry import lcmlog
    from mic_sffr.bench import jitter
    tt = lcmlog.read(rt_run / "telemetry.lcmlog", strict=True)["MIC_TASK_TIMING"]
    late_ns = tt["wake_lateness_ns"].astype(float)
    png = jitter.histogram_png({"controller": late_ns}, tmp_path / "lateness.png", "wake-up lateness")
    assert png.stat().st_size > 5_000
    assert len(late_ns) == tt.n and np.median(late_ns) >= 0


def test_realtime_ground_truth_on_every_sync(rt_run):
    """In real time the plant node publishes MIC_PLANT_TRUTH on every SYNC it answers
    (docs/cycle-contract.md): every cycle the controller got its sensors for has its truth, in
    plant time that never goes back (two SYNCs within one physics step, after a stall of the
    controller, are answered from the same state: equal times)."""
    from mic_sffr.telemetry import lcmlog
    log = lcmlog.read(rt_run / "telemetry.lcmlog", strict=True)
    truth = log["MIC_PLANT_TRUTH"]
    # the first message of each sync_cycle is the SYNC's; later ones with the same cycle are the
    # plant's every-10-ms truth while no SYNC comes (a stalled controller)
    _, first = np.unique(truth["sync_cycle"], return_index=True)
    on_sync = np.sort(first[truth["sync_cycle"][first] >= 0])
    assert np.all(np.diff(truth["utime"][on_sync]) >= 0)
    assert truth["utime"][on_sync][-1] > truth["utime"][on_sync][0]
    published = truth["sync_cycle"][on_sync]
    st = log["MIC_CONTROLLER_STATUS"]
    answered = st["cycle"][st["sensor_plant_utime"] >= 0]
    missing = np.setdiff1d(answered, published)
    assert len(answered) > 0 and len(missing) == 0, f"answered cycles without ground truth: {missing[:10]}"
