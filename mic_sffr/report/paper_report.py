#!/usr/bin/env python3
"""The paper's Sec. 4 reproduced: report.md, fig4.png and fig5.png from five runs.

    python -m mic_sffr.report.paper_report RUNS_ROOT        (make paper: mic_sffr/report/paper_report.py runs/paper)

RUNS_ROOT holds one folder per reading (verbatim, unsaturated, governor, sweep, trace), each the
output of one campaign of campaigns/paper/ (make paper): its runs in RUNS_ROOT/READING/runs/*/,
each with ``telemetry.lcmlog``, its resolved ``scenario.toml`` and ``result.json``, whose record
names the run, its case and labels and the parameters it set (``scan_runs``). Or RUNS_ROOT holds
one folder per case (fig4_mdes_1, fig4_mdes_0p5, fig4_mdes_0p2, fig5_mdes_0p15, fig5_mdes_1p0),
whose ``run.json`` names the case's scenario: a single (verbatim) reading.
Measured figures come from the logs only (mic_sffr/analysis/run_analysis.py); the
expected values from the scenario files (scenarios/*.toml through
mic_sffr.scenario.scenario) and the paper's text. Writes RUNS_ROOT/report.md,
fig4.png (columns M_des 1, 0.5, 0.2) and fig5.png (columns 0.15, 1.0), rows
a) object position error b) error rates c) orientation error d) base and
end-effector errors. Exit status 1 when a case is missing (the report is
still written, saying which).
"""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mic_sffr.analysis import claims

from mic_sffr.telemetry import lcmlog
from mic_sffr.analysis import run_analysis as ra

REPO = Path(__file__).resolve().parents[2]

FIG4 = ("fig4_mdes_1", "fig4_mdes_0p5", "fig4_mdes_0p2")
FIG5 = ("fig5_mdes_0p15", "fig5_mdes_1p0")
CASES = FIG4 + FIG5
#: undisturbed twin of a Fig. 5 case (same M_des, same trajectory), for the disturbance-driven error
TWIN = {"fig5_mdes_1p0": "fig4_mdes_1"}

# Tolerances of the verdicts (the paper gives figures by eye only; these are ours).
TOL = {
    "contact_time_s": 0.5,            # "t ~ 7.5 s"
    "paper_contact_time_s": 7.5,
    "y_before_m": 5e-3,               # "very close to zero" before contact
    "y_final_m": 1e-3,                # "vanishes" after contact
    "final_x_m": 5e-3,                # final x error against the expected distance
    "eq27_rel": 0.02,                 # |Kp e + Kd e' + F_c| / (Kp e) at the end
    "impedance_rel": 0.05,            # fitted omega_n, zeta against the designed values
    "impedance_rel_se": 0.02,         # the fit must determine them to this (conditioning)
    "orientation_drift_rad_per_s": 1e-3,
    "ratio_abs": 0.03,                # disturbance error ratio against M_des ratio (Eq. 39)
}


@dataclass
class Row:
    case: str
    id: str                    # the claim's stable ID (mic_sffr/analysis/claims.py); its text is `claim`
    measured: str
    expected: str
    ok: bool | None            # None: not applicable / not measurable
    why: str = ""              # the reason when it departs
    tol: str = ""              # the tolerance of the verdict
    dev: float | None = None   # the deviation from the expectation, in the tolerance's units
                               # (|t_c - 7.5| s, max |e_y| m, |e_x - expected| m, |residual| / |Kp e|,
                               # max(|omega_n|, |zeta| relative error)); None where not a number

    @property
    def claim(self) -> str:
        return claims.text(self.id)

    @property
    def verdict(self) -> str:
        return {True: "PASS", False: "DEPART", None: "n/a"}[self.ok]


@dataclass
class Case:
    name: str
    path: Path
    rd: ra.RunData
    scn: object
    m_des: float
    kp: float
    kd: float
    contact: dict = field(default_factory=dict)
    scenario: str = ""


@dataclass(frozen=True)
class Run:
    """One run of a reading, as its record says what it is: its name, folder, paper case,
    labels and parameters, and the scenario it ran (its own resolved file, or a scenario name)."""
    name: str
    path: Path
    case: str | None
    scenario: str
    labels: dict = field(default_factory=dict)
    params: dict = field(default_factory=dict)


def _json(p: Path) -> dict:
    try:
        return json.loads(p.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{p}: not JSON: {e}") from None


def scan_runs(root: Path) -> dict[str, Run]:
    """{run name: Run} of one reading's folder, each run from its record, never from a file or
    folder name:
    - a campaign's runs (``root/runs/*/``, make paper): result.json's "run" record (mic_sffr/experiments/campaign:
      name, labels with the case, parameters) and the run's own scenario.toml;
    - else run folders directly under ``root`` (one per case, make run): run.json's scenario,
      which is the run's case when it is one of the paper's (CASES) as it stands.
    Only runs that hold a telemetry.lcmlog count."""
    out: dict[str, Run] = {}
    if not root.is_dir():
        return out
    camp = root / "runs"
    if camp.is_dir():
        for d in sorted(p for p in camp.iterdir() if p.is_dir() and (p / "telemetry.lcmlog").is_file()):
            rec = _json(d / "result.json").get("run") if (d / "result.json").is_file() else None
            if not rec:
                raise ValueError(f"{d}: a campaign run without a record (result.json \"run\")")
            labels = rec.get("labels") or {}
            out[rec["name"]] = Run(rec["name"], d, labels.get("case"), str(d / "scenario.toml"), labels,
                                   rec.get("params") or {})
        return out
    for d in sorted(p for p in root.iterdir() if p.is_dir() and (p / "telemetry.lcmlog").is_file()):
        if not (d / "run.json").is_file():
            continue
        name = Path(str(_json(d / "run.json").get("scenario", ""))).stem
        if name:
            out[name] = Run(name, d, name if name in CASES else None, name)
    return out


def find_runs(root: Path) -> dict[str, Run]:
    """{case: Run} of one reading's folder: each paper case's run (one per case)."""
    out: dict[str, Run] = {}
    for name, r in scan_runs(root).items():
        if r.case is not None:
            if r.case in out:
                raise ValueError(f"{root}: two runs for case {r.case}: {out[r.case].name} and {name}")
            out[r.case] = r
    return out


def load_run(r: Run) -> Case:
    """The Case of a run of a reading, named by its case, labelled by the run's name."""
    return load_case(r.case, r.path, r.scenario, label=r.name)


def load_case(name: str, path: Path, scenario_name: str | None = None, label: str | None = None) -> Case:
    """Case ``name`` from the run in ``path``, of scenario ``scenario_name`` (a name or a file;
    default: the case's own), shown as ``label`` (default: the scenario)."""
    from mic_sffr.scenario import scenario

    scn = scenario.load(scenario_name or name)
    rd = ra.extract(lcmlog.read(path / "telemetry.lcmlog"))
    c = scn.controller
    case = Case(name, path, rd, scn, c.desired_mass_kg, c.stiffness_N_per_m, c.damping_Ns_per_m)
    if rd.truth is None:
        raise ValueError(f"{path / 'telemetry.lcmlog'}: no MIC_PLANT_TRUTH (contact force and orientation need it)")
    case.contact = ra.contact_onset(rd.truth["t"], rd.truth["contact_force_N"])
    case.scenario = label or scenario_name or name
    return case


def wall_offset_m(scn) -> float:
    """How far right of the object's CM the wall acts, on the object x axis: grasp point 2's
    offset (the paper's case, obstacle.contact_point = "grasp2"), or 0 (contact at the CM)."""
    return 0.0 if scn.obstacle.contact_point == "cm" else float(scn.object.grasp_offset_m[1])


def _f(x, fmt=".4g"):
    return "-" if x is None else format(x, fmt)


def _pct(share):
    """A share in [0, 1] as a percentage with two decimals, "-" when None."""
    return _f(None if share is None else 100 * share, ".2f")


def _saturation_why(c: Case) -> str:
    """The reason of a departure when the base torque is clipped after contact (> 1 % of the cycles)."""
    tc = c.contact.get("time_s")
    if tc is None:
        return ""
    m = c.rd.t >= tc
    share = ra.clipped_share(c.rd.sat_ctrl, ra.SAT_BASE_TORQUE, m) or 0.0
    jshare = ra.clipped_share(c.rd.sat_ctrl, ra.SAT_JOINTS, m) or 0.0
    if share <= 0.01 and jshare <= 0.01:
        return ""
    return (f"actuator limits bind after contact (base torque clipped in {100 * share:.0f} %, a joint in "
            f"{100 * jshare:.0f} % of the cycles): the base cannot hold the contact torque and rotates")


def _fit_candidates(fits: dict, names) -> list[tuple[str, dict]]:
    return [(n, fits[n]) for n in names if fits.get(n) and fits[n]["rel_se_omega"] is not None
            and fits[n]["rel_se_zeta"] is not None]


def _best_fit(cand: list[tuple[str, dict]]) -> tuple[str, dict] | None:
    """A subsystem's figure among its axes' fits (``_fit_candidates``): the best-conditioned
    axis (smallest rel. s.e. sum), or None."""
    return min(cand, key=lambda nf: nf[1]["rel_se_omega"] + nf[1]["rel_se_zeta"]) if cand else None


def _fit_holds(f: dict, des: dict) -> bool:
    """Eq. 27 holds: the fit determines both parameters and both are within tolerance."""
    return (max(f["rel_se_omega"], f["rel_se_zeta"]) <= TOL["impedance_rel_se"]
            and abs(f["omega_n_rad_per_s"] / des["omega_n_rad_per_s"] - 1) <= TOL["impedance_rel"]
            and abs(f["zeta"] / des["zeta"] - 1) <= TOL["impedance_rel"])


def _rcc_why(c: Case, name: str, fit: dict) -> str:
    """The reason of an end-effector 2 fit departure (asked only when the object's own fit holds)
    when the RCC's deflection is a sizeable part of its error in the fit window (> 5 % of the
    object error's peak) and accounts for the difference from the object's (the residual
    e_E2 - e_G - delta below a quarter of the deflection), else ""."""
    rd = c.rd
    if rd.truth is None or "rcc_deflection_m" not in rd.truth or fit.get("t0_s") is None:
        return ""
    ax = {"xE2": 0, "yE2": 1}[name]
    r = ra.rcc_deflection_in_error(rd.t, rd.task_err[:, 5 + ax], rd.obj_err[:, ax],
                                   ra.truth_on(rd, "rcc_deflection_m")[:, ax], fit["t0_s"], fit["t1_s"])
    if r["deflection_peak_m"] <= 0.05 * r["object_error_peak_m"] or r["residual_peak_m"] > 0.25 * r["deflection_peak_m"]:
        return ""
    return (f"end-effector 2 holds the object through the RCC, which must deflect to carry its share of Eq. 17's "
            f"force: its error is the object's plus the deflection (peak {1e3 * r['deflection_peak_m']:.2f} mm against "
            f"an object error of {1e3 * r['object_error_peak_m']:.2f} mm; e_E2 - e_G - delta at most "
            f"{1e3 * r['residual_peak_m']:.3f} mm), a response of the RCC's own spring-damper, not Eq. 27's; "
            f"see the chain of evidence")


#: the impedance claims' subsystem (run_analysis's fit groups) -> claim ID
IMPEDANCE_IDS = {"base": "imp_base", "end-effector 1": "imp_ee1", "end-effector 2": "imp_ee2",
                 "antenna": "imp_antenna", "object": "imp_object"}


def case_rows(c: Case) -> list[Row]:
    rd, scn = c.rd, c.scn
    rows: list[Row] = []
    ct = c.contact
    tc = ct["time_s"]
    # 1. contact time and axis
    if tc is None:
        rows.append(Row(c.name, "contact", "no contact", "t ~ 7.5 s, x only", False,
                        "the object never touched the obstacle"))
    else:
        ok = abs(tc - TOL["paper_contact_time_s"]) <= TOL["contact_time_s"] and ct["axis"] == "x" \
            and ct["other_axis_max_N"] <= ct["threshold_N"]
        rows.append(Row(c.name, "contact",
                        f"t = {tc:.3f} s, axis {ct['axis']}, other axis max {ct['other_axis_max_N']:.3g} N",
                        "t ~ 7.5 s, x only", ok,
                        "" if ok else "contact time or axis differs from the paper's",
                        tol=f"± {TOL['contact_time_s']} s; |F_y| < {ct['threshold_N']} N",
                        dev=abs(tc - TOL["paper_contact_time_s"])))
    # 2-3. y error before / after contact
    yb = ra.error_before_after(rd.t, rd.obj_err[:, 1], tc)
    disturbed = bool(np.any(rd.truth["disturbance_active"]))
    dist_why = ("the step disturbances stay on: Eq. 39 leaves the disturbance-driven error "
                "-M_des H~^-1 Q~_dist / Kp at rest, which a PD impedance does not remove")
    ok = yb["max_abs_before"] is not None and yb["max_abs_before"] <= TOL["y_before_m"]
    rows.append(Row(c.name, "y_before", f"max |e_y| = {_f(yb['max_abs_before'])} m",
                    "very close to 0", ok,
                    "" if ok else (dist_why if disturbed else "y error before contact is not small"),
                    tol=f"max <= {TOL['y_before_m']} m", dev=yb["max_abs_before"]))
    ok = abs(yb["final"]) <= TOL["y_final_m"]
    sat_why = _saturation_why(c)
    why = "" if ok else (dist_why if disturbed else sat_why or (
        "y error does not vanish after contact: it follows the object's orientation, which drifts after "
        "contact (the end-effectors' y errors), see the chain of evidence"))
    rows.append(Row(c.name, "y_after",
                    f"final e_y = {yb['final']:.3g} m (mean of last {yb['final_window_s']} s)",
                    "0 (vanishes)", ok, why, tol=f"|e_y| <= {TOL['y_final_m']} m"))
    # 4-5. final x error vs distance to the obstacle, two readings
    tr = scn.trajectory
    x_des_inf = tr.object_start_m[0] + tr.object_travel_m[0]
    edge = wall_offset_m(scn)
    fx = ra.final_x_error_vs_obstacle(rd.t, rd.obj_err[:, 0], rd.obj_des[:, 0], scn.obstacle.x_m,
                                      edge, ra.truth_on(rd, "contact_penetration_m"),
                                      x_des_final_m=x_des_inf)
    d = fx["final_error_m"] - fx["literal_expected_m"]
    ok = abs(d) <= TOL["final_x_m"]
    rows.append(Row(c.name, "final_x_literal",
                    f"e_x = {fx['final_error_m']:.4f} m",
                    f"x_des(end) - x_w = {fx['literal_expected_m']:.4f} m "
                    f"(t->inf: {fx['literal_expected_asymptote_m']:.4f} m)", ok,
                    tol=f"± {TOL['final_x_m']} m",
                    why="" if ok else (f"the wall is touched by the object's right grasp edge, "
                    f"{edge} m right of the CM, not by the CM, so the CM stops that much short" if edge > 0
                    else sat_why or "the object does not come to rest against the wall at the end of the run")))
    d = fx["final_error_m"] - fx["edge_expected_m"]
    ok = abs(d) <= TOL["final_x_m"]
    rows.append(Row(c.name, "final_x_edge",
                    f"e_x = {fx['final_error_m']:.4f} m (penetration {fx['penetration_m'] * 1e3:.3f} mm)",
                    f"x_des(end) - (x_w - {edge} + p) = {fx['edge_expected_m']:.4f} m", ok,
                    "" if ok else (sat_why or "the object does not come to rest against the wall at the end of the run"),
                    tol=f"± {TOL['final_x_m']} m", dev=abs(d)))
    # 6. steady contact force vs Kp e (Eq. 27 at rest)
    if tc is not None and rd.truth["in_contact"][-1]:
        sf = ra.steady_contact_force(rd.t, rd.obj_err[:, 0], rd.obj_err_rate[:, 0],
                                     ra.truth_on(rd, "contact_force_N")[:, 0], c.kp, c.kd)
        rel = abs(sf["eq27_residual_N"]) / abs(sf["kp_e_N"]) if sf["kp_e_N"] else None
        ok = rel is not None and rel <= TOL["eq27_rel"]
        rows.append(Row(c.name, "eq27",
                        f"F_c,x = {sf['force_N']:.2f} N, Kp e_x = {sf['kp_e_N']:.2f} N, -F/(Kp e) = {sf['ratio']:.4f}; "
                        f"Kp e + Kd e' + F_c = {sf['eq27_residual_N']:.3g} N",
                        "Kp e + Kd e' + F_c = 0", ok, tol=f"{100 * TOL['eq27_rel']:.0f} % of Kp e", why=
                        "" if ok else ("with the disturbances on, the balance at rest is Eq. 39's, "
                                       "Kp e + F_c = -M_des H~^-1 Q~_dist, not Eq. 27's" if bool(rd.truth["disturbance_active"][-1])
                                       else "the object does not show the designed stiffness against the wall"),
                        dev=rel))
    else:
        rows.append(Row(c.name, "eq27", "not in contact at the end",
                        "in contact", False, sat_why or (
                            "no steady contact to measure: the object bounces off the wall, the contact-force loop "
                            "(gain about H_b / M_des) made unstable at small M_des by the estimate's low-pass; see the "
                            "chain of evidence"), tol="-"))
    # 7-11. designed impedance per subsystem
    des = ra.designed_impedance(c.m_des, c.kp, c.kd)
    fits = ra.impedance_fits(rd)
    groups = {"base": ("x0", "y0", "psi0"), "end-effector 1": ("xE1", "yE1"), "end-effector 2": ("xE2", "yE2"),
              "antenna": ("phi3",), "object": ("object_x", "object_y")}
    obj_best = _best_fit(_fit_candidates(fits, groups["object"]))
    object_holds = obj_best is not None and _fit_holds(obj_best[1], des)
    for g, names in groups.items():
        cand = _fit_candidates(fits, names)
        best = _best_fit(cand)
        exp = f"omega_n = {des['omega_n_rad_per_s']:.3f} rad/s, zeta = {des['zeta']:.3f}"
        itol = f"± {100 * TOL['impedance_rel']:.0f} %, fit s.e. <= {100 * TOL['impedance_rel_se']:.0f} %"
        if best is None:
            rows.append(Row(c.name, IMPEDANCE_IDS[g], "no free-response window (contact, saturation)",
                            exp, False, "no window without contact and saturation excites this subsystem", tol=itol))
            continue
        n, f = best
        ew = f["omega_n_rad_per_s"] / des["omega_n_rad_per_s"] - 1
        ez = f["zeta"] / des["zeta"] - 1
        cond = max(f["rel_se_omega"], f["rel_se_zeta"]) <= TOL["impedance_rel_se"]
        ok = _fit_holds(f, des)
        why = ""
        if not cond:
            why = "the free-response window does not determine both parameters (weak excitation of one mode)"
        elif not ok:
            why = "the fitted impedance differs from the designed one"
        if not ok and g == "end-effector 2" and object_holds:
            why = _rcc_why(c, n, f) or why
            if g == "antenna":
                why = (f"the antenna starts at rest at its desired angle (a constant); its error, at most "
                       f"{float(np.max(np.abs(rd.task_err[:, 7]))):.2g} rad, is driven only through the coupling "
                       "with the other blocks, so the window holds a forced response, not Eq. 27's free one")
        others = ", ".join(f"{m}: {fits[m]['omega_n_rad_per_s']:.2f}/{fits[m]['zeta']:.3f}" for m, _ in cand if m != n)
        rows.append(Row(c.name, IMPEDANCE_IDS[g],
                        f"{n}: omega_n = {f['omega_n_rad_per_s']:.3f} ({100 * ew:+.2f} %), zeta = {f['zeta']:.3f} "
                        f"({100 * ez:+.2f} %), window {f['t0_s']:.3f}-{f['t1_s']:.3f} s, rel. s.e. "
                        f"{100 * max(f['rel_se_omega'], f['rel_se_zeta']):.2f} %" + (f"; others {others}" if others else ""),
                        exp, ok, why, tol=itol, dev=max(abs(ew), abs(ez))))
    # 12. orientation error
    to, eo, src = ra.orientation_error(rd)
    os_ = ra.orientation_stats(to, eo, tc)
    grows = os_["at_contact"] is not None and abs(os_["at_contact"]) > abs(os_["initial"])
    conv = os_["final_drift_rad_per_s"] is not None and abs(os_["final_drift_rad_per_s"]) <= TOL["orientation_drift_rad_per_s"]
    rows.append(Row(c.name, "orientation",
                    f"{_f(os_['initial'])} -> {_f(os_['at_contact'])} rad at contact -> final {_f(os_['final'])} rad, "
                    f"drift {_f(os_['final_drift_rad_per_s'])} rad/s ({src})",
                    "grows from 0 until contact, then converges", grows and conv,
                    "" if grows and conv else ("does not grow before contact" if not grows else (sat_why or (
                        "still drifting at the end: with pivoted grasps the object is a strut compressed between "
                        "end-effector 1 and the wall, held in orientation only by the end-effectors' y stiffness; "
                        "see the chain of evidence"))),
                    tol=f"final drift <= {TOL['orientation_drift_rad_per_s']} rad/s"))
    return rows


def _pre_contact_max(c: Case, arr) -> float:
    tc = c.contact["time_s"]
    m = c.rd.t < tc if tc is not None else np.ones(len(c.rd.t), bool)
    return float(np.max(np.abs(arr[m])))


def cross_rows(cases: dict[str, Case]) -> tuple[list[Row], dict]:
    rows: list[Row] = []
    extra: dict = {}
    # Eq. 39: disturbance-driven error proportional to M_des
    de = {}
    for n in FIG5:
        if n not in cases:
            continue
        c = cases[n]
        t_on = ra.disturbance_onset(c.rd)
        if t_on is None:
            continue
        tw = cases.get(TWIN.get(n, ""))
        de[n] = ra.disturbance_error(c.rd.t, c.rd.obj_err, t_on, c.contact["time_s"],
                                     t_ref=tw.rd.t if tw else None, e_ref=tw.rd.obj_err if tw else None)
        rows.append(Row(n, "dist_error",
                        f"onset {t_on:.3f} s; peak |Δe| = {de[n]['peak_delta_norm'] * 1e3:.3f} mm "
                        f"(x {de[n]['peak_delta'][0] * 1e3:.3f}, y {de[n]['peak_delta'][1] * 1e3:.3f} mm)"
                        + (f"; against undisturbed twin {TWIN[n]}: {de[n]['peak_twin_norm'] * 1e3:.3f} mm"
                           if "peak_twin_norm" in de[n] else ""),
                        "proportional to M_des (Eq. 39)", None, tol="-"))
    extra["disturbance"] = de
    if all(n in de for n in FIG5):
        a, b = cases[FIG5[0]], cases[FIG5[1]]
        want = a.m_des / b.m_des
        got = de[FIG5[0]]["peak_delta_norm"] / de[FIG5[1]]["peak_delta_norm"]
        ok = abs(got - want) <= TOL["ratio_abs"]
        rows.append(Row("fig5 0.15 vs 1.0", "eq39_ratio",
                        f"{got:.4f}", f"M_des ratio {want:.4f}", ok, tol=f"± {TOL['ratio_abs']}", why=
                        "" if ok else "the error does not scale with M_des: saturation of the base actuators "
                        "during the disturbance, or a different configuration (H~) between the runs, breaks Eq. 39's "
                        "proportionality"))
        smaller = []
        for lab, get in (("object", lambda c: c.rd.obj_err), ("base", lambda c: c.rd.task_err[:, 0:2]),
                         ("EE1", lambda c: c.rd.task_err[:, 3:5]), ("EE2", lambda c: c.rd.task_err[:, 5:7])):
            ma, mb = _pre_contact_max(a, get(a)), _pre_contact_max(b, get(b))
            smaller.append((lab, ma, mb))
        ok = all(ma < mb for _, ma, mb in smaller)
        rows.append(Row("fig5 0.15 vs 1.0", "mdes_dist_smaller",
                        "; ".join(f"{lab} {ma * 1e3:.2f} vs {mb * 1e3:.2f} mm" for lab, ma, mb in smaller),
                        "each 0.15 < 1.0", ok, "" if ok else "a subsystem's error is not smaller with the smaller M_des",
                        tol="strict"))
    if all(n in cases for n in FIG4):
        ys = [_pre_contact_max(cases[n], cases[n].rd.obj_err[:, 1]) for n in FIG4]
        rs = [_pre_contact_max(cases[n], cases[n].rd.obj_err_rate) for n in FIG4]
        ok = ys[0] >= ys[1] >= ys[2]
        rows.append(Row("fig4 1 / 0.5 / 0.2", "mdes_y_closer",
                        " / ".join(f"{y * 1e3:.3f}" for y in ys) + " mm", "non-increasing", ok,
                        "" if ok else "the y error does not decrease with M_des", tol="-"))
        ok = rs[0] >= rs[1] >= rs[2]
        rows.append(Row("fig4 1 / 0.5 / 0.2", "mdes_rates_smaller",
                        " / ".join(f"{r:.4f}" for r in rs) + " m/s (max before contact)", "non-increasing", ok, tol="-", why=
                        "" if ok else "the error rates do not decrease with M_des (the start-up transient, "
                        "limited by actuator saturation, dominates the maximum)"))
    return rows, extra


# ---------------------------------------------------------------------------------------------
# Figures
# ---------------------------------------------------------------------------------------------

READING_STYLE = {"verbatim": "the paper's limits", "unsaturated": "every limit lifted"}


def _robust_ylim(ax, series, t_view: float, pad: float = 0.15):
    """y limits from the samples with t <= t_view of every (t, y) in ``series`` (so the
    approach and the contact stay readable when a case diverges later); returns True when
    some later sample falls outside (the panel then says so)."""
    lo, hi, off = np.inf, -np.inf, False
    for t, y in series:
        t = np.asarray(t, float)
        y = np.asarray(y, float)
        m = t <= t_view
        if m.any():
            lo, hi = min(lo, float(np.nanmin(y[m]))), max(hi, float(np.nanmax(y[m])))
    if not np.isfinite(lo):
        return False
    span = max(hi - lo, 1e-6)
    lo, hi = lo - pad * span, hi + pad * span
    for t, y in series:
        y = np.asarray(y, float)
        if np.any(y < lo) or np.any(y > hi):
            off = True
    ax.set_ylim(lo, hi)
    return off


def _panels(col, c: Case, t_view: float, first: bool, ylims=None):
    """Rows a) object position error x, y; b) error rates; c) orientation error (plant truth);
    d) base and end-effector position errors X~ - the paper's Figs. 4 and 5."""
    rd, tc = c.rd, c.contact["time_s"]
    t = rd.t
    data = [[(t, rd.obj_err[:, 0]), (t, rd.obj_err[:, 1])],
            [(t, rd.obj_err_rate[:, 0]), (t, rd.obj_err_rate[:, 1])], None, None]
    col[0].plot(t, rd.obj_err[:, 0], lw=0.9, label="e_x")
    col[0].plot(t, rd.obj_err[:, 1], lw=0.9, label="e_y")
    col[1].plot(t, rd.obj_err_rate[:, 0], lw=0.9, label="de_x/dt")
    col[1].plot(t, rd.obj_err_rate[:, 1], lw=0.9, label="de_y/dt")
    to, eo, _ = ra.orientation_error(rd)
    col[2].plot(to, eo, lw=0.9, color="C2", label="theta_des - theta")
    data[2] = [(to, eo)]
    d = []
    for i, lab in ((0, "x0"), (1, "y0"), (3, "xE1"), (4, "yE1"), (5, "xE2"), (6, "yE2")):
        col[3].plot(t, rd.task_err[:, i], lw=0.8, label=lab)
        d.append((t, rd.task_err[:, i]))
    data[3] = d
    labels = ("a) object position error [m]", "b) error rate [m/s]", "c) orientation error [rad]",
              "d) base / EE errors [m]")
    for k, ax in enumerate(col):
        if ylims is not None:
            ax.set_ylim(*ylims[k])
            off = any(np.any((np.asarray(y) < ylims[k][0]) | (np.asarray(y) > ylims[k][1])) for _, y in data[k])
        else:
            off = _robust_ylim(ax, data[k], t_view)
        if tc is not None:
            ax.axvline(tc, color="k", lw=0.8, ls=":")
        if off:
            ax.text(0.99, 0.03, "off scale later", transform=ax.transAxes, ha="right", va="bottom",
                    fontsize=FONT["note"], color="C3")
        ax.grid(True, lw=0.3)
        ax.tick_params(labelsize=FONT["tick"])
        if first:
            ax.set_ylabel(labels[k], fontsize=FONT["label"])
        ax.legend(fontsize=FONT["legend"], loc="upper right", ncol=2)
    col[-1].set_xlabel("t [s]", fontsize=FONT["label"])
    return [ax.get_ylim() for ax in col]


#: the figures' font sizes [pt]: at FIG_DPI, a pt is 1.5 px, so the smallest text (legends) is
#: 12 px high in the PNG, legible without zooming
FONT = {"note": 9, "tick": 9, "label": 10, "legend": 8, "title": 10, "suptitle": 13}
FIG_DPI = 110


def paper_figure(readings: dict[str, dict[str, Case]], names, titles, out: Path, suptitle: str) -> Path:
    """One column pair per case: each reading's run (verbatim, unsaturated) side by side, rows
    a)-d) as in the paper; dotted line: contact (|F| > 1 N). Each pair shares the y scale of
    its unsaturated run (which does not diverge), or of the first 10 s without one, so the
    approach and the contact stay readable and a divergence goes off scale (marked)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rnames = [r for r in ("verbatim", "unsaturated") if r in readings] or list(readings)
    ncol = len(names) * len(rnames)
    fig, axs = plt.subplots(4, ncol, figsize=(3.8 * ncol, 12.0), sharex=True, squeeze=False)
    for j, (n, ti) in enumerate(zip(names, titles)):
        ylims = None
        order = sorted(range(len(rnames)), key=lambda k: rnames[k] != "unsaturated")
        for k in order:
            r = rnames[k]
            col = axs[:, j * len(rnames) + k]
            c = readings[r].get(n)
            head = f"{ti}\n{r} ({READING_STYLE.get(r, r)})"
            if c is None:
                col[0].set_title(head + ": run missing", fontsize=FONT["title"])
                continue
            tc = c.contact["time_s"]
            col[0].set_title(head + (f"\ncontact {tc:.2f} s" if tc is not None else "\nno contact"), fontsize=FONT["title"])
            lims = _panels(col, c, t_view=np.inf if r == "unsaturated" else 10.0, first=(j == 0 and k == 0),
                           ylims=ylims)
            if ylims is None:
                ylims = lims
    fig.suptitle(suptitle, fontsize=FONT["suptitle"])
    fig.tight_layout()
    fig.savefig(out, dpi=FIG_DPI)
    plt.close(fig)
    return out


def _configs(c: Case, times):
    """System configurations (mic_sffr.scenario.kinematics) at the truth samples nearest to ``times``."""
    from mic_sffr.scenario import kinematics

    tr = c.rd.truth
    out = []
    for t in times:
        i = int(np.clip(np.searchsorted(tr["t"], t), 0, len(tr["t"]) - 1))
        q = np.asarray(tr["q"][i], float)
        th = float(tr["object_angle_rad"][i])
        g = kinematics.configuration(c.scn.appendages, c.scn.base, c.scn.object, (q[0], q[1]), q[2], q[3:], th)
        out.append((float(tr["t"][i]), g, np.asarray(tr["object_position_m"][i], float), th))
    return out


def _draw_config(ax, c: Case, t, g, obj, th, alpha=1.0, label=True):
    import matplotlib.patches as mp

    b, psi = g.base_position, g.base_angle
    h = 0.5   # half side of the drawn base (mount radius 0.5 m)
    R = np.array([[np.cos(psi), -np.sin(psi)], [np.sin(psi), np.cos(psi)]])
    sq = (R @ np.array([[-h, -h], [h, -h], [h, h], [-h, h]]).T).T + np.asarray(b)
    ax.add_patch(mp.Polygon(sq, closed=True, fill=False, lw=1.2, color="C0", alpha=alpha))
    for js, tip in zip(g.joints, g.tips):
        pts = np.array(list(js) + [tip])
        ax.plot(pts[:, 0], pts[:, 1], "-o", color="C1", lw=1.5, ms=2.5, alpha=alpha)
    u = np.array([np.cos(th), np.sin(th)])
    ge = c.scn.object.grasp_offset_m
    p1, p2 = obj - ge[0] * u, obj + ge[1] * u
    ax.plot([p1[0], p2[0]], [p1[1], p2[1]], "-", color="C3", lw=3.0, alpha=alpha)
    ax.plot(*obj, "o", color="C3", ms=3, alpha=alpha)
    if label:
        ax.annotate(f"{t:.1f} s", xy=(b[0], b[1] - 0.75), ha="center", fontsize=7, alpha=alpha)


def maneuver_figure(c: Case, out: Path, times=(0.0, 3.0, 6.0, 7.5, 12.0, 20.0), title: str = "") -> Path:
    """The maneuver in the x-y plane from the telemetry log (plant truth): one panel per
    instant with the base (square), the links (joints as dots), the object (red bar between
    its grasp points), the wall, and the base and object CM paths so far."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tmax = float(c.rd.truth["t"][-1])
    cfgs = _configs(c, sorted({min(t, tmax) for t in times}))
    ncol = 3
    nrow = (len(cfgs) + ncol - 1) // ncol
    fig, axs = plt.subplots(nrow, ncol, figsize=(5.0 * ncol, 2.9 * nrow), squeeze=False, sharex=True, sharey=True)
    tr = c.rd.truth
    po, q = np.asarray(tr["object_position_m"]), np.asarray(tr["q"])
    xw = c.scn.obstacle.x_m
    for ax, (t, g, obj, th) in zip(axs.flat, cfgs):
        m = tr["t"] <= t
        ax.plot(po[m, 0], po[m, 1], lw=0.7, color="C3", ls="--")
        ax.plot(q[m, 0], q[m, 1], lw=0.7, color="C0", ls="--")
        _draw_config(ax, c, t, g, obj, th, label=False)
        ax.axvline(xw, color="k", lw=2.5)
        fc = tr["contact_force_N"][int(np.clip(np.searchsorted(tr["t"], t), 0, len(tr["t"]) - 1))][0]
        ax.set_title(f"t = {t:.1f} s   psi0 = {g.base_angle:+.3f} rad   F_c,x = {fc:.1f} N", fontsize=8)
        ax.set_aspect("equal")
        ax.set_xlim(-1.6, xw + 0.4)
        ax.set_ylim(-1.5, 1.5)
        ax.grid(True, lw=0.3)
    for ax in list(axs.flat)[len(cfgs):]:
        ax.axis("off")
    for ax in axs[-1]:
        ax.set_xlabel("x [m]")
    for ax in axs[:, 0]:
        ax.set_ylabel("y [m]")
    fig.suptitle(title or f"{c.scenario}: the maneuver from the telemetry log (plant truth). Blue: base and its CM "
                 "path; orange: arms and antenna; red: object and its CM path; black: the wall", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def maneuver_animation(c: Case, out: Path, step_s: float = 0.25, fps: int = 12) -> Path:
    """GIF of the maneuver (matplotlib PillowWriter), one frame per ``step_s`` of plant time."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import PillowWriter

    tmax = float(c.rd.truth["t"][-1])
    cfgs = _configs(c, np.arange(0.0, tmax + 1e-9, step_s))
    fig, ax = plt.subplots(figsize=(8, 3.6))
    xw = c.scn.obstacle.x_m
    w = PillowWriter(fps=fps)
    with w.saving(fig, str(out), dpi=70):
        for t, g, obj, th in cfgs:
            ax.clear()
            _draw_config(ax, c, t, g, obj, th, label=False)
            ax.axvline(xw, color="k", lw=2)
            ax.set_aspect("equal")
            ax.set_xlim(-1.6, xw + 0.4)
            ax.set_ylim(-1.5, 1.5)
            ax.grid(True, lw=0.3)
            f = c.rd.truth["contact_force_N"][int(np.clip(np.searchsorted(c.rd.truth["t"], t), 0,
                                                          len(c.rd.truth["t"]) - 1))]
            ax.set_title(f"{c.scenario}  t = {t:5.2f} s  F_c,x = {f[0]:7.1f} N", fontsize=9)
            w.grab_frame()
    plt.close(fig)
    return out


# ---------------------------------------------------------------------------------------------
# Report
# ---------------------------------------------------------------------------------------------

METHOD = """\
## How the figures are measured

- Source: each run's `telemetry.lcmlog` only (mic_sffr/analysis/run_analysis.py, the same code as
  `mic_sffr/report/plot_run.py`); expected values from the scenario files and the paper's Sec. 4.
- Time axis: plant simulated time (controller rows at the plant time of the sensor sample they used).
- Errors are `desired - actual` (controller status, i.e. what the controller estimated). The
  contact force is the plant's true force on the object; contact starts when |F| first exceeds
  1 N. "Final" and "steady" values are means over the last 0.5 s of the run.
- Orientation error: plant truth, initial angle - angle (the object's angle is not controlled).
- Designed impedance (Eq. 27): per controlled variable, a second-order model
  e'' + 2 zeta omega_n e' + omega_n^2 e = c fitted to e and e' over a free-response window
  (law active, no actuator clipped, before the first contact, disturbance state constant; at
  most 1.5 s) by an equation-error least-squares start and an output-error fit of the closed-form
  response (mic_sffr/analysis/run_analysis.py `fit_second_order`). The subsystem's figure is its
  best-conditioned axis; a fit whose relative standard error exceeds
  {se:.0f} % is not accepted (an overdamped response dominated by its slow exponential does not
  determine omega_n and zeta separately). Designed: omega_n = sqrt(Kp/M_des), zeta = Kd/(2 sqrt(Kp M_des)).
- Final x error, two readings of "converges to the distance between the final desired
  x-position and the obstacle x-position": literal (x_des - x_w) and edge (the wall is touched by
  the object's right grasp edge, 0.2 m right of the CM, which penetrates by p = F/k_w, so the CM
  rests at x_w - 0.2 + p). "Final desired x" is x_des at the end of the run (the trajectory is
  still moving); its t -> inf value is given too.
- Disturbance-driven error (Eq. 39): peak |e(t) - e(t_on-)| of the object error vector from the
  disturbance onset to contact; with the undisturbed twin (same M_des) also against that run.
"""


def _esc(s) -> str:
    return str(s).replace("|", "\\|")


def reading_rows(cases: dict[str, Case]) -> tuple[list[Row], list[Row], dict]:
    rows = [r for n in CASES if n in cases for r in case_rows(cases[n])]
    xrows, extra = cross_rows(cases)
    return rows, xrows, extra


def counts(rows: list[Row]) -> dict:
    return {"PASS": sum(r.ok is True for r in rows), "DEPART": sum(r.ok is False for r in rows),
            "n/a": sum(r.ok is None for r in rows)}


def headline(all_rows: dict[str, list[Row]], trace: dict | None = None) -> str:
    """PASS / DEPART per reading, and with the trace results how many unsaturated departures
    an experiment traced."""
    h = "; ".join(f"{r}: PASS {c['PASS']}, DEPART {c['DEPART']}" for r, c in
                  ((r, counts(rows)) for r, rows in all_rows.items()))
    if trace and "departures" in trace:
        h += f"; unsaturated departures traced to their cause: {trace['traced']} of {trace['departures']}"
    return h


def by_claim(all_rows: dict[str, list[Row]]) -> dict[tuple[str, str], dict[str, Row]]:
    """{(case, claim ID): {reading: Row}}, in the order the claims first appear."""
    by: dict[tuple[str, str], dict[str, Row]] = {}
    for r, rows in all_rows.items():
        for row in rows:
            by.setdefault((row.case, row.id), {})[r] = row
    return by


def claims_table(all_rows: dict[str, list[Row]]) -> list[str]:
    """One row per (case, claim): expected and tolerance once, then measured and verdict per reading."""
    rnames = list(all_rows)
    by = by_claim(all_rows)
    keys = list(by)
    L = ["| case | claim | expected | tolerance | " + " | ".join(f"{r}: measured | {r}: verdict" for r in rnames) + " |",
         "|---|---|---|---|" + "---|---|" * len(rnames)]
    for k in keys:
        any_row = next(iter(by[k].values()))
        cells = []
        for r in rnames:
            row = by[k].get(r)
            cells += [_esc(row.measured), row.verdict] if row else ["(no run)", "-"]
        L.append(f"| {_esc(k[0])} | {_esc(any_row.claim)} (`{k[1]}`) | {_esc(expected_cell(by[k]))} | {_esc(any_row.tol)} | "
                 + " | ".join(cells) + " |")
    return L


CLAIMS_HEAD = "## Claims of Sec. 4, both readings"


def verdict_tables(all_rows: dict[str, list[Row]]) -> list[str]:
    """Per case one short table: each claim's verdict in each reading (what it expects, its
    tolerance and what each run measured: claims_table, in claims.md)."""
    rnames = list(all_rows)
    by = by_claim(all_rows)
    keys = list(by)
    L = []
    for case in dict.fromkeys(k[0] for k in keys):
        L += [f"### {case}", "", "| claim | " + " | ".join(rnames) + " |", "|---|" + "---|" * len(rnames)]
        for k in (k for k in keys if k[0] == case):
            row = next(iter(by[k].values()))
            L.append(f"| {_esc(row.claim)} (`{k[1]}`) | "
                     + " | ".join(by[k][r].verdict if r in by[k] else "(no run)" for r in rnames) + " |")
        L.append("")
    return L


def expected_cell(rows_by_reading: dict[str, Row]) -> str:
    """The expected value of one (case, claim): once when every reading expects the same, else
    per reading (an expectation taken from the run itself, such as the desired x at the end of a
    run that stopped early, differs between readings; the first reading's must not stand for all)."""
    exp = {r: row.expected for r, row in rows_by_reading.items()}
    if len(set(exp.values())) == 1:
        return next(iter(exp.values()))
    return "; ".join(f"{r}: {e}" for r, e in exp.items())


def departures(rows: list[Row]) -> list[str]:
    dep = [r for r in rows if r.ok is False]
    if not dep:
        return ["Every claim checked holds within the stated tolerances."]
    by: dict[str, list[Row]] = {}
    for r in dep:
        by.setdefault(r.id, []).append(r)
    L = []
    for cid, rs in by.items():
        cases_of: dict[str, list[str]] = {}
        for r in rs:
            cases_of.setdefault(r.why or "see the table", []).append(r.case)
        L.append(f"- **{claims.text(cid)}** (`{cid}`): " + "; ".join(f"{why} ({', '.join(cs)})" for why, cs in cases_of.items()) + ".")
    return L


def saturation_lines(readings: dict[str, dict[str, Case]]) -> list[str]:
    L = ["| reading | case | limits (thrust / base torque / joints) | base torque clipped (run) | ... after contact "
         "| thrust clipped | joints clipped |", "|---|---|---|---|---|---|---|"]
    for r, cases in readings.items():
        for n in CASES:
            if n not in cases:
                continue
            c = cases[n]
            rd, tc = c.rd, c.contact.get("time_s")
            sat = rd.sat_ctrl
            tq, th, jt = (ra.clipped_share(sat, b) for b in (ra.SAT_BASE_TORQUE, ra.SAT_THRUST, ra.SAT_JOINTS))
            after = ra.clipped_share(sat, ra.SAT_BASE_TORQUE, rd.t >= tc) if tc is not None else None
            share_after = f"{100 * after:.1f} %" if after is not None else "no contact"
            lim = (f"{c.scn.base.thrust_limit_N[0]:g} N / {c.scn.base.torque_limit_Nm:g} N m / "
                   f"{max(x for a in c.scn.appendages for x in a.joint_torque_limit_Nm):g} N m")
            L.append(f"| {r} | {n} | {lim} | {100 * tq:.1f} % | {share_after} | {100 * th:.1f} % "
                     f"| {100 * jt:.1f} % |")
    return L


#: governor targets (with the paper's limits, Fig. 4 cases)
GOV = {"object_band_m": 0.05, "attitude_rad": 0.2, "torque_sat_share": 0.05, "identity": 1e-9}


def governor_metrics(c: Case) -> dict:
    rd, tr, tc = c.rd, c.rd.truth, c.contact["time_s"]
    psi = np.asarray(tr["q"])[:, 2]
    out = {"contact_s": tc, "in_contact_end": bool(tr["in_contact"][-1]),
           "max_attitude_rad": float(np.max(np.abs(psi)))}
    rest_x = c.scn.obstacle.x_m - wall_offset_m(c.scn)
    po = np.asarray(tr["object_position_m"], float)
    if tc is not None:
        m = tr["t"] >= tc
        y_des = c.scn.trajectory.object_start_m[1] + c.scn.trajectory.object_travel_m[1]
        out["max_off_wall_m"] = float(np.max(rest_x - po[m, 0]))
        out["max_abs_y_err_m"] = float(np.max(np.abs(po[m, 1] - y_des)))
        ma = rd.t >= tc
        out["torque_sat_share_after"] = ra.clipped_share(rd.sat_ctrl, ra.SAT_BASE_TORQUE, ma)
        out["thrust_sat_share_after"] = ra.clipped_share(rd.sat_ctrl, ra.SAT_THRUST, ma)
        fc = np.asarray(tr["contact_force_N"])[:, 0]
        fin = tr["t"] >= tr["t"][-1] - ra.FINAL_WINDOW_S
        out["final_force_N"] = float(np.mean(fc[fin]))
    return out


def governor_misses(g: dict) -> list[str]:
    """The governor targets (GOV) that governor_metrics(c) misses, each named with its figure."""
    if g["contact_s"] is None:
        return ["no contact"]
    miss = []
    if not g["in_contact_end"]:
        miss.append("not in contact at the end")
    if g["max_off_wall_m"] > GOV["object_band_m"]:
        miss.append(f"{g['max_off_wall_m']:.4f} m off the wall > {GOV['object_band_m']} m")
    if g["max_abs_y_err_m"] > GOV["object_band_m"]:
        miss.append(f"abs y error {g['max_abs_y_err_m']:.4f} m > {GOV['object_band_m']} m")
    if g["max_attitude_rad"] > GOV["attitude_rad"]:
        miss.append(f"attitude {g['max_attitude_rad']:.4f} rad > {GOV['attitude_rad']} rad")
    if not g["torque_sat_share_after"] < GOV["torque_sat_share"]:
        miss.append(f"base torque clipped in {100 * g['torque_sat_share_after']:.2f} % of the cycles after contact "
                    f">= {100 * GOV['torque_sat_share']:.0f} %")
    return miss


def governor_section(root: Path, readings: dict[str, dict[str, Case]]) -> tuple[list[str], dict]:
    runs = scan_runs(root / "governor")
    if not runs:
        return [], {}
    L = ["## Beyond the paper: the authority governor", "",
         "`controller.authority_governor = true` (firmware/core/include/mic/governor.hpp): the demanded "
         "object force Kp e is bounded by share x min(base torque limit / measured lever, thrust limit), "
         "share 0.5, with anti-windup while the base torque saturates, by a governed reference that holds "
         "the object's, the end-effectors' and the base's desired points back; the contact-force estimate "
         "the law sees is limited to twice that bound along it (an impact's peak would otherwise live on in "
         "the low-pass after the bounce); and while the thrust saturates the law's desired inertia grows "
         "(up to 5 M_des, back to M_des when it does not: the force feedback reaches the thrusters amplified "
         "by about H_b / M_des) (firmware/core/README.md \"Authority governor\"). Runs with the paper's limits. "
         f"Targets (Fig. 4): contact held to the end; after contact the object within {GOV['object_band_m']} m "
         f"of its rest position on the wall (x) and of y_des (y); base attitude within {GOV['attitude_rad']} rad; "
         f"base torque clipped in < {100 * GOV['torque_sat_share']:.0f} % of the cycles after contact.", "",
         "| scenario | contact | in contact at end | off the wall max | abs y error max | max abs attitude "
         "| base torque clipped after contact | thrust clipped after contact (no target) | final F_c,x | verdict |",
         "|---|---|---|---|---|---|---|---|---|---|"]
    res = {}
    lifted = {}
    for scn, run_ in runs.items():
        if run_.labels.get("limits") == "lifted":
            lifted[run_.case] = run_
            continue
        c = load_run(run_)
        g = governor_metrics(c)
        ok = not governor_misses(g)
        target = c.name in FIG4
        res[scn] = dict(g, ok=ok, target=target)
        L.append(f"| {scn} | {_f(g['contact_s'], '.3f')} s | {g['in_contact_end']} | {_f(g.get('max_off_wall_m'), '.4f')} m "
                 f"| {_f(g.get('max_abs_y_err_m'), '.4f')} m | {g['max_attitude_rad']:.4f} rad "
                 f"| {_pct(g.get('torque_sat_share_after'))} % | {_pct(g.get('thrust_sat_share_after'))} % "
                 f"| {_f(g.get('final_force_N'), '.2f')} N | {('PASS' if ok else 'DEPART') if target else ('(no target) ' + ('meets' if ok else 'misses'))} |")
    # identity where no limit binds
    u = readings.get("unsaturated", {}).get("fig4_mdes_1")
    if "fig4_mdes_1" in lifted and u is not None:
        g = ra.extract(lcmlog.read(lifted["fig4_mdes_1"].path / "telemetry.lcmlog"))
        n = min(len(g.t), len(u.rd.t))
        diffs = {k: float(np.max(np.abs(np.asarray(getattr(g, k))[:n] - np.asarray(getattr(u.rd, k))[:n])))
                 for k in ("obj_err", "task_err", "task_err_rate", "fc_est")}
        for k in ("base_force_N", "base_torque_Nm", "joint_torque_Nm"):
            diffs[k] = float(np.max(np.abs(np.asarray(g.cmd[k])[:n] - np.asarray(u.rd.cmd[k])[:n])))
        worst = max(diffs.values())
        ok = worst <= GOV["identity"] and len(g.t) == len(u.rd.t)
        res["identity"] = {"max_abs_diff": worst, "ok": ok, "rows": n}
        L += ["", f"Where no limit binds the governor changes nothing: {lifted['fig4_mdes_1'].name} against {u.scenario}, "
              f"largest difference over errors, rates, contact estimate and commands in {n} status rows: "
              f"**{worst:.3g}** (target <= {GOV['identity']:g}): **{'PASS' if ok else 'DEPART'}**."]
    L += ["", "Default: off (`scenarios/base.toml`). The scenarios are the paper's law, and the paper's verbatim "
          "reading must stay the paper's; a user who wants a robot that respects its actuators switches it on "
          "(`*_gov`). Where no limit binds the two are the same run (above), so the choice only matters where "
          "the paper's own limits cannot hold its maneuver.", ""]
    return L, res


def fig5_section(root: Path, readings: dict[str, dict[str, Case]], att_limit: float = 0.2) -> tuple[list[str], dict]:
    L = ["## Fig. 5 with the paper's limits: what the system can still do", ""]
    res: dict = {}
    v = readings.get("verbatim", {})
    L += [f"The 50 N m base disturbance exceeds the 20 N m base torque. Time from the disturbance onset until "
          f"the base attitude first exceeds {att_limit} rad, and until the object error first exceeds 5 cm:", "",
          "| case | onset | attitude > 0.2 rad after | object error > 5 cm after | max abs attitude |", "|---|---|---|---|---|"]
    for n in FIG5:
        c = v.get(n)
        if c is None:
            continue
        tr = c.rd.truth
        t_on = ra.disturbance_onset(c.rd)
        if t_on is None:
            continue
        psi = np.abs(np.asarray(tr["q"])[:, 2])
        k = np.flatnonzero((psi > att_limit) & (tr["t"] >= t_on))
        t_att = float(tr["t"][k[0]] - t_on) if k.size else None
        e = np.linalg.norm(c.rd.obj_err, axis=1)
        k2 = np.flatnonzero((e > 0.05) & (c.rd.t >= t_on))
        t_e = float(c.rd.t[k2[0]] - t_on) if k2.size else None
        res[n] = {"onset_s": t_on, "attitude_limit_after_s": t_att, "object_5cm_after_s": t_e}
        L.append(f"| {n} | {t_on:.3f} s | {_f(t_att, '.3f')} s | {_f(t_e, '.3f')} s | {float(psi.max()):.3f} rad |")
    sweep = scan_runs(root / "sweep")
    if sweep:
        u_rows = []
        if readings.get("unsaturated"):
            ur, ux, _ = reading_rows({n: c for n, c in readings["unsaturated"].items() if n in FIG5})
            u_rows = ur + ux
        u_pass = {(r.case, r.id) for r in u_rows if r.ok}
        tables = (("paper", "", "Base torque sweep (every other limit the paper's)"),
                  ("lifted", "_free", "Base torque sweep with every other limit lifted (thrust, joints, bus range)"))
        for limits, suffix, title in tables:
            runs: dict[int, dict[str, Case]] = {}
            for run_ in sorted(sweep.values(), key=lambda r: (sweep_torque(r), r.name)):
                if run_.labels.get("limits") == limits and sweep_torque(run_) is not None:
                    runs.setdefault(sweep_torque(run_), {})[run_.case] = load_run(run_)
            if not runs:
                continue
            L += ["", f"{title}. A Fig. 5 claim *holds at T* when it passes as it does in the unsaturated reading "
                  "(claims that depart there for other causes are not asked of the sweep):", "",
                  "| base torque limit | claims held / asked | departing | leaves run at | clipped in run after the disturbance onset (thrust / base torque / joints) |",
                  "|---|---|---|---|---|"]
            held_by: dict[int, dict[str, bool]] = {}
            key = "sweep" + suffix
            for T, cs in runs.items():
                r_, x_, _ = reading_rows(cs)
                asked = [r for r in r_ + x_ if (r.case, r.id) in u_pass]
                held = [r for r in asked if r.ok]
                miss = [f"{r.case}: {r.claim}" for r in asked if not r.ok]
                held_by[T] = {n_: all(r.ok for r in asked if r.case == n_) for n_ in sorted({r.case for r in asked})}
                clip = "; ".join(f"{n}: " + " / ".join(f"{_pct(x)} %" for x in _clipped_after_onset(c)) for n, c in cs.items())
                left = "; ".join(f"{n}: " + ("stays in run" if (t_l := left_run_at(c)) is None else f"{t_l:.3f} s")
                                 for n, c in cs.items())
                res.setdefault(key, {})[T] = {"held": len(held), "asked": len(asked), "departing": miss}
                dep_ids = "; ".join(f"{n_}: " + ", ".join(f"`{r.id}`" for r in asked if not r.ok and r.case == n_)
                                    for n_ in dict.fromkeys(r.case for r in asked if not r.ok))
                L.append(f"| {T} N m | {len(held)} / {len(asked)} | {dep_ids or '-'} | {left} | {clip} |")
            t_min, t_case = holding_torques(held_by)
            res["min_torque_Nm" + suffix] = t_min
            res["min_torque_Nm_per_case" + suffix] = t_case
            none = "none of " + ", ".join(f"{t} N m" for t in runs)
            L += ["", f"Smallest base torque in this sweep from which every asked Fig. 5 claim holds: "
                  f"**{str(t_min) + ' N m' if t_min else none}** (from there on, every larger torque of the "
                  "sweep holds too); per case, its own claims: "
                  + "; ".join(f"{n_} {str(t_) + ' N m' if t_ else none}" for n_, t_ in t_case.items()) + "."]
    unsat = {n: c for n, c in readings.get("unsaturated", {}).items() if n in FIG5}
    if unsat:
        L += ["", "The base torque the unsaturated reading commands from the disturbance onset on (no limit binds "
              "there, so this is what a limit must hold for that run's trajectory):", "",
              "| case | median | 95th percentile | max |", "|---|---|---|---|"]
        for n, c in unsat.items():
            d = torque_demand_after_onset(c)
            res.setdefault("torque_demand_Nm", {})[n] = dict(zip(("median", "p95", "max"), d))
            L.append(f"| {n} | " + " | ".join(f"{x:.1f} N m" for x in d) + " |")
    return L + [""], res


def holding_torques(held_by: dict[int, dict[str, bool]]) -> tuple[int | None, dict[str, int | None]]:
    """From {torque: {case: all its asked claims held}}: the smallest torque from which every
    case holds at that torque and every larger one in the sweep, and the same torque per case;
    None where no such torque is in the sweep (a case that holds at 100 N m but not at 200 N m
    does not hold from 100 N m)."""
    per: dict[str, int | None] = {}
    every: int | None = None
    for T in sorted(held_by):
        for n, ok in held_by[T].items():
            per[n] = (per.get(n) or T) if ok else None
        ok_all = bool(held_by[T]) and all(held_by[T].values())
        every = (every or T) if ok_all else None
    return every, per


SWEEP_KEY = "base.torque_limit_Nm"


def sweep_torque(r: Run) -> int | None:
    """The base torque limit [N m] a sweep run sets (its record's parameter ``base.torque_limit_Nm``),
    None when it sets none."""
    v = r.params.get(SWEEP_KEY)
    return None if v is None else int(round(float(v)))


def left_run_at(c: Case) -> float | None:
    """Plant time [s] of the first controller status row not in mode RUN (hold or safe); None
    when the run stays in RUN."""
    k = np.flatnonzero(c.rd.mode != ra.MODE_RUN)
    return float(c.rd.t[k[0]]) if k.size else None


def _clipped_after_onset(c: Case) -> tuple[float, float, float]:
    """Shares of the control cycles in mode RUN from the disturbance onset on with the thrust,
    the base torque, a joint clipped (controller saturation mask). Cycles out of RUN are left
    out: hold and safe command no effort, so they clip nothing."""
    m = (c.rd.t >= (ra.disturbance_onset(c.rd) or 0.0)) & (c.rd.mode == ra.MODE_RUN)
    return tuple(ra.clipped_share(c.rd.sat_ctrl, b, m) or 0.0 for b in (ra.SAT_THRUST, ra.SAT_BASE_TORQUE, ra.SAT_JOINTS))


def torque_demand_after_onset(c: Case) -> tuple[float, float, float]:
    """(median, 95th percentile, max) of the commanded |base torque| [N m] from the disturbance
    onset on: in a run where no limit binds, what the base torque limit must hold."""
    t_on = ra.disturbance_onset(c.rd) or 0.0
    tau = np.abs(np.asarray(c.rd.cmd["base_torque_Nm"], dtype=float).reshape(len(c.rd.t), -1)[:, 0])
    tau = tau[c.rd.t >= t_on]
    if tau.size == 0:
        return (0.0, 0.0, 0.0)
    return tuple(float(x) for x in np.percentile(tau, [50, 95, 100]))


TRACE_HEAD = "# Chain of evidence: each departure of the unsaturated reading against each experiment"


def trace_section(root: Path, unsat_rows: list[Row]) -> tuple[list[str], dict]:
    """The report's chain-of-evidence section (per experiment: how many traced claims pass) and
    its results; writes root/trace.md, every traced claim's figures in the case and in the experiment."""
    runs = scan_runs(root / "trace")
    if not runs:
        return [], {}
    dep = {(r.case, r.id): r for r in unsat_rows if r.ok is False}
    T = [TRACE_HEAD, "", "Each experiment removes one suspected cause from the unsaturated case (its run in "
         "campaigns/paper/trace.toml says what it sets and why) and re-measures the claims that departed there.", "",
         "| experiment (run) | what it removes | case | claim | unsaturated | experiment | verdict |",
         "|---|---|---|---|---|---|---|"]
    L = ["## Chain of evidence: departures of the unsaturated reading", "",
         "Each experiment removes one suspected cause from the unsaturated case (its run in "
         "campaigns/paper/trace.toml says what it sets and why) and re-measures the claims that departed "
         "there; each claim's figures before and after: [trace.md](trace.md).", ""]
    res = {}
    case_of = {scn: r.case for scn, r in runs.items()}
    for scn, run_ in runs.items():
        c = load_run(run_)
        rows = case_rows(c)
        for r in rows:
            k = (r.case, r.id)
            if k in dep:
                res.setdefault(scn, {})[r.id] = r.verdict
                T.append(f"| {scn} | {_esc(c.scn.scenario.description)} | {r.case} | {_esc(r.claim)} | "
                         f"{_esc(dep[k].measured)} (DEPART) | {_esc(r.measured)} | {r.verdict} |")
    (root / "trace.md").write_text("\n".join(T) + "\n")
    for scn, v in res.items():
        passed = [k for k, x in v.items() if x == "PASS"]
        L.append(f"- `{scn}`: " + (f"with the cause removed, {len(passed)} of {len(v)} traced claims pass "
                                   f"({'; '.join(f'{claims.text(k)} (`{k}`)' for k in passed) or '-'})" if v
                                   else "no departing claim of its case to trace")
                 + (": the cause is confirmed for those." if passed else ": the cause is not confirmed."))
    rest = untraced(dep, res, case_of)
    n_rest = sum(len(cs) for cs in rest.values())
    if rest:
        L.append("- Not traced to a cause by an experiment that then passes: "
                 + "; ".join(f"{claims.text(cl)} (`{cl}`: {', '.join(cs)})" for cl, cs in rest.items())
                 + " (see the departures of the unsaturated reading for the reading of each).")
    L.append(f"- Departures of the unsaturated reading traced (some experiment of the case, with its cause "
             f"removed, passes the claim): **{len(dep) - n_rest} of {len(dep)}**.")
    res_all = {"experiments": res, "untraced": rest, "departures": len(dep), "traced": len(dep) - n_rest}
    return L + [""], res_all


def untraced(dep: dict[tuple[str, str], Row], res: dict[str, dict[str, str]],
             case_of: dict[str, str]) -> dict[str, list[str]]:
    """{claim ID: [cases]} of the departures of the unsaturated reading that no experiment of the
    same case turned into a PASS (``case_of``: each experiment's case, from its record). Per
    (case, claim): an antenna fit traced at M_des 1 does not trace the antenna fit at M_des 0.2."""
    passed = {(case_of[scn], cl) for scn, v in res.items() for cl, x in v.items() if x == "PASS"}
    out: dict[str, list[str]] = {}
    for case, claim in dep:
        if (case, claim) not in passed:
            out.setdefault(claim, []).append(case)
    return out


def write_report(root: Path, readings: dict[str, dict[str, Case]], missing: dict[str, list[str]],
                 all_rows: dict[str, list[Row]], sections: list[list[str]], trace: dict | None = None) -> Path:
    L = ["# Paper Sec. 4 reproduced: claims and measured figures, in both readings", "",
         f"**Headline: {headline(all_rows, trace)}** (n/a rows are figures without a verdict).", "",
         f"Runs: `{root}`. Readings: " + "; ".join(
             f"**{r}** ({READING_STYLE.get(r, r)}): " + ", ".join(f"`{c.scenario}`" for n in CASES if (c := cs.get(n)))
             for r, cs in readings.items()) + ".", ""]
    for r, m in missing.items():
        if m:
            L += [f"**Missing runs ({r}): {', '.join(m)}** (no folder with telemetry.lcmlog for them).", ""]
    L += ["Why two readings: the paper's printed limits (base thrust 100 N, base torque 20 N m, joints 70 N m) "
          "cannot hold its own maneuver: holding the contact force (~92 N at ~0.43 m from the base CM) needs "
          "~40 N m of base torque, and the Fig. 5 base disturbance alone is 50 N m; the paper's figures show "
          "neither the divergence nor any saturation, so its results imply actuators that do not saturate. "
          "The unsaturated reading lifts every limit: base thrust and torque, joints, and the bus encoding "
          "range (CMD_ACTUATORS in mic.dbc carries +-8388.607 N / N m; the controller clips there itself and "
          "counts it). The saturation table below is the evidence: no clipping at all in the unsaturated reading.",
          "", "Figures: `fig4.png`, `fig5.png` (each case: verbatim | unsaturated side by side), "
          "`maneuver.png` and `maneuver.gif` (the unsaturated fig4_mdes_1 run), `maneuver_verbatim.png`. "
          "The paper's panels and the figures here:", "",
          "| the paper's panel | here (fig4.png: Fig. 4, fig5.png: Fig. 5; a column per case and reading) | claims read from it |",
          "|---|---|---|",
          "| a) object position error | row a): e_x, e_y of the object; dotted: the contact | `contact`, `y_before`, "
          "`y_after`, `final_x_literal`, `final_x_edge`, `imp_object` |",
          "| b) error rates | row b): de_x/dt, de_y/dt | `eq27` (the rate term at rest) |",
          "| c) orientation error | row c): theta_des - theta of the object (plant truth; not controlled with "
          "pivot grasps) | - |",
          "| d) base and end-effector errors | row d): x0, y0, xE1, yE1, xE2, yE2 | `imp_base`, `imp_ee1`, `imp_ee2` |",
          "",
          "## Actuator authority: share of control cycles clipped (controller saturation mask)", ""]
    L += saturation_lines(readings)
    L += ["", CLAIMS_HEAD, "", "Each claim's verdict, per case and reading. What each claim expects, its tolerance and "
          "what each run measured: [claims.md](claims.md).", ""]
    L += verdict_tables(all_rows)
    (root / "claims.md").write_text("\n".join(["# Paper Sec. 4: every claim, measured", "",
                                                "The table behind [report.md](report.md): per case and claim, what "
                                                "it expects, its tolerance, and what each reading's run measured.", "",
                                                CLAIMS_HEAD, ""] + claims_table(all_rows)) + "\n")
    for r, rows in all_rows.items():
        L += ["", f"## Where the {r} reading departs, and why", ""]
        L += departures(rows)
    L.append("")
    for sec in sections:
        L += sec
    L += ["", METHOD.format(se=100 * TOL["impedance_rel_se"]), "Tolerances: " +
          ", ".join(f"`{k}` = {v}" for k, v in TOL.items()) + "."]
    out = root / "report.md"
    out.write_text("\n".join(L) + "\n")
    return out


def load_readings(root: Path) -> tuple[dict[str, dict[str, Case]], dict[str, list[str]]]:
    """{reading: {case: Case}}: root/verbatim and root/unsaturated when present, else root
    itself as the one (verbatim) reading."""
    dirs = {r: root / r for r in ("verbatim", "unsaturated") if (root / r).is_dir()}
    if not dirs:
        dirs = {"verbatim": root}
    readings, missing = {}, {}
    for r, d in dirs.items():
        readings[r] = {n: load_run(run_) for n, run_ in find_runs(d).items()}
        missing[r] = [n for n in CASES if n not in readings[r]]
    return readings, missing


def run(root, animation_step_s: float = 0.25) -> dict:
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"runs folder not found: {root}")
    readings, missing = load_readings(root)
    all_rows, extras = {}, {}
    for r, cases in readings.items():
        rows, xrows, extra = reading_rows(cases)
        all_rows[r] = rows + xrows
        extras[r] = extra
    sections, results = [], {}
    gl, results["governor"] = governor_section(root, readings)
    sections.append(gl)
    fl, results["fig5"] = fig5_section(root, readings)
    sections.append(fl)
    tl, results["trace"] = trace_section(root, all_rows.get("unsaturated", []))
    sections.append(tl)
    rep = write_report(root, readings, missing, all_rows, sections, results["trace"])
    f4 = paper_figure(readings, FIG4, ("M_des = diag(1)", "M_des = diag(0.5)", "M_des = diag(0.2)"),
                      root / "fig4.png", "Fig. 4: no disturbance. Rows: a) object position error, b) error rates, "
                      "c) orientation error, d) base and end-effector errors; dotted: contact")
    f5 = paper_figure(readings, FIG5, ("M_des = diag(0.15)", "M_des = diag(1.0)"), root / "fig5.png",
                      "Fig. 5: disturbances on the base and arm 2. Rows: a) object position error, b) error rates, "
                      "c) orientation error, d) base and end-effector errors; dotted: contact")
    figs = [f4, f5]
    main_case = readings.get("unsaturated", {}).get("fig4_mdes_1") or readings.get("verbatim", {}).get("fig4_mdes_1")
    if main_case is not None:
        figs.append(maneuver_figure(main_case, root / "maneuver.png"))
        figs.append(maneuver_animation(main_case, root / "maneuver.gif", step_s=animation_step_s))
    vc = readings.get("verbatim", {}).get("fig4_mdes_1") if "unsaturated" in readings else None
    if vc is not None:
        figs.append(maneuver_figure(vc, root / "maneuver_verbatim.png"))
    summary = {r: counts(rows) for r, rows in all_rows.items()}
    table = [dict(reading=rd_, case=row.case, id=row.id, claim=row.claim, verdict=row.verdict, dev=row.dev,
                  measured=row.measured, expected=row.expected, tolerance=row.tol)
             for rd_, rows in all_rows.items() for row in rows]
    (root / "report.json").write_text(json.dumps({"headline": summary, "claims": table, "results": results}, indent=2,
                                                 default=lambda o: o.item() if hasattr(o, "item") else str(o)) + "\n")
    return {"report": rep, "figures": figs, "missing": missing, "rows": all_rows, "headline": summary,
            "results": results, "extra": extras}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs_root", help="runs folder: RUNS/verbatim/<case>, RUNS/unsaturated/<case>, ... "
                    "(or one folder per case: a single reading)")
    ap.add_argument("--animation-step", type=float, default=0.25, help="plant time per GIF frame [s] (default 0.25)")
    a = ap.parse_args(argv)
    try:
        r = run(a.runs_root, a.animation_step)
    except (FileNotFoundError, ValueError, KeyError) as e:
        print(f"paper_report: {e}", file=sys.stderr)
        return 1
    print(f"wrote {r['report']}")
    for f in r["figures"]:
        print(f"wrote {f}")
    print("headline: " + headline(r["rows"], r["results"].get("trace")))
    miss = {k: v for k, v in r["missing"].items() if v}
    if miss:
        print("paper_report: missing runs: " + "; ".join(f"{k}: {', '.join(v)}" for k, v in miss.items()), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
