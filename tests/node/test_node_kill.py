"""kill -9 of the controller (a stand-in process) while the plant node runs in lockstep: the
node reports SyncMissing (and CommandTimeout) in heartbeats every ~100 ms and keeps running; a
restarted stand-in (counters from 0 again) is answered at once: the loop resumes. SIGINT ->
clean stop, exit 130 (docs/cycle-contract.md)."""
from __future__ import annotations

import pytest


@pytest.fixture(scope="module")
def kill(node_netns):
    return node_netns("kill")


def test_sync_missing_heartbeats_after_kill(kill):
    hbs = kill["hb_after_kill"]
    missing = [h for h in hbs if h["SyncMissing"]]
    # 0.8 s observed, SyncMissing from 0.1 s, one heartbeat per 0.1 s: 6 or 7 (>= 5 with margin)
    assert len(missing) >= 5, hbs
    assert all(h["CommandTimeout"] for h in missing), "lockstep wall watchdog: actuators zeroed"
    assert all(h["State"] == 3 for h in missing), "State SAFE while the actuators are zeroed"
    gaps = [b["dt"] - a["dt"] for a, b in zip(missing, missing[1:])]
    assert all(0.05 < g < 0.3 for g in gaps), gaps
    assert kill["alive_after_kill"]


def test_loop_resumes_after_restart(kill):
    r = kill["restart"]
    assert kill["restart_rc"] == 0 and r is not None
    # the new stand-in's first SYNC (Cycle 0) is stale for the plant, which stands at a later cycle:
    # the plant's heartbeat says where (LastCycle) and the stand-in sends SYNC LastCycle + 2 at
    # once and goes on from there, as mic_controller does: no cycle without sensors
    assert r["cycles"] == 200 and r["rejoins"] == 1 and r["missed"] == 0 and r["stale"] == 0, r
    assert kill["alive_after_restart"]


def test_sigint_clean_stop_exit_130(kill):
    assert kill["node_rc"] == 130, kill["node_stderr"]
    assert kill["node"]["sync_missing_episodes"] >= 1
