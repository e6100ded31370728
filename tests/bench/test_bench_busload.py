"""mic_sffr/bench/busload.py: worst-case frame lengths (bit stuffing) and the CAN response-time
analysis of Davis, Burns, Bril, Lukkien 2007."""
from __future__ import annotations

import itertools
import math
import random
from pathlib import Path

import pytest

from mic_sffr.bench import busload as bl

REPO = Path(__file__).resolve().parents[2]


# ---------------------------------------------------------------- bit counts

def test_classic_8_byte_standard_id_is_135_bits():
    """Textbook worst case (Davis et al. 2007 Eq. 1, Tindell 1994): 8 bytes, 11-bit ID."""
    assert bl.classic_bits(8) == 135


def test_classic_other_textbook_counts():
    """Eq. 1: 0 bytes / 11-bit ID = 34+13+8 = 55 bits; 8 bytes / 29-bit ID = 54+64+13+29 = 160."""
    assert bl.classic_bits(0) == 55
    assert bl.classic_bits(8, extended=True) == 160


def _stuff_count(bits: tuple[int, ...]) -> int:
    """ISO 11898 stuffing rule applied literally: after 5 consecutive equal bits insert the
    complement, which itself starts the next run; a stuff bit after the last bit counts."""
    n, run, last = 0, 0, None
    for b in bits:
        if b == last:
            run += 1
        else:
            last, run = b, 1
        if run == 5:
            n += 1
            last, run = 1 - b, 1
    return n


@pytest.mark.parametrize("L", range(1, 17))
def test_worst_case_stuff_bound_is_exact_by_exhaustion(L):
    """floor((L-1)/4), the bound used for every stuffed region, equals the maximum number of
    stuff bits over all 2^L bit strings (so it is a bound, and not a loose one)."""
    worst = max(_stuff_count(b) for b in itertools.product((0, 1), repeat=L))
    assert worst == (L - 1) // 4


def test_fd_hand_counts_standard_id():
    """Hand-derived counts (docstring of busload.py), 11-bit ID, BRS:
    nominal = 17 + 4 + 13 = 34 always; data = 1 + 4 + 8n + (S - 4) + 4 + crc + F."""
    expect = {  # n: data-phase bits
        8: 1 + 4 + 64 + (21 - 4) + 4 + 17 + 6,       # S = floor(85/4) = 21  -> 113
        12: 1 + 4 + 96 + (29 - 4) + 4 + 17 + 6,      # S = floor(117/4) = 29 -> 153
        16: 1 + 4 + 128 + (37 - 4) + 4 + 17 + 6,     # S = floor(149/4) = 37 -> 193
        20: 1 + 4 + 160 + (45 - 4) + 4 + 21 + 7,     # CRC-21 from 20 bytes  -> 238
        64: 1 + 4 + 512 + (133 - 4) + 4 + 21 + 7,    # S = floor(533/4) = 133 -> 678
    }
    assert expect[8] == 113 and expect[64] == 678
    for n, data in expect.items():
        b = bl.fd_bits(n)
        assert b.nominal_bits == 34, n
        assert b.data_bits == data, n


def test_fd_times_at_1_and_5_mbit():
    """C = 34 bits / 1 Mbit/s + data bits / 5 Mbit/s: 56.6 us (8 B), 169.6 us (64 B)."""
    assert bl.fd_time_s(8, 1e6, 5e6) == pytest.approx(56.6e-6, abs=1e-12)
    assert bl.fd_time_s(64, 1e6, 5e6) == pytest.approx(169.6e-6, abs=1e-12)
    # without bit-rate switch every bit is at the nominal rate
    assert bl.fd_time_s(8, 1e6, 5e6, brs=False) == pytest.approx(147e-6, abs=1e-12)


def test_fd_extended_id_arbitration_field():
    """29-bit ID: 36 arbitration bits (SOF, 11, SRR, IDE, 18, RRS, FDF, res, BRS), 8 stuff
    bits charged nominal; data-phase stuff = floor((36+5+8n-1)/4) - 8."""
    b = bl.fd_bits(8, extended=True)
    assert (b.arbitration, b.arbitration_stuff, b.tail) == (36, 8, 13)
    assert b.data_stuff == (36 + 5 + 64 - 1) // 4 - 8


def test_fd_payload_rounds_up_to_a_valid_length():
    """ISO CAN FD lengths: 10 bytes travel as 12; more than 64 is an error."""
    assert bl.fd_bits(10).payload == 12
    assert bl.fd_bits(33).payload == 48
    with pytest.raises(bl.BusLoadError):
        bl.fd_bits(65)


def test_fd_worst_case_never_shorter_than_unstuffed_frame():
    """Monotone in the payload and at least the unstuffed ISO field count."""
    prev = 0.0
    for n in bl.FD_LENGTHS:
        t = bl.fd_time_s(n, 1e6, 5e6)
        b = bl.fd_bits(n)
        crc = 17 if n <= 16 else 21
        unstuffed = 17 + 13 + (1 + 4 + 8 * n + 4 + crc)
        assert b.total_bits >= unstuffed
        assert t > prev
        prev = t


# ---------------------------------------------------------------- response times

MS = 1e-3
TAU = 8e-6  # 125 kbit/s: 125 bits = 1 ms


def _abc(tc=3.4):
    # hand-worked example in the style of Davis et al. 2007 Sec. 3: three 1 ms frames
    return [bl.Msg("A", 1, 1 * MS, 2.5 * MS), bl.Msg("B", 2, 1 * MS, 3.5 * MS),
            bl.Msg("C", 3, 1 * MS, tc * MS)]


def test_wcrt_hand_example_busy_period_beyond_first_instance():
    """Frames A, B, C, C = 1 ms each, T = 2.5, 3.5, 3.4 ms, D = T, tau_bit = 8 us.
    By hand: C's level-3 busy period t = 10 ms (1,3,4,6,7,8,10,10), Q = ceil(10/3.4) = 3;
    q = 0: w = 2, R = 3; q = 1: w = 1 + 3 + 2 = 6, R = 6 - 3.4 + 1 = 3.6 ms; q = 2: w = 9,
    R = 9 - 6.8 + 1 = 3.2. So R_C = 3.6 ms > D = 3.4 ms: unschedulable.
    A: B = 1, R = 2 ms. B: B = 1, q = 0 gives 3 ms (q = 1 gives 1.5 ms)."""
    r = {w.name: w for w in bl.wcrt_davis(_abc(), TAU)}
    assert r["C"].busy_period == pytest.approx(10 * MS)
    assert r["C"].Q == 3
    assert r["C"].R_q == pytest.approx([3.0 * MS, 3.6 * MS, 3.2 * MS])
    assert r["C"].R == pytest.approx(3.6 * MS) and r["C"].worst_q == 1
    assert not r["C"].schedulable
    assert r["A"].R == pytest.approx(2 * MS) and r["A"].B == pytest.approx(1 * MS)
    assert r["B"].R == pytest.approx(3 * MS) and r["B"].Q == 2
    assert r["A"].schedulable and r["B"].schedulable


def test_naive_analysis_is_optimistic_on_the_hand_example():
    """Tindell 1994 (first instance only) says R_C = 3.0 ms <= 3.4 ms, schedulable; the
    simulated synchronous release shows C's 2nd instance taking 3.6 ms (Davis et al. 2007's
    point), which the revised analysis bounds exactly."""
    naive = {w.name: w for w in bl.wcrt_tindell(_abc(), TAU)}
    assert naive["C"].R == pytest.approx(3.0 * MS) and naive["C"].schedulable
    sim = bl.simulate(_abc())
    assert sim["C"] == pytest.approx(3.6 * MS)
    assert sim["C"] > naive["C"].R
    revised = {w.name: w for w in bl.wcrt_davis(_abc(), TAU)}
    assert revised["C"].R >= sim["C"] - 1e-12


def test_lower_priority_blocking_is_max_lp_transmission():
    """B_m = max C_k over lower-priority k (non-preemptive bus); the lowest frame has B = 0."""
    m = [bl.Msg("hi", 1, 0.1, 10), bl.Msg("mid", 2, 0.3, 10), bl.Msg("lo", 3, 0.5, 10),
         bl.Msg("lo2", 4, 0.2, 10)]
    r = {w.name: w for w in bl.wcrt_davis(m, 1e-6)}
    assert r["hi"].B == pytest.approx(0.5) and r["lo"].B == pytest.approx(0.2)
    assert r["lo2"].B == 0.0
    assert r["hi"].R == pytest.approx(0.6)  # blocked by 'lo', then sent


def test_jitter_adds_to_response_and_interference():
    """J_m adds to R_m directly; J_k of a higher-priority frame can add an interfering instance."""
    base = [bl.Msg("h", 1, 1.0, 5.0), bl.Msg("l", 2, 1.0, 10.0)]
    r0 = {w.name: w.R for w in bl.wcrt_davis(base, 1e-3)}
    jl = [bl.Msg("h", 1, 1.0, 5.0), bl.Msg("l", 2, 1.0, 10.0, J=0.5)]
    assert {w.name: w.R for w in bl.wcrt_davis(jl, 1e-3)}["l"] == pytest.approx(r0["l"] + 0.5)
    jh = [bl.Msg("h", 1, 1.0, 5.0, J=4.5), bl.Msg("l", 2, 1.0, 10.0)]
    # h's jittered second instance lands within l's window: ceil((1 + 4.5 + tau)/5) = 2
    assert {w.name: w.R for w in bl.wcrt_davis(jh, 1e-3)}["l"] == pytest.approx(3.0)


def test_overloaded_bus_is_unbounded():
    """U > 1: busy periods do not close, the analysis reports no bound (R = inf)."""
    m = [bl.Msg("a", 1, 0.6, 1.0), bl.Msg("b", 2, 0.6, 1.0)]
    r = bl.wcrt_davis(m, 1e-3)
    assert math.isinf(r[1].R) and not r[1].schedulable


def test_analysis_bounds_simulation_on_random_sets():
    """Safety of the analysis: for random 4-frame sets (U < 0.9) and random release offsets,
    no simulated response time exceeds the revised WCRT (tau_bit -> 0 matches the simulator,
    where a frame released at the instant arbitration starts still takes part)."""
    rng = random.Random(6)
    checked = 0
    for _ in range(60):
        msgs = []
        for i in range(4):
            T = rng.choice([2.0, 2.5, 3.0, 3.5, 4.0, 5.0])
            msgs.append(bl.Msg(f"m{i}", i + 1, rng.uniform(0.2, 0.9), T))
        if sum(m.C / m.T for m in msgs) >= 0.9:
            continue
        R = {w.name: w.R for w in bl.wcrt_davis(msgs, 1e-9)}
        for _ in range(5):
            off = {m.name: rng.uniform(0, m.T) for m in msgs}
            sim = bl.simulate(msgs, off, until=200.0)
            for k, v in sim.items():
                assert v <= R[k] + 1e-9, (msgs, off, k)
        checked += 1
    assert checked >= 20


# ---------------------------------------------------------------- the DBC

def test_project_dbc_analysis_consistent():
    """Every frame's C is the FD formula of its length, load = sum C/T, R >= C."""
    res = bl.analyse_dbc(REPO / "firmware" / "can" / "mic.dbc")
    assert res["frames"], "no frames"
    tot = 0.0
    for f in res["frames"]:
        assert f["fd"], f["name"]
        assert f["C_us"] == pytest.approx(bl.fd_time_s(f["dlc_bytes"], 1e6, 5e6, f["extended"], f["brs"]) * 1e6)
        assert f["R_us"] >= f["C_us"]
        tot += f["C_us"] / (f["T_ms"] * 1e3)
    assert res["bus_load_pct"] == pytest.approx(100 * tot)
    ids = [f["id"] for f in res["frames"]]
    assert ids == sorted(ids), "table in priority order"


def test_rate_argument_scales_control_frames_only(tmp_path):
    """--rate-hz sets the period of the control-cycle frames (smallest DBC cycle), not the
    heartbeats: doubling the rate doubles their share of the load."""
    dbc = REPO / "firmware" / "can" / "mic.dbc"
    a = bl.analyse_dbc(dbc, rate_hz=1000.0)
    b = bl.analyse_dbc(dbc, rate_hz=2000.0)
    for fa, fb in zip(a["frames"], b["frames"]):
        if fa["T_ms"] == 1.0:
            assert fb["load_pct"] == pytest.approx(2 * fa["load_pct"])
        else:
            assert fb["load_pct"] == pytest.approx(fa["load_pct"])


def test_frame_without_cycle_time_names_the_frame(tmp_path):
    p = tmp_path / "x.dbc"
    p.write_text('VERSION ""\nNS_ :\nBS_:\nBU_: A\nBO_ 291 FOO: 8 A\n SG_ s : 0|8@1+ (1,0) [0|255] "" A\n')
    with pytest.raises(bl.BusLoadError, match="FOO"):
        bl.analyse_dbc(p)
    assert bl.analyse_dbc(p, rate_hz=1000.0)["frames"][0]["C_us"] == pytest.approx(135.0)  # classic


def test_cli_unknown_jitter_frame_fails(capsys):
    rc = bl.main(["--jitter-us", "NOPE=10"])
    assert rc == 2 and "NOPE" in capsys.readouterr().err


def test_the_report_says_which_rates_the_physical_bus_cannot_carry():
    """Section 5 at 2 and 4 kHz: the control frames' load is C/T summed, so doubling the rate
    doubles it; above 100 % no WCRT exists and the report says the bus cannot carry that rate."""
    from mic_sffr.bench import report
    one = bl.analyse_dbc(bl.DEFAULT_DBC, 1e6, 5e6)
    by = {f"{hz:g}": bl.rate_summary(bl.DEFAULT_DBC, 1e6, 5e6, hz) for hz in (2000.0, 4000.0)}
    ctl = sum(f["load_pct"] for f in one["frames"] if f["T_ms"] == 1)
    assert abs(by["4000"]["bus_load_pct"] - (one["bus_load_pct"] + 3 * ctl)) < 1e-6
    text = "\n".join(report._rate_lines(bl._finite(dict(one, by_rate=by))))
    assert "| 4000 Hz |" in text and "unbounded" in text
    assert ("do not fit a physical CAN FD bus" in text) == (not by["2000"]["all_schedulable"])


def test_every_robot_of_the_scenarios_gets_its_bus_analysed_at_its_rate(tmp_path):
    """Section 5's robot table (robots_summary): one row per bus layout and control rate over all
    of scenarios/, the paper's robot on mic.dbc first; a robot's row is its own DBC's analysis at
    its scenario's rate, so its load is the frames' C / T of that DBC (checked against analyse_dbc
    of the written file), and the scenarios that share a layout share its row."""
    from mic_sffr.bench import report
    rows = bl.robots_summary(tmp_path)
    assert rows[0]["layout"] == "mic" and "fig4_mdes_1" in rows[0]["scenarios"] and rows[0]["joints"] == 5
    ceph = next(r for r in rows if "cepheus_reach" in r["scenarios"])
    assert ceph["rate_hz"] == 200.0 and ceph["joints"] == 4 and "urdf_cepheus_reach" in ceph["scenarios"]
    assert ceph["bus_load_pct"] == pytest.approx(bl.analyse_dbc(Path(ceph["dbc"]), rate_hz=200.0)["bus_load_pct"])
    two = next(r for r in rows if "two_arm_fig4" in r["scenarios"])
    assert two["layout"] == ceph["layout"] and two["rate_hz"] == 1000.0   # one bus, two rates: two rows
    text = "\n".join(report._robot_lines(bl._finite(dict(by_robot=rows))))
    assert f"| robot {ceph['layout']} | 4, 2 | 64 B, 48 B | 200 Hz |" in text
