"""tools/faults.py (make faults): rules name DBC messages and become their IDs (firmware/can/mic.dbc,
the one source), an unknown name is an error naming it, and the report's target lines judge
the rows by the issue's rules (1 % loss: error ratio <= 2 and no safe; 100 ms burst: hold, safe,
recovery)."""
import pytest

from tools import faults


def test_rules_take_their_ids_from_the_dbc_and_carry_the_seed():
    ids = faults.dbc_ids()
    assert ids["SENSOR_NAV"] == 384 and ids["SYNC"] == 128
    spec = faults.rules_with_ids("SENSOR_NAV:drop:0.01,CMD_ACTUATORS:burst:5@10", ids)
    assert spec == f"0x180:drop:0.01,0x100:burst:5@10,seed={faults.SEED}"
    assert faults.rules_with_ids("", ids) == ""


def test_an_unknown_message_name_is_refused_by_name():
    with pytest.raises(SystemExit, match="SENSOR_FOO"):
        faults.rules_with_ids("SENSOR_FOO:drop:0.1", faults.dbc_ids())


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
