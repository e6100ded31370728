"""Figures of the bare plant: real-time factor and momentum drift.

    python -m mic_sffr.plant.bench [--scenario NAME] [--runs 5] [--sim-s 2]

Real-time factor = simulated seconds per wall second of ``Plant.step_to`` (no bus), median
of ``--runs`` runs, each from a state with random velocities (the RCC and every internal
force active, the 1 kHz sample/command cadence of the bus layer emulated: one ``sample()``
and one ``apply_command()`` per millisecond). Momentum drift: free floating run of 10 s
with random velocities, obstacle moved away; relative change of the linear momentum and of
the angular momentum about the system CM. The forces are the mic.forces engine plugin (plant/).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import numpy as np

from mic_sffr.scenario import scenario
from .plant import Plant


def rtf_runs(name: str, runs: int, sim_s: float, cadence: bool) -> list[float]:
    out = []
    for r in range(runs):
        p = Plant(scenario.load(name), watchdog=False)
        p.set_velocity(np.random.default_rng(r).normal(0, 0.3, p.model.nv))
        n = int(round(sim_s * 1000))
        t0 = time.perf_counter()
        if cadence:
            zero = np.zeros(p.model.nu)
            for k in range(1, n + 1):
                p.sample(k * 1e-3)
                p.apply_command(zero)
        else:
            p.step_to(sim_s)
        out.append(sim_s / (time.perf_counter() - t0))
    return out


def momentum_drift(name: str, sim_s: float = 10.0, seed: int = 20240611) -> dict:
    p = Plant(scenario.load(name, {"obstacle": {"x_m": 1.0e3}}))
    p.set_velocity(np.random.default_rng(seed).normal(0.0, 0.3, p.model.nv))
    g0 = p.ground_truth()
    p.step_to(sim_s)
    g1 = p.ground_truth()
    P0, P1 = g0["linear_momentum_Ns"], g1["linear_momentum_Ns"]
    L0, L1 = g0["angular_momentum_about_cm_Nms"], g1["angular_momentum_about_cm_Nms"]
    line = g1["system_cm_m"] - (g0["system_cm_m"] + g0["cm_velocity_m_per_s"] * p.t_s)
    return {"sim_s": sim_s, "P0_Ns": P0.tolist(), "L0_Nms": L0,
            "linear_rel": float(np.linalg.norm(P1 - P0) / np.linalg.norm(P0)),
            "angular_rel": float(abs(L1 - L0) / abs(L0)),
            "cm_line_deviation_m": float(np.linalg.norm(line))}


def main() -> None:
    ap = argparse.ArgumentParser(prog="python -m mic_sffr.plant.bench", description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="base")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--sim-s", type=float, default=2.0)
    a = ap.parse_args()
    bare = rtf_runs(a.scenario, a.runs, a.sim_s, cadence=False)
    cad = rtf_runs(a.scenario, a.runs, a.sim_s, cadence=True)
    print(json.dumps({
        "scenario": a.scenario, "load_average": os.getloadavg(), "forces": "mic.forces plugin",
        "rtf_step_to_median": statistics.median(bare), "rtf_step_to_runs": bare,
        "rtf_1kHz_sample_command_median": statistics.median(cad), "rtf_1kHz_runs": cad,
        "momentum_drift": momentum_drift(a.scenario),
    }, indent=2))


if __name__ == "__main__":
    main()
