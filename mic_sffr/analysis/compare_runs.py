#!/usr/bin/env python3
"""`make compare-runs A=RUN_DIR B=RUN_DIR`: two runs side by side (a change against its baseline,
real time against lockstep, one law against another).

    python -m mic_sffr.analysis.compare_runs A B [--out DIR]

Reads each run folder's telemetry log (MIC_CONTROLLER_STATUS, MIC_PLANT_TRUTH), run.json and
summary.json (when `make run` made the plots). Writes DIR/report.md and DIR/overlay.png
(default runs/compare-runs/A-NAME_vs_B-NAME) and prints the headline:

- what ran (scenario, mode, bus, law) and how it ended (final mode and reason, sensor deadline,
  final object error, contact time, CPU per cycle), the two columns side by side;
- the ground truth compared cycle by cycle (records paired by their SYNC cycle): the largest
  distance between the two objects' CM and between the bases, when, and at the end;
- whether the controller's status records are bit-identical (every field of every paired
  cycle), and if not the first cycle and field that differ: two lockstep runs of one scenario
  must be, so any difference there is a change of behaviour;
- overlay.png: object x and y, the object error and the base angle of both runs against time.

Exit 0; 2 naming what is missing (a run folder, its telemetry log).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
LOG = "telemetry.lcmlog"


class CompareError(Exception):
    pass


def load(run_dir: Path) -> dict:
    from mic_sffr.telemetry import lcmlog
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise CompareError(f"{run_dir}: not a run folder")
    if not (run_dir / LOG).is_file():
        raise CompareError(f"{run_dir / LOG}: not found (a run folder of `make run` holds it)")
    log = lcmlog.read(run_dir / LOG, channels=["MIC_CONTROLLER_STATUS", "MIC_PLANT_TRUTH"])
    for ch in ("MIC_CONTROLLER_STATUS", "MIC_PLANT_TRUTH"):
        if ch not in log:
            raise CompareError(f"{run_dir / LOG}: no {ch} messages")

    def js(name):
        p = run_dir / name
        return json.loads(p.read_text()) if p.is_file() else None
    return {"dir": run_dir, "status": log["MIC_CONTROLLER_STATUS"], "truth": log["MIC_PLANT_TRUTH"],
            "run": js("run.json") or {}, "summary": js("summary.json")}


def paired(a, b, key: str):
    """Indices into a and b of the records with the same `key` (cycle), in cycle order."""
    ka, kb = np.asarray(a[key], np.int64), np.asarray(b[key], np.int64)
    common, ia, ib = np.intersect1d(ka, kb, assume_unique=False, return_indices=True)
    return common, ia, ib


def truth_distance(A: dict, B: dict) -> dict:
    """Object CM and base position of the two runs, record pairs by SYNC cycle."""
    cyc, ia, ib = paired(A["truth"], B["truth"], "sync_cycle")
    if cyc.size == 0:
        return {"paired": 0}
    ta, tb = A["truth"], B["truth"]
    d_obj = np.linalg.norm(np.asarray(ta["object_position_m"])[ia] - np.asarray(tb["object_position_m"])[ib], axis=1)
    d_base = np.linalg.norm(np.asarray(ta["q"])[ia, :2] - np.asarray(tb["q"])[ib, :2], axis=1)
    t = np.asarray(ta["utime"], float)[ia] * 1e-6
    k, j = int(np.argmax(d_obj)), int(np.argmax(d_base))
    return {"paired": int(cyc.size), "only_a": int(ta.n - cyc.size), "only_b": int(tb.n - cyc.size),
            "object_max_m": float(d_obj[k]), "object_max_at_s": float(t[k]), "object_end_m": float(d_obj[-1]),
            "base_max_m": float(d_base[j]), "base_max_at_s": float(t[j]), "base_end_m": float(d_base[-1]),
            "identical": bool(np.all(d_obj == 0) and np.all(d_base == 0))}


def _differ(va: np.ndarray, vb: np.ndarray) -> np.ndarray:
    """Elementwise "not the same value": NaN against NaN is the same (a slot a robot does not
    have is NaN in both runs' records)."""
    ne = va != vb
    if va.dtype.kind == "f":
        ne &= ~(np.isnan(va) & np.isnan(vb))
    return ne


def status_identity(A: dict, B: dict) -> dict:
    """Every field of every paired controller status record equal, else the first cycle and the
    fields that differ there."""
    sa, sb = A["status"], B["status"]
    cyc, ia, ib = paired(sa, sb, "cycle")
    first, fields = None, []
    for name in sa.fields:
        if name not in sb.fields or name == "utime":
            continue
        va, vb = np.asarray(sa[name])[ia], np.asarray(sb[name])[ib]
        if va.shape != vb.shape:
            fields.append(name)
            continue
        ne = np.any(_differ(va, vb).reshape(len(ia), -1), axis=1)
        if ne.any():
            k = int(np.argmax(ne))
            if first is None or cyc[k] < first:
                first = int(cyc[k])
            fields.append(name)
    firsts = []
    if first is not None:
        k = int(np.searchsorted(cyc, first))
        for name in fields:
            va, vb = np.asarray(sa[name])[ia][k], np.asarray(sb[name])[ib][k]
            if np.any(_differ(va, vb)):
                firsts.append(name)
    return {"paired": int(cyc.size), "identical": not fields and sa.n == sb.n, "differing_fields": fields,
            "first_cycle": first, "first_fields": firsts}


def facts(R: dict) -> dict:
    """The figures of one run shown side by side (None where the run did not record one)."""
    run, ctl, s = R["run"], (R["run"].get("controller_summary") or {}), R["summary"] or {}
    cpu = (run.get("cpu") or {}).get("total_per_cycle_us")
    c = s.get("contact") or {}
    err = ctl.get("final_error_m")
    return {"scenario": run.get("scenario"), "mode": run.get("mode"), "bus": run.get("bus"), "law": ctl.get("law"),
            "cycles": ctl.get("cycles", R["status"].n),
            "final mode": f"{ctl.get('final_mode')} ({ctl.get('final_reason')})" if ctl else None,
            "sensor deadline met": f"{100 * ctl['deadline_share_met']:.2f} %" if ctl.get("deadline_share_met") is not None else None,
            "final object error (m)": f"({err[0]:+.4f}, {err[1]:+.4f})" if err else None,
            "contact at (s)": f"{c['time_s']:.3f} on {c.get('axis')}" if c.get("time_s") is not None else None,
            "holds / safe cycles": "{} / {}".format(*(s.get("modes", {}).get(m, 0) for m in ("HOLD", "SAFE"))) if s else None,
            "overruns": ctl.get("overruns"), "sensor timeouts": ctl.get("sensor_timeouts"),
            "CPU per cycle, all processes (us)": cpu}


def overlay(A: dict, B: dict, la: str, lb: str, out: Path) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axs = plt.subplots(4, 1, figsize=(10, 10), sharex=True)
    for R, lab, st in ((A, la, "-"), (B, lb, "--")):
        t = np.asarray(R["truth"]["utime"], float) * 1e-6
        p = np.asarray(R["truth"]["object_position_m"])
        axs[0].plot(t, p[:, 0], st, lw=1, label=f"{lab}")
        axs[1].plot(t, p[:, 1], st, lw=1, label=f"{lab}")
        ts = np.asarray(R["status"]["utime"], float) * 1e-6
        e = np.linalg.norm(np.asarray(R["status"]["object_error_m"]), axis=1)
        axs[2].plot(ts, e, st, lw=1, label=f"{lab}")
        axs[3].plot(t, np.asarray(R["truth"]["q"])[:, 2], st, lw=1, label=f"{lab}")
    walls = {json.loads((R["dir"] / "scenario.json").read_text()).get("obstacle", {}).get("x_m")
             for R in (A, B) if (R["dir"] / "scenario.json").is_file()} - {None}
    for w in sorted(walls):
        axs[0].axhline(w, color="k", lw=0.8, ls=":", label=f"wall x = {w:g} m")
    for ax, y in zip(axs, ("object x [m] (truth)", "object y [m] (truth)", "|object error| [m] (controller)",
                           "base angle [rad] (truth)")):
        ax.set_ylabel(y)
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=8)
    axs[-1].set_xlabel("t [s]")
    fig.suptitle(f"{la} vs {lb}")
    fig.tight_layout()
    f = out / "overlay.png"
    fig.savefig(f, dpi=100)
    plt.close(fig)
    return f


def compare(a: Path, b: Path, out: Path | None = None) -> dict:
    A, B = load(a), load(b)
    la, lb = f"A: {A['dir'].name}", f"B: {B['dir'].name}"
    out = Path(out) if out else REPO / "runs" / "compare-runs" / f"{A['dir'].name}_vs_{B['dir'].name}"
    out.mkdir(parents=True, exist_ok=True)
    fa, fb = facts(A), facts(B)
    td, si = truth_distance(A, B), status_identity(A, B)
    if si["identical"] and td.get("identical"):
        head = f"identical: every controller status field and the truth positions of {si['paired']} cycles"
    else:
        head = (f"differ: objects up to {1e3 * td.get('object_max_m', float('nan')):.3f} mm apart "
                f"(at {td.get('object_max_at_s', float('nan')):.3f} s; {1e3 * td.get('object_end_m', float('nan')):.3f} mm "
                f"at the end); controller status " + ("identical" if si["identical"] else
                f"differs from cycle {si['first_cycle']} ({', '.join(si['first_fields'][:4])})"))
    L = [f"# {A['dir'].name} vs {B['dir'].name}", "", f"A = `{A['dir']}`, B = `{B['dir']}`. **{head}.**", "",
         "| | A | B |", "|---|---|---|"]
    for k in fa:
        L.append(f"| {k} | {'-' if fa[k] is None else fa[k]} | {'-' if fb[k] is None else fb[k]} |")
    L += ["", "## Ground truth, cycle by cycle (records paired by SYNC cycle)", ""]
    if td["paired"]:
        L += [f"- paired cycles {td['paired']} (only in A {td['only_a']}, only in B {td['only_b']})",
              f"- object CM distance: max {1e3 * td['object_max_m']:.4f} mm at {td['object_max_at_s']:.3f} s, "
              f"at the end {1e3 * td['object_end_m']:.4f} mm",
              f"- base position distance: max {1e3 * td['base_max_m']:.4f} mm at {td['base_max_at_s']:.3f} s, "
              f"at the end {1e3 * td['base_end_m']:.4f} mm"]
    else:
        L.append("- no cycle in common")
    L += ["", "## Controller status records", "",
          f"- paired cycles {si['paired']}; bit-identical in every field: **{'yes' if si['identical'] else 'no'}**"]
    if not si["identical"] and si["first_cycle"] is not None:
        L.append(f"- first difference at cycle {si['first_cycle']}: {', '.join(si['first_fields'])}; fields that "
                 f"differ anywhere: {', '.join(si['differing_fields'])}")
    fig = overlay(A, B, la, lb, out)
    L += ["", f"![overlay]({fig.name})", ""]
    (out / "report.md").write_text("\n".join(L) + "\n")
    (out / "compare.json").write_text(json.dumps({"a": str(A["dir"]), "b": str(B["dir"]), "facts": {"a": fa, "b": fb},
                                                  "truth": td, "status": si, "headline": head}, indent=2) + "\n")
    return {"out": out, "headline": head, "truth": td, "status": si}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--out", default=None, help="output folder (default runs/compare-runs/A_vs_B)")
    a = ap.parse_args(argv)
    try:
        r = compare(Path(a.a), Path(a.b), a.out)
    except (CompareError, ValueError, KeyError) as e:
        print(f"compare_runs: {e}", file=sys.stderr)
        return 2
    print(f"compare_runs: {r['headline']}")
    print(f"compare_runs: {r['out'] / 'report.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
