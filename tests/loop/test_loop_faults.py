"""Fault handling across the two processes (issue 4): kill -9 each node mid-run, restart it.

Real-time mode (in lockstep a dead peer stops time itself). One scenario run (netns_faults.py)
inside a private network namespace; the checks read its LCM log."""
from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

from .conftest import CONTROLLER, PY, REPO, netns_unavailable
from .netns_faults import RATE_HZ, SCENARIO
from mic_sffr.telemetry import telemetry_types

MODE_RUN, MODE_SAFE = (telemetry_types.node_states()[m] for m in ("RUN", "SAFE"))  # DBC NodeState
LOSS_REASONS = {2, 3, 5}          # REASON_SENSOR_MISSING, _SENSOR_STALE, _PEER_LOST (controller_status_t)
COMMAND_TIMEOUT_BIT = 1 << 0      # node_health_t.fault_bits of the plant (HB_PLANT CommandTimeout)
SAFE_WITHIN_CYCLES = 10           # issue 4: safe within 10 cycles of the plant's loss
# How many cycles get their sensors in time is this VM's speed, not the protocol: the same run's
# second before the plant's kill is the baseline, and a resumed loop must get at least this share
# of that baseline's run share. (CI, 2026-12-17, cyclictest p99 0.9 ms: 321 of about 550 cycles in
# run after the controller restart; a fixed 60 % share failed on it.)
RESUMED_SHARE_OF_BASELINE = 0.5
WINDOW_S = 0.5                    # and no window this long without a cycle in run


@pytest.fixture(scope="module")
def fault_run(tmp_path_factory):
    why = netns_unavailable()
    if why:
        pytest.skip(why)
    out = tmp_path_factory.mktemp("faults")
    r = subprocess.run([str(REPO / "tools" / "netns-run"), str(PY), str(REPO / "tests" / "loop" / "netns_faults.py"),
                        str(out), str(CONTROLLER)], cwd=REPO, capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    info = json.loads(r.stdout.strip().splitlines()[-1])
    from mic_sffr.telemetry import lcmlog
    log = lcmlog.read(out / "telemetry.lcmlog", strict=True)
    return info["events"], log, out


def _split_controllers(st):
    """The two controllers' records: the cycle counter restarts at 0 with the second one."""
    cyc = st["cycle"]
    restart = np.flatnonzero(np.diff(cyc) < 0)
    assert len(restart) == 1, f"expected one controller restart in the log, found {len(restart)}"
    k = restart[0] + 1
    return slice(0, k), slice(k, len(cyc))


def _baseline_run_share(ev, st):
    """The first controller's share of cycles in run in the second before the plant's kill."""
    first, _ = _split_controllers(st)
    t = st.log_utime[first] * 1e-6
    before = (t > ev["plant_kill"] - 1.0) & (t <= ev["plant_kill"])
    return float((st["mode"][first][before] == MODE_RUN).mean())


def _assert_resumed(st, part, window, baseline, what):
    """The loop has resumed in the records st[part][window]:
    - the mode rule of the cycle contract, exactly: from its first cycle in run on, the controller
      is in run in every cycle whose sensor set arrived complete and fresh (sensor_plant_utime set),
      and in hold or safe in every other one;
    - it is alive throughout: no WINDOW_S without a cycle in run;
    - it runs about as often as before the faults on this machine: its run share is at least
      RESUMED_SHARE_OF_BASELINE of the baseline's."""
    mode = st["mode"][part][window]
    fresh = st["sensor_plant_utime"][part][window] >= 0
    t = st.log_utime[part][window] * 1e-6
    run = mode == MODE_RUN
    assert run.any(), f"never in run {what}"
    k0 = np.flatnonzero(run)[0]
    wrong = np.flatnonzero(run[k0:] != fresh[k0:])
    assert len(wrong) == 0, (f"{what}: {len(wrong)} cycles where mode run differs from a fresh sensor set, first at "
                             f"cycle {st['cycle'][part][window][k0 + wrong[0]]} (mode {mode[k0 + wrong[0]]})")
    t_run = t[run]
    gaps = np.diff(np.r_[t[0], t_run, t[-1]])
    assert gaps.max() < WINDOW_S, f"{what}: {gaps.max():.3f} s without a cycle in run"
    share = float(run[k0:].mean())
    print(f"{what}: run in {run.sum()} of {len(run)} cycles ({share:.1%}; baseline before the faults {baseline:.1%})")
    assert share >= RESUMED_SHARE_OF_BASELINE * baseline


def test_controller_is_safe_within_10_cycles_of_plant_loss(fault_run):
    """kill -9 of the plant: the controller counts the missing sensors, holds, and is in safe mode
    (zero thrust, joint damping) no later than 10 cycles after the last sensor set it received,
    and stays safe while the plant is dead."""
    ev, log, out = fault_run
    st = log["MIC_CONTROLLER_STATUS"]
    first, _ = _split_controllers(st)
    t = st.log_utime[first] * 1e-6
    mode = st["mode"][first]
    cyc = st["cycle"][first]
    fresh = st["sensor_plant_utime"][first] >= 0
    before = (t > ev["plant_kill"] - 1.0) & (t <= ev["plant_kill"])
    assert (mode[before] == MODE_RUN).mean() > 0.8, (
        "the loop was not running in the second before the kill (real time too slow here?): "
        f"modes {np.bincount(mode[before], minlength=4)}")
    k_last = np.flatnonzero(fresh & (t <= ev["plant_kill"] + 0.1))[-1]
    dead = np.flatnonzero((np.arange(len(t)) > k_last) & (t < ev["plant_restart"]))
    safe = dead[mode[dead] == MODE_SAFE]
    assert len(safe), "controller never went safe after the plant was killed"
    cycles = int(cyc[safe[0]] - cyc[k_last])
    print(f"plant lost: last sensor set at cycle {cyc[k_last]}, safe {cycles} cycles later")
    assert cycles <= SAFE_WITHIN_CYCLES
    assert np.all(mode[dead[dead >= safe[0]]] == MODE_SAFE), "left safe mode while the plant was dead"
    assert st["mode_reason"][first][safe[0]] in LOSS_REASONS
    cmd = st["base_force_cmd_N"][first][safe[0]]
    assert np.all(cmd == 0.0), f"safe mode must command zero thrust, got {cmd}"


def test_loop_resumes_after_plant_restart(fault_run):
    """The restarted plant answers SYNC again; the controller returns to mode run."""
    ev, log, _ = fault_run
    st = log["MIC_CONTROLLER_STATUS"]
    first, _ = _split_controllers(st)
    t = st.log_utime[first] * 1e-6
    _assert_resumed(st, first, (t > ev["plant_ready"]) & (t < ev["controller_kill"]), _baseline_run_share(ev, st),
                    "after the plant restart")


def test_plant_zeroes_actuators_after_controller_loss(fault_run):
    """kill -9 of the controller: the plant's watchdog zeroes every actuator once no command came
    for plant.command_timeout_s (20 ms of plant time), keeps them zero, and says so
    (CommandTimeout in its heartbeat). Judged on the plant's own clock (ground truth utime), so a
    plant lagging the wall clock under load does not blur it."""
    ev, log, _ = fault_run
    from mic_sffr.scenario.scenario import load
    timeout = load(str(SCENARIO)).plant.command_timeout_s
    truth = log["MIC_PLANT_TRUTH"]
    tw = truth.log_utime * 1e-6
    tp = truth["utime"] * 1e-6                        # plant time
    # the plant's last SYNC-driven sample before the kill: the controller's last sign of life
    alive = np.flatnonzero((tw < ev["controller_kill"]) & (truth["sync_cycle"] >= 0) & (tw > ev["plant_ready"]))
    assert len(alive), "no ground truth from the second plant before the controller was killed"
    k_alive = alive[-1]
    while k_alive + 1 < len(tp) and truth["sync_cycle"][k_alive + 1] != truth["sync_cycle"][k_alive]:
        k_alive += 1                                    # SYNCs still in flight at the kill
    after = np.flatnonzero((np.arange(len(tp)) > k_alive) & (tw < ev["controller_restart"]))
    tripped = after[truth["watchdog_tripped"][after]]
    assert len(tripped), "the watchdog never tripped while the controller was dead"
    delay = tp[tripped[0]] - tp[k_alive]
    print(f"controller lost: watchdog tripped {delay * 1e3:.1f} ms (plant time) after the last SYNC")
    # + up to one control period from the last SYNC to its command, + two no-SYNC truth periods
    assert delay <= timeout + 1.0 / RATE_HZ + 2 * 0.010 + 0.002
    rest = after[after >= tripped[0]]
    applied = np.concatenate([truth["base_force_applied_N"][rest], truth["base_torque_applied_Nm"][rest, None],
                              truth["joint_torque_applied_Nm"][rest]], axis=1)
    assert np.all(applied == 0.0) and np.all(truth["watchdog_tripped"][rest])
    health = log["MIC_HEALTH_PLANT"]
    th = health.log_utime * 1e-6
    late = (th > ev["controller_kill"] + 0.3) & (th < ev["controller_restart"])
    assert late.any(), "no plant heartbeat while the controller was dead"
    assert np.all(health["fault_bits"][late] & COMMAND_TIMEOUT_BIT), "CommandTimeout not reported"


def test_loop_resumes_after_controller_restart(fault_run):
    """The restarted controller starts at cycle 0, reaches mode run, and its commands are applied."""
    ev, log, _ = fault_run
    st = log["MIC_CONTROLLER_STATUS"]
    _, second = _split_controllers(st)
    t = st.log_utime[second] * 1e-6
    assert st["cycle"][second][0] == 0
    _assert_resumed(st, second, t < ev["stop"], _baseline_run_share(ev, st), "after the controller restart")
    truth = log["MIC_PLANT_TRUTH"]
    tt = truth.log_utime * 1e-6
    # up to the stop: the controller is stopped first, and the plant then rightly trips its watchdog
    late = (tt > ev["controller_restart"] + 1.0) & (tt < ev["stop"])
    assert late.any() and not np.any(truth["watchdog_tripped"][late][-100:])
    assert np.any(truth["joint_torque_applied_Nm"][late] != 0.0)


def test_peers_are_seen_alive_between_heartbeats_at_200_hz(fault_run):
    """Heartbeats go out every GenMsgCycleTime (100 ms) of node time at any control rate, so a live
    peer is never reported lost by the 3 x 100 ms timeout: while both nodes run (the first phase,
    1 s after the controller started until the plant's kill), every MIC_HEALTH_CONTROLLER record
    carries the plant's state (peer_state != -1) and a heartbeat age below 300 ms. (With heartbeats
    every 100 cycles, at 200 Hz they were 500 ms apart and the plant flickered 'lost'.)"""
    ev, log, out = fault_run
    h = log["MIC_HEALTH_CONTROLLER"]
    t = h.log_utime * 1e-6
    both = (t > ev["controller1_start"] + 1.0) & (t < ev["plant_kill"] - 0.05)
    assert both.sum() >= 10, f"only {both.sum()} controller health records while both ran"
    assert (h["peer_state"][both] != -1).all(), h["peer_state"][both]
    assert (h["peer_heartbeat_age_s"][both] < 0.3).all(), h["peer_heartbeat_age_s"][both]
