"""The unsaturated reading of the paper's Fig. 4, M_des = 1 (scenarios/fig4_mdes_1_unsat.toml: every
actuator limit lifted), over the bus in lockstep: the Sec. 4 claims that this reading reproduces,
measured by mic_sffr/report/paper_report.py's own code on the run's telemetry.

One 20 s lockstep run (about 20-60 s of wall time on an idle 2-core host; more when loaded).
The claims that depart in this reading for a traced physical cause (the literal reading of the
final x error, the antenna fit, the orientation after contact) are the report's business, not
asserted here."""
from __future__ import annotations

import pytest

from mic_sffr.report import paper_report as pr

#: claim IDs (mic_sffr/analysis/claims.py)
EXPECT_PASS = ("contact", "y_before", "final_x_edge", "eq27", "imp_base", "imp_ee1", "imp_ee2", "imp_object")


@pytest.fixture(scope="module")
def unsat_rows(stack, tmp_path_factory):
    d = stack("fig4_mdes_1_unsat", "lockstep", 20.0, tmp_path_factory.mktemp("paper") / "fig4_mdes_1_unsat")
    c = pr.load_case("fig4_mdes_1", d, "fig4_mdes_1_unsat")
    return c, {r.id: r for r in pr.case_rows(c)}


@pytest.mark.parametrize("claim", EXPECT_PASS)
def test_unsaturated_fig4_mdes_1_claim_passes(unsat_rows, claim):
    """Sec. 4 with every limit lifted: contact at ~7.5 s in x only; e_y ~ 0 before contact;
    e_x -> x_des - CM rest position on the wall; F_c = Kp e at rest (Eq. 27); omega_n and zeta
    of Eq. 27 within 5 % for the base, both end-effectors and the object."""
    _, rows = unsat_rows
    r = rows[claim]
    assert r.ok is True, f"{claim}: measured {r.measured}; expected {r.expected} ({r.tol}); {r.why}"


def test_unsaturated_reading_clips_nothing(unsat_rows):
    """The unsaturated reading is unsaturated: no actuator command clipped in any cycle,
    neither by a scenario limit nor by the bus range (the controller counts both)."""
    c, _ = unsat_rows
    assert int((c.rd.sat_ctrl != 0).sum()) == 0


# --- the same run with the fixed-point controller (issue 12) -------------------------------------
FIXED_FACTOR = 2.0   # issue 12: the fixed-point loop keeps each claim within 2x the double run's deviation


@pytest.fixture(scope="module")
def fixed_rows(stack, tmp_path_factory):
    from .conftest import CONTROLLER_FIXED
    assert CONTROLLER_FIXED.exists(), f"{CONTROLLER_FIXED} missing: the firmware build must precede these tests"
    d = stack("fig4_mdes_1_unsat", "lockstep", 20.0, tmp_path_factory.mktemp("paper") / "fig4_mdes_1_unsat_fixed",
              controller=CONTROLLER_FIXED)
    c = pr.load_case("fig4_mdes_1", d, "fig4_mdes_1_unsat")
    return c, {r.id: r for r in pr.case_rows(c)}, d


@pytest.mark.parametrize("claim", EXPECT_PASS)
def test_fixed_point_loop_keeps_claim_within_twice_double(unsat_rows, fixed_rows, claim):
    """Controller<mic::Fixed> (Q31.32) closing the same lockstep loop: each Sec. 4 claim still
    passes, and its deviation from the expectation (Row.dev: contact-time offset, e_y before
    contact, final e_x offset, Eq. 27 residual, impedance fit error) is at most twice the
    double controller's."""
    _, rd_ = unsat_rows
    _, rf, _ = fixed_rows
    d, f = rd_[claim], rf[claim]
    assert d.dev is not None and f.dev is not None, f"{claim}: no numeric deviation ({d.measured} / {f.measured})"
    print(f"{claim}: deviation double {d.dev:.4g}, fixed {f.dev:.4g} (ratio {f.dev / d.dev if d.dev else float('inf'):.3f})")
    assert f.ok is True, f"{claim} (fixed): measured {f.measured}; expected {f.expected} ({f.tol}); {f.why}"
    assert f.dev <= FIXED_FACTOR * d.dev, (
        f"{claim}: fixed-point deviation {f.dev:.4g} > {FIXED_FACTOR} x double's {d.dev:.4g}")


def test_fixed_point_loop_stays_in_range(fixed_rows):
    """The fixed-point controller ran as Q31.32 (its summary says so), no Fixed operation left the
    range (mic::fixed_saturations() = 0: the unsaturated reading's ranges fit Q31.32, see
    firmware/arm/README.md), and the run ended in mode run."""
    import json
    _, _, d = fixed_rows
    s = json.loads((d / "run.json").read_text())["controller_summary"]
    assert s["scalar"] == "fixed_q31_32"
    assert s["fixed_saturations"] == 0
    assert s["final_mode"] == "run", s["final_reason"]
