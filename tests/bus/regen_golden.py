"""Regenerate golden_frames.json (only when mic.dbc changes on purpose).

The golden file freezes the bytes of chosen physical values. Both the
GoogleTest (firmware/bus/tests/test_golden.cpp, generated C codec) and
test_golden.py (cantools) must reproduce them; after regenerating, check the
diff by hand (the README of firmware/can explains one frame byte by byte).

    .venv/bin/python tests/bus/regen_golden.py
"""
import json
from pathlib import Path

import can
from can.interfaces.udp_multicast.utils import pack_message

from mic_sffr.bus import Codec

HERE = Path(__file__).parent

CASES = [
    ("SYNC", 0, {"Mode": 1, "Lockstep": 1, "Cycle": 1, "Period_s": 0.001}, "first SYNC, lockstep, 1 kHz"),
    ("SYNC", 255, {"Mode": 3, "Lockstep": 0, "Cycle": 4294967295, "Period_s": 0.0005},
     "counter 255, cycle at its 32-bit maximum, SAFE, 2 kHz"),
    ("SENSOR_NAV", 0, {"Cycle": 1, "SampleTime_s": 0.001,
                       "BaseX_m": 0.0293, "BaseY_m": -0.0295, "BasePsi_rad": 0.0,
                       "BaseVx_m_per_s": 0.0, "BaseVy_m_per_s": 0.0, "BaseOmega_rad_per_s": 0.0,
                       "ObjX_m": -0.1791, "ObjY_m": 0.4, "ObjTheta_rad": 0.0,
                       "ObjVx_m_per_s": 0.0, "ObjVy_m_per_s": 0.0, "ObjOmega_rad_per_s": 0.0},
     "initial state of scenarios/base.toml"),
    ("SENSOR_NAV", 17, {"Cycle": 123456, "SampleTime_s": 123.4567,
                        "BaseX_m": 10.0, "BaseY_m": -1.234567, "BasePsi_rad": 3.14159265,
                        "BaseVx_m_per_s": 0.5, "BaseVy_m_per_s": -0.000001, "BaseOmega_rad_per_s": 0.0123,
                        "ObjX_m": 3.1, "ObjY_m": 0.399999, "ObjTheta_rad": -3.14159265,
                        "ObjVx_m_per_s": -20.0, "ObjVy_m_per_s": 1e-7, "ObjOmega_rad_per_s": -0.25},
     "BaseX_m 10 m and ObjVx -20 m/s saturate at +-8.388607/-8.388608 (Saturated=1)"),
    ("SENSOR_ARMS", 1, {"Cycle": 2,
                        "Th11_rad": 2.7, "Th12_rad": -2.7, "Th21_rad": 1.0, "Th22_rad": 2.5, "Th31_rad": 0.0,
                        "DTh11_rad_per_s": 0.001, "DTh12_rad_per_s": -0.002, "DTh21_rad_per_s": 0.5,
                        "DTh22_rad_per_s": -1.5, "DTh31_rad_per_s": 0.0,
                        "Ee1Fx_N": 12.34, "Ee1Fy_N": -5.67, "Ee1Nz_Nm": 0.0, "Ee2Fx_N": -150.0,
                        "Ee2Fy_N": 0.01, "Ee2Nz_Nm": -0.1234},
     "initial joint angles of base.toml, some rates and forces"),
    ("CMD_ACTUATORS", 2, {"Cycle": 2, "BaseFx_N": 100.0, "BaseFy_N": -100.0, "BaseTau_Nm": 20.0,
                          "TauTh11_Nm": 70.0, "TauTh12_Nm": -70.0, "TauTh21_Nm": 1.2345,
                          "TauTh22_Nm": -0.001, "TauTh31_Nm": 0.0},
     "commands at the scenario's actuator limits"),
    ("HB_CONTROLLER", 9, {"State": 1, "SensorMissing": 0, "SensorStale": 1, "E2eError": 1, "Overrun": 0,
                          "CommandLimited": 1, "BusError": 0, "ConfigError": 0, "TelemetryDropped": 0,
                          "E2eRejects": 3, "Freshness": 41}, "RUN with stale/E2E/limited bits, 42nd heartbeat"),
    ("HB_PLANT", 200, {"State": 3, "CommandTimeout": 1, "E2eError": 0, "BusError": 0, "SensorSaturated": 0,
                       "PhysicsError": 0, "ConfigError": 0, "SyncMissing": 1, "E2eRejects": 65535, "LastCycle": 123456,
                       "Freshness": 4294967295}, "SAFE after a command timeout, Freshness at its 32-bit maximum"),
]


def main() -> None:
    codec = Codec()
    frames = []
    for name, counter, values, note in CASES:
        data = codec.encode_payload(name, values, counter=counter)
        decoded = codec.decode_payload(codec.database.spec(name).frame_id, data)
        frames.append({"name": name, "frame_id": codec.database.spec(name).frame_id, "counter": counter,
                       "note": note, "values": values,
                       "decoded": {k: v for k, v in decoded.items() if k not in ("E2eCrc",)},
                       "hex": data.hex()})
    datagrams = []
    for ts, name, idx in ((1700000000.25, "SYNC", 0), (12.5, "SENSOR_ARMS", 4)):
        f = frames[idx]
        msg = can.Message(timestamp=ts, arbitration_id=f["frame_id"], is_extended_id=False, is_fd=True,
                          bitrate_switch=True, data=bytes.fromhex(f["hex"]))
        datagrams.append({"note": f"python-can pack_message of the {name} golden frame",
                          "timestamp": ts, "frame_id": f["frame_id"], "extended": False, "fd": True,
                          "brs": True, "data": f["hex"], "hex": pack_message(msg).hex()})
    msg = can.Message(timestamp=0.0, arbitration_id=0x1ABCDE0, is_extended_id=True, is_fd=False,
                      data=b"\x01\x02\x03")
    datagrams.append({"note": "classic frame, extended ID, 3 bytes", "timestamp": 0.0,
                      "frame_id": 0x1ABCDE0, "extended": True, "fd": False, "brs": False,
                      "data": "010203", "hex": pack_message(msg).hex()})
    out = {"about": "Golden CAN frames of firmware/can/mic.dbc: bytes (hex) for given physical values, E2E "
                    "profile 5 (CRC-16/CCITT-FALSE) with the given alive counter. 'decoded' is what a "
                    "receiver reads back (saturated, quantised). 'datagrams' are python-can udp_multicast "
                    "wire bytes. Checked by firmware/bus/tests/test_golden.cpp and tests/bus/test_golden.py. "
                    "Regenerate only on purpose: tests/bus/regen_golden.py.",
           "frames": frames, "datagrams": datagrams}
    (HERE / "golden_frames.json").write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
