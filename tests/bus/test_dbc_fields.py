"""The DBC's MicField attribute (which controller quantity a signal carries) and the
generator's rules on it (firmware/can/gen_db_header.py): every group is indexed 0..n-1
once, every data signal of a frame that has MicField signals has one, and a DBC that
breaks a rule stops the build with a message naming the frame and the signal."""
import re
import subprocess
import sys
from pathlib import Path

import cantools
import pytest

ROOT = Path(__file__).resolve().parents[2]
DBC = ROOT / "firmware" / "can" / "mic.dbc"
GEN = ROOT / "firmware" / "can" / "gen_db_header.py"


def generate(tmp_path, text):
    dbc = tmp_path / "mic.dbc"
    dbc.write_text(text)
    out = tmp_path / "mic_can_db.hpp"
    r = subprocess.run([sys.executable, str(GEN), str(dbc), str(out)], capture_output=True, text=True)
    return r, (out.read_text() if out.exists() else "")


def test_field_counts_are_the_dbc_signals_of_each_group(tmp_path):
    """field_count::G is the number of signals whose MicField names G, read independently with cantools."""
    r, hdr = generate(tmp_path, DBC.read_text())
    assert r.returncode == 0, r.stderr
    counts = {}
    for m in cantools.database.load_file(str(DBC)).messages:
        for s in m.signals:
            a = s.dbc.attributes.get("MicField") if s.dbc else None
            if a is not None and a.value:
                counts[a.value.split()[0]] = counts.get(a.value.split()[0], 0) + 1
    got = dict(re.findall(r"inline constexpr int (\w+) = (\d+);", hdr.split("namespace field_count {")[1]))
    assert {k: int(v) for k, v in got.items()} == counts
    # the paper's robot: 5 joints in q order, 2 end-effector force sensors of 3 components
    assert counts["joint_angle"] == counts["joint_rate"] == counts["joint_torque"] == 5
    assert counts["ee_force"] == 6 and counts["fault_bit"] == 8
    assert "kIndexTh31_rad = 4;" in hdr and "kIndexEe2Nz_Nm = 5;" in hdr


@pytest.mark.parametrize("edit, message", [
    (('BA_ "MicField" SG_ 385 Th22_rad "joint_angle 3";\n', ""),
     "frame SENSOR_ARMS (0x181): signal(s) Th22_rad: no MicField"),
    (('"joint_angle 3"', '"joint_angle 2"'),
     "frame SENSOR_ARMS (0x181): signal Th22_rad: MicField 'joint_angle 2' is also signal SENSOR_ARMS.Th21_rad's"),
    (('"joint_torque 4"', '"joint_torque 5"'),
     "MicField group joint_torque: no signal has index 4"),
    (('"fault_bit 7"', '"fault_bit seven"'),
     "frame HB_CONTROLLER (0x701): signal TelemetryDropped: MicField 'fault_bit seven' must be 'GROUP INDEX'"),
])
def test_a_broken_field_rule_stops_the_build_naming_frame_and_signal(tmp_path, edit, message):
    text = DBC.read_text()
    assert edit[0] in text
    r, _ = generate(tmp_path, text.replace(edit[0], edit[1], 1))
    assert r.returncode != 0
    assert message in r.stderr, r.stderr


def test_python_reads_the_same_table_in_index_order():
    """mic_sffr.bus Database.fields: each group's signals in MicField index order (what the
    ARM replay's measurement file and the controller's Measurements are laid out by)."""
    from mic_sffr.bus import load_database
    db = load_database()
    arms = db.fields("SENSOR_ARMS")
    assert arms["joint_angle"] == ["Th11_rad", "Th12_rad", "Th21_rad", "Th22_rad", "Th31_rad"]
    assert arms["ee_force"][3:] == ["Ee2Fx_N", "Ee2Fy_N", "Ee2Nz_Nm"]
    assert db.fields("CMD_ACTUATORS")["base_torque"] == ["BaseTau_Nm"]
    assert db.fields("HB_CONTROLLER")["fault_bit"][7] == "TelemetryDropped"
    assert db.fields("SYNC") == {}
