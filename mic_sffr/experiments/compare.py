"""`make compare`: MIC against Object Impedance Control, decentralized impedance and J^T PD
(docs/laws.md) on the same robot, maneuvers and limits -> runs/compare/report.md.

    python -m mic_sffr.experiments.compare [--out runs/compare] [--only figs,stiffness,...] [--report-only]
                            [--mc-runs N] [--again] [--executor local|serial|local:N|tcp://HOST:8786]

Every experiment is a campaign of campaigns/compare/ on the campaign runner (mic_sffr/experiments/campaign),
with ``controller.law`` as one grid axis; each run is a lockstep run of the whole stack over the
bus, and its resolved scenario (runs/compare/NAME/runs/rNNNN/scenario.toml) replays it with
``make run SCENARIO=... MODE=lockstep DURATION=20``. A campaign already run is resumed (finished
runs are reused while their key matches). ``--mc-runs N`` runs only the first N runs of the
paired Monte Carlo (N / 4 samples per law: every law sees the same plants). ``--report-only``
runs nothing and writes the report from the results on disk.

The report: verdicts on the paper's two central claims for every law; one table per experiment
(laws as columns, metrics as rows); Fig. 4-5 style traces with the four laws overlaid;
robustness maps; the compute per step under callgrind; and where MIC does not win.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from mic_sffr.experiments.campaign.spec import variant  # a run's reading: its [[run]] entry, else its scenario
from mic_sffr.paths import build_dir

REPO = Path(__file__).resolve().parents[2]
#: the Fig. 5 cases (disturbances on), by their labels.case
FIG5 = ("fig5_mdes_0p15", "fig5_mdes_1p0")
CAMPAIGNS = REPO / "campaigns" / "compare"
LAWS = ("mic", "oic", "decentralized", "jt_pd")
LAW_KEY = "controller.law"
#: experiments in report order
EXPERIMENTS = ("figs", "disturbance", "stiffness", "wall", "rate", "delay", "model_error")

#: rows of the per-experiment tables: (metric, label, better: "low" | "high" | None)
ROWS = (
    ("claims_passed", "paper claims passed (of claims_total)", "high"),
    ("contact_time_s", "contact time (s)", None),
    ("contact_held_share", "contact held (share of time after contact + 0.5 s)", "high"),
    ("contact_breaks", "contact breaks", "low"),
    ("final_ex_m", "final object e_x (m)", None),
    ("object_rotation_max_rad", "object rotation, max (rad; not controlled)", "low"),
    ("object_cm_past_wall_m", "object CM beyond the wall, max (m; > 0: turned round, not physical)", None),
    ("max_abs_ey_before_contact_m", "max abs(e_y) before contact (m)", "low"),
    ("max_abs_ey_after_contact_m", "max abs(e_y) after contact (m)", "low"),
    ("dev_imp_base", "impedance fit: base (max rel. error of omega_n, zeta; claim <= 0.05)", "low"),
    ("dev_imp_ee1", "impedance fit: end-effector 1", "low"),
    ("dev_imp_ee2", "impedance fit: end-effector 2", "low"),
    ("dev_imp_object", "impedance fit: object", "low"),
    ("dev_imp_antenna", "impedance fit: antenna", "low"),
    ("dev_eq27", "steady contact force: abs(Kp e + Kd e' + F_c) / Kp e at the end (claim <= 0.02)", "low"),
    ("squeeze_median_N", "squeeze force, median (N)", None),
    ("squeeze_max_N", "squeeze force, max abs (N)", "low"),
    ("rcc_deflection_max_m", "RCC deflection, max (m)", "low"),
    ("rms_base_force_N", "effort: base force RMS (N)", "low"),
    ("rms_base_torque_Nm", "effort: base torque RMS (N m)", "low"),
    ("rms_joint_torque_Nm", "effort: joint torque RMS (N m)", "low"),
    ("sat_thrust_share", "clipped: thrust (share of cycles)", "low"),
    ("sat_torque_share", "clipped: base torque", "low"),
    ("sat_joint_share", "clipped: a joint", "low"),
    ("final_mode", "final mode (reason)", None),
)
IMPEDANCE = ("imp_base", "imp_ee1", "imp_ee2", "imp_object")


def survived(m: dict) -> bool:
    """A run the law survived: still in run at the end, the simulation never diverged (the plant
    ends such a run), the object's CM never beyond the wall
    (the plant's wall acts on one object point only, so an object that turns round passes it),
    and the contact held (>= 90 % of the time after it began) when there was one."""
    if m.get("final_mode") != "run" or m.get("physics_diverged_at_s") is not None:
        return False
    past = m.get("object_cm_past_wall_m")
    if past is not None and past > 0:
        return False
    held = m.get("contact_held_share")
    return held is None or held >= 0.9


def load_results(out: Path, name: str) -> list[dict]:
    p = out / name / "results.json"
    if not p.exists():
        return []
    data = json.loads(p.read_text())
    return data["runs"] if isinstance(data, dict) and "runs" in data else data


def point_of(r: dict) -> tuple:
    """The grid point of a run without the law and the Monte Carlo's random plant errors:
    (reading, other parameters); the keys a run list's entry sets are its reading's, not the point's."""
    own = set((r.get("run") or {}).get("entry_set") or ())
    p = {k: v for k, v in (r.get("params") or {}).items()
         if k != LAW_KEY and not k.startswith("plant_truth.") and k not in own}
    return (variant(r), json.dumps(p, sort_keys=True))


def by_point(results: list[dict]) -> dict[tuple, dict[str, dict]]:
    """{grid point: {law: result}} over the runs that finished ok."""
    out: dict[tuple, dict[str, dict]] = {}
    for r in results:
        if r.get("status") != "ok":
            continue
        law = (r.get("params") or {}).get(LAW_KEY)
        out.setdefault(point_of(r), {})[law] = r
    return out


def fmt(v, metric: str = "") -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if metric.startswith("pass_"):
            return "pass" if v else "miss"
        a = abs(v)
        return f"{v:.4g}" if a >= 1e-3 or a == 0 else f"{v:.2e}"
    return str(v)


def cell(m: dict, metric: str) -> str:
    if metric == "claims_passed":
        return f"{m.get('claims_passed')}/{m.get('claims_total')}"
    if metric == "final_mode":
        return f"{m.get('final_mode')} ({m.get('final_reason')})"
    return fmt(m.get(metric), metric)


def best_laws(laws: dict[str, dict], metric: str, better: str) -> list[str]:
    vals = {l: r["metrics"].get(metric) for l, r in laws.items()}
    vals = {l: (abs(v) if better == "low" else v) for l, v in vals.items() if isinstance(v, (int, float))}
    if len(vals) < 2:
        return []
    target = min(vals.values()) if better == "low" else max(vals.values())
    return [l for l, v in vals.items() if v == target]


def point_label(point: tuple) -> str:
    scn, params = point
    p = json.loads(params)
    return scn + ("" if not p else ", " + ", ".join(f"{k} = {v}" for k, v in p.items()))


def table(laws: dict[str, dict], run_prefix: str) -> list[str]:
    present = [l for l in LAWS if l in laws]
    L = ["| metric | " + " | ".join(present) + " |", "|---" * (len(present) + 1) + "|"]
    for metric, label, better in ROWS:
        vals = [laws[l]["metrics"] for l in present]
        if all(m.get(metric) is None for m in vals):
            continue
        best = best_laws({l: laws[l] for l in present}, metric, better) if better else []
        cells = [(f"**{cell(m, metric)}**" if l in best and len(best) < len(present) else cell(m, metric))
                 for l, m in zip(present, vals)]
        L.append(f"| {label} | " + " | ".join(cells) + " |")
    L.append("| run (replay: `make run SCENARIO=<dir>/scenario.toml MODE=lockstep`) | "
             + " | ".join(f"`{run_prefix}/{laws[l]['run_id']}`" for l in present) + " |")
    return L


def verdicts(figs: list[dict], dist: list[dict]) -> list[str]:
    """The paper's two central claims, per law, over the runs that test them: the designed
    impedance of every participant (the unsaturated Fig. 4-5 runs), and negligible tracking
    errors under significant disturbances (the y error before contact, when the disturbances
    act: the unsaturated Fig. 5 runs and the disturbance sweep's unsaturated runs). A run's reading and
    case are its record's labels (campaigns/compare/*.toml), not its scenario's name."""
    imp = {l: [0, 0] for l in LAWS}
    trk = {l: [0, 0] for l in LAWS}
    after = {l: [0, 0] for l in LAWS}
    for r in figs + dist:
        labels = r.get("labels") or {}
        if r.get("status") != "ok" or labels.get("reading") != "unsaturated":
            continue
        law, m = r["params"][LAW_KEY], r["metrics"]
        if r in figs:
            imp[law][1] += 1
            imp[law][0] += int(all(m.get(f"pass_{s}") == 1 for s in IMPEDANCE))
        if labels.get("case") in FIG5:
            for d, s in ((trk, "y_before"), (after, "y_after")):
                d[law][1] += 1
                d[law][0] += int(m.get(f"pass_{s}") == 1)
    cells = lambda d: " | ".join(f"{d[l][0]}/{d[l][1]} runs" for l in LAWS)  # noqa: E731
    return ["| claim | " + " | ".join(LAWS) + " |", "|---" * (len(LAWS) + 1) + "|",
            "| all participants show the designed impedance (base, both end-effectors and the object within 5 % "
            "in omega_n and zeta; Fig. 4-5 unsaturated) | " + cells(imp) + " |",
            "| negligible tracking errors under significant disturbances (max abs(e_y) <= 5 mm before contact, "
            "while the disturbances act; Fig. 5 unsaturated, the disturbance sweep unsaturated) | " + cells(trk) + " |",
            "| (and after contact: e_y vanishes, within 1 mm at the end; same runs) | " + cells(after) + " |"]


def summary(pts: dict[tuple, dict[str, dict]]) -> list[str]:
    """One line per grid point: claims passed and survived, per law."""
    L = ["| grid point | " + " | ".join(LAWS) + " |", "|---" * (len(LAWS) + 1) + "|"]
    for point, laws in pts.items():
        cells = []
        for l in LAWS:
            m = laws.get(l, {}).get("metrics")
            cells.append("-" if m is None else f"{m['claims_passed']}/{m['claims_total']} "
                         f"{'survived' if survived(m) else '**lost**'}")
        L.append(f"| {point_label(point)} | " + " | ".join(cells) + " |")
    return L


def where_mic_loses(points: dict[tuple, dict[str, dict]]) -> list[str]:
    """Per metric with a direction: the cells where another law did strictly better than MIC."""
    L = []
    for metric, label, better in ROWS:
        if better is None:
            continue
        lost, total, winners = 0, 0, {}
        for laws in points.values():
            if "mic" not in laws or len(laws) < 2:
                continue
            b = best_laws(laws, metric, better)
            if not b:
                continue
            total += 1
            if "mic" not in b:
                lost += 1
                for w in b:
                    winners[w] = winners.get(w, 0) + 1
        if lost:
            L.append(f"- {label}: another law better than MIC in {lost} of {total} cells "
                     f"({', '.join(f'{w} {n}' for w, n in sorted(winners.items()))})")
    return L


def robustness(out: Path, name: str, results: list[dict], key: str, title: str,
               log: bool = True) -> tuple[list[str], Path | None]:
    """The largest or smallest value of one grid key each law survives, and a map of claims passed."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows: dict[tuple, dict] = {}
    for r in results:
        if r.get("status") != "ok":
            continue
        v = r["params"].get(key)
        x = float(np.max(v)) if isinstance(v, list) else float(v)
        rows.setdefault((variant(r), r["params"][LAW_KEY]), {}).setdefault(x, []).append(r["metrics"])
    scenarios = sorted({s for s, _ in rows})
    fig, axs = plt.subplots(len(scenarios), 2, figsize=(10, 3.0 * len(scenarios)), squeeze=False)
    for i, scn in enumerate(scenarios):
        for law in LAWS:
            d = rows.get((scn, law), {})
            xs = sorted(d)
            if not xs:
                continue
            axs[i][0].plot(xs, [np.mean([m["claims_passed"] for m in d[x]]) for x in xs], "o-", label=law)
            axs[i][1].plot(xs, [np.mean([survived(m) for m in d[x]]) for x in xs], "o-", label=law)
        for ax, yl in zip(axs[i], ("paper claims passed (mean)", "share of runs survived")):
            ax.set_xscale("log" if log else "linear")
            ax.set_ylabel(yl)
            ax.set_title(scn, fontsize=9)
            ax.grid(True, alpha=0.3)
        axs[i][0].legend(fontsize=8)
    for ax in axs[-1]:
        ax.set_xlabel(key)
    fig.suptitle(title)
    fig.tight_layout()
    p = out / f"map_{name}.png"
    fig.savefig(p, dpi=90)
    plt.close(fig)
    L = ["| scenario | law | values survived (every run at that value) | values failed |", "|---|---|---|---|"]
    for scn in scenarios:
        for law in LAWS:
            d = rows.get((scn, law), {})
            ok = [x for x in sorted(d) if all(survived(m) for m in d[x])]
            bad = [x for x in sorted(d) if x not in ok]
            L.append(f"| {scn} | {law} | {', '.join(f'{x:g}' for x in ok) or 'none'} | "
                     f"{', '.join(f'{x:g}' for x in bad) or 'none'} |")
    return L, p


def traces(out: Path, figs: list[dict], scenario: str) -> Path | None:
    """Object error x, y and base angle against time, the four laws overlaid (Fig. 4-5 style)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mic_sffr.telemetry import lcmlog
    from mic_sffr.analysis import run_analysis as ra
    from mic_sffr.experiments.campaign.runner import here

    runs = {r["params"][LAW_KEY]: here(r["run_dir"]) for r in figs
            if r.get("status") == "ok" and variant(r) == scenario}
    runs = {l: d for l, d in runs.items() if (d / "telemetry.lcmlog").exists()}
    if not runs:
        return None
    fig, axs = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for law in LAWS:
        if law not in runs:
            continue
        rd = ra.extract(lcmlog.read(runs[law] / "telemetry.lcmlog"))
        axs[0].plot(rd.t, rd.obj_err[:, 0], label=law, lw=1)
        axs[1].plot(rd.t, rd.obj_err[:, 1], label=law, lw=1)
        axs[2].plot(rd.t, rd.task_err[:, 2], label=law, lw=1)
    for ax, yl in zip(axs, ("object e_x (m)", "object e_y (m)", "base e_psi (rad)")):
        ax.set_ylabel(yl)
        ax.grid(True, alpha=0.3)
    axs[1].set_ylim(-0.1, 0.1)
    axs[0].legend(ncol=4)
    axs[2].set_xlabel("t (s)")
    fig.suptitle(scenario)
    fig.tight_layout()
    p = out / f"traces_{scenario}.png"
    fig.savefig(p, dpi=90)
    plt.close(fig)
    return p


def law_scenario(folder: Path, base: str, law: str) -> Path:
    """folder/LAW.toml: scenarios/BASE.toml with [controller] law = LAW."""
    scn = folder / f"{law}.toml"
    scn.write_text(f'extends = "{REPO / "scenarios" / f"{base}.toml"}"\n[controller]\nlaw = "{law}"\n')
    return scn


def compute_per_step(build: Path, cycles=(1000, 3000)) -> list[str]:
    """Instructions per controller step under callgrind, per law (Fig. 4 M_des 1): the difference
    of two runs of mic_bench_core, so start-up cancels."""
    bench = build / "core" / "mic_bench_core"
    if shutil.which("valgrind") is None or not bench.exists():
        return [f"not measured: {'valgrind' if shutil.which('valgrind') is None else bench} missing"]
    L = ["| law | instructions per step (double) | float |", "|---|---|---|"]
    with tempfile.TemporaryDirectory() as td:
        for law in LAWS:
            scn = law_scenario(Path(td), "fig4_mdes_1_unsat", law)
            per = []
            for scalar in ("double", "float"):
                ir = []
                for n in cycles:
                    f = Path(td) / f"cg.{law}.{scalar}.{n}"
                    subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={f}", str(bench),
                                    "--scenario", str(scn), "--cycles", str(n), "--scalar", scalar, "--no-timing",
                                    "--json"], capture_output=True, check=True, timeout=600)
                    for line in f.read_text().splitlines():
                        if line.startswith("summary:") or line.startswith("totals:"):
                            ir.append(int(line.split()[1]))
                            break
                per.append((ir[1] - ir[0]) / (cycles[1] - cycles[0]))
            L.append(f"| {law} | {per[0]:.0f} | {per[1]:.0f} |")
    return L


def compute_on_target(build: Path, seconds: float = 2.0) -> list[str]:
    """Instructions per controller step on the Cortex-M7 under QEMU, per law (Fig. 4 M_des 1 with
    the paper's limits, the law's own closed loop in the core's test plant): one cross build per
    law (firmware/arm/report.py, the target is configured for one scenario), in build/arm-laws/LAW."""
    from firmware.arm import report as arm

    missing = [t for t in ("arm-none-eabi-g++", "qemu-system-arm") if shutil.which(t) is None]
    if missing or not (build / "arm" / "mic_config_header").exists():
        return [f"not measured: {', '.join(missing) or build / 'arm' / 'mic_config_header'} missing"]
    L = ["| law | instructions per step, double: median (max) | float: median (max) | cycles in run | "
         "double at 400 MHz, 1 IPC (max) |", "|---|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as td:
        for law in LAWS:
            scn = law_scenario(Path(td), "fig4_mdes_1", law)
            arm_build = build.parent / "arm-laws" / law
            r = arm.cross_build(arm_build, scn, build)
            if r.returncode != 0:
                L.append(f"| {law} | cross build failed: {(r.stdout + r.stderr).strip().splitlines()[-1][:120]} | | | |")
                continue
            m = arm.instructions_on_target(arm_build, scn, build, Path(td) / law, seconds)
            d, f = m["double"], m["float"]
            if d is None or f is None:
                L.append(f"| {law} | no cycle in run | | | |")
                continue
            L.append(f"| {law} | {d[0]:.0f} ({d[1]:.0f}) | {f[0]:.0f} ({f[1]:.0f}) | {d[2]} | "
                     f"{d[0] / arm.CLOCK_HZ * 1e6:.1f} us ({d[1] / arm.CLOCK_HZ * 1e6:.1f}) |")
    return L


def model_error_table(results: list[dict]) -> list[str]:
    ok = [r for r in results if r.get("status") == "ok"]
    per = {l: [r for r in ok if r["params"][LAW_KEY] == l] for l in LAWS}
    if not ok:
        return ["Not run yet: `make compare` runs it (400 lockstep runs of 20 s, about 1.5 h on a 2-core VM); "
                "`COMPARE_MC_RUNS=N make compare` runs the first N (N / 4 paired samples per law)."]

    def rms_err(r):
        vals = []
        for k, v in r["params"].items():
            if k.startswith("plant_truth."):
                vals += [x - 1.0 for x in (v if isinstance(v, list) else [v])]
        return float(np.sqrt(np.mean(np.square(vals)))) if vals else 0.0

    L = ["| metric | " + " | ".join(LAWS) + " |", "|---" * (len(LAWS) + 1) + "|"]
    L.append("| runs | " + " | ".join(str(len(per[l])) for l in LAWS) + " |")
    L.append("| survived (run at the end, contact held) | "
             + " | ".join(f"{np.mean([survived(r['metrics']) for r in per[l]]):.0%}" if per[l] else "-" for l in LAWS) + " |")
    L.append("| largest RMS model error survived | "
             + " | ".join(f"{max([rms_err(r) for r in per[l] if survived(r['metrics'])], default=0):.1%}" if per[l] else "-"
                          for l in LAWS) + " |")
    for s in ("imp_object", "imp_base", "imp_ee1", "imp_ee2", "eq27", "y_before", "contact"):
        L.append(f"| claim {s} holds | "
                 + " | ".join(f"{np.mean([r['metrics'].get(f'pass_{s}') == 1 for r in per[l]]):.0%}" if per[l] else "-"
                              for l in LAWS) + " |")
    for m in ("dev_imp_object", "max_abs_ey_after_contact_m", "rms_joint_torque_Nm"):
        L.append(f"| median {m} | "
                 + " | ".join(fmt(float(np.median([r['metrics'][m] for r in per[l] if r['metrics'].get(m) is not None])))
                              if any(r['metrics'].get(m) is not None for r in per[l]) else "-" for l in LAWS) + " |")
    return L


def write_report(out: Path, build: Path, measure_compute: bool = True) -> Path:
    res = {n: load_results(out, n) for n in EXPERIMENTS}
    L = ["# MIC against OIC, decentralized impedance and J^T PD", "",
         "Generated by `make compare` (mic_sffr/experiments/compare.py) from the campaigns of campaigns/compare/. The laws and "
         "their equations: docs/laws.md. Every cell comes from one lockstep run of the whole stack over the bus "
         "(plant and controller as two processes); the run folder named under each table holds its resolved "
         "scenario, which replays the run: `make run SCENARIO=runs/compare/<experiment>/runs/rNNNN/scenario.toml "
         "MODE=lockstep DURATION=20`. **Bold**: the best law of a row where the laws differ. The claims and their "
         "tolerances are those of `make paper` (mic_sffr/report/paper_report.py). Survived: the controller is in run at the "
         "end, the object's CM never went beyond the wall, and the contact held >= 90 % of the time after it "
         "began.", ""]
    L += ["## Verdicts on the paper's two central claims", ""]
    L += verdicts(res["figs"], res["disturbance"]) + [""]
    allpoints: dict = {}
    for name in EXPERIMENTS:
        if name == "model_error":
            continue
        pts = by_point(res[name])
        allpoints.update({(name,) + k: v for k, v in pts.items()})
    L += ["## Where MIC does not win", "",
          "Counted over every cell of the experiments below (the Monte Carlo apart) where MIC and at least one "
          "other law finished; a metric is listed when another law was strictly better in at least one cell.", ""]
    L += (where_mic_loses(allpoints) or ["- MIC was best or tied on every metric in every cell."]) + [""]
    titles = {"figs": "Fig. 4 and Fig. 5: unsaturated, the paper's limits, the governor",
              "disturbance": "Disturbance sweep", "stiffness": "Flexible grasp: RCC stiffness",
              "wall": "Flexible wall", "rate": "Control rate", "delay": "Measurement delay (cycles)"}
    if res["figs"]:
        L += ["## Figures: the four laws overlaid", ""]
        for scn in ("fig4_mdes_1_unsat", "fig5_mdes_0p15_unsat", "fig4_mdes_1"):
            p = traces(out, res["figs"], scn)
            if p:
                L += [f"![{scn}]({p.name})", ""]
    maps = {"stiffness": "rcc.stiffness_N_per_m", "wall": "obstacle.stiffness_N_per_m",
            "disturbance": "disturbance.base.force_N", "rate": "controller.rate_Hz",
            "delay": "plant.sensor_delay_cycles"}
    for name in ("figs", "disturbance", "stiffness", "wall", "rate", "delay"):
        pts = by_point(res[name])
        if not pts:
            L += [f"## {titles[name]}", "", f"not run (`make compare` runs campaigns/compare/{name}.toml)", ""]
            continue
        L += [f"## {titles[name]}", "", f"campaign campaigns/compare/{name}.toml, report runs/compare/{name}/report.md. "
              "Paper claims passed, and whether the law survived the run:", ""] + summary(pts) + [""]
        if name in maps:
            rows, p = robustness(out, name, res[name], maps[name], titles[name], log=name != "delay")
            L += [f"Robustness against {maps[name]} (each value: every run at it):", ""] + rows + [""]
            if p:
                L += [f"![{name}]({p.name})", ""]
        for point, laws in pts.items():
            L += [f"### {point_label(point)}", ""] + table(laws, f"runs/compare/{name}/runs") + [""]
    L += ["## Model error (+-10 % on the plant's inertial parameters, paired samples)", "",
          "campaign campaigns/compare/model_error.toml; sample j is the same plant for every law.", ""]
    L += model_error_table(res["model_error"]) + [""]
    L += ["## Compute per controller step", "",
          "Instructions per step under callgrind (`mic_bench_core`, Fig. 4 M_des 1, the difference of 3000 and "
          "1000 steps): repeatable where wall times on this VM are not.", ""]
    L += (compute_per_step(build) if measure_compute else ["not measured (--no-compute)"]) + [""]
    L += ["On the Cortex-M7 (firmware/arm: QEMU mps2-an500 with `-icount shift=0`, each step timed by SysTick, "
          "+-40 instructions; Fig. 4 M_des 1 with the paper's limits, each law's own loop in the core's test "
          "plant for 2 s; one cross build per law). An estimate, not a cycle count: firmware/arm/README.md.", ""]
    L += (compute_on_target(build) if measure_compute else ["not measured (--no-compute)"]) + [""]
    p = out / "report.md"
    p.write_text("\n".join(L) + "\n")
    return p


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mic_sffr.experiments.compare", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=REPO / "runs" / "compare")
    ap.add_argument("--only", default=",".join(EXPERIMENTS), help="experiments to run: " + ",".join(EXPERIMENTS))
    ap.add_argument("--report-only", action="store_true")
    ap.add_argument("--again", action="store_true",
                    help="re-measure finished runs from their kept logs (figs), run the others again")
    ap.add_argument("--no-compute", action="store_true", help="skip the callgrind measurement")
    ap.add_argument("--mc-runs", type=int, default=None, help="first N runs of the paired Monte Carlo only")
    ap.add_argument("--executor", default=os.environ.get("DASK_SCHEDULER") or "local")
    ap.add_argument("--build-dir", type=Path, default=build_dir())
    a = ap.parse_args(argv)
    from mic_sffr.experiments.campaign import runner, spec
    names = [n.strip() for n in a.only.split(",") if n.strip()]
    bad = [n for n in names if n not in EXPERIMENTS]
    if bad:
        print(f"compare: --only: unknown experiment(s) {bad}; known: {', '.join(EXPERIMENTS)}", file=sys.stderr)
        return 2
    a.out.mkdir(parents=True, exist_ok=True)
    runner.interruptible()
    failed = False
    if not a.report_only:
        for n in names:
            c = spec.load(CAMPAIGNS / f"{n}.toml")
            only = list(range(min(a.mc_runs, c.n_runs))) if n == "model_error" and a.mc_runs else None
            res, _ = runner.run_and_report(c, a.out, a.build_dir.resolve(), executor=a.executor, only=only,
                                           again=a.again)
            if res["interrupted"]:
                print("compare: interrupted; the same command resumes", file=sys.stderr)
                return 130
            failed |= any(r["status"] == "failed" for r in res["results"])
    p = write_report(a.out, a.build_dir.resolve(), not a.no_compute)
    print(f"compare: report {p}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
