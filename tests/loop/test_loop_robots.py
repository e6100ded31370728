"""Robots beyond the paper's on their own bus (docs/robots.md): the scenario's robot gets its DBC
(python -m mic_sffr.plant dbc), the controller and plant built against it (mic_sffr/stack/robot_build.py), and
the two run as separate processes over the bus.

two_arm_fig4 is the paper's free-flyer without its antenna (4 joints): with every limit lifted
the free response before the contact must be the designed impedance, omega_n = sqrt(Kp / M_des)
and zeta = Kd / (2 sqrt(Kp M_des)), on the object and on every task coordinate the robot has."""
from __future__ import annotations

import json
import math
import subprocess

import can
import cantools
import numpy as np

from mic_sffr.scenario import scenario as sc

from .conftest import CONTROLLER

SCENARIO = "two_arm_fig4"


def test_the_paper_build_refuses_a_robot_with_other_counts_naming_both():
    """The main build speaks mic.dbc (5 joints): the 4-joint robot is refused at start-up, before
    any bus is opened, with both counts (frames.hpp check_fits_bus)."""
    r = subprocess.run([str(CONTROLLER), "--scenario", str(sc.resolve_path(SCENARIO)), "--duration", "0.01",
                        "--bus", "socketcan:mic_none0"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert "carries 5 joints and 2 end-effector force sensors" in r.stderr, r.stderr
    assert "the scenario has 4 joints and 2 end-effectors" in r.stderr, r.stderr


def test_a_four_joint_robot_runs_on_its_own_bus_with_the_designed_impedance(stack, tmp_path):
    run = stack(SCENARIO, "lockstep", 2.5, tmp_path / "run", plots=True)
    scn = sc.load(SCENARIO)
    c = scn.controller
    wn = math.sqrt(c.stiffness_N_per_m / c.desired_mass_kg)
    zeta = c.damping_Ns_per_m / (2.0 * math.sqrt(c.stiffness_N_per_m * c.desired_mass_kg))

    # the bus of the run is the robot's: SENSOR_ARMS and CMD_ACTUATORS carry its 4 joints
    db = cantools.database.load_file(str(run / "bus.dbc"), strict=True)
    arms = db.get_message_by_name("SENSOR_ARMS")
    assert [s.name for s in arms.signals if s.name.startswith("Th")] == ["Th11_rad", "Th12_rad", "Th21_rad",
                                                                        "Th22_rad"]
    cmd = db.get_message_by_name("CMD_ACTUATORS")
    seen = {arms.frame_id: 0, cmd.frame_id: 0}
    for m in can.CanutilsLogReader(str(run / "bus.log")):
        if m.arbitration_id in seen:
            seen[m.arbitration_id] += 1
            assert len(m.data) == db.get_message_by_frame_id(m.arbitration_id).length
    assert min(seen.values()) >= 2400, seen   # one of each per cycle, 2500 cycles

    s = json.loads((run / "summary.json").read_text())
    assert set(s["modes"]) == {"RUN"}, s["modes"]   # in run throughout
    fits = s["impedance_fit"]
    names = ["object_x", "object_y", "x0", "y0", "xE1", "yE1", "xE2", "yE2"]
    assert "phi3" not in fits, "no antenna, no antenna coordinate"
    for n in names:
        f = fits[n]
        assert f["failed"] is None, (n, f)
        assert abs(f["omega_n_rad_per_s"] / wn - 1) < 0.05 and abs(f["zeta"] / zeta - 1) < 0.05, (n, f, wn, zeta)

    # the telemetry is sized by the robot: the truth holds its 7 coordinates, the status its 7 task
    # coordinates, 4 joint torques and 2 end-effectors (lcm_types/: n_q, n_task, n_joints, n_ee)
    from mic_sffr.telemetry import lcmlog
    log = lcmlog.read(run / "telemetry.lcmlog", ["MIC_PLANT_TRUTH", "MIC_CONTROLLER_STATUS"])
    q = np.asarray(log["MIC_PLANT_TRUTH"]["q"])
    assert q.shape[1] == 7 and np.isfinite(q).all() and (log["MIC_PLANT_TRUTH"]["n_q"] == 7).all()
    st = log["MIC_CONTROLLER_STATUS"]
    assert st["task_error"].shape[1:] == (7,) and st["joint_torque_cmd_Nm"].shape[1:] == (4,)
    assert st["ee_force_measured_N"].shape[1:] == (2, 2)

    # make robots (mic_sffr/experiments/robots_report.py) reads this run as its record says: the bus from its
    # bus.dbc, each fit's deviation the summary's fit against the designed impedance
    from mic_sffr.experiments import robots_report as rr
    row = rr.robot_row(SCENARIO, run)
    assert (row["joints"], row["end_effectors"], row["own_bus"], row["rate_hz"]) == (4, 2, True, 1000.0)
    assert (row["sensor_arms_bytes"], row["cmd_bytes"]) == (64, 48)
    f, g = row["fits"]["object_x"], fits["object_x"]
    assert f["d_omega"] == g["omega_n_rad_per_s"] / wn - 1 and f["d_zeta"] == g["zeta"] / zeta - 1 and f["holds"]
    assert "phi3" not in row["fits"] and row["eq27"] is None   # 2.5 s: no contact yet
    text = rr.markdown([row], {SCENARIO: "four joints"})
    assert f"| [{SCENARIO}]({SCENARIO}/errors.png) | four joints | 4, 2 | own (64 B, 48 B) | 1000 Hz |" in text


def _designed(scn):
    c = scn.controller
    return (math.sqrt(c.stiffness_N_per_m / c.desired_mass_kg),
            c.damping_Ns_per_m / (2.0 * math.sqrt(c.stiffness_N_per_m * c.desired_mass_kg)))


def test_the_cepheus_testbed_unsaturated_shows_the_designed_impedance(stack, tmp_path):
    """cepheus_reach_unsat: NTUA Cepheus's published parameters (each cited in cepheus_reach.toml)
    at the testbed's 200 Hz, limits lifted. The maneuver moves along x only, so the x coordinates
    of the object, the base and both end-effectors carry the free response before the contact."""
    run = stack("cepheus_reach_unsat", "lockstep", 2.0, tmp_path / "run", plots=True)
    wn, zeta = _designed(sc.load("cepheus_reach_unsat"))
    s = json.loads((run / "summary.json").read_text())
    assert s["cycles"]["cycles"] == 400 and set(s["modes"]) == {"RUN"}, (s["cycles"], s["modes"])   # 200 Hz
    for n in ("object_x", "x0", "xE1", "xE2"):
        f = s["impedance_fit"][n]
        assert f["failed"] is None, (n, f)
        assert abs(f["omega_n_rad_per_s"] / wn - 1) < 0.05 and abs(f["zeta"] / zeta - 1) < 0.05, (n, f, wn, zeta)


def test_the_cepheus_testbed_with_its_thrusters_saturates_in_contact(stack, tmp_path):
    """cepheus_reach: with the 0.87 N thrusters the base cannot give the ~2.2 N that Kp e asks at
    the wall, so in contact the thrust sits at its limit (the saturated reading), while the law
    stays in run (no supervisor bound trips)."""
    run = stack("cepheus_reach", "lockstep", 6.0, tmp_path / "run", plots=True)
    scn = sc.load("cepheus_reach")
    s = json.loads((run / "summary.json").read_text())
    assert set(s["modes"]) == {"RUN"}, s["modes"]
    assert s["contact"]["time_s"] is not None and s["contact"]["axis"] == "x", s["contact"]
    asked = scn.controller.stiffness_N_per_m * s["object_error_m"]["x"]["final"]   # Kp e at the wall
    assert asked > 2 * scn.base.thrust_limit_N[0], asked
    assert s["saturation_share_after_contact"]["thrust"] > 0.9, s["saturation_share_after_contact"]


def test_the_cepheus_urdf_runs_the_same_maneuver(stack, tmp_path):
    """urdf_cepheus_reach takes the robot from robots/cepheus.urdf: the same numbers as
    cepheus_reach's TOML, so over the bus in lockstep every controller status field of every
    cycle and every truth position must be the same (mic_sffr/analysis/compare_runs.py)."""
    from mic_sffr.analysis import compare_runs
    a = stack("cepheus_reach", "lockstep", 2.0, tmp_path / "toml")
    b = stack("urdf_cepheus_reach", "lockstep", 2.0, tmp_path / "urdf")
    r = compare_runs.compare(a, b, tmp_path / "cmp")
    assert r["status"]["identical"] and r["truth"]["identical"], r
    assert r["truth"]["paired"] >= 400



def test_one_arm_and_a_reaction_wheel_the_wheel_holds_the_attitude(stack, tmp_path):
    """cepheus_wheel_unsat: one 2-joint arm holds the payload by its pivot alone (one end-effector,
    no RCC) and the base's reaction wheel takes the whole attitude torque (law.hpp
    allocate_to_wheels): over the bus, the thrusters' torque command is 0 in every run cycle while
    the wheel's motor works, the base's attitude stays within 1 mrad, and the x coordinates of the
    payload, the base and the end-effector show the designed impedance before the contact."""
    run = stack("cepheus_wheel_unsat", "lockstep", 2.0, tmp_path / "run", plots=True)
    scn = sc.load("cepheus_wheel_unsat")
    wn, zeta = _designed(scn)
    db = cantools.database.load_file(str(run / "bus.dbc"), strict=True)
    arms = db.get_message_by_name("SENSOR_ARMS")
    assert [s.name for s in arms.signals if s.name.startswith(("Th", "Ee"))] == [
        "Th11_rad", "Th12_rad", "Th21_rad", "Ee1Fx_N", "Ee1Fy_N", "Ee1Nz_Nm"]
    assert arms.get_signal_by_name("DTh21_rad_per_s").scale == 1e-3   # the wheel's coarser rate scale

    s = json.loads((run / "summary.json").read_text())
    assert s["cycles"]["cycles"] == 400 and set(s["modes"]) == {"RUN"}, (s["cycles"], s["modes"])
    from mic_sffr.analysis import run_analysis as ra
    from mic_sffr.telemetry import lcmlog
    rd = ra.extract(lcmlog.read(run / "telemetry.lcmlog"))
    run_cycles = rd.mode == 1
    assert run_cycles.sum() >= 390
    assert np.all(rd.cmd["base_torque_Nm"][run_cycles] == 0.0), "the thrusters kept some attitude torque"
    wheel = rd.cmd["joint_torque_Nm"][run_cycles, 2]
    assert np.abs(wheel).max() > 1e-3, "the wheel's motor did nothing"
    assert rd.cmd["joint_torque_Nm"].shape[1] == 3                 # the telemetry has the robot's 3 joints
    assert rd.truth["ee_force_true_N"].shape[1:] == (1, 2)          # and its one end-effector
    assert np.abs(rd.truth["q"][:, 2]).max() < 1e-3                 # psi0 [rad]
    assert ra.task_names(run) == ("x0", "y0", "psi0", "xE1", "yE1", "rw2")
    fits = s["impedance_fit"]
    assert "rw2" not in fits and "xE2" not in fits, list(fits)
    for n in ("object_x", "x0", "xE1"):
        f = fits[n]
        assert f["failed"] is None, (n, f)
        assert abs(f["omega_n_rad_per_s"] / wn - 1) < 0.05 and abs(f["zeta"] / zeta - 1) < 0.05, (n, f, wn, zeta)
    # make robots' wheel table reads the same from the run
    from mic_sffr.experiments import robots_report as rr
    (w,) = rr.robot_row("cepheus_wheel_unsat", run)["wheels"]
    assert w["base_torque_zero_share"] == 1.0 and w["run_cycles"] == int(run_cycles.sum())
    assert w["wheel_torque_max_Nm"] == np.abs(wheel).max() and w["psi0_max_rad"] < 1e-3
    assert "| cepheus_wheel_unsat | wheel | 100.0 % of" in rr.markdown([rr.robot_row("cepheus_wheel_unsat", run)], {})
