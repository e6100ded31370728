"""mic_sffr/bench/jitter.py on synthetic timestamps: lateness is measured on the absolute grid
start + k*period (never against the previous wake-up); overruns; missed deadlines."""
from __future__ import annotations

import numpy as np
import pytest

from mic_sffr.bench import jitter as jt

P = 1_000_000          # 1 ms in ns
S = 5_000_000_000      # grid origin


def test_injected_lateness_is_recovered_exactly():
    """A grid with known lateness per cycle: lateness_abs returns exactly the injected values."""
    rng = np.random.default_rng(1)
    inj = rng.integers(0, 50_000, 10_000)
    woke = S + np.arange(inj.size) * P + inj
    assert np.array_equal(jt.lateness_abs(woke, S, P), inj)
    st = jt.summary(inj)
    assert jt.analyse(woke, period_ns=P, start_ns=S)["lateness"] == st
    assert st["count"] == 10_000 and st["max"] == inj.max() / 1e3


def test_summary_percentiles_on_known_series():
    """0..999 us: median 499.5, p99 = 990 (the 'higher' value), p99.9 = 999, max 999."""
    st = jt.summary(np.arange(1000) * 1000)
    assert st["median"] == pytest.approx(499.5)
    assert st["p99"] == pytest.approx(990.0)
    assert st["p999"] == pytest.approx(999.0)
    assert st["max"] == 999.0 and st["count"] == 1000


def test_jitter_does_not_accumulate():
    """Alternating 0/100 us lateness for 100 000 cycles: the absolute lateness stays within
    [0, 100] us; it does not drift with k."""
    n = 100_000
    inj = np.where(np.arange(n) % 2 == 0, 0, 100_000)
    late = jt.lateness_abs(S + np.arange(n) * P + inj, S, P)
    assert late.min() == 0 and late.max() == 100_000
    assert abs(late[-1000:].mean() - late[:1000].mean()) < 1.0


def test_clock_drift_shows_as_growing_lateness():
    """A task whose real period is 1 ms + 10 ns drifts: the absolute method shows lateness
    growing by 10 ns per cycle (10 us after 1000 cycles); the previous-wake-up method sees a
    constant 10 ns and would hide the drift."""
    n = 1001
    woke = S + np.arange(n) * (P + 10)
    late = jt.lateness_abs(woke, S, P)
    assert late[-1] == 10_000
    naive = jt.naive_interval_error(woke, P)
    assert np.all(naive == 10)


def test_naive_method_gives_a_different_answer():
    """One wake-up 200 us late, all others on time: absolute lateness has one 200 us entry
    (exactly one non-zero value). The
    previous-wake-up method sees +200 then -200 us: two wrong entries, one of them negative."""
    n = 1000
    inj = np.zeros(n, dtype=np.int64)
    inj[500] = 200_000
    woke = S + np.arange(n) * P + inj
    late = jt.lateness_abs(woke, S, P)
    assert np.count_nonzero(late) == 1 and late[500] == 200_000
    naive = jt.naive_interval_error(woke, P)
    assert naive[499] == 200_000 and naive[500] == -200_000
    assert np.count_nonzero(naive) == 2
    # the code under test uses the absolute definition: analyse() reports no negative value
    res = jt.analyse(woke, period_ns=P, start_ns=S)
    assert res["negative_lateness"] == 0 and res["lateness"]["min"] == 0.0


def test_skipped_releases_use_the_cycle_index():
    """After an overrun the task skips releases (cycles 3, 4 missing): with the cycle index the
    lateness of cycle 5 is measured against start + 5P, and 2 skipped releases are counted."""
    cycle = np.array([0, 1, 2, 5, 6])
    woke = S + cycle * P + 1000
    res = jt.analyse(woke, period_ns=P, start_ns=S, cycle=cycle)
    assert res["lateness"]["max"] == 1.0 and res["lateness"]["min"] == 1.0
    assert res["skipped_releases"] == 2


def test_overruns_and_missed_deadlines():
    """exec > period is an overrun; end > scheduled + deadline is a miss. With deadline 0.5 ms:
    exec 0.4 ms and 50 us late -> end at 0.45 ms, met; exec 0.6 ms -> missed, no overrun;
    exec 1.2 ms -> overrun and missed."""
    late = np.array([50_000, 0, 0, 0])
    ex = np.array([400_000, 600_000, 1_200_000, 1_000_000])
    woke = S + np.arange(4) * P + late
    r = jt.analyse(woke, period_ns=P, start_ns=S, exec_ns=ex, deadline_ns=500_000)
    assert r["overruns"] == 1                # exactly == period is not an overrun
    assert r["missed_deadlines"] == 3
    r2 = jt.analyse(woke, period_ns=P, start_ns=S, end_ns=woke + ex)
    # deadline = period: only cycle 2 misses (cycle 3 ends exactly at its deadline: met)
    assert r2["missed_deadlines"] == 1 and r2["overruns"] == 1


def test_scheduled_timestamps_take_precedence_and_shapes_are_checked():
    sched = S + np.arange(3) * P
    assert list(jt.lateness_abs(sched + 7, scheduled_ns=sched)) == [7, 7, 7]
    with pytest.raises(jt.JitterError):
        jt.lateness_abs(sched, scheduled_ns=sched[:2])
    with pytest.raises(jt.JitterError):
        jt.lateness_abs(sched)


def test_histogram_png_and_cli(tmp_path):
    woke = S + np.arange(2000) * P + np.arange(2000) % 37 * 1000
    csv = tmp_path / "t.csv"
    csv.write_text("cycle,woke_ns,exec_ns\n" + "".join(f"{k},{w},{300000}\n" for k, w in enumerate(woke)))
    png, js = tmp_path / "h.png", tmp_path / "r.json"
    assert jt.main([str(csv), "--period-ns", str(P), "--start-ns", str(S), "--png", str(png),
                    "--json", str(js)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    import json
    r = json.loads(js.read_text())
    assert r["lateness"]["max"] == 36.0 and r["overruns"] == 0
    assert jt.main([str(csv)]) == 2          # no period: clear error, non-zero
