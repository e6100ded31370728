"""Figure h of bench section 8 (mic_sffr/bench/plant_rt.py compare_runs): the real-time run agrees
with the lockstep run when the object positions at the SAME SYNC cycle (= plant time) are within
5 mm at the lockstep run's first contact and at the last common cycle, and the real-time
controller never reported HOLD, SAFE or FAULT."""
from __future__ import annotations

import numpy as np

from mic_sffr.bench import plant_rt as pr
from mic_sffr.telemetry import telemetry_types as tt

MODES = tt.node_states()


def run(n=1000, contact_from=600, offset_m=(0.0, 0.0), first_cycle=0, modes=None):
    cyc = np.arange(first_cycle, n)
    x = 0.001 * cyc                                    # 1 mm per cycle: an index slip shows at once
    pos = np.stack([x + offset_m[0], np.zeros_like(x) + offset_m[1]], axis=1)
    contact = cyc >= contact_from
    mode = np.full(n - first_cycle, MODES["RUN"]) if modes is None else np.asarray(modes)
    return dict(cycle=cyc, pos=pos, contact=contact, mode=mode)


def test_identical_runs_agree():
    r = pr.compare_runs(run(), run(), MODES)
    assert r["ok"] and r["contact_mm"] == 0.0 and r["end_mm"] == 0.0
    assert r["contact_cycle"] == 600 and r["end_cycle"] == 999


def test_positions_are_compared_by_cycle_not_by_record_index():
    """The real-time log may start later (its first truth records lost to start-up): cycle 600 of
    one run is compared with cycle 600 of the other, not with its 600th record."""
    r = pr.compare_runs(run(), run(first_cycle=37), MODES)
    assert r["ok"] and r["contact_mm"] == 0.0 and r["common_cycles"] == 1000 - 37


def test_an_offset_beyond_5_mm_is_a_miss_and_is_measured():
    r = pr.compare_runs(run(), run(offset_m=(0.003, 0.0051)), MODES)
    assert not r["ok"]
    assert abs(r["end_mm"] - 1e3 * np.hypot(0.003, 0.0051)) < 1e-9


def test_within_5_mm_passes():
    r = pr.compare_runs(run(), run(offset_m=(0.003, 0.0039)), MODES)
    assert r["ok"] and r["end_mm"] < pr.AGREE_MM


def test_a_hold_in_the_real_time_run_fails_even_when_positions_agree():
    modes = np.full(1000, MODES["RUN"])
    modes[500] = MODES["HOLD"]
    r = pr.compare_runs(run(), run(modes=modes), MODES)
    assert not r["ok"] and r["rt_hold_safe_records"] == 1


def test_no_contact_in_lockstep_is_no_verdict_of_agreement():
    r = pr.compare_runs(run(contact_from=10**6), run(), MODES)
    assert not r["ok"] and r["contact_mm"] is None and "contact" in r["why"]


# ---- figures a and e against the baselines of issue 20 (synthetic section files)

def test_plant_cpu_is_judged_against_the_same_physics_without_the_bus():
    """Figure a: median <= 1.25x and p99 <= 2x mic_plant_bench's median and p99 at the same rate."""
    bench = {"cpu_us": {"median": 100.0, "p99": 150.0}}
    assert pr.plant_cpu_row("1000 Hz", {"p50": 125.0, "p99": 300.0}, bench)[4].startswith("PASS (1.25x, 2.00x)")
    assert pr.plant_cpu_row("1000 Hz", {"p50": 126.0, "p99": 200.0}, bench)[4].startswith("MISS")
    assert pr.plant_cpu_row("1000 Hz", {"p50": 110.0, "p99": 301.0}, bench)[4].startswith("MISS")
    assert pr.plant_cpu_row("1000 Hz", {"p50": 110.0, "p99": 200.0}, {})[4] == "MISS", "no baseline, no pass"


def test_lockstep_cycle_is_judged_against_physics_plus_step_plus_two_round_trips():
    """Figure e: wall per cycle <= 1.2 (physics per cycle + Controller::step + 2 RTT)."""
    bench = {"cpu_us": {"median": 100.0}}
    core = {"double": {"per_cycle_ns": {"median": 10_000.0}}}     # 10 us
    pp = {"rtt": {"median": 50.0}}                                # floor: 100 + 10 + 100 = 210 us
    at = lambda us: {"cycles": 20000, "wall_s": 20000 * us * 1e-6, "real_time_factor": 1e3 / us}
    row = pr.lockstep_row(at(252.0), bench, core, pp, {})
    assert row[4].startswith("PASS (1.20x)") and "210.0" in row[2]
    assert pr.lockstep_row(at(253.0), bench, core, pp, {})[4].startswith("MISS")


def test_every_rate_gets_figures_a_b_and_d(tmp_path):
    """Section 8 at 1, 2 and 4 kHz: one a, b and d row per rate, each against its own baseline."""
    import json
    rates = {}
    for hz in (1000.0, 2000.0, 4000.0):
        rates[f"{hz:g}"] = dict(rate_hz=hz, miss_share=0.001, cyclictest_late_share=0.0005, budget_us=0.6e6 / hz,
                                holds=True, plant_cycle_cpu_us={"p50": 50.0, "p99": 80.0},
                                controller_lateness_us={"p99": 30.0}, cyclictest={"p99": 20.0})
    bench = {"cpu_us": {"median": 45.0, "p99": 60.0}}   # 1 kHz: plant_bench; the others: plant_bench_by_rate
    (tmp_path / "plant_rt.json").write_text(json.dumps({"rates": rates, "plant_bench": bench,
                                                        "plant_bench_by_rate": {"2000": bench, "4000": bench}}))
    rows = pr.figures(tmp_path)["rows"]
    for hz in ("1000 Hz", "2000 Hz", "4000 Hz"):
        mine = [r for r in rows if hz in r[0]]
        assert [r[0][:2] for r in mine] == ["a.", "b.", "d."], hz
        assert mine[0][4].startswith("PASS") and mine[1][4] == "PASS" and mine[2][4].startswith("MISS (1.50x)")


def test_figure_c_is_also_given_against_the_exchange_without_the_plant(tmp_path):
    """c' (report): SYNC -> last sensor over the same exchange on the bus with nothing between
    (ping-pong with two 64-byte answers), and the difference as the plant's share."""
    import json
    (tmp_path / "bus_latency.json").write_text(json.dumps({"sync_to_last_sensor": {"median": 46.5}}))
    (tmp_path / "pingpong.json").write_text(json.dumps({"rtt": {"median": 15.2}}))
    (tmp_path / "pingpong_sensors.json").write_text(json.dumps({"rtt": {"median": 24.0}}))
    rows = {r[0][:3]: r for r in pr.figures(tmp_path)["rows"]}
    assert rows["c. "][4] == "MISS (3.06x)"
    c2 = rows["c'."]
    assert "SYNC -> 2 x 64 B echoes median 24" in c2[2] and "ping-pong RTT x 1.58" in c2[2]
    assert c2[4].startswith("1.94x; the plant's share 22.5")


def test_figure_a_has_its_instruction_count_beside_the_cpu_time(tmp_path):
    """a' (report): the node's instructions per cycle in the lockstep loop over the physics
    alone's at the same rate (callgrind: what of a is the node's own code, free of machine noise)."""
    import json
    rates = {"2000": dict(rate_hz=2000.0, miss_share=0.0, cyclictest_late_share=0.0, budget_us=300.0, holds=True,
                          plant_cycle_cpu_us={"p50": 234.5, "p99": 351.5}, controller_lateness_us={"p99": 30.0},
                          cyclictest={"p99": 20.0})}
    (tmp_path / "plant_rt.json").write_text(json.dumps({
        "rates": rates, "plant_bench_by_rate": {"2000": {"cpu_us": {"median": 68.9, "p99": 125.6},
                                                         "instructions_per_cycle": 660580.0}},
        "loop_instructions": {"2000": {"measured": True, "per_cycle": 670020.6}}}))
    rows = [r for r in pr.figures(tmp_path)["rows"] if "2000 Hz" in r[0]]
    assert [r[0][:3] for r in rows] == ["a. ", "a'.", "b. ", "d. "]
    assert rows[0][4].startswith("MISS (3.40x")
    assert rows[1][1] == "loop: 0.670 M" and rows[1][2] == "no bus: 0.661 M" and rows[1][4].startswith("1.014x")
