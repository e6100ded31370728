"""The native plant node (build/firmware/plant/mic_plant) in lockstep against a Python stand-in controller,
inside a private network namespace (docs/cycle-contract.md). One 300-cycle run (pattern commands
for k < 200, none after; bad frames injected at k = 50..52) is judged by several tests; a second
identical run checks determinism."""
from __future__ import annotations

import pytest

T_US = 1000          # the stand-in's period, 1 ms
TIMEOUT_CYCLES = 20  # scenarios/base.toml [plant] command_timeout_s = 0.02 at 1 kHz


@pytest.fixture(scope="module")
def runs(node_netns):
    return [node_netns("loop", "--cycles", "300"), node_netns("loop", "--cycles", "300")]


@pytest.fixture(scope="module")
def run(runs):
    return runs[0]


def sensor_frames(r, name):
    return [f for f in r["plant_frames"] if f["name"] == name]


def cycle_heartbeats(frames):
    """The plant frames without the wall-timed heartbeats: HB_PLANT with SyncMissing goes out every
    100 ms of wall time while no SYNC comes (a stalled stand-in on a loaded machine), which is by
    design not part of the cycle-driven, deterministic traffic."""
    return [f for f in frames if not (f["name"] == "HB_PLANT" and f["hb"]["SyncMissing"])]


def test_node_exits_0_after_duration(run):
    """Contract: exit 0 at the end of the run; plant time = duration."""
    assert run["node_rc"] == 0, run["node_stderr"]
    assert run["node"]["finished"] and run["node"]["plant_time_s"] == pytest.approx(0.3, abs=1e-12)
    assert run["node"]["syncs"] == 300


def test_one_nav_and_arms_per_sync_with_its_cycle(run):
    """Contract step 2: exactly one SENSOR_NAV and one SENSOR_ARMS per SYNC, Cycle = the SYNC's."""
    assert run["standin"]["missed"] == 0 and run["standin"]["stale"] == 0
    for name in ("SENSOR_NAV", "SENSOR_ARMS"):
        fr = sensor_frames(run, name)
        assert [f["cycle"] for f in fr] == list(range(300)), name
        assert all(f["k"] == f["cycle"] for f in fr), f"{name}: answered in another cycle's window"


def test_lockstep_plant_time_is_k_times_T(run):
    """Lockstep: the SYNC number k (from 0) samples at plant time k*T exactly (1 us wire resolution;
    SENSOR_NAV carries the sample time of both sensor frames of its cycle)."""
    assert [f["st_us"] for f in sensor_frames(run, "SENSOR_NAV")] == [k * T_US for k in range(300)]
    assert [m["utime"] for m in run["truth"]] == [k * T_US for k in range(300)]
    assert [m["cycle"] for m in run["truth"]] == list(range(300))   # MIC_PLANT_TRUTH every cycle


def test_command_applied_from_the_next_step(run):
    """Zero-order hold: the command of cycle k (sent after sample k) is what the actuators apply
    during [kT, (k+1)T], so the truth sampled at k+1 shows it (saturation: the pattern stays
    inside the limits). Cycle 53's command comes after a counter gap: accepted, the gap counted."""
    truth = {m["cycle"]: m for m in run["truth"]}
    sent = {int(k): v for k, v in run["sent_cmd"].items()}
    checked = 0
    for k in range(1, 199):
        want = sent[k]
        got = truth[k + 1]["applied"]
        assert got == pytest.approx(want, abs=1e-12), f"cycle {k}: applied {got} != command {want}"
        checked += 1
    assert checked == 198
    assert truth[0]["applied"] == [0.0] * 8      # nothing commanded before the first command


def test_watchdog_zeroes_actuators_after_timeout(run):
    """Watchdog: the last command is at k = 199; with none after, the actuators are zero from
    at most command_timeout_s later (plant time), and the truth says watchdog_tripped."""
    truth = {m["cycle"]: m for m in run["truth"]}
    assert any(abs(x) > 0 for x in truth[199]["applied"])
    for k in range(200 + TIMEOUT_CYCLES + 1, 300):
        assert truth[k]["applied"] == [0.0] * 8, k
        assert truth[k]["wd"], k
    assert run["health"][-1]["fault_bits"] & 1, "CommandTimeout bit in the last MIC_HEALTH_PLANT"


def test_bad_frames_rejected_counted_and_node_keeps_answering(run):
    """E2E profile 5 and framing: wrong length, bad CRC, a repeated counter, unknown ID and a
    garbage datagram are each rejected and counted by kind; a counter gap is accepted and counted
    (the receiver's checks, e2e.hpp); the node answered every SYNC."""
    kinds = run["node"]["rejected_by_kind"]
    assert kinds == {"SYNC:WRONG_LENGTH": 1, "CMD_ACTUATORS:BAD_CRC": 1, "CMD_ACTUATORS:REPEATED": 1,
                     "?:UNKNOWN_ID": 1, "?:MALFORMED": 1}
    assert run["node"]["commands_applied"] == 200          # all sent, the one after the gap too
    assert run["node"]["counter_gap"] == 1, "the counter skipped on purpose at k = 52"
    hbs = [f["hb"] for f in cycle_heartbeats(run["plant_frames"]) if f["name"] == "HB_PLANT"]
    assert hbs[1]["E2eRejects"] == 5 and hbs[1]["E2eError"] == 1   # first heartbeat after the injection
    assert hbs[2]["E2eError"] == 0                                  # cleared: none since the last one


def test_heartbeats_on_cycle_multiple_of_100(run):
    """Contract step 5: HB_PLANT exactly on the SYNCs with Cycle % 100 == 0 (sent right after
    that cycle's sensor frames: nothing but the sensors on the SYNC -> sensor path), State RUN."""
    fr = cycle_heartbeats(run["plant_frames"])
    at = [fr[i - 1]["cycle"] for i, f in enumerate(fr) if f["name"] == "HB_PLANT" and i > 0
          and fr[i - 1]["name"] == "SENSOR_ARMS"]
    assert at == [0, 100, 200]
    assert all(f["hb"]["State"] == 1 for f in fr if f["name"] == "HB_PLANT")


def _assert_same_payloads(a, b, names=("SENSOR_NAV", "SENSOR_ARMS", "HB_PLANT")):
    """The plant's frames of two runs: the same non-empty payload sequence per message (the MAC
    left out: each run has its own key, or none)."""
    for name in names:
        # a wall-timed heartbeat takes an HB_PLANT alive counter and Freshness: heartbeats compare
        # bytes 3..7 (after CRC and counter, before Freshness), sensor frames all but the MAC
        lo, hi = (6, 16) if name == "HB_PLANT" else (0, -16)
        pa = [f["hex"][lo:hi] for f in cycle_heartbeats(a["plant_frames"]) if f["name"] == name]
        pb = [f["hex"][lo:hi] for f in cycle_heartbeats(b["plant_frames"]) if f["name"] == name]
        assert len(pa) == len(pb) > 0 and pa == pb, name


def test_lockstep_runs_are_deterministic(runs):
    """Lockstep determinism: two runs against the same deterministic stand-in give identical
    payload sequences per CAN ID (sensor frames and heartbeats)."""
    a, b = runs
    _assert_same_payloads(a, b)
    # and the commands, which depend on the sensor values, too
    assert a["sent_cmd"] == b["sent_cmd"]


def test_late_controller_does_not_change_a_lockstep_run(runs, node_netns):
    """Lockstep time stands still while the plant waits: a controller 60 ms late (three times
    plant.command_timeout_s) between its command and the next SYNC trips the wall watchdog,
    but the SYNC that continues its cycle sequence restores the held command, so the payloads
    are those of the run without pauses (a loaded machine must not change lockstep physics)."""
    a = runs[0]
    c = node_netns("loop", "--cycles", "300", "--pause-at", "120,121,150")
    # each pause trips it and its SYNC resumes; a loaded machine may add trips between a SYNC and
    # its command (that command then replaces the zeros before plant time moves: no resume needed)
    assert c["node"]["wall_watchdog_resumed"] >= 3, c["node"]
    assert c["node"]["wall_watchdog_trips"] >= c["node"]["wall_watchdog_resumed"], c["node"]
    _assert_same_payloads(a, c)
    assert a["sent_cmd"] == c["sent_cmd"]


def test_replayed_frames_change_nothing(runs, node_netns):
    """Freshness by Cycle (docs/cycle-contract.md): a rogue node replays valid frames captured
    earlier (the SYNC and CMD_ACTUATORS of cycles k-10 and k-9, and cycle k's own SYNC again) at
    k = 90, 150 and 180 (away from the injected bad frames of k = 50..52). The plant rejects and
    counts every one as stale, changing nothing (so their alive counters do not disturb the real
    sender's), and the run's payloads are those of the run without the rogue node."""
    a = runs[0]
    c = node_netns("loop", "--cycles", "300", "--replay-at", "90,150,180")
    kinds = c["node"]["rejected_by_kind"]
    stale = kinds.get("SYNC:STALE", 0) + kinds.get("CMD_ACTUATORS:STALE", 0)
    assert c["replayed"] > 0 and stale == c["replayed"], (c["replayed"], kinds)
    assert c["node"]["commands_applied"] == a["node"]["commands_applied"]
    _assert_same_payloads(a, c, ("SENSOR_NAV", "SENSOR_ARMS"))
    assert a["sent_cmd"] == c["sent_cmd"]


FORGE_AT = "60,90,150,180"


def test_rogue_without_the_key_cannot_move_the_plant(runs, node_netns):
    """SecOC (firmware/bus/include/mic/bus/secoc.hpp): with the node and the stand-in sharing a
    key, a rogue node that knows the DBC and even the next E2E alive counter, but not the key,
    sends full-torque CMD_ACTUATORS for the current cycle ahead of the real one at four cycles.
    The plant drops and counts every one (AUTH_FAILED, before the E2E check, so the real
    sender's counter is undisturbed), and the sensor payloads are those of the run without the
    rogue node and without SecOC (the MAC changes no physics)."""
    a = runs[0]
    c = node_netns("loop", "--cycles", "300", "--secoc", "--forge-at", FORGE_AT)
    kinds = c["node"]["rejected_by_kind"]
    # + the two bad frames the loop injects at k = 50 on secured IDs (a truncated SYNC, a CMD with a
    # flipped bit): with SecOC they fail their MAC before the E2E check sees them
    assert kinds.get("SYNC:WRONG_LENGTH", 0) == 0 and kinds.get("CMD_ACTUATORS:BAD_CRC", 0) == 0, kinds
    assert c["forged"] == 4 and kinds.get("?:AUTH_FAILED", 0) == c["forged"] + 2, (c["forged"], kinds)
    assert c["node"]["commands_applied"] == a["node"]["commands_applied"]
    _assert_same_payloads(a, c, ("SENSOR_NAV", "SENSOR_ARMS"))


def test_rogue_with_the_key_does_move_the_plant(runs, node_netns):
    """The control experiment: the same forgeries signed with the key are authentic frames, so
    the plant applies the first command of the cycle (the rogue's) and rejects the real one as
    a repeated counter; the trajectory then differs. What stops the rogue above is the MAC, not
    the timing of the forgery."""
    a = runs[0]
    c = node_netns("loop", "--cycles", "300", "--secoc", "--forge-at", FORGE_AT, "--forger-has-key")
    kinds = c["node"]["rejected_by_kind"]
    assert kinds.get("?:AUTH_FAILED", 0) == 2, kinds   # only the two injected bad frames of k = 50
    assert kinds.get("CMD_ACTUATORS:REPEATED", 0) == 1 + 4, kinds   # k = 50's repeat + the 4 real ones
    nav_a = [f["hex"][:-16] for f in sensor_frames(a, "SENSOR_NAV")]   # without the MAC
    nav_c = [f["hex"][:-16] for f in sensor_frames(c, "SENSOR_NAV")]
    assert nav_a[:61] == nav_c[:61], "identical up to the first forged command (cycle 60, seen at 61)"
    assert nav_a[61:] != nav_c[61:], "the key holder's forged commands changed nothing"


def test_replays_cannot_start_a_session_while_the_controller_is_silent(runs, node_netns):
    """Freshness that survives a silent controller (docs/cycle-contract.md): after SyncMissing
    (100 ms without a SYNC) the plant still accepts only a SYNC later than the last it accepted (a
    restarted controller continues from the plant heartbeat's LastCycle), so the SYNC and
    CMD_ACTUATORS of cycles 100..109 replayed from earlier in the same run (same key, valid MACs)
    start nothing: all rejected as stale, no command applied, no physics stepped."""
    a = runs[0]
    c = node_netns("loop", "--cycles", "300", "--secoc", "--silent-replay", "10")
    kinds = c["node"]["rejected_by_kind"]
    assert c["replayed"] == 20 and c["node"]["sync_missing_episodes"] >= 1, (c["replayed"], c["node"])
    assert kinds.get("SYNC:STALE", 0) == 10 and kinds.get("CMD_ACTUATORS:STALE", 0) == 10, kinds
    assert c["node"]["syncs"] == a["node"]["syncs"]
    assert c["node"]["commands_applied"] == a["node"]["commands_applied"]
