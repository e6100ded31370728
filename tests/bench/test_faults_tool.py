"""mic_sffr/experiments/faults.py (make faults): rules name DBC messages and become their IDs (firmware/can/mic.dbc,
the one source), an unknown name is an error naming it, and the report's target lines judge
the rows by the issue's rules (1 % loss: error ratio <= 2 and no safe; 100 ms burst: hold, safe,
recovery)."""
import pytest

from mic_sffr.experiments import faults


def test_rules_take_their_ids_from_the_dbc_and_carry_the_seed():
    ids = faults.dbc_ids()
    assert ids["SENSOR_NAV"] == 384 and ids["SYNC"] == 128
    spec = faults.rules_with_ids("SENSOR_NAV:drop:0.01,CMD_ACTUATORS:burst:5@10", ids, 7)
    assert spec == "0x180:drop:0.01,0x100:burst:5@10,seed=7"
    assert faults.rules_with_ids("", ids, 7) == ""


def test_an_unknown_message_name_is_refused_by_name():
    with pytest.raises(SystemExit, match="SENSOR_FOO"):
        faults.rules_with_ids("SENSOR_FOO:drop:0.1", faults.dbc_ids(), 7)


def row(case, **kw):
    base = dict(case=case, hold_entries=0, safe_entries=0, recoveries=0, final_mode="run", final_reason="x",
                sensor_timeouts=0, stale_frames=0, e2e={}, plant_rejected={}, injected={}, crashed=False,
                error_ratio=1.0, max_distance_from_clean_mm=0.0)
    return dict(base, **kw)


def test_targets_pass_and_miss_by_the_issue_rules():
    good = [row("sensor_loss_1pct", hold_entries=80, error_ratio=1.3),
            row("sensor_burst_100ms", hold_entries=1, safe_entries=1, recoveries=1)]
    text = faults.markdown(good, 8, "fig4_mdes_1")
    assert text.count("**PASS**") == 2 and "crashed: none" in text
    bad = [row("sensor_loss_1pct", error_ratio=2.5),
           row("sensor_burst_100ms", hold_entries=1, safe_entries=1, final_mode="safe", recoveries=0),
           row("sync_loss_1pct", crashed=True)]
    text = faults.markdown(bad, 8, "fig4_mdes_1")
    assert text.count("**MISS**") == 2 and "crashed: sync_loss_1pct" in text


def test_late_frames_are_stale_frames_of_cases_that_delay_nothing_and_the_report_names_them():
    """In lockstep a stale frame without a delay rule arrived after the controller's timeout: the
    host's timing, not the fault, made that cycle a hold. The report must say so, per case."""
    rows = [row("clean", stale_frames=351, rules=""),
            row("sensor_loss_1pct", stale_frames=0, rules="0x180:drop:0.01,seed=7"),
            row("sensor_reorder_1pct", stale_frames=12, rules="0x180:delay:0.01:1,seed=7")]
    assert [faults.late_frames(r) for r in rows] == [351, 0, 0]
    text = faults.markdown(rows, 5, "fig4_mdes_1", "vcan0", 2.0)
    assert "Lockstep timeout" in text and "2 s" in text
    timing = text.split("## Timing", 1)[1]
    assert "clean (351)" in timing and "sensor_reorder_1pct" not in timing
    assert "none" in faults.markdown(rows[1:], 5, "fig4_mdes_1").split("## Timing", 1)[1]


def test_the_lockstep_timeout_is_per_bus_and_a_bad_one_is_refused_by_name():
    assert faults.lockstep_timeout_s("udp") == 0.05
    assert faults.lockstep_timeout_s("vcan0") == 2.0
    with pytest.raises(SystemExit, match="--lockstep-timeout-s"):
        faults.main(["--lockstep-timeout-s", "0", "--only", "none", "--out", "/nonexistent/x"])


def test_an_attack_passes_only_bit_identical_with_every_rogue_frame_counted_by_both_nodes():
    """Issue 24's rule for the attack cases: every field of every record equal to the clean run's,
    no hold or safe, and rejections beyond the clean run = frames the rogue sent, on each node (a
    node that counted fewer dropped some silently)."""
    import numpy as np
    clean_traj = {"MIC_PLANT_TRUTH": {"q": np.zeros((3, 8)), "sync_cycle": np.arange(3)},
                  "MIC_CONTROLLER_STATUS": {"object_error_m": np.array([[1e-3, np.nan]] * 3)}}
    same = {ch: {f: v.copy() for f, v in d.items()} for ch, d in clean_traj.items()}
    clean = {"rejected": (2, 1)}
    info = {"attack": {"sent": {"replay:all:1000": 500, "forge-hb": 10}}}
    ok = faults.attack_result(info, same, clean_traj, row("a", controller_rejected_total=512,
                                                          plant_rejected_total=511), clean)
    assert ok["attack_verdict"] == "PASS" and ok["identical_to_clean"] and ok["attack_sent"] == 510
    moved = {ch: {f: v.copy() for f, v in d.items()} for ch, d in clean_traj.items()}
    moved["MIC_PLANT_TRUTH"]["q"][2, 0] = 1e-300          # one number, one cycle
    r = faults.attack_result(info, moved, clean_traj, row("a", controller_rejected_total=512,
                                                          plant_rejected_total=511), clean)
    assert r["attack_verdict"] == "MISS" and r["differing_fields"] == ["MIC_PLANT_TRUTH.q"]
    lost = faults.attack_result(info, same, clean_traj, row("a", controller_rejected_total=511,
                                                            plant_rejected_total=511), clean)
    assert lost["attack_verdict"] == "MISS" and lost["rejected_beyond_clean"] == {"controller": 509, "plant": 510}
    held = faults.attack_result(info, same, clean_traj, row("a", hold_entries=1, controller_rejected_total=512,
                                                            plant_rejected_total=511), clean)
    assert held["attack_verdict"] == "MISS"


def test_controller_rejections_are_its_checks_and_its_drivers_drops_without_gaps():
    cs = {"e2e": {"ok": 9, "bad_crc": 1, "repeated": 2, "stale": 3, "wrong_length": 4, "unknown_id": 5,
                  "not_receiver": 6, "counter_gap": 100},
          "garbage": {"bad_envelope": 7, "unsupported": 8, "wrong_length": 4, "unknown_id": 5, "auth_failed": 9}}
    assert faults.controller_rejected(cs) == 1 + 2 + 3 + 4 + 5 + 6 + 7 + 8 + 9


def test_a_realtime_attack_is_judged_by_its_deadline_share_and_the_decoy_is_a_control():
    clean = {"rejected": (30, 0), "share": 0.9984}
    info = lambda share: {"attack": {"sent": {"replay:all:1000": 900}},  # noqa: E731
                          "controller_summary": {"deadline_share_met": share}}
    good = faults.attack_result(info(0.9979), {}, None, row("replay_mixed_1khz", attack="replay:all:1000",
                                controller_rejected_total=925, plant_rejected_total=900), clean, realtime=True)
    assert good["attack_verdict"] == "PASS", good
    slow = faults.attack_result(info(0.9970), {}, None, row("replay_mixed_1khz", attack="replay:all:1000",
                                controller_rejected_total=925, plant_rejected_total=900), clean, realtime=True)
    assert slow["attack_verdict"] == "MISS", "0.14 point below the clean run's share"
    uncounted = faults.attack_result(info(0.9990), {}, None, row("x", attack="replay:all:1000",
                                     controller_rejected_total=899, plant_rejected_total=900), clean, realtime=True)
    assert uncounted["attack_verdict"] == "MISS", "the controller counted fewer rejections than rogue frames"
    decoy = faults.attack_result(info(0.9960), {}, None, row("decoy_1khz", attack="decoy:1000",
                                 controller_rejected_total=0, plant_rejected_total=0), clean, realtime=True)
    assert decoy["attack_verdict"] == "control"


def test_the_cases_are_the_faults_campaign_and_each_reading_picks_its_own():
    """campaigns/faults.toml is the one list of cases: every run is labelled with its kind and what
    the contract expects, every fault rule names DBC messages; lockstep runs every case but the
    real-time decoy, real time the clean run, the attacks and the decoy; --only keeps the clean
    reference and refuses an unknown case by name."""
    c = faults.load_campaign()
    ids = faults.dbc_ids()
    kinds = {e.name: e.labels["kind"] for e in c.entries}
    assert set(kinds.values()) == {"clean", "fault", "restart", "attack", "decoy"}
    assert list(kinds.values()).count("clean") == 1
    for e in c.entries:
        assert e.labels["expected"], e.name
        if "faults" in e.options:
            assert faults.rules_with_ids(e.options["faults"], ids, c.seed).endswith(f"seed={c.seed}")
    lock = faults.cases(c, False, None)
    assert {kinds[e.name] for e in lock} == {"clean", "fault", "restart", "attack"}
    real = faults.cases(c, True, None)
    assert {kinds[e.name] for e in real} == {"clean", "attack", "decoy"}
    assert [e.name for e in faults.cases(c, False, ["sync_loss_1pct"])] == ["clean", "sync_loss_1pct"]
    with pytest.raises(SystemExit, match="no case 'decoy_1khz'"):
        faults.cases(c, False, ["decoy_1khz"])
