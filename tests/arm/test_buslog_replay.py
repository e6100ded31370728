"""The replay's measurements taken from a lockstep run of the whole stack (firmware/arm/buslog.py):
the SENSOR_NAV + SENSOR_ARMS frames of each cycle in the bus log are exactly what the running
controller decoded, so Controller<double> replayed on them on the host (mic_replay_host_double)
must send the run's CMD_ACTUATORS again, to half the bus quantum (1e-3 N, N m, rounded), in
every cycle; the object angle is unwrapped as the controller's cycle does it."""
from __future__ import annotations

import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from firmware.arm import buslog, report
from mic_sffr.paths import build_dir
from tests.loop.conftest import netns_unavailable
from mic_sffr.stack import stack

REPO = Path(__file__).resolve().parents[2]
HOST_BUILD = build_dir().resolve()
SCENARIO = "fig4_mdes_1"


def test_host_replay_reproduces_the_stack_commands(tmp_path):
    why = netns_unavailable()
    if why:
        pytest.skip(why)
    run_dir = tmp_path / "run"
    r = stack.run(SCENARIO, mode="lockstep", bus="udp", duration=1.5, run_dir=run_dir, build=HOST_BUILD, timeout=300)
    assert r.returncode == 0, r.output[-4000:]
    meas = tmp_path / "measurements.bin"
    bl = buslog.measurements_from_run(run_dir, meas)
    assert bl["n_cycles"] == 1500
    out = tmp_path / "host_double.bin"
    subprocess.run([HOST_BUILD / "arm" / "mic_replay_host_double", REPO / "scenarios" / f"{SCENARIO}.toml", meas, out],
                   check=True, capture_output=True)
    h = report.read_commands(out)
    c = bl["commands"]
    assert not np.isnan(c[:-1]).any(), "a command in the bus log for every cycle but perhaps the last"
    d = np.abs(h.cmd[: len(c), : c.shape[1]] - c)
    print(f"host replay vs the stack's CMD_ACTUATORS: max |diff| {np.nanmax(d):.3g} over {len(c)} cycles")
    assert np.nanmax(d) <= report.STACK_CMD_BOUND
    assert (h.info[1:, 0] == 1).all(), "every replayed cycle after the first in mode run"


def test_wrap_angle_matches_the_core():
    """buslog.wrap_angle is types.hpp's wrap_angle: into (-pi, pi], +pi stays, -pi maps to +pi."""
    assert buslog.wrap_angle(math.pi) == math.pi
    assert buslog.wrap_angle(-math.pi) == math.pi
    assert abs(buslog.wrap_angle(3 * math.pi / 2) + math.pi / 2) < 1e-15
    assert buslog.wrap_angle(0.25) == 0.25


def test_missing_bus_log_is_named(tmp_path):
    with pytest.raises(buslog.BusLogError, match="bus.log: no bus log"):
        buslog.measurements_from_run(tmp_path, tmp_path / "m.bin")
