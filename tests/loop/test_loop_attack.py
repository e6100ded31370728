"""A rogue node without the key cannot change a run (issue 24): the paper's scenario in lockstep,
once clean and once with mic_sffr/stack/attack.py on the bus running every attack at once (replays of
every message at 1 kHz and in 10 kHz bursts, forged sensor frames and heartbeats with the right
Cycle, counter and Freshness, random frames with valid CRCs on every ID, garbage datagrams).
Properties: every field of every MIC_CONTROLLER_STATUS and MIC_PLANT_TRUTH record is bit-identical
to the clean run's; no hold or safe; each node counts every rogue frame as a rejection (nothing
dropped silently). `make faults` runs each attack alone (runs/faults/report.md)."""
from __future__ import annotations

import json

SCENARIO, SECONDS = "fig4_mdes_1", 3.0
ATTACKS = "replay:all:1000 burst:all:100 forge-sensor forge-hb random:500 garbage:200"


def run(stack, run_dir, *extra) -> dict:
    stack(SCENARIO, "lockstep", SECONDS, run_dir, extra=("--lockstep-timeout-s", "2", *extra))
    return json.loads((run_dir / "run.json").read_text())


def test_every_attack_at_once_leaves_a_lockstep_run_bit_identical_and_every_frame_counted(stack, tmp_path):
    from mic_sffr.experiments import faults
    clean = run(stack, tmp_path / "clean")
    hit = run(stack, tmp_path / "attacked", "--attack", ATTACKS)
    sent = hit["attack"]["sent"]
    assert all(n > 0 for n in sent.values()), sent
    diffs = faults.differences(faults.trajectory(tmp_path / "attacked"), faults.trajectory(tmp_path / "clean"))
    assert diffs == [], f"fields that differ from the clean run: {diffs}"
    cs, ps = hit["controller_summary"], hit["plant_summary"]
    assert cs["final_mode"] == "run" and cs["sensor_timeouts"] == 0 and cs["recoveries"] == 0
    total = sum(sent.values())
    assert faults.controller_rejected(cs) - faults.controller_rejected(clean["controller_summary"]) == total
    assert ps["rejected"] - clean["plant_summary"]["rejected"] == total
    kinds = ps["rejected_by_kind"]
    for k in ("SYNC:STALE", "CMD_ACTUATORS:STALE", "SENSOR_NAV:NOT_RECEIVER", "?:AUTH_FAILED", "?:MALFORMED"):
        assert kinds.get(k, 0) > 0, (k, kinds)
    for k in ("stale", "not_receiver"):
        assert cs["e2e"][k] > 0, cs["e2e"]
    assert cs["garbage"]["auth_failed"] > 0 and cs["garbage"]["bad_envelope"] > 0, cs["garbage"]
