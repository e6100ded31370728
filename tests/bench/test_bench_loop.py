"""mic_sffr/bench/loop.py on synthetic input: the timing series of MIC_TASK_TIMING, the candump
bus.log parser and SYNC-relative latencies, the ping-pong output parser, the lockstep summary,
and the report rows built from them."""
import json

import numpy as np
import pytest

from mic_sffr.bench import loop, report


def _frame(t_s: float, fid: int, cycle: int, length: int = 12) -> str:
    data = bytes([0xAA, 0xBB, 0x01, 0x00]) + cycle.to_bytes(4, "little") + bytes(length - 8)
    return f"({t_s:.6f}) vcan0 {fid:03X}##1{data.hex().upper()} R"


def _series(late_ns, exec_ns, s2s_ns=None, period=1_000_000, recv=None, overrun=None):
    n = len(late_ns)
    return dict(cycle=np.arange(n), period_ns=np.full(n, period), wake_lateness_ns=np.array(late_ns),
                execution_ns=np.array(exec_ns),
                sync_to_last_sensor_ns=np.array(s2s_ns if s2s_ns is not None else [100_000] * n),
                overrun=np.array(overrun if overrun is not None else [False] * n),
                sensor_frames_expected=np.full(n, 2), sensor_frames_received=np.array(recv or [2] * n))


def test_candump_parser_reads_time_id_and_cycle_field():
    """candump -l line: (sec.usec) iface ID##<flags><hex>; Cycle = bytes 4..7 little endian (DBC 32|32@1+)."""
    text = "\n".join([_frame(1797034978.198867, 0x080, 7), _frame(1797034978.199474, 0x100, 7, 32),
                      "(1797034978.199489) vcan0 701##15A99000001000000 R",
                      "(1797034978.2) vcan0 123#0102 R"])   # classic frame, 2 bytes: no cycle
    t, ids, cyc = loop.parse_candump(text)
    assert t[0] == 1797034978_198867000 and t[3] == 1797034978_200000000
    assert ids.tolist() == [0x080, 0x100, 0x701, 0x123]
    assert cyc[:2].tolist() == [7, 7] and cyc[2] == 1 and cyc[3] == -1


def test_candump_parser_names_the_bad_line():
    with pytest.raises(loop.LoopError, match="line 2"):
        loop.parse_candump(_frame(1.0, 0x080, 1) + "\ngarbage\n")


def test_bus_latencies_tie_answers_to_their_sync_by_cycle():
    """Sensor answers of cycle k arriving after SYNC k+1 still count for k (freshness by Cycle, not by
    order); the later of NAV and ARMS defines the 'last sensor' time; a cycle without both is left out."""
    lines = []
    for k in range(3):
        t0 = 10.0 + k * 1e-3
        lines.append(_frame(t0, loop.ID_SYNC, k))
    # answers, out of order and late: cycle 0 sensors after SYNC 2
    lines += [_frame(10.0021, loop.ID_ARMS, 0, 64), _frame(10.0025, loop.ID_NAV, 0, 48),
              _frame(10.0013, loop.ID_NAV, 1, 48), _frame(10.0014, loop.ID_ARMS, 1, 64),
              _frame(10.0028, loop.ID_NAV, 2, 48),                        # cycle 2: ARMS missing
              _frame(10.0006, loop.ID_CMD, 0, 32), _frame(10.0016, loop.ID_CMD, 1, 32)]
    b = loop.bus_latencies(*loop.parse_candump("\n".join(lines)))
    assert b["syncs"] == 3 and b["both_sensors"] == 2 and b["commands"] == 2
    assert sorted(b["sync_to_last_sensor"].tolist()) == [400_000, 2_500_000]
    assert b["sync_to_command"].tolist() == [600_000, 600_000]


def test_bus_latencies_reject_answer_before_question():
    """A log whose answers mostly precede their questions is wrong (not a delivery-order effect)."""
    text = "\n".join([_frame(5.0, loop.ID_SYNC, 1), _frame(4.9, loop.ID_CMD, 1, 32)])
    with pytest.raises(loop.LoopError, match="1 of 1 answers logged before their SYNC"):
        loop.bus_latencies(*loop.parse_candump(text))


def test_bus_latencies_count_and_leave_out_a_few_answers_logged_before_their_sync():
    """Multicast loopback delivers to one socket after the other: up to 1 % of the cycles may have
    their answer logged a little before the SYNC; they are counted and left out of the statistics."""
    lines = []
    for k in range(200):
        t0 = 10.0 + k * 1e-3
        dt = -3e-6 if k == 7 else 2e-4   # cycle 7: both answers reach the logger 3 us before SYNC 7
        lines += [_frame(t0, loop.ID_SYNC, k), _frame(t0 + dt / 2, loop.ID_NAV, k, 48),
                  _frame(t0 + dt, loop.ID_ARMS, k, 64), _frame(t0 + 3e-4, loop.ID_CMD, k, 32)]
    lines.sort()
    b = loop.bus_latencies(*loop.parse_candump("\n".join(lines)))
    assert b["noncausal_sync_to_last_sensor"] == 1 and b["noncausal_sync_to_command"] == 0
    assert len(b["sync_to_last_sensor"]) == 199 and (b["sync_to_last_sensor"] > 0).all()


def test_analyse_timing_counts_overruns_missed_deadlines_and_sensor_share():
    """missed deadline = lateness + execution > T (D = T); overruns = the task's flag; the sensor
    deadline is missed when fewer than the expected frames arrived."""
    s = _series(late_ns=[5_000, 10_000, 400_000, 2_000], exec_ns=[600_000, 995_000, 700_000, 100_000],
                recv=[2, 1, 2, 0], overrun=[False, True, True, False])
    r = loop.analyse_timing(s, {"deadline_share_met": 0.5, "skipped_releases": 1, "sched_fifo": True})
    assert r["period_ns"] == 1_000_000 and r["cycles"] == 4
    assert r["missed_deadlines"] == 2          # 10+995 = 1005 us and 400+700 = 1100 us
    assert r["overruns"] == 2
    assert r["sensor_deadline_missed"] == 2 and r["sensor_deadline_share_met"] == 0.5
    assert r["skipped_releases"] == 1 and r["controller_summary"]["sched_fifo"] is True
    assert r["lateness"]["max"] == 400.0 and r["lateness"]["count"] == 4   # us
    assert r["exec"]["max"] == 995.0


def test_analyse_timing_rejects_a_changing_period():
    s = _series([0, 0], [1, 1])
    s["period_ns"] = np.array([1_000_000, 500_000])
    with pytest.raises(loop.LoopError, match="period_ns changes"):
        loop.analyse_timing(s)


class _Channel:
    def __init__(self, fields):
        self.fields = fields

    def __getitem__(self, k):
        return self.fields[k]


def test_timing_series_from_a_log_object_sorted_by_cycle():
    """timing_series takes a tools/lcmlog Log (a mapping of channels here) and orders by cycle."""
    fields = dict(cycle=np.array([2, 0, 1]), period_ns=np.full(3, 1000), wake_lateness_ns=np.array([30, 10, 20]),
                  execution_ns=np.array([3, 1, 2]), sync_to_last_sensor_ns=np.array([-1, 5, 6]))
    s = loop.timing_series({loop.TIMING_CHANNEL: _Channel(fields)})
    assert s["cycle"].tolist() == [0, 1, 2] and s["wake_lateness_ns"].tolist() == [10, 20, 30]
    assert s["sync_to_last_sensor_ns"].tolist() == [5, 6, -1]
    with pytest.raises(loop.LoopError, match="no MIC_TASK_TIMING"):
        loop.timing_series({})
    with pytest.raises(loop.LoopError, match="execution_ns"):
        loop.timing_series({loop.TIMING_CHANNEL: _Channel({k: v for k, v in fields.items() if k != "execution_ns"})})


def test_bus_latency_result_excludes_incomplete_cycles():
    """sync_to_last_sensor_ns = -1 marks an incomplete set: left out of the statistics, counted."""
    s = _series([0] * 4, [500_000] * 4, s2s_ns=[200_000, -1, 300_000, -1])
    r = loop.bus_latency_result(s, None)
    row = r["rows"][0]
    assert row["incomplete_cycles"] == 2 and row["summary"]["count"] == 2 and row["summary"]["max"] == 300.0
    assert r["sync_to_last_sensor"] == row["summary"]


def test_parse_pingpong_output():
    out = ('{"transport": "udp:239.74.163.2:43113", "round_trips": 2000, "lost": 0, "rtt_us": {"median": 10.3, '
           '"p99": 16.1, "p999": 27.8, "max": 84.7, "min": 8.8}}\n')
    r = loop.parse_pingpong("noise line\n" + out)
    assert r["transport"].startswith("udp") and r["lost"] == 0
    assert r["rtt"] == dict(unit="us", median=10.3, p99=16.1, p999=27.8, max=84.7, min=8.8, count=2000)
    # the older tool without p99.9
    r = loop.parse_pingpong('{"round_trips": 5, "lost": 1, "rtt_us": {"median": 1.0, "p99": 2.0, "max": 3.0}}')
    assert r["rtt"]["p999"] is None and r["rtt"]["count"] == 5
    with pytest.raises(loop.LoopError, match="no rtt_us"):
        loop.parse_pingpong('{"echoed": 3}')
    with pytest.raises(loop.LoopError, match="out of order"):
        loop.parse_pingpong('{"rtt_us": {"median": 5.0, "p99": 2.0, "max": 3.0}}')


def test_lockstep_result_from_run_json():
    info = dict(scenario="fig5_mdes_0p15", run_dir="/x", exit_codes={"controller": 0},
                controller_summary=dict(controller_time_s=20.0, wall_s=16.0, realtime_factor=1.25, cycles=20000),
                plant_summary=dict(wall_s=16.2), _wall_s=22.0, _command="mic_sffr/stack/run_stack.py ...")
    r = loop.lockstep_result(info)
    assert (r["simulated_s"], r["wall_s"], r["real_time_factor"], r["cycles"]) == (20.0, 16.0, 1.25, 20000)
    with pytest.raises(loop.LoopError, match="no controller summary"):
        loop.lockstep_result(dict(run_dir="/x", exit_codes={"controller": 2}))


def test_report_rows_and_ratios_from_loop_outputs(tmp_path):
    """The report shows controller lateness beside cyclictest with their ratio, the bus rows beside the
    ping-pong round trip, and the lockstep RTF beside the physics alone."""
    s = _series([10_000, 20_000], [600_000, 600_000])
    lat = loop.analyse_timing(s, {"deadline_share_met": 1.0, "sched_fifo": True, "mlockall": True})
    lat.update(label="synthetic", command="run_stack")
    (tmp_path / "lateness.json").write_text(json.dumps(lat))
    ct = dict(command="cyclictest -p 80", policy="SCHED_FIFO", tool="cyclictest",
              lateness=dict(unit="us", median=5.0, p99=10.0, p999=10.0, max=20.0, count=2))
    (tmp_path / "cyclictest.json").write_text(json.dumps(ct))
    (tmp_path / "bus_latency.json").write_text(json.dumps(loop.bus_latency_result(s, None)))
    pp = loop.parse_pingpong('{"round_trips": 2, "lost": 0, "rtt_us": {"median": 50.0, "p99": 50.0, "p999": 50.0, "max": 50.0}}')
    (tmp_path / "pingpong.json").write_text(json.dumps(pp))
    (tmp_path / "lockstep.json").write_text(json.dumps(dict(scenario="a", simulated_s=20.0, wall_s=10.0,
                                                            real_time_factor=2.0)))
    (tmp_path / "physics.json").write_text(json.dumps(dict(scenario="a", simulated_s=20.0, wall_s=5.0,
                                                           real_time_factor=4.0)))
    text = report.build(tmp_path, tmp_path / "report.md")
    assert "| ratio controller / cyclictest | 3.00x | 2.00x | 2.00x | 1.00x | |" in text
    assert "| controller lateness (us) | 15.00 | 20.00 | 20.00 | 20.00 | 2 |" in text
    assert "ratio to ping-pong round trip | 2.00x" in text        # 100 us SYNC->sensor / 50 us RTT
    assert "| ratio closed loop / physics alone | | | 0.50x |" in text
    assert "met in 100.00 % of cycles" in text
