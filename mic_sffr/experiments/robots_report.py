"""`make robots`: every robot of the project in one report, runs/robots/report.md.

Each case is a lockstep run of the whole stack (mic_sffr/stack/run_stack.py: the controller and the plant
over the robot's own bus, built for it when it is not mic.dbc's, docs/robots.md) for the
scenario's duration, with its plots. The report gives per robot its bus (joints, end-effectors,
frame lengths, control rate), how the run ended, the contact, Eq. 27 at rest (the steady contact
force against Kp e + Kd e'), the clipped share of each actuator group after the contact, and the
free response before the contact against the designed impedance (omega_n = sqrt(Kp / M_des),
zeta = Kd / (2 sqrt(Kp M_des)); every coordinate the run excites: a fit that fails or that the
maneuver does not excite is shown as such), with the run's figures linked.

    python -m mic_sffr.experiments.robots_report [--out runs/robots] [--only NAME,NAME] [--duration S]

The robots are campaigns/robots.toml (a [[run]] each; labels.shows: what it shows), run on the
campaign runner into OUT/runs/NAME/.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from mic_sffr.stack import stack

REPO = Path(__file__).resolve().parents[2]
CAMPAIGN = REPO / "campaigns" / "robots.toml"
#: a fit within this of the designed omega_n and zeta holds (issue 21's target)
TOLERANCE = 0.05


def designed(ctl: dict) -> tuple[float, float]:
    k, d, m = ctl["stiffness_N_per_m"], ctl["damping_Ns_per_m"], ctl["desired_mass_kg"]
    return math.sqrt(k / m), d / (2.0 * math.sqrt(k * m))


def wheel_figures(robot, run_dir: Path) -> list[dict]:
    """Per reaction wheel of the robot (docs/robots.md "Reaction wheels"), from the run's telemetry
    over its run cycles: the share of them in which the thrusters' torque command is exactly 0
    (the wheel took all of it), the largest wheel torque commanded, and from the truth the largest
    base attitude |psi0| and wheel speed reached."""
    import numpy as np

    from mic_sffr.telemetry import lcmlog
    from mic_sffr.telemetry import telemetry_types as tt
    if not any(ap.role == "wheel" for ap in robot.appendages):
        return []
    log = lcmlog.read(run_dir / "telemetry.lcmlog", ["MIC_CONTROLLER_STATUS", "MIC_PLANT_TRUTH"])
    st, tr = log["MIC_CONTROLLER_STATUS"], log["MIC_PLANT_TRUTH"]
    run = st["mode"] == tt.types()["controller_status_t"].MODE_RUN
    n = int(run.sum())
    out = []
    joint = 0
    for ap in robot.appendages:
        if ap.role == "wheel":
            out.append(dict(name=ap.name, run_cycles=n,
                            base_torque_zero_share=float((st["base_torque_cmd_Nm"][run] == 0.0).mean()) if n else None,
                            wheel_torque_max_Nm=float(np.abs(st["joint_torque_cmd_Nm"][run, joint]).max()) if n else None,
                            limit_Nm=ap.joint_torque_limit_Nm[0],
                            psi0_max_rad=float(np.abs(tr["q"][:, 2]).max()),
                            speed_max_rad_per_s=float(np.abs(tr["qdot"][:, 3 + joint]).max())))
        joint += ap.n_links
    return out


def robot_row(name: str, run_dir: Path, link: str | None = None) -> dict:
    """What the report shows of one run (its summary.json, scenario.json, bus.dbc, run.json; its
    scenario.toml when a campaign ran it, else scenario ``name``); ``link``: the run folder as the
    report links it (default: ``name``)."""
    import cantools

    from mic_sffr.bus.robot_dbc import layout_id
    from mic_sffr.plant.model import joint_tags
    from mic_sffr.scenario.scenario import load
    s = json.loads((run_dir / "summary.json").read_text())
    scn = json.loads((run_dir / "scenario.json").read_text())
    db = cantools.database.load_file(str(run_dir / "bus.dbc"))
    lengths = {m.name: m.length for m in db.messages}
    ctl = scn["controller"]
    wn, zeta = designed(ctl)
    fits = {}
    for coord, f in (s.get("impedance_fit") or {}).items():
        if f is None:   # no free-response window: every cycle before the contact clipped or disturbed
            fits[coord] = dict(failed="no free-response window (at every cycle an actuator clipped, "
                                      "the object touched or the mode was not run)")
            continue
        if f.get("failed"):
            fits[coord] = dict(failed=f["failed"])
            continue
        dw, dz = f["omega_n_rad_per_s"] / wn - 1, f["zeta"] / zeta - 1
        fits[coord] = dict(omega_n=f["omega_n_rad_per_s"], zeta=f["zeta"], d_omega=dw, d_zeta=dz, r2=f.get("r2"),
                           holds=abs(dw) <= TOLERANCE and abs(dz) <= TOLERANCE)
    st = s.get("steady_contact") or {}
    eq27 = None
    if st:
        eq27 = dict(force_N=st["force_N"], asked_N=-(ctl["stiffness_N_per_m"] * st["error_m"]
                                                      + ctl["damping_Ns_per_m"] * st["error_rate_m_per_s"]))
    robot = load(run_dir / "scenario.toml" if (run_dir / "scenario.toml").exists() else name)
    return dict(scenario=name, link=link or name, joints=len(joint_tags(robot)), wheels=wheel_figures(robot, run_dir),
                end_effectors=sum(a.end_effector != "none" for a in robot.appendages),
                rate_hz=ctl["rate_Hz"], sensor_arms_bytes=lengths["SENSOR_ARMS"], cmd_bytes=lengths["CMD_ACTUATORS"],
                own_bus=layout_id(db) != "mic",
                modes=s.get("modes"), deadline=s.get("deadline_met_share"), contact=s.get("contact"), eq27=eq27,
                clipped=s.get("saturation_share_after_contact"), designed=dict(omega_n=wn, zeta=zeta), fits=fits)


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:+.1f} %"


def markdown(rows: list[dict], what: dict[str, str]) -> str:
    L = ["# Robots: every robot of the project, each on its own bus", "",
         "Lockstep runs of the whole stack (mic_sffr/experiments/robots_report.py; docs/robots.md). Designed impedance: "
         "omega_n = sqrt(Kp / M_des), zeta = Kd / (2 sqrt(Kp M_des)); a fit holds within "
         f"{TOLERANCE:.0%} of both. A coordinate the maneuver hardly moves before the contact gives a fit "
         "the window does not determine (low R^2): read those rows with it.", "",
         "| scenario | robot | joints, EEs | bus (SENSOR_ARMS, CMD) | rate | ended | sensor deadline met | contact "
         "| F_c at rest vs -(Kp e + Kd e') | clipped after contact (thrust, base torque, joints) |",
         "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        c = r["contact"] or {}
        e = r["eq27"]
        k = r["clipped"] or {}
        modes = ", ".join(f"{m} {n}" for m, n in (r["modes"] or {}).items())
        deadline = "-" if r["deadline"] is None else f"{100 * r['deadline']:.2f} %"
        L.append(f"| [{r['scenario']}]({r.get('link', r['scenario'])}/errors.png) | {what.get(r['scenario'], '')} | "
                 f"{r['joints']}, {r['end_effectors']} | {'own' if r['own_bus'] else 'mic.dbc'} "
                 f"({r['sensor_arms_bytes']} B, {r['cmd_bytes']} B) | {r['rate_hz']:g} Hz | {modes} | "
                 f"{deadline} | "
                 + (f"{c['time_s']:.2f} s on {c['axis']}" if c.get("time_s") is not None else "none") + " | "
                 + (f"{e['force_N']:+.2f} N vs {e['asked_N']:+.2f} N" if e else "-") + " | "
                 + " / ".join(f"{100 * k[g]:.1f} %" if k.get(g) is not None else "-"
                              for g in ("thrust", "base_torque", "joints")) + " |")
    wheels = [(r["scenario"], w) for r in rows for w in r.get("wheels") or []]
    if wheels:
        L += ["", "## Reaction wheels", "",
              "The law's base torque goes to the wheel first and the thrusters keep what the wheel's torque "
              "limit leaves (docs/robots.md). Over the run cycles:", "",
              "| scenario | wheel | thrusters' torque command 0 | largest wheel torque (limit) | largest base "
              "attitude abs(psi0) | largest wheel speed |", "|---|---|---|---|---|---|"]
        for name, w in wheels:
            z = "-" if w["base_torque_zero_share"] is None else f"{100 * w['base_torque_zero_share']:.1f} % of {w['run_cycles']}"
            t = "-" if w["wheel_torque_max_Nm"] is None else f"{w['wheel_torque_max_Nm']:.4g} N m ({w['limit_Nm']:g})"
            L.append(f"| {name} | {w['name']} | {z} | {t} | {1e3 * w['psi0_max_rad']:.3f} mrad | "
                     f"{w['speed_max_rad_per_s']:.1f} rad/s |")
    L += ["", "## Free response before the contact against the designed impedance", ""]
    for r in rows:
        d = r["designed"]
        L += [f"### {r['scenario']}", "", f"designed omega_n {d['omega_n']:.3f} rad/s, zeta {d['zeta']:.3f}", "",
              "| coordinate | omega_n (rad/s) | deviation | zeta | deviation | R^2 of the fit | holds |",
              "|---|---|---|---|---|---|---|"]
        for coord, f in r["fits"].items():
            if "failed" in f:
                L.append(f"| {coord} | - | - | - | - | - | no fit: {f['failed']} |")
            else:
                r2 = "-" if f["r2"] is None else f"{f['r2']:.4f}"
                L.append(f"| {coord} | {f['omega_n']:.3f} | {_pct(f['d_omega'])} | {f['zeta']:.3f} | "
                         f"{_pct(f['d_zeta'])} | {r2} | {'yes' if f['holds'] else 'no'} |")
        L.append("")
    return "\n".join(L)


def main(argv=None) -> int:
    import dataclasses

    from mic_sffr.experiments.campaign import runner, spec

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=REPO / "runs" / "robots")
    ap.add_argument("--only", default="", help="comma-separated run names (default: every robot)")
    ap.add_argument("--duration", type=float, default=None, help="seconds per run (default: each scenario's)")
    a = ap.parse_args(argv)
    c = spec.load(CAMPAIGN)
    names = [e.name for e in c.entries]
    if a.only:
        unknown = [n for n in a.only.split(",") if n not in names]
        if unknown:
            print(f"robots_report: --only {', '.join(unknown)}: not a case ({', '.join(names)})", file=sys.stderr)
            return 2
    entries = [e for e in c.entries if not a.only or e.name in a.only.split(",")]
    out = a.out.resolve()
    c = dataclasses.replace(c, name=out.name, entries=entries, duration_s=a.duration or None)
    runner.interruptible()
    res = runner.run_campaign(c, out.parent, stack.build_dir(), bus="auto", reuse=False, measure=False)
    if res["interrupted"]:
        return 130
    rows = []
    for r in res["results"]:
        rd = runner.here(r["run_dir"]) if r.get("run_dir") else None
        if r["status"] != "ok" or rd is None or not (rd / "summary.json").exists():
            print(f"robots_report: {r['run_id']}: the run failed: {r.get('error')} (see {rd}/run_stack.out)",
                  file=sys.stderr)
            return 1
        rows.append(robot_row(r["run_id"], rd, link=f"runs/{r['run_id']}"))
    (out / "report.json").write_text(json.dumps(rows, indent=1))
    (out / "report.md").write_text(markdown(rows, {e.name: e.labels.get("shows", "") for e in entries}))
    print(f"robots_report: wrote {out / 'report.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
