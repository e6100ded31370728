"""mic_controller end to end against the stand-in plant (tests/app/fake_plant.py)
over python-can's udp_multicast, inside a private network namespace. Each test
names the contract rule (docs/cycle-contract.md) it checks:
  - lockstep: one SYNC per cycle, Cycle +1 without gaps, one CMD_ACTUATORS per
    SYNC with the same Cycle, heartbeats on k % 100 == 0, mode RUN once the
    first sensor set arrived; telemetry: one status and one timing record per
    cycle, health with every heartbeat;
  - missing sensor sets are counted, hold -> safe -> recovery, stale frames
    counted; the heartbeat's fault bits are latched between heartbeats;
  - start-up errors: exit 2 with one line naming what is wrong;
  - SIGTERM: clean stop, summary line, exit 130.
"""
from __future__ import annotations

import json
import subprocess

import pytest
from pathlib import Path

from mic_sffr.telemetry import telemetry_types

REPO = Path(__file__).resolve().parents[2]

SCENARIO = "scenarios/fig4_mdes_1.toml"


def summary_of(stdout: str) -> dict:
    lines = [l for l in stdout.splitlines() if l.startswith("summary ")]
    assert len(lines) == 1, stdout[-2000:]
    return json.loads(lines[0][len("summary "):])


def closed_loop(netns, build, tmp_path, ctl_args: str, plant_args: str = "", timeout: float = 120.0):
    """Fake plant + controller in one namespace; returns (rc, controller stdout, plant summary, stderr)."""
    exe = build / "app" / "mic_controller"
    script = f"""
      .venv/bin/python tests/app/fake_plant.py --bus udp --idle-exit-s 1.5 --out {tmp_path}/plant.json {plant_args} \
          > {tmp_path}/plant.out 2> {tmp_path}/plant.err &
      FP=$!
      for i in $(seq 100); do grep -q ready {tmp_path}/plant.err && break; sleep 0.1; done
      set +e
      {exe} --scenario {SCENARIO} --bus udp {ctl_args} > {tmp_path}/ctl.out 2> {tmp_path}/ctl.err
      echo $? > {tmp_path}/ctl.rc
      wait $FP
    """
    r = netns(script, timeout=timeout)
    assert r.returncode == 0, r.stderr[-2000:]
    rc = int((tmp_path / "ctl.rc").read_text())
    plant = json.loads((tmp_path / "plant.json").read_text())
    return rc, (tmp_path / "ctl.out").read_text(), plant, (tmp_path / "ctl.err").read_text()


def test_lockstep_cycle_frames_heartbeats_and_telemetry_counts(netns, build, tmp_path):
    from mic_sffr.telemetry.lcmlog import read
    log = tmp_path / "telemetry.lcmlog"
    rc, out, plant, err = closed_loop(
        netns, build, tmp_path, f"--mode lockstep --duration 2 --lcm-url 'file://{log}?mode=w'")
    assert rc == 0, err
    s = summary_of(out)
    # Bus, as the plant saw it.
    assert plant["syncs"] == 2000 and plant["first_cycle"] == 0 and plant["last_cycle"] == 1999
    assert plant["sync_gaps"] == 0, "SYNC Cycle +1 per cycle"
    assert plant["commands"] == 2000 and plant["command_cycle_mismatch"] == 0 and plant["missing_commands"] == 0
    assert plant["lockstep_bits"] == [1] and plant["periods_s"] == [0.001]
    assert plant["sync_modes"] == {"0": 1, "1": 1999}, "INIT on the first SYNC, RUN from the first sensor set"
    assert plant["rejected"] == {}, "every controller frame passes the plant's E2E check"
    hbs = plant["hb_controller"]
    assert [h["sync"] for h in hbs] == list(range(0, 2000, 100)), "HB_CONTROLLER on k % 100 == 0"
    assert all(h["State"] == 1 and h["SensorMissing"] == 0 and h["E2eRejects"] == 0 for h in hbs)
    # The controller's own account.
    assert s["cycles"] == 2000 and s["final_mode"] == "run" and s["sensor_timeouts"] == 0
    assert s["e2e"]["ok"] == 2 * 2000 + 20 and s["stale_frames"] == 0
    assert s["plant_heartbeats"] == 20 and s["plant_lost"] is False
    assert s["controller_time_s"] == pytest.approx(2.0)
    # Telemetry: one status + one timing record per cycle, a health record per heartbeat (+ STOPPED).
    lg = read(str(log))
    st, tt, hh = lg["MIC_CONTROLLER_STATUS"], lg["MIC_TASK_TIMING"], lg["MIC_HEALTH_CONTROLLER"]
    assert st.n == 2000 and tt.n == 2000 and hh.n == 21
    assert list(st["cycle"]) == list(range(2000))
    assert list(st["utime"][:3]) == [0, 1000, 2000], "lockstep: utime = k * T"
    assert list(st["sensor_plant_utime"][:3]) == [0, 1000, 2000], "plant time of the sample = k * T"
    states = telemetry_types.node_states()  # DBC NodeState = controller_status_t MODE_*
    assert set(st["mode"][1:]) == {states["RUN"]}
    assert set(tt["sensor_frames_received"]) == {2} and tt["sensor_timeouts_total"][-1] == 0
    assert tt["e2e_crc_errors_total"][-1] == 0 and tt["telemetry_overflows_total"][-1] == 0
    assert (tt["sync_to_last_sensor_ns"] > 0).all()
    assert hh["state"][-1] == states["STOPPED"], "last health record: STOPPED"


def test_missing_and_stale_sets_hold_safe_recover_and_are_counted(netns, build, tmp_path):
    rc, out, plant, err = closed_loop(
        netns, build, tmp_path, "--mode lockstep --duration 1 --lockstep-timeout-s 0.05 --status-period-s 0",
        "--drop-cycles 500:515 --stale-cycles 800:803")
    assert rc == 0, err
    s = summary_of(out)
    assert s["sensor_timeouts"] == 15 + 3
    assert s["stale_frames"] == 2 * 3, "both sensor frames of each stale cycle"
    assert s["recoveries"] == 1, "15 missed cycles > safe_after_missed_cycles = 10: safe, then recovery"
    # every sent sensor frame but the stale ones, and the heartbeats (not the one of dropped cycle 500)
    assert s["final_mode"] == "run" and s["e2e"]["ok"] == 2 * (1000 - 15) - 2 * 3 + 10 - 1
    assert s["e2e"]["stale"] == 2 * 3 and s["e2e"]["counter_gap"] == 2 * 3, \
        "the frames after the stale ones are accepted, the rejected ones' counters counted as a gap"
    hb = {h["sync"]: h for h in plant["hb_controller"]}
    assert hb[500]["SensorMissing"] == 1 and hb[500]["State"] == 2, "cycle 500 missed: HOLD"
    assert hb[600]["SensorMissing"] == 1 and hb[600]["State"] == 1, "501..514 missed, latched until HB 600"
    assert hb[700]["SensorMissing"] == 0 and hb[700]["SensorStale"] == 0
    assert hb[800]["SensorStale"] == 1 and hb[800]["State"] == 2
    assert plant["commands"] == 1000 and plant["command_cycle_mismatch"] == 0, "a command every cycle, even in safe"


def test_startup_errors_exit_2_with_one_line(build, tmp_path):
    exe = str(build / "app" / "mic_controller")
    cases = [
        ([exe, "--scenario", "scenarios/no_such.toml"], "no_such.toml"),
        ([exe, "--scenario", SCENARIO, "--mode", "fast"], "--mode"),
        ([exe, "--scenario", SCENARIO, "--bus", "nosuchif0"], "nosuchif0"),
    ]
    bad = tmp_path / "bad.toml"
    bad.write_text('extends = "%s/scenarios/base.toml"\n[controller]\ndesired_mass_kg = -1.0\n' % REPO)
    cases.append(([exe, "--scenario", str(bad)], "controller.desired_mass_kg"))
    for argv, needle in cases:
        r = subprocess.run(argv, capture_output=True, text=True, timeout=30)
        assert r.returncode == 2, (argv, r.stdout, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and needle in lines[0], (argv, r.stderr)


def test_lcm_that_cannot_open_exits_2(netns, build):
    r = netns(f"{build}/app/mic_controller --scenario {SCENARIO} --bus udp --lcm-url 'nosuch://x'; echo rc=$?")
    # liblcm prints its own "Error: LCM provider ..." line first; ours is the last one and names the URL.
    last = r.stderr.strip().splitlines()[-1]
    assert "rc=2" in r.stdout and last.startswith("mic_controller: telemetry: cannot open LCM at 'nosuch://x'"), r.stderr


def test_sigterm_stops_cleanly_with_summary_and_130(netns, build, tmp_path):
    exe = build / "app" / "mic_controller"
    r = netns(f"""
      {exe} --scenario {SCENARIO} --bus udp --duration 30 --no-rt > {tmp_path}/ctl.out 2>&1 &
      C=$!; sleep 1.0; kill -TERM $C; wait $C; echo rc=$?""", timeout=60)
    assert "rc=130" in r.stdout, r.stdout + r.stderr
    out = (tmp_path / "ctl.out").read_text()
    s = summary_of(out)
    assert s["end"] == "signal" and 300 < s["cycles"] < 2000
    assert s["sensor_timeouts"] == s["cycles"], "no plant in this namespace: every set missing"
    assert s["final_mode"] == "init", "no sensor set ever arrived: zero commands, never run"
    assert s["plant_lost"] is True
    assert any(l.startswith("status t=") and " mode=init " in l and "plant=lost" in l for l in out.splitlines())
