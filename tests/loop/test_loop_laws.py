"""Every control law ([controller] law, docs/laws.md) in a short lockstep loop over the bus: the
real controller and plant as two processes, Fig. 4 at M_des 1 with the limits lifted (no command
is clipped, so the logged command is the law's own).

Each run is checked against the rule its law states for the actuators, from the telemetry alone
(the errors and commands the controller logged, MIC_CONTROLLER_STATUS):
- oic, decentralized: the base's inertial force and torque are a PD on the base's own errors,
  F = Kp e_b + Kd e_b', and the antenna's torque a PD on its angle;
- jt_pd: Q = Jc^T (Kp e~ + Kd e~'); an end-effector point moves with the base's translation
  (its Jc block on x0, y0 is I2), so the base force is the PD of the base plus the PD of every
  end-effector, and the antenna's torque the PD of its angle (its Jc row has 1 at its joint);
- mic: its base force is not such a PD (MIC's computed torque), which shows the checks tell the
  laws apart.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from .conftest import REPO
from mic_sffr.telemetry import lcmlog, telemetry_types

RUN = telemetry_types.node_states()["RUN"]
SCENARIO = REPO / "scenarios" / "fig4_mdes_1_unsat.toml"
DURATION_S = 3.0
LAWS = ("mic", "oic", "decentralized", "jt_pd")


@pytest.fixture(scope="module")
def runs(stack, tmp_path_factory):
    root = tmp_path_factory.mktemp("laws")
    out = {}
    for law in LAWS:
        scn = root / f"{law}.toml"
        scn.write_text(f'extends = "{SCENARIO}"\n[controller]\nlaw = "{law}"\n')
        out[law] = stack(str(scn), "lockstep", DURATION_S, root / law)
    return out


def _gains():
    from mic_sffr.scenario import scenario as sc
    c = sc.load(SCENARIO).controller
    return c.stiffness_N_per_m, c.damping_Ns_per_m


def _status(run_dir):
    st = lcmlog.read(run_dir / "telemetry.lcmlog", strict=True)["MIC_CONTROLLER_STATUS"]
    run = st["mode"] == RUN
    return {k: np.asarray(v)[run] for k, v in st.fields.items()}


def _pd_residuals(st, law):
    """Largest |command - rule| of the base force (inertial), base torque and antenna torque."""
    kp, kd = _gains()
    e, ed = st["task_error"], st["task_error_rate"]
    pd = kp * e + kd * ed
    psi = st["base_angle_rad"]
    fb = st["base_force_cmd_N"]
    f_in = np.stack([np.cos(psi) * fb[:, 0] - np.sin(psi) * fb[:, 1],
                     np.sin(psi) * fb[:, 0] + np.cos(psi) * fb[:, 1]], axis=1)
    want_f = pd[:, 0:2].copy()
    if law == "jt_pd":
        want_f += pd[:, 3:5] + pd[:, 5:7]
    return (np.abs(f_in - want_f).max(), np.abs(st["base_torque_cmd_Nm"] - pd[:, 2]).max(),
            np.abs(st["joint_torque_cmd_Nm"][:, 4] - pd[:, 7]).max(), np.abs(want_f).max())


@pytest.mark.parametrize("law", LAWS)
def test_the_controller_runs_the_scenarios_law_without_clipping(runs, law):
    """The controller's summary names the law of its scenario; it stays in run from its first
    complete sensor set on, and nothing is clipped (the unsaturated reading)."""
    info = json.loads((runs[law] / "run.json").read_text())
    assert info["controller_summary"]["law"] == law
    st = lcmlog.read(runs[law] / "telemetry.lcmlog", strict=True)["MIC_CONTROLLER_STATUS"]
    t = np.asarray(st["cycle"]) * 1e-3
    assert np.all(np.asarray(st["mode"])[t >= 0.01] == RUN)
    assert len(t) >= DURATION_S / 1e-3 * 0.99
    assert not np.any(np.asarray(st["saturation_mask"])), "a command was clipped with the limits lifted"


@pytest.mark.parametrize("law", ("oic", "decentralized", "jt_pd"))
def test_base_and_antenna_commands_follow_the_laws_pd_rule(runs, law):
    """The rule of the module docstring, every run cycle, to 1e-6 N (N m) against forces of tens of N."""
    rf, rt, ra, scale = _pd_residuals(_status(runs[law]), law)
    print(f"{law}: |F - rule| <= {rf:.2e} N, |n - rule| <= {rt:.2e} N m, |tau_ant - rule| <= {ra:.2e} N m "
          f"(largest rule force {scale:.1f} N)")
    assert scale > 1.0
    assert law == "jt_pd" or rt < 1e-6
    assert rf < 1e-6 and ra < 1e-6


def test_mic_base_command_is_not_a_pd(runs):
    """MIC's base force is Jc^T of its computed torque (Eq. 23), not a PD of the base's errors:
    the rule above misses it by more than 1 N, so the PD checks above are not vacuous."""
    rf, _, _, _ = _pd_residuals(_status(runs["mic"]), "oic")
    print(f"mic: |F - base PD| up to {rf:.1f} N")
    assert rf > 1.0
