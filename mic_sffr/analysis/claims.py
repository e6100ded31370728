"""The paper's Sec. 4 claims this project checks, each under a stable ID.

The ID is what code and tests refer to (mic_sffr/report/paper_report.py's rows, the campaign metrics'
``pass_<id>`` and ``dev_<id>`` columns, the compare report, the tests); the text is what a reader
sees beside it and may be reworded without breaking anything. IDs never change meaning: a claim
that is checked differently gets a new ID.

Scopes: ``case``, one run of a scenario; ``fig5``, each disturbed case of Fig. 5; ``cross``, a
comparison of several cases (Fig. 4's three M_des, Fig. 5's two).
"""
from __future__ import annotations

#: id -> (scope, text), in the report's order
CLAIMS: dict[str, tuple[str, str]] = {
    "contact": ("case", "contact time and axis"),
    "y_before": ("case", "y error before contact near zero"),
    "y_after": ("case", "y error vanishes after contact"),
    "final_x_literal": ("case", "final x error = final desired x - obstacle x (literal: CM at the wall)"),
    "final_x_edge": ("case", "final x error = final desired x - CM x at rest on the wall (edge reading)"),
    "eq27": ("case", "steady contact force = Kp e (Eq. 27 at rest)"),
    "imp_base": ("case", "designed impedance: base"),
    "imp_ee1": ("case", "designed impedance: end-effector 1"),
    "imp_ee2": ("case", "designed impedance: end-effector 2"),
    "imp_antenna": ("case", "designed impedance: antenna"),
    "imp_object": ("case", "designed impedance: object"),
    "orientation": ("case", "orientation error grows until contact, then converges to a limited value"),
    "dist_error": ("fig5", "disturbance-driven object error (onset to contact)"),
    "eq39_ratio": ("cross", "disturbance-driven error ratio (Eq. 39)"),
    "mdes_dist_smaller": ("cross", "smaller M_des, smaller errors under disturbance (before contact)"),
    "mdes_y_closer": ("cross", "decreasing M_des keeps the y error closer to zero before contact"),
    "mdes_rates_smaller": ("cross", "decreasing M_des gives smaller error rates (smoother tracking)"),
}

#: the claims every single run is checked for (a campaign run's pass_/dev_ columns), in order
CASE_CLAIMS: tuple[str, ...] = tuple(i for i, (scope, _) in CLAIMS.items() if scope == "case")


def text(claim_id: str) -> str:
    """The claim's text; KeyError naming the unknown ID and this file."""
    try:
        return CLAIMS[claim_id][1]
    except KeyError:
        raise KeyError(f"claim {claim_id!r}: no such claim ID (mic_sffr/analysis/claims.py CLAIMS)") from None
