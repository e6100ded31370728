"""C++ bus seam <-> python-can over udp_multicast, inside a private network
namespace (the netns fixture skips when not root). Each test names the rule:
frames cross both ways bit-exact with E2E intact; every rejection kind is
counted on the receiving side and neither side stops; own frames are dropped;
the candump -l log decodes with `cantools decode` and its counters have no gaps."""
import json
import subprocess
import sys

import can

from mic_sffr.bus import DBC_PATH, Codec, E2EResult

PY = sys.executable


def run_scenario(netns, build, name, *extra):
    r = netns(f"{PY} tests/bus/netns_interop.py {name} {build} {' '.join(map(str, extra))}", timeout=90)
    assert r.returncode == 0, f"{name}: rc {r.returncode}\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}"
    return json.loads(r.stdout.splitlines()[-1])


def test_udp_driver_gtests_in_netns(netns, bus_build):
    r = netns(f"MIC_BUS_NETNS=1 {bus_build / 'mic_bus_tests'} --gtest_filter='UdpLoopback.*'")
    assert r.returncode == 0, r.stdout[-3000:]
    assert "[  PASSED  ] 5 tests" in r.stdout and "SKIPPED" not in r.stdout


def test_cxx_frames_reach_python_can_and_decode(netns, bus_build):
    r = run_scenario(netns, bus_build, "cxx_to_py")
    assert r["probe_rc"] == 0
    assert r["received"] == {"SYNC": 300, "CMD_ACTUATORS": 300, "HB_CONTROLLER": 1}
    assert r["results"] == {"OK": 601}, "every C++ frame passes the Python E2E check (counters without gaps)"
    assert r["bad_values"] == []


def test_python_can_frames_reach_cxx_and_rejections_are_counted(netns, bus_build):
    r = run_scenario(netns, bus_build, "py_to_cxx")
    s = r["summary"]
    assert r["probe_rc"] == 0, r["stderr"]
    # 40 + 40 good, +1 before the stale copy, +1 after the gap, +1 in sequence, HB_PLANT, last SENSOR_ARMS
    assert s["accepted"] == 85
    assert s["e2e"] == {"ok": 85, "unknown id": 1, "wrong length": 1, "bad crc": 1, "repeated counter": 1,
                        "stale": 1, "not addressed to this node": 0}
    assert s["gap"] == 7, "the counters of the bad-CRC and short frames and the 5 skipped on purpose"
    assert s["driver"]["rx_malformed"] == 4 and s["driver"]["rx_frames"] == 90
    oks = [f for f in r["frames"] if f["result"] == "ok" and f["id"] == 0x180]
    assert oks[0]["BaseX_m"] == 0.029301 and oks[0]["SampleTime_s"] == 0.001
    assert oks[2]["Saturated"] == 1 and oks[2]["ObjVx_m_per_s"] == -8.388608  # -20 m/s clipped by the plant side
    arms = [f for f in r["frames"] if f["result"] == "ok" and f["id"] == 0x181]
    assert arms[-1]["Cycle"] == 105 and arms[-1]["Ee2Fx_N"] == -255.0, "still receiving after the bad frames"


def test_python_side_counts_garbage_datagrams_and_survives(netns, bus_build):
    r = run_scenario(netns, bus_build, "py_malformed")
    assert r["malformed"] == 5
    assert r["results"].count("OK") == 7 and r["results"][:5] == ["MALFORMED"] * 5  # HB + 3 x (SYNC, CMD)


def test_python_can_reads_its_own_frames_and_the_receiver_drops_them(netns, bus_build):
    r = run_scenario(netns, bus_build, "py_own")
    assert r["python_can_reads_own"] is True  # python-can has no own-frame filter (documented)
    assert r["receiver_returned"] is False and r["own_dropped"] == 1


def test_candump_log_decodes_with_cantools_and_counters_have_no_gaps(netns, bus_build, tmp_path):
    r = run_scenario(netns, bus_build, "log", tmp_path)
    assert r["probe_rc"] == 0 and r["logger_rc"] == 0
    log = tmp_path / "bus.log"
    lines = log.read_text().splitlines()
    assert len(lines) == 401  # HB_CONTROLLER + 200 x (SYNC, CMD_ACTUATORS)
    assert all(l.split()[2][3:5] == "##" for l in lines), "CAN FD lines: ID##<flags><data>"
    dec = subprocess.run([PY, "-m", "cantools", "decode", "--single-line", str(DBC_PATH)],
                         input=log.read_text(), capture_output=True, text=True, timeout=60)
    assert dec.returncode == 0, dec.stderr
    out = dec.stdout.splitlines()
    assert len(out) == 401 and all(" :: " in l for l in out)
    assert not any("Unknown frame id" in l for l in out)
    codec = Codec()
    for msg in can.LogReader(str(log)):
        assert codec.check(msg).result == E2EResult.OK
    assert codec.monitor.rejected() == 0


def test_pingpong_with_two_answers_waits_for_both_64_byte_echoes(netns, bus_build, tmp_path):
    """mic_bus_pingpong --answers 2 --answer-len 64 (make bench's floor of the SYNC -> sensor
    frames exchange): every SYNC gets two echoes of 64 bytes under the two bench IDs, each with
    the SYNC's bytes in front and zeros after (the bus log of a third process); ping counts a
    round trip per SYNC; a length CAN FD cannot carry is refused, naming it."""
    b, log = bus_build, tmp_path / "bus.log"
    r = netns(f"{b / 'mic_bus_logger'} --bus udp -o {log} & L=$!; sleep 0.3; "
              f"{b / 'mic_bus_pingpong'} --bus udp pong --timeout-s 1 --answers 2 --answer-len 64 & P=$!; sleep 0.3; "
              f"{b / 'mic_bus_pingpong'} --bus udp ping --count 50 --answers 2; wait $P; sleep 0.2; kill -INT $L; wait $L",
              timeout=30)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout.splitlines()[-2])      # ping's line; the pong's {"echoed"} is last
    assert res["answers"] == 2 and res["round_trips"] == 50 and res["lost"] == 0, res
    frames = [(int(ln.split()[2].split("#")[0], 16), ln.split()[2].split("##")[1][1:]) for ln in log.read_text().splitlines()]
    syncs = [d for i, d in frames if i == 0x080]
    echoes = {0x712: [d for i, d in frames if i == 0x712], 0x713: [d for i, d in frames if i == 0x713]}
    assert len(syncs) >= 50 and all(len(e) == len(syncs) for e in echoes.values())
    for k, sync in enumerate(syncs):
        for e in echoes.values():
            assert len(e[k]) == 128 and e[k].startswith(sync) and set(e[k][len(sync):]) == {"0"}, (k, sync, e[k])
    bad = subprocess.run([str(b / "mic_bus_pingpong"), "pong", "--answer-len", "50"],
                         capture_output=True, text=True, timeout=10)
    assert bad.returncode == 1 and "--answer-len 50 is not a CAN FD length" in bad.stderr
