"""MIC_MJ_TIMERS=0 (set by tools/vcan/run-in-uml.sh: in user-mode Linux every clock read is a
system call, and MuJoCo 4 reads the clock ~30 times a step for its timer statistics) gives
MuJoCo a constant clock. Property: the plant's trajectory is bit-identical with and without it,
and the timers really are off (their accumulated duration is 0 with it, > 0 without)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

TOP = Path(__file__).resolve().parents[2]

_PROBE = r"""
import json, mujoco, numpy as np
from mic_sffr.plant.plant import Plant
from mic_sffr.scenario.scenario import load
p = Plant(load("fig4_mdes_1"))
for _ in range(200):
    mujoco.mj_step(p.model, p.data)
print(json.dumps({"qpos": p.data.qpos.tobytes().hex(), "qvel": p.data.qvel.tobytes().hex(),
                  "timer_s": float(sum(t.duration for t in p.data.timer))}))
"""


def _run(timers: str | None) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "MIC_MJ_TIMERS"}
    if timers is not None:
        env["MIC_MJ_TIMERS"] = timers
    p = subprocess.run([sys.executable, "-c", _PROBE], cwd=TOP, env=env, capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stderr[-2000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_constant_clock_leaves_the_trajectory_bit_identical():
    on, off = _run(None), _run("0")
    assert off["qpos"] == on["qpos"] and off["qvel"] == on["qvel"]
    assert on["timer_s"] > 0.0, "MuJoCo's own timers read nothing: the probe measures nothing"
    assert off["timer_s"] == 0.0, f"MIC_MJ_TIMERS=0 left the timers running ({off['timer_s']} s)"
