"""plot_run.py and paper_report.py end to end on synthetic logs."""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mic_sffr.analysis import claims
from mic_sffr.report import paper_report as pr
from mic_sffr.analysis import run_analysis as ra

from . import report_synth as rs

REPO = Path(__file__).resolve().parents[2]
PY = sys.executable
PNGS = ("errors.png", "contact.png", "actuators.png", "timing.png")


def _env():
    return dict(os.environ, MPLBACKEND="Agg")


def test_plot_run_reads_only_the_log(tmp_path):
    """A run folder holding only telemetry.lcmlog (no scenario, no run.json), run from another
    working directory, gives the PNGs and summary.json; the summary's figures match the
    synthetic run's known answers (duration, cycles, contact time within one cycle and axis,
    overruns, E2E failures, max error, steady force, fitted omega_n)."""
    run = tmp_path / "run"
    cfg = rs.SynthCfg(m_des=1.0, duration_s=10.0, sat_s=0.02)
    ans = rs.write_run(run / "telemetry.lcmlog", cfg)
    assert [p.name for p in run.iterdir()] == ["telemetry.lcmlog"]
    r = subprocess.run([PY, str(REPO / "mic_sffr" / "report" / "plot_run.py"), str(run)], capture_output=True, text=True,
                       env=_env(), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    for f in PNGS + ("summary.json",):
        assert (run / f).is_file() and (run / f).stat().st_size > 0, f
        assert str(run / f) in r.stdout
    s = json.loads((run / "summary.json").read_text())
    for k in ("duration_s", "cycles", "object_error_m", "task_error", "contact", "steady_contact",
              "orientation_error_rad", "overruns", "e2e_failures", "deadline_met_share", "timing",
              "impedance_fit"):
        assert k in s, k
    assert s["duration_s"] == pytest.approx(cfg.duration_s)
    assert s["cycles"]["cycles"] == ans["n"] and s["cycles"]["gaps"] == 0
    assert s["contact"]["axis"] == "x"
    assert abs(s["contact"]["time_s"] - ans["t_contact_fine"]) <= 1e-3 + 1e-9
    assert s["overruns"] == 3 and s["e2e_failures"] == 2
    assert s["object_error_m"]["x"]["max_abs"] == pytest.approx(max(abs(ans["e_all"][:, 0])))
    sc = s["steady_contact"]   # Eq. 27 without the acceleration term: -F_c = Kp e + Kd e'
    assert -sc["force_N"] == pytest.approx(cfg.kp * sc["error_m"] + cfg.kd * sc["error_rate_m_per_s"], rel=0.005)
    assert s["impedance_fit"]["object_x"]["omega_n_rad_per_s"] == pytest.approx(ans["omega_n"], rel=0.01)
    # modes by the DBC's names; the one change (INIT at cycle 0, then RUN) with its time and reason
    assert s["modes"] == {"INIT": 1, "RUN": ans["n"] - 1}
    assert [(c["mode"], c["reason"]) for c in s["mode_changes"]] == [("RUN", "none")]
    assert 0.0 <= s["mode_changes"][0]["t_s"] <= 2e-3
    sat = s["saturation_share_after_contact"]
    assert set(sat) == {"thrust", "base_torque", "joints"} and all(0.0 <= v <= 1.0 for v in sat.values())


def test_plot_run_missing_log_fails_with_the_path(tmp_path):
    """No telemetry.lcmlog: exit status 1 and a message naming the file."""
    r = subprocess.run([PY, str(REPO / "mic_sffr" / "report" / "plot_run.py"), str(tmp_path)], capture_output=True, text=True,
                       env=_env())
    assert r.returncode == 1
    assert "telemetry.lcmlog" in r.stderr


CASE_CLAIMS = claims.CASE_CLAIMS   # the per-run claims' stable IDs


def _table_rows(md: str, header: str) -> list[list[str]]:
    """The rows of one report table; the claim cell ("text (`id`)") as its ID when it has one."""
    part = md.split(header, 1)[1].split("\n## ", 1)[0]
    rows = [ln for ln in part.splitlines() if ln.startswith("| ") and not ln.startswith("| case")
            and not ln.startswith("| cases")]
    out = []
    for ln in rows:
        cells = [c.strip() for c in ln.strip("|").split(" | ")]
        m = re.fullmatch(r"(.*) \(`(\w+)`\)", cells[1]) if len(cells) > 1 else None
        if m:
            assert m.group(1) == claims.text(m.group(2)), cells[1]   # the text beside an ID is that ID's
            cells[1] = m.group(2)
        out.append(cells)
    return out


CLAIMS = "## Claims of Sec. 4, both readings"


def _verdicts_per_case(md: str) -> dict[tuple[str, str], list[str]]:
    """{(case, claim ID): [verdict per reading]} of report.md's short tables (### CASE, then
    | claim (`id`) | verdict | ...)."""
    out, case = {}, None
    for ln in md.split(CLAIMS, 1)[1].split("\n## ", 1)[0].splitlines():
        if ln.startswith("### "):
            case = ln[4:].strip()
        elif ln.startswith("| ") and not ln.startswith("| claim"):
            cells = [c.strip() for c in ln.strip("|").split(" | ")]
            out[(case, re.fullmatch(r".* \(`(\w+)`\)", cells[0]).group(1))] = cells[1:]
    return out


def test_paper_report_one_row_per_claim_per_case(synth_runs):
    """claims.md has exactly one row per claim per case, each with expected, tolerance,
    measured and a verdict, the cross-case rows (Eq. 39 ratio); report.md gives per case the
    same verdicts in a short table, the headline with PASS and DEPART counts, a departures
    section, the figures and the maneuver picture and GIF."""
    root, answers = synth_runs
    r = subprocess.run([PY, str(REPO / "mic_sffr" / "report" / "paper_report.py"), str(root), "--animation-step", "3"], capture_output=True, text=True,
                       env=_env())
    assert r.returncode == 0, r.stderr
    md = (root / "report.md").read_text()
    rows = _table_rows((root / "claims.md").read_text(), CLAIMS)
    assert _verdicts_per_case(md) == {(row[0], row[1]): [row[-1]] for row in rows}
    for case in answers:
        claims = [row[1] for row in rows if row[0] == case and row[-1] != "n/a"]
        assert sorted(claims) == sorted(CASE_CLAIMS), case
    case_rows = [row for row in rows if row[0] in answers and row[-1] != "n/a"]
    assert all(len(row) == 6 and row[-1] in ("PASS", "DEPART") and row[3] for row in case_rows)
    ratio = [row for row in rows if row[1] == "eq39_ratio"]
    assert len(ratio) == 1 and ratio[0][-1] == "PASS"
    assert float(ratio[0][4]) == pytest.approx(0.15, abs=0.01)
    n_pass = sum(row[-1] == "PASS" for row in rows)
    n_dep = sum(row[-1] == "DEPART" for row in rows)
    assert f"verbatim: PASS {n_pass}, DEPART {n_dep}" in md.split("\n", 3)[2]
    assert f"verbatim: PASS {n_pass}, DEPART {n_dep}" in r.stdout
    assert "## Where the verbatim reading departs, and why" in md
    for f in ("fig4.png", "fig5.png", "maneuver.png", "maneuver.gif"):
        assert (root / f).stat().st_size > 0


def test_paper_report_verdicts_on_the_ideal_loop(synth_runs):
    """On the ideal closed loop the report's verdicts follow the physics: the edge reading of
    the final x error and every designed-impedance row PASS; the literal reading DEPARTs
    (0.2 m grasp edge)."""
    root, _ = synth_runs
    if not (root / "report.md").exists():
        subprocess.run([PY, str(REPO / "mic_sffr" / "report" / "paper_report.py"), str(root), "--animation-step", "3"], check=True, env=_env())
    rows = _table_rows((root / "claims.md").read_text(), CLAIMS)
    for row in rows:
        if row[1].startswith("imp_") or row[1] in ("final_x_edge", "contact"):
            assert row[-1] == "PASS", row
        if row[1] == "final_x_literal":
            assert row[-1] == "DEPART", row


def test_paper_report_missing_case_exit_1(tmp_path, synth_runs):
    """A runs folder without some cases: report still written, they are named, exit status 1."""
    root, _ = synth_runs
    only = tmp_path / "paper"
    only.mkdir()
    src = root / "run_fig4_mdes_1"
    (only / "fig4_mdes_1").mkdir()
    (only / "fig4_mdes_1" / "telemetry.lcmlog").symlink_to(src / "telemetry.lcmlog")
    r = subprocess.run([PY, str(REPO / "mic_sffr" / "report" / "paper_report.py"), str(only), "--animation-step", "3"], capture_output=True, text=True,
                       env=_env())
    assert r.returncode == 1
    assert "fig5_mdes_0p15" in r.stderr
    assert "Missing runs" in (only / "report.md").read_text()


def test_claims_table_gives_each_reading_its_own_expected_value():
    """Table rule: the expected column states what each reading's verdict was judged against.
    When two readings expect different values (the final desired x of a run that went to safe
    early is not that of a run that ran to its end), both are shown, each named by its reading;
    when they agree it is stated once."""
    rows = {"verbatim": [pr.Row("fig5_mdes_1p0", "final_x_literal", "e_x = -0.0211 m", "x_des(end) - x_w = -1.2087 m", False),
                         pr.Row("fig5_mdes_1p0", "eq27", "1", "same", True)],
            "unsaturated": [pr.Row("fig5_mdes_1p0", "final_x_literal", "e_x = 0.7954 m", "x_des(end) - x_w = 0.6438 m", False),
                            pr.Row("fig5_mdes_1p0", "eq27", "1", "same", True)]}
    table = pr.claims_table(rows)
    (lit,) = [ln for ln in table if "(`final_x_literal`)" in ln]
    assert "verbatim: x_des(end) - x_w = -1.2087 m" in lit
    assert "unsaturated: x_des(end) - x_w = 0.6438 m" in lit
    (same,) = [ln for ln in table if "(`eq27`)" in ln]
    assert "| same |" in same and "verbatim: same" not in same


def test_a_trace_confirms_a_departure_only_for_its_own_case():
    """Chain-of-evidence rule: an experiment removes a cause from one case, so a PASS there
    traces that (case, claim) only; the same claim departing in another case stays untraced
    until an experiment of that case passes it."""
    ant = "imp_antenna"
    dep = {("fig4_mdes_1", ant): pr.Row("fig4_mdes_1", ant, "-25 %", "0 %", False),
           ("fig4_mdes_0p2", ant): pr.Row("fig4_mdes_0p2", ant, "-30 %", "0 %", False)}
    case_of = {"step_1": "fig4_mdes_1", "filter_0p2": "fig4_mdes_0p2", "step_0p2": "fig4_mdes_0p2"}
    res = {"step_1": {ant: "PASS"}}
    assert pr.untraced(dep, res, case_of) == {ant: ["fig4_mdes_0p2"]}
    res["filter_0p2"] = {ant: "DEPART"}
    assert pr.untraced(dep, res, case_of) == {ant: ["fig4_mdes_0p2"]}
    res["step_0p2"] = {ant: "PASS"}
    assert pr.untraced(dep, res, case_of) == {}


def test_a_sweep_holds_from_a_torque_only_if_every_larger_one_holds():
    """Sweep rule: the minimum base torque is the one from which the claims hold at every larger
    torque of the sweep; a torque that holds but is followed by one that does not is no minimum,
    and a case that never holds has none."""
    held = {50: {"a": False, "b": True, "c": False}, 100: {"a": True, "b": False, "c": False},
            200: {"a": True, "b": True, "c": False}, 1000: {"a": True, "b": True, "c": True}}
    every, per = pr.holding_torques(held)
    assert per == {"a": 100, "b": 200, "c": 1000}
    assert every == 1000
    held[1000]["b"] = False
    assert pr.holding_torques(held) == (None, {"a": 100, "b": None, "c": 1000})
    assert pr.holding_torques({}) == (None, {})


def _campaign_run(d: Path, record: dict | None) -> None:
    d.mkdir(parents=True)
    (d / "telemetry.lcmlog").write_bytes(b"")
    (d / "scenario.toml").write_text("")
    (d / "result.json").write_text(json.dumps({"status": "ok", **({"run": record} if record else {})}))


def test_a_reading_is_read_from_each_runs_record_never_from_its_name(tmp_path):
    """Experiments as data: a campaign run's case, labels and swept torque are its record's
    (result.json "run"), whatever its folder or run is called; a run folder of a campaign
    without a record is an error that names the folder; two runs of one case in one reading
    are an error naming both."""
    root = tmp_path / "sweep"
    _campaign_run(root / "runs" / "anything", dict(name="a", labels={"case": "fig5_mdes_1p0", "limits": "lifted"},
                                                   params={"base.torque_limit_Nm": 200.0}))
    _campaign_run(root / "runs" / "fig4_mdes_1_tq50", dict(name="b", labels={"case": "fig5_mdes_0p15"}, params={}))
    runs = pr.scan_runs(root)
    assert sorted(runs) == ["a", "b"]
    assert runs["a"].case == "fig5_mdes_1p0" and runs["a"].labels["limits"] == "lifted"
    assert runs["a"].scenario == str(root / "runs" / "anything" / "scenario.toml")
    assert pr.sweep_torque(runs["a"]) == 200 and pr.sweep_torque(runs["b"]) is None
    assert runs["b"].case == "fig5_mdes_0p15"          # not fig4_mdes_1, which its folder is named after
    assert {c: r.name for c, r in pr.find_runs(root).items()} == {"fig5_mdes_1p0": "a", "fig5_mdes_0p15": "b"}
    _campaign_run(root / "runs" / "c", dict(name="c", labels={"case": "fig5_mdes_1p0"}))
    with pytest.raises(ValueError, match="two runs for case fig5_mdes_1p0: a and c"):
        pr.find_runs(root)
    _campaign_run(root / "runs" / "norecord", None)
    with pytest.raises(ValueError, match="norecord: a campaign run without a record"):
        pr.scan_runs(root)


def _fake_case(t, mode, sat, tau, dist_on_s):
    """A Case-shaped record with only what the sweep helpers read."""
    from types import SimpleNamespace
    rd = SimpleNamespace(t=t, mode=mode, sat_ctrl=sat, cmd={"base_torque_Nm": tau},
                         truth={"t": t, "disturbance_active": (t >= dist_on_s).astype(np.int8)})
    return SimpleNamespace(rd=rd)


def test_sweep_shares_count_only_run_cycles_after_the_disturbance_onset():
    """Saturation-mask accounting: thrust = bits 0-1, base torque = bit 2, joints = bits 3+;
    shares are over the cycles in RUN from the disturbance onset on (hold and safe command no
    effort, so counting them would dilute the share); the torque demand is |tau| from the onset
    on; the first cycle out of RUN is when the run left it."""
    n = 1000
    t = np.arange(n) * 1e-3
    mode = np.full(n, ra.MODE_RUN, dtype=np.int8)
    mode[800:] = ra.MODE_RUN + 2           # safe from 0.8 s on
    sat = np.zeros(n, dtype=int)
    sat[:200] = 0b100                      # before the onset (0.2 s): not counted
    sat[200:350] = 0b100                   # base torque: 150 of the 600 run cycles after the onset
    sat[350:410] = 0b01 | (1 << 4)         # thrust and a joint: 60 of 600
    sat[800:] = 0b111                      # out of RUN: not counted
    tau = np.where(t >= 0.2, 10.0 + 90.0 * (t - 0.2), 500.0)  # 10..99.91 N m after the onset
    c = _fake_case(t, mode, sat, tau, 0.2)
    assert ra.disturbance_onset(c.rd) == pytest.approx(0.2)
    assert pr.left_run_at(c) == pytest.approx(0.8)
    thrust, torque, joints = pr._clipped_after_onset(c)
    assert (thrust, torque, joints) == pytest.approx((60 / 600, 150 / 600, 60 / 600))
    med, p95, mx = pr.torque_demand_after_onset(c)
    ramp = 10.0 + 90.0 * (t[200:] - 0.2)
    assert (med, p95, mx) == pytest.approx((np.median(ramp), np.percentile(ramp, 95), ramp.max()))
    assert mx < 500.0                      # the pre-onset 500 N m is not the demand
    c2 = _fake_case(t, np.full(n, ra.MODE_RUN, dtype=np.int8), sat, tau, 0.2)
    assert pr.left_run_at(c2) is None


def test_spans_are_the_maximal_runs_of_a_mask():
    """The shaded spans of the plots (hold, safe, a clipped actuator group): each maximal run of
    samples where the mask holds, from its first sample to the first sample after it."""
    from mic_sffr.report.plot_run import spans
    t = np.arange(6) * 0.5
    assert spans(t, [False, True, True, False, True, True]) == [(0.5, 1.5), (2.0, 2.5)]
    assert spans(t, [True] * 6) == [(0.0, 2.5)]
    assert spans(t, [False] * 6) == []
