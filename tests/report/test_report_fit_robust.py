"""The impedance fit is bounded and a failed fit never takes a run's outputs down.

The record of ``report_synth.fit_trap_record`` (a slow sine in e with an independent-noise
rate) drove the former unbounded output-error fit's zeta to overflow (OverflowError: complex
exponentiation in second_order_response), and mic_sffr/report/plot_run.py then wrote no figures and no
summary.json. Seeds 1 (a 1 s window) and 3 (through a 3 s log, window 0.02-1.52 s) are ones that did.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from mic_sffr.report import plot_run
from . import report_synth as rs
from mic_sffr.analysis import run_analysis as ra


def test_second_order_response_finite_for_extreme_zeta():
    """The closed form stays finite and starts at (e0, v0) for zeta up to 1e200 (overdamped
    roots in cancellation-free form), and rejects non-finite parameters with ValueError."""
    t = np.linspace(0, 1.5, 1501)
    for z in (1e-3, 0.999999, 1.0, 1.0000001, 3.0, 1e6, 1e200):
        e, v = ra.second_order_response(t, 10.0, z, 0.01, -0.2, 1.0)
        assert np.all(np.isfinite(e)) and np.all(np.isfinite(v)), z
        assert e[0] == pytest.approx(0.01, abs=1e-12) and v[0] == pytest.approx(-0.2, abs=1e-9), z
    with pytest.raises(ValueError, match="zeta"):
        ra.second_order_response(t, 10.0, float("inf"), 0.0, 0.0)


def test_fit_on_the_overflow_record_is_bounded_or_failed():
    """fit_second_order on the provoking record returns (no exception) either a result inside
    the fit bounds or failed=<reason>."""
    t = np.arange(0, 1.0, 1e-3)
    e, v = rs.fit_trap_record(t, 1)
    f = ra.fit_second_order(t, e, v)
    if f["failed"] is None:
        assert ra.FIT_OMEGA_BOUNDS[0] < f["omega_n_rad_per_s"] < ra.FIT_OMEGA_BOUNDS[1]
        assert ra.FIT_ZETA_BOUNDS[0] < f["zeta"] < ra.FIT_ZETA_BOUNDS[1]
    else:
        assert f["omega_n_rad_per_s"] is None and isinstance(f["failed"], str)


def test_plot_run_writes_every_output_on_the_overflow_record(tmp_path):
    """plot_run on a 3 s synthetic log whose object y error is the provoking record: every
    figure and summary.json are written; the object_y fit is bounded or reported failed, and
    the other axes' fits are unaffected (object x within 1 % of the designed omega_n)."""
    cfg = rs.SynthCfg(duration_s=3.0, sat_s=0.02, fit_trap_seed=3)
    ans = rs.write_run(tmp_path / "telemetry.lcmlog", cfg)
    r = plot_run.run(tmp_path)
    for name in ("errors.png", "contact.png", "actuators.png", "timing.png", "summary.json"):
        assert (tmp_path / name).stat().st_size > 0, name
    s = json.loads((tmp_path / "summary.json").read_text())
    fy = s["impedance_fit"]["object_y"]
    assert fy is None or fy["failed"] or ra.FIT_ZETA_BOUNDS[0] < fy["zeta"] < ra.FIT_ZETA_BOUNDS[1]
    fx = r["summary"]["impedance_fit"]["object_x"]
    assert fx["omega_n_rad_per_s"] == pytest.approx(ans["omega_n"], rel=0.01)
