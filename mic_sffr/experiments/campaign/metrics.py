"""The metrics of one campaign run, measured from its run folder as `make paper` measures them.

Per paper claim of Sec. 4 (tools/paper_report.case_rows, one run's claims), under its stable ID
(mic_sffr/analysis/claims.py): ``pass_<id>`` (1 pass, 0 depart, empty where not applicable) and ``dev_<id>``, the deviation from the
expectation in the claim's tolerance units (empty where not a number). Then the figures a
controller engineer looks at first: contact time, final object errors, the share of cycles
with each actuator group clipped, mode entries, the final mode and reason, and the deadline
share and cycles per second of the controller's summary, and the plant time at which the
simulation diverged (the run ended there) when it did. Eq. 39's ratio needs two runs (a
disturbed case and its undisturbed twin): it is in `make paper`, not here.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from mic_sffr.analysis import claims

#: the column stems: the per-run claims' stable IDs (mic_sffr/analysis/claims.py)
CLAIM_STEMS = claims.CASE_CLAIMS


#: the figures every law is measured by (docs/laws.md "Metrics"), from the plant's truth
LAW_METRICS = ("max_abs_ey_after_contact_m", "contact_held_share", "contact_breaks", "object_rotation_max_rad",
               "object_cm_past_wall_m", "squeeze_median_N",
               "squeeze_max_N", "rcc_deflection_max_m", "rms_base_force_N", "rms_base_torque_Nm",
               "rms_joint_torque_Nm")


def columns() -> list[str]:
    """Every metric column, in table order."""
    cols = ["contact_time_s", "final_ex_m", "final_ey_m", "max_abs_ey_before_contact_m", *LAW_METRICS,
            "sat_thrust_share", "sat_torque_share", "sat_joint_share", "hold_entries", "safe_entries",
            "final_mode", "final_reason", "physics_diverged_at_s", "deadline_share_met", "cycles_per_s",
            "claims_passed", "claims_total"]
    for s in CLAIM_STEMS:
        cols += [f"pass_{s}", f"dev_{s}"]
    return cols


def squeeze_N(ee_force: np.ndarray, object_angle: np.ndarray) -> np.ndarray:
    """The internal (squeeze) force of a two-grasp object: f = (F_1 - F_2) . u / 2, with F_i the
    force end-effector i exerts on the object and u = (cos theta, sin theta) the object's x axis
    (grasp 1 at -x, grasp 2 at +x). Positive: the grasps push toward each other (compression);
    it carries no net force (F_1 + F_2 is the net, F_1 - F_2 the internal part along the line)."""
    u = np.stack([np.cos(object_angle), np.sin(object_angle)], axis=1)
    return 0.5 * np.einsum("ij,ij->i", ee_force[:, 0, :] - ee_force[:, 1, :], u)


def truth_metrics(tr: dict, t_contact: float | None, wall_x_m: float | None = None) -> dict:
    """Contact held, the object's rotation and its CM against the wall, squeeze, RCC deflection
    and actuator effort, from MIC_PLANT_TRUTH: the same definitions for every law. Contact held:
    the share of the time from 0.5 s after the first contact to the end in which the wall
    touches the object; breaks: contact -> no contact. The object's orientation is not controlled
    (pivot grasps): its largest rotation from the start, unwrapped. The wall acts on one object
    point (obstacle.contact_point); ``object_cm_past_wall_m`` > 0 says the CM went beyond it, a
    state the plant's wall does not prevent and a real wall would (the object has turned round)."""
    t = np.asarray(tr["t"], float)
    out: dict = {}
    th = np.unwrap(np.asarray(tr["object_angle_rad"], float))
    out["object_rotation_max_rad"] = float(np.max(np.abs(th - th[0])))
    if wall_x_m is not None:
        out["object_cm_past_wall_m"] = float(np.max(np.asarray(tr["object_position_m"], float)[:, 0]) - wall_x_m)
    if t_contact is not None:
        after = t >= t_contact
        c = np.asarray(tr["in_contact"], bool)
        held = t >= t_contact + 0.5
        out["contact_held_share"] = float(np.mean(c[held])) if held.any() else None
        ca = c[after]
        out["contact_breaks"] = int(np.sum(ca[:-1] & ~ca[1:]))
    sq = squeeze_N(np.asarray(tr["ee_force_true_N"], float), np.asarray(tr["object_angle_rad"], float))
    out["squeeze_median_N"] = float(np.median(sq))
    out["squeeze_max_N"] = float(np.max(np.abs(sq)))
    out["rcc_deflection_max_m"] = float(np.max(np.linalg.norm(np.asarray(tr["rcc_deflection_m"], float), axis=1)))
    rms = lambda x: float(np.sqrt(np.mean(np.square(x))))  # noqa: E731
    out["rms_base_force_N"] = rms(np.linalg.norm(np.asarray(tr["base_force_applied_N"], float), axis=1))
    out["rms_base_torque_Nm"] = rms(np.asarray(tr["base_torque_applied_Nm"], float))
    out["rms_joint_torque_Nm"] = rms(np.asarray(tr["joint_torque_applied_Nm"], float))
    return out


def extract(run_dir: Path, scenario_path: Path) -> dict:
    from mic_sffr.report import paper_report as pr
    from mic_sffr.analysis import run_analysis as ra
    from mic_sffr.telemetry import telemetry_types as tt

    run_dir = Path(run_dir)
    info = json.loads((run_dir / "run.json").read_text())
    cs = info.get("controller_summary") or {}
    case = pr.load_case(str(scenario_path), run_dir, scenario_name=str(scenario_path))
    rd = case.rd
    out: dict = {c: None for c in columns()}
    out["contact_time_s"] = case.contact.get("time_s")
    n = max(1, int(round(0.5 / max(1e-9, float(np.median(np.diff(rd.t))) if len(rd.t) > 1 else 1e-3))))
    out["final_ex_m"] = float(np.mean(rd.obj_err[-n:, 0]))
    out["final_ey_m"] = float(np.mean(rd.obj_err[-n:, 1]))
    yb = ra.error_before_after(rd.t, rd.obj_err[:, 1], out["contact_time_s"])
    out["max_abs_ey_before_contact_m"] = yb["max_abs_before"]
    out["max_abs_ey_after_contact_m"] = yb["max_abs_after"]
    if rd.truth is not None:
        out.update(truth_metrics(rd.truth, out["contact_time_s"], case.scn.obstacle.x_m))
    sat = rd.sat_ctrl
    out["sat_thrust_share"] = float(np.mean((sat & ra.SAT_THRUST) != 0))
    out["sat_torque_share"] = float(np.mean((sat & ra.SAT_BASE_TORQUE) != 0))
    out["sat_joint_share"] = float(np.mean((sat & ra.SAT_JOINTS) != 0))
    modes = tt.node_states()
    m = np.asarray(rd.mode, dtype=int)
    for name, col in (("HOLD", "hold_entries"), ("SAFE", "safe_entries")):
        out[col] = int(np.sum((m[1:] == modes[name]) & (m[:-1] != modes[name]))) + int(len(m) > 0 and m[0] == modes[name])
    out["final_mode"] = cs.get("final_mode")
    out["final_reason"] = cs.get("final_reason")
    # the plant's simulation diverged (MuJoCo reset it) and the run ended there: plant time, else None
    out["physics_diverged_at_s"] = (info.get("plant_summary") or {}).get("physics_diverged_at_s")
    out["deadline_share_met"] = cs.get("deadline_share_met")
    out["cycles_per_s"] = cs.get("cycles_per_s")
    passed = total = 0
    for row in pr.case_rows(case):
        s = row.id
        out[f"pass_{s}"] = None if row.ok is None else int(bool(row.ok))
        out[f"dev_{s}"] = None if row.dev is None else float(row.dev)
        if row.ok is not None:
            total += 1
            passed += int(bool(row.ok))
    out["claims_passed"], out["claims_total"] = passed, total
    return out
