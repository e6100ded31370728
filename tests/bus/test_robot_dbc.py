"""The bus of a robot (mic_sffr/bus/robot_dbc.py): mic.dbc's layout rule applied to the robot's
joints and end-effectors. For the paper's robot it must give mic.dbc itself, signal for signal;
for another robot a DBC that both the firmware generator and the Python database accept, with
every signal where the rule puts it; a robot whose frame would not fit CAN FD is refused."""
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from mic_sffr.scenario import scenario as sc
from mic_sffr.bus import Database
from mic_sffr.bus.database import DatabaseError
from mic_sffr.bus.robot_dbc import is_template_layout, robot_database, robot_dbc

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("name", ["fig4_mdes_1", "urdf_fig4_mdes_1", "fig5_mdes_0p15"])
def test_the_paper_robot_gets_mic_dbc_itself(name):
    assert is_template_layout(robot_database(sc.load(name)))


def test_a_four_joint_robot_gets_the_rule_s_layout(tmp_path):
    scn = sc.load("two_arm_fig4")
    path = tmp_path / "robot.dbc"
    path.write_text(robot_dbc(scn))
    db = Database(path)      # the Python database's layout rules (E2E fields, freshness, MAC last)
    assert not is_template_layout(db.db)
    arms, cmd = db.spec("SENSOR_ARMS").message, db.spec("CMD_ACTUATORS").message
    # 64 header bits, then 24-bit signals back to back; MAC in the last 8 bytes of the smallest FD length
    data = [s for s in arms.signals if s.start >= 64 and s.name != "SecOcMac"]
    assert [s.name for s in data] == ["Th11_rad", "Th12_rad", "Th21_rad", "Th22_rad", "DTh11_rad_per_s",
                                      "DTh12_rad_per_s", "DTh21_rad_per_s", "DTh22_rad_per_s", "Ee1Fx_N",
                                      "Ee1Fy_N", "Ee1Nz_Nm", "Ee2Fx_N", "Ee2Fy_N", "Ee2Nz_Nm"]
    assert [s.start for s in data] == [64 + 24 * i for i in range(14)]
    assert arms.length == 64 and arms.get_signal_by_name("SecOcMac").start == 8 * 56   # 8 + 42 + 8 = 58 -> 64
    assert cmd.length == 48 and cmd.get_signal_by_name("SecOcMac").start == 8 * 40     # 8 + 21 + 8 = 37 -> 48
    assert db.fields("CMD_ACTUATORS")["joint_torque"] == ["TauTh11_Nm", "TauTh12_Nm", "TauTh21_Nm", "TauTh22_Nm"]
    # scaling and ranges are the template's (mic.dbc's Th11_rad, Ee1Nz_Nm)
    tmpl = Database().spec("SENSOR_ARMS").message
    for a, b in (("Th22_rad", "Th11_rad"), ("Ee2Nz_Nm", "Ee1Nz_Nm")):
        sa, sb = arms.get_signal_by_name(a), tmpl.get_signal_by_name(b)
        assert (sa.scale, sa.minimum, sa.maximum, sa.unit) == (sb.scale, sb.minimum, sb.maximum, sb.unit)
    # and the firmware's generator accepts it, counting 4 joints and 2 end-effectors
    out = tmp_path / "mic_can_db.hpp"
    r = subprocess.run([sys.executable, str(ROOT / "firmware" / "can" / "gen_db_header.py"), str(path), str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    hdr = out.read_text()
    assert "inline constexpr int joint_angle = 4;" in hdr and "inline constexpr int ee_force = 6;" in hdr


def test_a_robot_too_big_for_one_frame_is_refused_naming_frame_and_counts():
    apps = [SimpleNamespace(name=f"arm{i}", n_links=3, role="manipulator", end_effector="pivot" if i == 0 else "rcc"
                            if i == 1 else "none") for i in range(4)]
    scn = SimpleNamespace(scenario=SimpleNamespace(name="big"), appendages=apps)
    with pytest.raises(DatabaseError) as e:
        robot_database(scn)
    msg = str(e.value)
    assert "scenario big: SENSOR_ARMS would need 106 bytes (30 signals" in msg, msg
