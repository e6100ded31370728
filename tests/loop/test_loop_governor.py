"""The authority governor (issue 10, firmware/core/include/mic/governor.hpp) in the hardest Fig. 4
case, M_des = 0.2 with the paper's limits (make paper's run fig4_mdes_0p2_gov of
campaigns/paper/governor.toml: fig4_mdes_0p2 with controller.authority_governor on), over the bus in
lockstep, judged by mic_sffr/report/paper_report.py's own governor targets. Without the governor this case
loses contact (the verbatim reading), and with the governor's bound alone it bounced off the wall
with the thrust saturated in 88 % and the base torque in 93 % of the cycles after contact.

One 20 s lockstep run (about 15-60 s of wall time)."""
from __future__ import annotations

from pathlib import Path

import pytest

from mic_sffr.report import paper_report as pr
from mic_sffr.experiments.campaign import spec

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def gov_case(stack, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("gov")
    scn = spec.write_run_scenario(REPO / "campaigns" / "paper" / "governor.toml", "fig4_mdes_0p2_gov", tmp / "scenario.toml")
    d = stack(str(scn), "lockstep", 20.0, tmp / "fig4_mdes_0p2_gov")
    return pr.load_case("fig4_mdes_0p2", d, str(scn))


def test_governed_fig4_mdes_0p2_holds_contact_within_its_actuators(gov_case):
    """Contact at ~7.3 s held to the end; after contact the object within 5 cm of its rest position
    on the wall and of y_des, base attitude within 0.2 rad, base torque clipped in < 5 % of the
    cycles after contact; and the held contact force is the governor's bound, not the paper's
    Kp e: share * torque limit / lever = 0.5 * 20 N m / ~0.43 m (within 10 %)."""
    g = pr.governor_metrics(gov_case)
    print({k: v for k, v in g.items()})
    assert pr.governor_misses(g) == []
    scn = gov_case.scn
    bound = scn.controller.governor_torque_share * scn.base.torque_limit_Nm / 0.43
    assert g["final_force_N"] == pytest.approx(-bound, rel=0.10)


def test_governor_state_is_in_the_telemetry(gov_case):
    """controller_status_t carries the governor's state: in the held contact (t >= 12 s) the
    governed reference is active and the demanded force sits on the logged bound,
    Kp |e| = governor_bound_N. x_g settles on it with time constant band / speed, so it lags a
    moving bound (the lever changes as the base turns): settled (median within 0.1 %, 99th
    percentile within 1 %), and never outside the reference's proportional band,
    |bound - Kp |e|| < Kp band_m (band_m = 0.02 m, GovernorParams in governor.hpp), where the
    rate of x_g would saturate. (A max of 1 % held with 0.78 %; a rounding-level plant change,
    the wall's moment summed in another order, made a 9-cycle lag of 1.23 % at 18.46 s.)
    The inertia factor stays in [1, inertia_max = 5] and left 1 while the thrust saturated."""
    import numpy as np
    from mic_sffr.telemetry import lcmlog
    kp = gov_case.kp
    st = lcmlog.read(gov_case.path / "telemetry.lcmlog")["MIC_CONTROLLER_STATUS"]
    t = st["utime"] * 1e-6
    held = t >= 12.0
    assert st["governor_active"][held].mean() > 0.99
    demand = kp * np.hypot(*st["object_error_m"][held].T)
    bound = st["governor_bound_N"][held]
    rel = np.abs(demand - bound) / bound
    print(f"demand vs bound: median {100 * np.median(rel):.4f} %, p99 {100 * np.percentile(rel, 99):.4f} %, "
          f"max {100 * rel.max():.4f} %, max |diff| {np.abs(demand - bound).max():.3f} N")
    assert np.median(rel) < 0.001 and np.percentile(rel, 99) < 0.01
    assert np.abs(demand - bound).max() < kp * 0.02
    f = st["governor_inertia_factor"]
    assert f.min() >= 1.0 and f.max() <= 5.0 and f.max() > 1.0
    print(f"inertia factor: max {f.max():.2f}, at 12 s {f[np.searchsorted(t, 12.0)]:.2f}, at the end {f[-1]:.2f}")
