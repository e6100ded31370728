"""The metrics of one campaign run, measured from its run folder as `make paper` measures them.

Per paper claim of Sec. 4 (tools/paper_report.case_rows, one run's claims): ``pass_<claim>``
(1 pass, 0 depart, empty where not applicable) and ``dev_<claim>``, the deviation from the
expectation in the claim's tolerance units (empty where not a number). Then the figures a
controller engineer looks at first: contact time, final object errors, the share of cycles
with each actuator group clipped, mode entries, the final mode and reason, and the deadline
share and cycles per second of the controller's summary. Eq. 39's ratio needs two runs (a
disturbed case and its undisturbed twin): it is in `make paper`, not here.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

#: paper_report claim text (prefix) -> column stem
CLAIMS = (
    ("contact time and axis", "contact"),
    ("y error before contact", "y_before"),
    ("y error vanishes", "y_after"),
    ("final x error = final desired x - obstacle x", "final_x_literal"),
    ("final x error = final desired x - CM x", "final_x_edge"),
    ("steady contact force", "eq27"),
    ("designed impedance: base", "imp_base"),
    ("designed impedance: end-effector 1", "imp_ee1"),
    ("designed impedance: end-effector 2", "imp_ee2"),
    ("designed impedance: antenna", "imp_antenna"),
    ("designed impedance: object", "imp_object"),
    ("orientation error", "orientation"),
)
CLAIM_STEMS = tuple(s for _, s in CLAIMS)


def claim_stem(text: str) -> str:
    for prefix, stem in CLAIMS:
        if text.startswith(prefix):
            return stem
    raise KeyError(f"paper_report claim {text!r} has no campaign column (tools/campaign/metrics.py CLAIMS)")


def columns() -> list[str]:
    """Every metric column, in table order."""
    cols = ["contact_time_s", "final_ex_m", "final_ey_m", "max_abs_ey_before_contact_m",
            "sat_thrust_share", "sat_torque_share", "sat_joint_share", "hold_entries", "safe_entries",
            "final_mode", "final_reason", "deadline_share_met", "cycles_per_s", "claims_passed", "claims_total"]
    for s in CLAIM_STEMS:
        cols += [f"pass_{s}", f"dev_{s}"]
    return cols


def extract(run_dir: Path, scenario_path: Path) -> dict:
    from tools import paper_report as pr
    from tools import run_analysis as ra
    from tools import telemetry_types as tt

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
    sat = rd.sat_ctrl
    out["sat_thrust_share"] = float(np.mean((sat & 0b011) != 0))
    out["sat_torque_share"] = float(np.mean((sat & 0b100) != 0))
    out["sat_joint_share"] = float(np.mean((sat >> 3) != 0))
    modes = tt.node_states()
    m = np.asarray(rd.mode, dtype=int)
    for name, col in (("HOLD", "hold_entries"), ("SAFE", "safe_entries")):
        out[col] = int(np.sum((m[1:] == modes[name]) & (m[:-1] != modes[name]))) + int(len(m) > 0 and m[0] == modes[name])
    out["final_mode"] = cs.get("final_mode")
    out["final_reason"] = cs.get("final_reason")
    out["deadline_share_met"] = cs.get("deadline_share_met")
    out["cycles_per_s"] = cs.get("cycles_per_s")
    passed = total = 0
    for row in pr.case_rows(case):
        s = claim_stem(row.claim)
        out[f"pass_{s}"] = None if row.ok is None else int(bool(row.ok))
        out[f"dev_{s}"] = None if row.dev is None else float(row.dev)
        if row.ok is not None:
            total += 1
            passed += int(bool(row.ok))
    out["claims_passed"], out["claims_total"] = passed, total
    return out
