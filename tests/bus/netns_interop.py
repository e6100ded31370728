"""Interop scenarios between the C++ bus seam and python-can, run INSIDE a
private network namespace by test_bus_interop.py (never run it outside one:
it sends multicast). Prints one JSON object with what it measured.

    python tests/bus/netns_interop.py cxx_to_py|py_to_cxx|log|py_own BUILD_DIR [OUT_DIR]
"""
from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
from pathlib import Path

import can

from mic_sffr.bus import UDP_GROUP, UDP_PORT, Codec, E2EResult, FrameReceiver, open_bus

PY = sys.executable


def wait_ready(proc: subprocess.Popen, word: str = "mic_bus_probe:") -> None:
    line = proc.stderr.readline()
    if word not in line:
        raise RuntimeError(f"probe did not start: {line!r}")
    time.sleep(0.05)  # socket joined before the line is printed; margin for the scheduler


def cxx_to_py(build: Path) -> dict:
    """C++ sends SYNC + CMD_ACTUATORS; python-can receives, E2E-checks, decodes."""
    codec = Codec()
    bus = open_bus("udp")
    rx = FrameReceiver(bus, codec, node="PLANT")
    cycles = 300
    probe = subprocess.Popen([str(build / "mic_bus_probe"), "--bus", "udp", "tx", "--cycles", str(cycles),
                              "--period-us", "300"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    got = {"SYNC": 0, "CMD_ACTUATORS": 0, "HB_CONTROLLER": 0}
    bad_values = []
    results = {}
    end = time.monotonic() + 10
    while sum(got.values()) < 2 * cycles + 1 and time.monotonic() < end:
        d = rx.recv(0.5)
        if d is None:
            continue
        results[d.result.name] = results.get(d.result.name, 0) + 1
        if d.result != E2EResult.OK:
            continue
        got[d.name] = got.get(d.name, 0) + 1
        v = d.values
        if d.name == "CMD_ACTUATORS":
            k = v["Cycle"]
            want = {"BaseFx_N": 0.001 * k, "BaseFy_N": -0.002 * k, "BaseTau_Nm": 0.001 * k,
                    "TauTh11_Nm": 0.5, "TauTh12_Nm": -0.5, "TauTh21_Nm": 1.25, "TauTh22_Nm": -1.25,
                    "TauTh31_Nm": 0.01 * k}
            for s, w in want.items():
                if abs(v[s] - w) > 0.5e-3 + 1e-12:  # half the 1e-3 resolution
                    bad_values.append((k, s, v[s], w))
        if d.name == "SYNC" and (v["Mode"] != 1 or v["Lockstep"] != 1 or abs(v["Period_s"] - 0.001) > 1e-12):
            bad_values.append(("SYNC", v))
    out, err = probe.communicate(timeout=10)
    bus.shutdown()
    return {"received": got, "results": results, "bad_values": bad_values[:5], "probe": json.loads(out.splitlines()[-1]),
            "probe_rc": probe.returncode}


def nav_values(k: int) -> dict:
    return {"Cycle": k, "SampleTime_s": k * 1e-3, "BaseX_m": 0.0293 + 1e-6 * k, "BaseY_m": -0.0295,
            "BasePsi_rad": 0.0, "BaseVx_m_per_s": 0.0, "BaseVy_m_per_s": 0.0, "BaseOmega_rad_per_s": 0.0,
            "ObjX_m": -0.1791 + 1e-5 * k, "ObjY_m": 0.4, "ObjTheta_rad": 0.0,
            "ObjVx_m_per_s": -20.0 if k == 3 else 0.01, "ObjVy_m_per_s": 0.0, "ObjOmega_rad_per_s": 0.0}


def arms_values(k: int) -> dict:
    v = {f"Th{j}_rad": a for j, a in zip(("11", "12", "21", "22", "31"), (2.7, -2.7, 1.0, 2.5, 0.0))}
    v.update({f"DTh{j}_rad_per_s": 0.0 for j in ("11", "12", "21", "22", "31")})
    v.update({"Cycle": k, "Ee1Fx_N": 1.0, "Ee1Fy_N": 2.0, "Ee1Nz_Nm": 0.0,
              "Ee2Fx_N": -150.0 - k, "Ee2Fy_N": 0.0, "Ee2Nz_Nm": -0.1234})
    return v


def py_to_cxx(build: Path) -> dict:
    """python-can sends sensor frames and every kind of bad frame; C++ checks and counts."""
    codec = Codec()
    bus = open_bus("udp")
    n_good = 40
    probe = subprocess.Popen([str(build / "mic_bus_probe"), "--bus", "udp", "rx", "--count", str(2 * n_good + 5),
                              "--timeout-s", "8"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_ready(probe)
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    raw.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 0)

    def send(msg):
        bus.send(msg)
        time.sleep(0.0003)

    for k in range(1, n_good + 1):
        send(codec.encode("SENSOR_NAV", nav_values(k)))
        send(codec.encode("SENSOR_ARMS", arms_values(k)))
    # --- rejections, one of each kind (see E2EResult) ---
    good = codec.encode("SENSOR_NAV", nav_values(100))  # counter n_good: accepted
    send(good)
    send(good)                                                         # the same again: stale (Cycle not later)
    send(codec.encode("SENSOR_NAV", nav_values(101), counter=good.data[2]))  # a new Cycle, the same counter: repeated
    bad = bytearray(codec.encode_payload("SENSOR_NAV", nav_values(101)))
    bad[10] ^= 0x40
    send(can.Message(arbitration_id=0x180, is_extended_id=False, is_fd=True, bitrate_switch=True, data=bad))  # bad CRC
    send(can.Message(arbitration_id=0x180, is_extended_id=False, is_fd=True, bitrate_switch=True,
                     data=codec.encode_payload("SENSOR_NAV", nav_values(102))[:32]))                 # wrong length
    codec.protector.counters[0x180] = (codec.protector.counters[0x180] + 5) & 0xFF
    send(codec.encode("SENSOR_NAV", nav_values(103)))                  # a counter gap: accepted, counted
    send(codec.encode("SENSOR_NAV", nav_values(104)))                  # in sequence again: accepted
    send(can.Message(arbitration_id=0x123, is_extended_id=False, is_fd=True, data=bytes(12)))        # unknown ID
    for junk in (b"\xc1garbage", b"\x8b\xa9timest", b"", bytes(range(256)) * 4):
        raw.sendto(junk, (UDP_GROUP, UDP_PORT))                          # malformed datagrams
        time.sleep(0.0003)
    send(codec.encode("HB_PLANT", {"State": 3, "CommandTimeout": 1, "E2eError": 0, "BusError": 0,
                                   "SensorSaturated": 0, "PhysicsError": 0, "ConfigError": 0, "SyncMissing": 0,
                                   "E2eRejects": 0, "LastCycle": 0}))
    send(codec.encode("SENSOR_ARMS", arms_values(105)))
    out, err = probe.communicate(timeout=15)
    bus.shutdown()
    lines = [json.loads(x) for x in out.splitlines()]
    return {"frames": lines[:-1], "summary": lines[-1]["summary"], "probe_rc": probe.returncode, "stderr": err[-500:]}


def log(build: Path, out_dir: Path) -> dict:
    """The python logger records C++ traffic in candump -l format."""
    log_path = out_dir / "bus.log"
    logger = subprocess.Popen([PY, "-m", "mic_sffr.bus.logger", "--bus", "udp", "-o", str(log_path),
                               "--duration", "20"], stderr=subprocess.PIPE, text=True)
    line = logger.stderr.readline()
    if "logger:" not in line:
        raise RuntimeError(f"logger did not start: {line!r}")
    time.sleep(0.1)
    probe = subprocess.run([str(build / "mic_bus_probe"), "--bus", "udp", "tx", "--cycles", "200",
                            "--period-us", "500"], capture_output=True, text=True, timeout=20)
    time.sleep(0.2)
    logger.terminate()
    logger.wait(timeout=10)
    return {"log": str(log_path), "probe_rc": probe.returncode, "logger_rc": logger.returncode}


def py_malformed(build: Path) -> dict:
    """C++ sends garbage datagrams, then frames; python-can side counts and survives."""
    codec = Codec()
    bus = open_bus("udp")
    rx = FrameReceiver(bus, codec, node="PLANT")
    subprocess.run([str(build / "mic_bus_probe"), "--bus", "udp", "garbage", "--count", "5"],
                   capture_output=True, timeout=10, check=True)
    subprocess.run([str(build / "mic_bus_probe"), "--bus", "udp", "tx", "--cycles", "3"],
                   capture_output=True, timeout=10, check=True)
    results = []
    while (d := rx.recv(0.5)) is not None:
        results.append(d.result.name)
    bus.shutdown()
    return {"results": results, "malformed": codec.monitor.total(E2EResult.MALFORMED)}


def py_own() -> dict:
    """Does python-can's udp_multicast bus read back its own frames? (It has no filter.)"""
    codec = Codec()
    bus = open_bus("udp")
    bus.send(codec.encode("HB_PLANT", {"State": 1, "CommandTimeout": 0, "E2eError": 0, "BusError": 0,
                                       "SensorSaturated": 0, "PhysicsError": 0, "ConfigError": 0,
                                       "SyncMissing": 0, "E2eRejects": 0, "LastCycle": 0}))
    raw_own = bus.recv(0.5)
    bus.send(codec.encode("HB_PLANT", {"State": 1, "CommandTimeout": 0, "E2eError": 0, "BusError": 0,
                                       "SensorSaturated": 0, "PhysicsError": 0, "ConfigError": 0,
                                       "SyncMissing": 0, "E2eRejects": 0, "LastCycle": 0}))
    rx = FrameReceiver(bus, codec, node="PLANT")
    filtered = rx.recv(0.3)
    bus.shutdown()
    return {"python_can_reads_own": raw_own is not None, "receiver_returned": filtered is not None,
            "own_dropped": rx.own_dropped}


if __name__ == "__main__":
    which, build = sys.argv[1], Path(sys.argv[2]) if len(sys.argv) > 2 else None
    if which == "cxx_to_py":
        r = cxx_to_py(build)
    elif which == "py_to_cxx":
        r = py_to_cxx(build)
    elif which == "log":
        r = log(build, Path(sys.argv[3]))
    elif which == "py_malformed":
        r = py_malformed(build)
    elif which == "py_own":
        r = py_own()
    else:
        sys.exit(f"unknown scenario {which}")
    print(json.dumps(r))
