"""Scenario files: merge semantics, the schema's errors (file + dotted key), derived geometry."""
import math
import subprocess
import sys

from pathlib import Path

import pytest

from mic_sffr.scenario import scenario
from mic_sffr.scenario.scenario import ScenarioError

ROOT = Path(__file__).resolve().parents[2]

CASES = ["base", "fig4_mdes_1", "fig4_mdes_0p5", "fig4_mdes_0p2", "fig5_mdes_0p15", "fig5_mdes_1p0"]


@pytest.mark.parametrize("name", CASES)
def test_every_case_file_validates(name):
    scn = scenario.load(name)
    assert scn.scenario.name == name
    assert scn.n_joints == 5


def test_cases_override_only_what_they_say():
    base, f5 = scenario.load("base"), scenario.load("fig5_mdes_0p15")
    assert f5.controller.desired_mass_kg == 0.15
    assert f5.disturbance.base.enabled and f5.disturbance.arm.enabled
    # tables merge key by key: the rest of [disturbance.base] is inherited
    assert f5.disturbance.base.force_N == base.disturbance.base.force_N
    assert f5.files[-1].endswith("fig5_mdes_0p15.toml") and f5.files[0].endswith("base.toml")
    assert scenario.load("fig4_mdes_1").controller.desired_mass_kg == 1.0   # TOML int accepted


def test_deep_merge_tables_by_key_arrays_whole():
    parent = {"a": {"x": 1, "y": [1, 2, 3]}, "t": [{"k": 1}, {"k": 2}]}
    child = {"a": {"y": [9]}, "t": [{"k": 5}]}
    out = scenario.deep_merge(parent, child)
    assert out == {"a": {"x": 1, "y": [9]}, "t": [{"k": 5}]}
    assert parent["a"]["y"] == [1, 2, 3]          # inputs untouched


def test_derived_base_position_puts_system_cm_at_origin():
    d = scenario.load("base").derived
    assert d.base_position_m[0] == pytest.approx(0.0293, abs=5e-5)
    assert d.base_position_m[1] == pytest.approx(-0.0295, abs=5e-5)
    geo = scenario.initial_geometry(scenario.load("base"))
    assert math.hypot(*geo.system_cm) < 1e-12


def test_derived_object_cm_within_5mm_of_paper():
    """Paper: object CM starts at (-0.1791, 0.4) m; the decided mounts give it within 5 mm."""
    d = scenario.load("base").derived
    assert math.hypot(d.object_cm_m[0] + 0.1791, d.object_cm_m[1] - 0.4) < 5e-3


def test_rcc_offset_is_the_tip_to_grasp2_vector_in_the_link_frame():
    scn = scenario.load("base")
    geo = scenario.initial_geometry(scn)
    i = [a.end_effector for a in scn.appendages].index("rcc")
    ox, oy = scn.derived.rcc_offset_link_m
    a = geo.tip_angles[i]
    cx = geo.tips[i][0] + math.cos(a) * ox - math.sin(a) * oy
    cy = geo.tips[i][1] + math.sin(a) * ox + math.cos(a) * oy
    assert (cx, cy) == pytest.approx(geo.grasp2, abs=1e-12)
    assert math.hypot(ox, oy) == pytest.approx(0.29, abs=0.005)     # base.toml comment


ERRORS = [
    # (file body, expected fragment of the message)
    ("[base]\nmasss_kg = 5.0\n", "base.masss_kg: unknown key"),
    ("[rcc]\nstiffness_N_per_m = [1.0, 1.0]\nextra = 1\n", "rcc.extra: unknown key"),
    ("[base]\nmass_g = 50000.0\n", "base.mass_g: wrong unit: expected mass_kg"),
    ("[obstacle]\nx_mm = 3100.0\n", "obstacle.x_mm: wrong unit: expected x_m"),
    ("[base]\nmass_kg = \"fifty\"\n", "base.mass_kg: wrong type"),
    ("[plant]\nseed = 1.5\n", "plant.seed: wrong type"),
    ("[disturbance.base]\nenabled = 1\n", "disturbance.base.enabled: wrong type"),
    ("[base]\nmass_kg = -50.0\n", "base.mass_kg: must be > 0, got -50.0"),
    ("[object]\ninertia_kgm2 = 0.0\n", "object.inertia_kgm2: must be > 0"),
    ("[base]\ninertia_kgm2 = -1.0\n", "base.inertia_kgm2: must be > 0"),
    ("[rcc]\nstiffness_N_per_m = [1200.0, 0.0]\n", "rcc.stiffness_N_per_m[1]: must be > 0"),
    ("[obstacle]\nstiffness_N_per_m = -1.0\n", "obstacle.stiffness_N_per_m: must be > 0"),
    ("[base]\nthrust_limit_N = [100.0, 0.0]\n", "base.thrust_limit_N[1]: must be > 0"),
    ("[plant]\nphysics_rate_Hz = 0.0\n", "plant.physics_rate_Hz: must be > 0"),
    ("[base]\nthrust_limit_N = [100.0]\n", "base.thrust_limit_N: must have 2 elements, got 1"),
    ("[sensors.joint_angle]\nquantum = [0.0, 0.0]\n", "sensors.joint_angle.quantum: must have 5"),
    ("[disturbance.arm]\nappendage = \"arm7\"\n", "disturbance.arm.appendage: no appendage named"),
]


@pytest.mark.parametrize("body,fragment", ERRORS)
def test_schema_error_names_file_and_key(write_scenario, body, fragment):
    p = write_scenario(body)
    with pytest.raises(ScenarioError) as e:
        scenario.load(p)
    msg = str(e.value)
    assert fragment in msg
    assert msg.split(": ")[0].endswith("x.toml")       # the file that set the key


def test_missing_key_names_the_key(write_scenario):
    text = (ROOT / "scenarios" / "base.toml").read_text().replace("torque_limit_Nm = 20.0", "")
    p = write_scenario(text, extends=False)
    with pytest.raises(ScenarioError, match=r"x\.toml: base\.torque_limit_Nm: missing key"):
        scenario.load(p)


def test_array_of_tables_is_replaced_whole(write_scenario):
    """A derived file's [[appendage]] replaces the parent's array: with one entry the others
    (and their keys) are gone, so the pivot/rcc arms are missing."""
    p = write_scenario('[[appendage]]\nname = "arm1"\n')
    with pytest.raises(ScenarioError, match=r"appendage\[0\]\.role: missing key"):
        scenario.load(p)


def test_negative_link_mass_dotted_index(write_scenario):
    text = (ROOT / "scenarios" / "base.toml").read_text().replace(
        "link_mass_kg = [4.0, 3.0]\nlink_inertia_kgm2 = [0.5, 0.25]\njoint_torque_limit_Nm = [70.0, 70.0]\n"
        "initial_joint_angle_rad = [1.0, 2.5]",
        "link_mass_kg = [-4, 3.0]\nlink_inertia_kgm2 = [0.5, 0.25]\njoint_torque_limit_Nm = [70.0, 70.0]\n"
        "initial_joint_angle_rad = [1.0, 2.5]")
    p = write_scenario(text, extends=False)
    with pytest.raises(ScenarioError, match=r"x\.toml: appendage\[1\]\.link_mass_kg\[0\]: must be > 0, got -4$"):
        scenario.load(p)


def test_extends_cycle_and_missing_parent(tmp_path):
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text('extends = "b.toml"\n')
    b.write_text('extends = "a.toml"\n')
    with pytest.raises(ScenarioError, match="cycle"):
        scenario.load(a)
    c = tmp_path / "c.toml"
    c.write_text('extends = "nope.toml"\n')
    with pytest.raises(ScenarioError, match="c.toml: extends: no such file"):
        scenario.load(c)


@pytest.mark.parametrize("body,fragment", [
    ("[base]\nmass_kg = -1.0\n", "base.mass_kg: must be > 0"),
    ("[base]\nmass_g = 1.0\n", "base.mass_g: wrong unit"),
    ("[obstacle]\nwall = 1.0\n", "obstacle.wall: unknown key"),
    ("[object]\ninertia_kgm2 = \"big\"\n", "object.inertia_kgm2: wrong type"),
])
def test_cli_exits_2_with_one_line_naming_the_key(write_scenario, body, fragment):
    p = write_scenario(body)
    r = subprocess.run([sys.executable, "-m", "mic_sffr.plant", "describe", "--scenario", str(p)],
                       cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0] and "x.toml" in lines[0]


def test_cli_missing_key_exits_2(write_scenario):
    text = (ROOT / "scenarios" / "base.toml").read_text().replace("seed = 1 ", "")
    p = write_scenario(text, extends=False)
    r = subprocess.run([sys.executable, "-m", "mic_sffr.plant", "describe", "--scenario", str(p)],
                       cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "plant.seed: missing key" in r.stderr


def test_cli_describe_json_initial_state():
    import json
    r = subprocess.run([sys.executable, "-m", "mic_sffr.plant", "describe", "--scenario", "fig5_mdes_0p15"],
                       cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    j = json.loads(r.stdout)
    s = j["initial_state"]
    assert math.hypot(*s["system_cm_m"]) < 1e-12
    assert math.hypot(*s["rcc_deflection_m"]) < 1e-12
    assert set(s["bodies_cm_m"]) == {"base", "arm1_link1", "arm1_link2", "arm2_link1",
                                     "arm2_link2", "antenna_link1", "object"}
    assert s["grasp_points_m"]["grasp1"] == s["end_effector_points_m"]["arm1"]
    assert j["scenario"]["controller"]["desired_mass_kg"] == 0.15


@pytest.mark.parametrize("cmd", [["--help"], ["describe", "--help"], ["simulate", "--help"]])
def test_cli_help(cmd):
    r = subprocess.run([sys.executable, "-m", "mic_sffr.plant", *cmd], cwd=ROOT, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0 and "usage:" in r.stdout


def test_cli_simulate_writes_csv(tmp_path):
    out = tmp_path / "o.csv"
    r = subprocess.run([sys.executable, "-m", "mic_sffr.plant", "simulate", "--scenario", "base",
                        "--duration", "0.05", "--out", str(out), "--command", "500", "0", "0",
                        "0", "0", "0", "0", "0"], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "real-time factor" in r.stderr
    import json
    assert json.loads(r.stdout)["command_applied"][0] == 100.0          # clipped
    assert len(out.read_text().splitlines()) == 1 + 5
