"""The measurement delay over the bus ([plant] sensor_delay_cycles, docs/cycle-contract.md): with
d = 1 the sensor frames of SYNC k carry the sample of SYNC k - 1, so the controller's logged
sample time (MIC_CONTROLLER_STATUS.sensor_plant_utime, SampleTime_s off the wire) runs one period
behind its cycle, the frames are still accepted (Cycle is the SYNC's) and the loop stays in run."""
from __future__ import annotations

import numpy as np

from .conftest import REPO
from mic_sffr.telemetry import lcmlog, telemetry_types

SCENARIO = REPO / "scenarios" / "fig4_mdes_1_unsat.toml"


def test_one_cycle_of_measurement_delay_reaches_the_controller(stack, tmp_path):
    scn = tmp_path / "delay.toml"
    scn.write_text(f'extends = "{SCENARIO}"\n[plant]\nsensor_delay_cycles = 1\n')
    run = stack(str(scn), "lockstep", 1.0, tmp_path / "run")
    st = lcmlog.read(run / "telemetry.lcmlog", strict=True)["MIC_CONTROLLER_STATUS"]
    cyc = np.asarray(st["cycle"], np.int64)
    utime = np.asarray(st["sensor_plant_utime"], np.int64)
    ok = utime >= 0                                    # a complete sensor set
    assert ok.sum() >= 0.99 * len(cyc) and len(cyc) >= 990
    assert np.array_equal(utime[ok], np.maximum(cyc[ok] - 1, 0) * 1000), "SampleTime_s = (k - 1) T"
    assert np.all(np.asarray(st["mode"])[cyc >= 10] == telemetry_types.node_states()["RUN"])
