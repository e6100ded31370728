"""Equivalence of the native plant node and the Python reference plant (mic_sffr/plant/plant.py): the
five paper cases run in lockstep over the bus (native node + the C++ controller, mic_sffr/stack/run_stack.py);
then the reference Plant replays the run from the bus log, applying each cycle's CMD_ACTUATORS as
the node did, and encodes its own sensor frames with the cantools codec. Property: every
SENSOR_NAV and SENSOR_ARMS payload of the run, E2E counter and CRC included, is byte-identical
to the reference's (same MJCF, plugin and sampler; same stepping and watchdog rules).

Each case runs MIC_EQUIV_SECONDS of plant time (default 8 s: past the Fig. 5 disturbance
trigger, ~3.4 s, and the Fig. 4 contact, ~7.3 s)."""
from __future__ import annotations

import os
from pathlib import Path

import can
import pytest

from mic_sffr.stack import stack

REPO = Path(__file__).resolve().parents[2]
CASES = ("fig4_mdes_1", "fig4_mdes_0p5", "fig4_mdes_0p2", "fig5_mdes_0p15", "fig5_mdes_1p0")
SECONDS = float(os.environ.get("MIC_EQUIV_SECONDS", "8"))


def _read_bus_log(path: Path) -> list[can.Message]:
    return list(can.CanutilsLogReader(str(path)))


@pytest.mark.parametrize("case", CASES)
def test_native_node_payloads_equal_the_reference_plant(case, tmp_path, node_netns):
    from mic_sffr.bus import Codec
    from mic_sffr.plant.plant import FRAME_SIGNALS, Plant, sensor_frames
    from mic_sffr.scenario.scenario import load

    run_dir = tmp_path / case
    r = stack.run(case, mode="lockstep", bus="udp", duration=SECONDS, run_dir=run_dir, timeout=600)
    assert r.returncode == 0, r.output[-3000:]
    from mic_sffr.bus.secoc import load_key_file
    codec = Codec()
    db = codec.database
    secoc = Codec(secoc_key=load_key_file(run_dir / "secoc.key")).secoc   # the run's key: every frame signed
    sensors = {db.spec(n).frame_id: n for n in sensor_frames(db)}
    cmd_id = db.spec("CMD_ACTUATORS").frame_id
    run_sensor: dict[str, list[bytes]] = {n: [] for n in sensors.values()}
    cmds: dict[int, dict] = {}
    for m in _read_bus_log(run_dir / "bus.log"):
        if m.arbitration_id in sensors:
            stripped = secoc.verify_and_strip(m.arbitration_id, bytes(m.data))
            assert stripped is not None, f"{case}: a sensor frame whose MAC is wrong"
            run_sensor[sensors[m.arbitration_id]].append(stripped)
        elif m.arbitration_id == cmd_id:
            v = codec.decode_payload(cmd_id, bytes(m.data))
            cmds[int(v["Cycle"])] = v
    n = int(round(SECONDS * 1000))
    assert all(len(v) == n for v in run_sensor.values()), {k: len(v) for k, v in run_sensor.items()}

    scn = load(case)
    T = 1.0 / scn.controller.rate_Hz
    p = Plant(scn)
    sig = {name: [g.name for g in db.spec(name).message.signals
                  if g.name not in FRAME_SIGNALS]
           for name in sensors.values()}
    order = ["BaseFx_N", "BaseFy_N", "BaseTau_Nm"] + [g.name for g in db.spec("CMD_ACTUATORS").message.signals
                                                       if g.name.startswith("TauTh")]
    assert [p.model.actuator(i).name for i in range(p.model.nu)] == order
    idx = {s: i for i, s in enumerate(p.signals)}
    mismatches = []
    for k in range(n):
        p.step_to(k * T)
        v = p.sensor_values()
        for name in sensors.values():
            values = {s: v[idx[s]] for s in sig[name]}
            values.update(Cycle=k, SampleTime_s=p.t_s)   # (SENSOR_ARMS has no SampleTime_s: not encoded)
            ref = bytes(codec.encode_payload(name, values))
            if ref != run_sensor[name][k]:
                mismatches.append((k, name, ref.hex(), run_sensor[name][k].hex()))
        if k in cmds:
            p.apply_command([cmds[k][s] for s in order])
        if len(mismatches) > 3:
            break
    assert not mismatches, f"{case}: first differing frames (cycle, frame, reference, native): {mismatches[:3]}"
    assert len(cmds) >= n - 1, "a command every cycle (the last may end the run)"
