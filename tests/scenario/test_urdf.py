"""The URDF import (mic_sffr/scenario/urdf.py) and a scenario's ``robot = "x.urdf"`` key.

Properties checked:
- robots/paper.urdf gives scenarios/base.toml's robot number for number, so the URDF-described
  scenario resolves to fig4_mdes_1's keys exactly; robots/cepheus.urdf the same for cepheus_reach;
- the dynamics of the imported tree (the MJCF mic_sffr generates from it) equal MuJoCo's own
  compile of the same URDF: mass matrix H(q) and bias forces C(q, qdot) qdot within 1e-12 at
  random states (joints matched by name, not by position);
- the reading is exact on random trees (1-4 chains of 1-4 joints, random mounts and masses):
  the tables give back the numbers the URDF was written from;
- every departure from the planar form is refused with the file and the element named;
- the scenario rules: the URDF is the one source of its keys, chains are matched by name;
- the controller's loader refuses an unresolved URDF scenario by name and accepts the resolved one.
"""
from __future__ import annotations

import math
import re
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest

from mic_sffr.plant import model as mdl
from mic_sffr.scenario import scenario as sc
from mic_sffr.scenario import urdf

REPO = Path(__file__).resolve().parents[2]
PAPER = REPO / "robots" / "paper.urdf"
ROBOT_KEYS = ("mount_radius_m", "mount_angle_deg", "link_r_m", "link_l_m", "link_mass_kg",
              "link_inertia_kgm2", "joint_torque_limit_Nm")


def test_paper_urdf_gives_base_tomls_robot_exactly():
    rb = urdf.read(PAPER)
    scn = sc.load("fig4_mdes_1")
    assert rb.tables["base"] == {"mass_kg": scn.base.mass_kg, "inertia_kgm2": scn.base.inertia_kgm2}
    assert rb.names == tuple(a.name for a in scn.appendages)
    for t, a in zip(rb.tables["appendage"], scn.appendages):
        for k in ROBOT_KEYS:
            want = getattr(a, k)
            assert (tuple(t[k]) if isinstance(want, tuple) else t[k]) == want, (a.name, k, t[k], want)


#: (the scenario in TOML, its twin with the robot from a URDF, the URDF)
TWINS = [("fig4_mdes_1", "urdf_fig4_mdes_1", PAPER),
         ("cepheus_reach", "urdf_cepheus_reach", REPO / "robots" / "cepheus.urdf")]


@pytest.mark.parametrize("toml_name, urdf_name, path", TWINS, ids=[t[1] for t in TWINS])
def test_the_urdf_scenario_resolves_to_its_toml_twin(toml_name, urdf_name, path):
    a, b = sc.load(toml_name), sc.load(urdf_name)
    ra, rb = dict(a.raw), dict(b.raw)
    assert ra.pop("scenario")["duration_s"] == rb.pop("scenario")["duration_s"]
    assert ra == rb
    assert f"robots/{path.name}" in b.files[-2]


def _urdf_model(path: Path) -> mujoco.MjModel:
    spec = mujoco.MjSpec.from_file(str(path))
    # the planar form's slider links are massless, which MuJoCo refuses for moving bodies; its
    # smallest accepted bound, mjMINVAL = 1e-15 kg (and kg m^2), on every body (the tips too)
    # moves H and C by less than 1e-13 here
    spec.compiler.boundmass = 1e-15
    spec.compiler.boundinertia = 1e-15
    return spec.compile()


@pytest.mark.parametrize("toml_name, urdf_name, path", TWINS, ids=[t[1] for t in TWINS])
def test_imported_dynamics_equal_mujocos_compile_of_the_urdf(toml_name, urdf_name, path):
    scn = sc.load(urdf_name)
    rb = urdf.read(path)
    ours = mdl.build_model(scn, with_object=False, plant=False)
    theirs = _urdf_model(path)
    nv = 3 + sum(a.n_links for a in scn.appendages)
    assert ours.nv == theirs.nv == nv
    qi_ours = mdl.q_indices(ours, scn)
    names = list(rb.base_joints) + [j for a in scn.appendages for j in rb.joints[a.name]]
    qi_theirs = [int(theirs.joint(n).qposadr[0]) for n in names]
    assert [int(theirs.joint(n).dofadr[0]) for n in names] == qi_theirs   # hinges and slides only
    d1, d2 = mujoco.MjData(ours), mujoco.MjData(theirs)
    rng = np.random.default_rng(21)
    worst_h = worst_c = 0.0
    for _ in range(50):
        q = np.concatenate([rng.uniform(-3, 3, 2), rng.uniform(-math.pi, math.pi, nv - 2)])
        qd = rng.uniform(-5, 5, nv)
        for m, d, qi in ((ours, d1, qi_ours), (theirs, d2, qi_theirs)):
            d.qpos[:] = 0
            d.qvel[:] = 0
            d.qpos[qi] = q
            d.qvel[qi] = qd
            mujoco.mj_forward(m, d)
        h1, h2 = np.zeros((nv, nv)), np.zeros((nv, nv))
        mujoco.mj_fullM(ours, d1, h1)                 # MuJoCo 4: (m, d, dst)
        mujoco.mj_fullM(theirs, d2, h2)
        h1, h2 = h1[np.ix_(qi_ours, qi_ours)], h2[np.ix_(qi_theirs, qi_theirs)]
        c1, c2 = d1.qfrc_bias[qi_ours], d2.qfrc_bias[qi_theirs]
        worst_h = max(worst_h, float(np.max(np.abs(h1 - h2))))
        worst_c = max(worst_c, float(np.max(np.abs(c1 - c2))))
        # the states do exercise the velocity terms (C ~ m l qd^2: ~600 N for the paper's robot,
        # ~1 N for the 0.2 kg links of Cepheus)
        assert np.max(np.abs(c1)) > 1e-2
    assert worst_h <= 1e-12, worst_h
    assert worst_c <= 1e-12, worst_c


# ---- random trees: the reading gives back what the URDF was written from ------------------

def _inertial(link, x, mass, izz):
    i = ET.SubElement(link, "inertial")
    ET.SubElement(i, "origin", xyz=f"{x!r} 0 0")
    ET.SubElement(i, "mass", value=repr(mass))
    ET.SubElement(i, "inertia", ixx=repr(izz / 2), iyy=repr(izz / 2), izz=repr(izz), ixy="0", ixz="0", iyz="0")


def _joint(root, name, kind, parent, child, xyz="0 0 0", axis="0 0 1", effort=None):
    j = ET.SubElement(root, "joint", name=name, type=kind)
    ET.SubElement(j, "parent", link=parent)
    ET.SubElement(j, "child", link=child)
    ET.SubElement(j, "origin", xyz=xyz, rpy="0 0 0")
    if kind != "fixed":
        ET.SubElement(j, "axis", xyz=axis)
    if effort is not None:
        ET.SubElement(j, "limit", effort=repr(effort), velocity="1", lower="-3", upper="3")
    return j


def write_tree(path: Path, base: tuple[float, float], chains: list[dict]) -> None:
    """A planar free-flyer URDF from the scenario's numbers (mount polar, r, l, m, I, effort)."""
    root = ET.Element("robot", name="random")
    for n in ("world", "sx", "sy"):
        ET.SubElement(root, "link", name=n)
    _joint(root, "jx", "prismatic", "world", "sx", axis="1 0 0", effort=1.0)
    _joint(root, "jy", "prismatic", "sx", "sy", axis="0 1 0", effort=1.0)
    _joint(root, "jz", "continuous", "sy", "body")
    _inertial(ET.SubElement(root, "link", name="body"), 0.0, *base)
    for c in chains:
        a = math.radians(c["mount_angle_deg"])
        parent, xyz = "body", f"{c['mount_radius_m'] * math.cos(a)!r} {c['mount_radius_m'] * math.sin(a)!r} 0"
        for k in range(len(c["link_r_m"])):
            link = c["name"] if k == 0 else f"{c['name']}_l{k + 1}"
            _inertial(ET.SubElement(root, "link", name=link), c["link_r_m"][k], c["link_mass_kg"][k],
                      c["link_inertia_kgm2"][k])
            _joint(root, f"{c['name']}_j{k + 1}", "revolute", parent, link, xyz=xyz,
                   effort=c["joint_torque_limit_Nm"][k])
            parent, xyz = link, f"{c['link_r_m'][k] + c['link_l_m'][k]!r} 0 0"
        ET.SubElement(root, "link", name=f"{c['name']}_tip")
        _joint(root, f"{c['name']}_tipj", "fixed", parent, f"{c['name']}_tip", xyz=xyz)
    ET.ElementTree(root).write(path)


@pytest.mark.parametrize("seed", range(12))
def test_random_trees_read_back_exactly(tmp_path, seed):
    rng = np.random.default_rng(seed)
    chains = []
    for i in range(int(rng.integers(1, 5))):
        n = int(rng.integers(1, 5))
        chains.append({
            "name": f"c{i}", "mount_radius_m": float(rng.uniform(0.1, 1.0)),
            "mount_angle_deg": float(rng.uniform(-179, 179)),
            "link_r_m": [float(v) for v in rng.uniform(0.05, 0.6, n)],
            "link_l_m": [float(v) for v in rng.uniform(0.05, 0.6, n)],
            "link_mass_kg": [float(v) for v in rng.uniform(0.5, 6, n)],
            "link_inertia_kgm2": [float(v) for v in rng.uniform(0.01, 2, n)],
            "joint_torque_limit_Nm": [float(v) for v in rng.uniform(1, 100, n)]})
    base = (float(rng.uniform(5, 80)), float(rng.uniform(0.2, 20)))
    p = tmp_path / "r.urdf"
    write_tree(p, base, chains)
    rb = urdf.read(p)
    assert rb.tables["base"]["mass_kg"] == base[0]
    assert rb.tables["base"]["inertia_kgm2"] == pytest.approx(base[1], rel=1e-12)
    assert rb.names == tuple(c["name"] for c in chains)
    for got, want in zip(rb.tables["appendage"], chains):
        for k in ROBOT_KEYS:
            assert np.allclose(got[k], want[k], rtol=1e-12, atol=1e-12), (k, got[k], want[k])
        assert rb.joints[want["name"]] == tuple(f"{want['name']}_j{k + 1}" for k in range(len(want["link_r_m"])))


# ---- departures from the planar form: refused, naming the file and the element -------------

def _edit(text: str, old: str, new: str) -> str:
    assert text.count(old) == 1, old
    return text.replace(old, new)


T = PAPER.read_text()
TH12 = '<parent link="arm1"/><child link="arm1_link2"/>\n    <origin xyz="1 0 0"/><axis xyz="0 0 1"/>'
BAD = {
    "axis_reversed": (_edit(T, TH12, TH12.replace('axis xyz="0 0 1"', 'axis xyz="0 0 -1"')),
                      "joint 'th12'", "axis 0 0 -1"),
    "cm_off_the_link_axis": (_edit(T, '<origin xyz="0.5 0 0"/><mass value="4"/>\n      <inertia ixx="0.001" iyy="0.5" '
                                   'izz="0.5" ixy="0" ixz="0" iyz="0"/></inertial>\n    <visual><origin xyz="0.5 0 0" '
                                   'rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.03" length="1"/>'
                                   '</geometry></visual>\n  </link>\n  <joint name="th12"',
                                   '<origin xyz="0.5 0.1 0"/><mass value="4"/>\n      <inertia ixx="0.001" iyy="0.5" '
                                   'izz="0.5" ixy="0" ixz="0" iyz="0"/></inertial>\n  </link>\n  <joint name="th12"'),
                             "link 'arm1'", "inertial origin y"),
    "mount_rotated": (_edit(T, '<origin xyz="-0.5 0 0" rpy="0 0 0"/>', '<origin xyz="-0.5 0 0" rpy="0 0 0.3"/>'),
                      "joint 'th11'", "origin rpy"),
    "no_tip": (_edit(T, '<joint name="antenna_tip_joint" type="fixed">\n    <parent link="antenna"/><child '
                        'link="antenna_tip"/><origin xyz="0.5 0 0"/>\n  </joint>\n  <link name="antenna_tip"/>\n', ''),
               "link 'antenna'", "tip link"),
    "slider_with_mass": (_edit(T, '<link name="slider_x"/>', '<link name="slider_x"><inertial><mass value="1e-6"/>'
                               '<inertia ixx="1e-9" iyy="1e-9" izz="1e-9" ixy="0" ixz="0" iyz="0"/></inertial></link>'),
                         "link 'slider_x'", "massless"),
    "floating_base": (_edit(_edit(T, '<joint name="base_x" type="prismatic">', '<joint name="base_x" type="floating">'),
                            '<axis xyz="1 0 0"/><limit lower="-100" upper="100" effort="100" velocity="10"/>', ''),
                      "joint 'base_x'", "type floating"),
    "prismatic_in_an_arm": (_edit(T, '<joint name="th22" type="revolute">', '<joint name="th22" type="prismatic">'),
                            "joint 'th22'", "type prismatic"),
    "no_effort": (_edit(T, '<origin xyz="0.3535533905932738 -0.35355339059327373 0"/><axis xyz="0 0 1"/>\n    '
                        '<limit lower="-6.3" upper="6.3" effort="70" velocity="10"/>',
                        '<origin xyz="0.3535533905932738 -0.35355339059327373 0"/><axis xyz="0 0 1"/>'),
                  "joint 'th21'", "limit effort"),
    "base_cm_offset": (_edit(T, '<inertial><origin xyz="0 0 0"/><mass value="50"/>',
                             '<inertial><origin xyz="0.1 0 0"/><mass value="50"/>'), "link 'base'", "CM"),
    "branch_in_a_chain": (_edit(T, '<link name="antenna_tip"/>',
                                '<link name="antenna_tip"/>\n  <joint name="extra" type="revolute"><parent link="arm1"/>'
                                '<child link="extra_l"/><origin xyz="1 0 0"/><axis xyz="0 0 1"/>'
                                '<limit effort="1" lower="-1" upper="1" velocity="1"/></joint>\n'
                                '  <link name="extra_l"><inertial><origin xyz="0.1 0 0"/><mass value="1"/><inertia '
                                'ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>'),
                          "link 'arm1'", "serial chain"),
    "xml_syntax": (T.replace("</robot>", ""), "paper.urdf", "MuJoCo's URDF parser"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_non_planar_urdf_is_refused_naming_file_and_element(tmp_path, case):
    text, element, what = BAD[case]
    p = tmp_path / "paper.urdf"
    p.write_text(text)
    with pytest.raises(urdf.UrdfError) as e:
        urdf.read(p)
    msg = str(e.value)
    assert msg.startswith(str(p)) or "paper.urdf" in msg, msg
    assert element in msg and what in msg, msg


def test_a_chain_of_five_joints_is_refused(tmp_path):
    c = {"name": "long", "mount_radius_m": 0.5, "mount_angle_deg": 0.0, "link_r_m": [0.1] * 5,
         "link_l_m": [0.1] * 5, "link_mass_kg": [1.0] * 5, "link_inertia_kgm2": [0.1] * 5,
         "joint_torque_limit_Nm": [10.0] * 5}
    p = tmp_path / "long.urdf"
    write_tree(p, (10.0, 1.0), [c])
    with pytest.raises(urdf.UrdfError, match=r"long\.urdf: joint 'long_j5': chain 'long' has more than 4 joints"):
        urdf.read(p)


# ---- the scenario's robot key -------------------------------------------------------------

def _scenario(tmp_path: Path, body: str) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(f'extends = "{REPO / "scenarios" / "fig4_mdes_1.toml"}"\nrobot = "{PAPER}"\n' + body)
    return p


def test_the_urdf_is_the_one_source_of_its_keys(tmp_path):
    with pytest.raises(sc.ScenarioError, match=r"s\.toml: base\.mass_kg: given by the robot .*paper\.urdf; remove it here"):
        sc.load(_scenario(tmp_path, "[base]\nmass_kg = 40.0\n"))


def _appendages(names_and_extra: list[tuple[str, str]]) -> str:
    out = ""
    for name, extra in names_and_extra:
        out += (f'[[appendage]]\nname = "{name}"\nrole = "{"antenna" if name == "antenna" else "manipulator"}"\n'
                f'end_effector = "{ {"arm1": "pivot", "arm2": "rcc"}.get(name, "none") }"\n'
                f'initial_joint_angle_rad = {[0.0] if name == "antenna" else [2.7, -2.7] if name == "arm1" else [1.0, 2.5]}\n'
                + extra)
    return out


def test_own_appendage_entries_take_the_geometry_from_the_urdf(tmp_path):
    scn = sc.load(_scenario(tmp_path, _appendages([("arm1", ""), ("arm2", ""), ("antenna", "")])))
    assert scn.raw["appendage"] == sc.load("fig4_mdes_1").raw["appendage"]


def test_an_own_appendage_entry_may_not_repeat_a_urdf_key(tmp_path):
    body = _appendages([("arm1", ""), ("arm2", "link_mass_kg = [4.0, 3.0]\n"), ("antenna", "")])
    with pytest.raises(sc.ScenarioError, match=r"s\.toml: appendage\[1\]\.link_mass_kg: given by the robot"):
        sc.load(_scenario(tmp_path, body))


def test_chains_are_matched_by_name(tmp_path):
    with pytest.raises(sc.ScenarioError, match=r"appendage\[2\]\.name: 'mast' is no chain of the robot .*"
                                               r"\(its chains, named after their first links: arm1, arm2, antenna\)"):
        sc.load(_scenario(tmp_path, _appendages([("arm1", ""), ("arm2", ""), ("mast", "")])))
    with pytest.raises(sc.ScenarioError, match=r"the chain\(s\) antenna with no \[\[appendage\]\] entry"):
        sc.load(_scenario(tmp_path, _appendages([("arm1", ""), ("arm2", "")])))


def test_a_bad_urdf_is_a_scenario_error_naming_both_files(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text(re.sub(r'<link name="slider_x"/>', '<link name="slider_x"><inertial><mass value="2"/>'
                          '<inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>', T))
    p = tmp_path / "s.toml"
    p.write_text(f'extends = "{REPO / "scenarios" / "fig4_mdes_1.toml"}"\nrobot = "bad.urdf"\n')
    with pytest.raises(sc.ScenarioError, match=r"s\.toml: robot: .*bad\.urdf: link 'slider_x': mass 2 kg"):
        sc.load(p)


def test_controller_refuses_the_unresolved_scenario_and_accepts_the_resolved_one(controller_exe, tmp_path):
    def run(path):
        return subprocess.run([str(controller_exe), "--scenario", str(path), "--duration", "0.01",
                               "--bus", "socketcan:mic_none0"], capture_output=True, text=True, timeout=60)
    src = REPO / "scenarios" / "urdf_fig4_mdes_1.toml"
    r = run(src)
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert "urdf_fig4_mdes_1.toml: key 'robot'" in r.stderr and "python -m mic_sffr.plant resolve" in r.stderr, r.stderr
    out = tmp_path / "resolved.toml"
    subprocess.run([str(REPO / ".venv" / "bin" / "python"), "-m", "mic_sffr.plant", "resolve", "--scenario", str(src),
                    "-o", str(out)], check=True, cwd=REPO)
    r = run(out)
    assert "scenario" not in r.stderr and "resolved.toml" not in r.stderr, r.stderr   # accepted: the bus fails
    assert "bus" in r.stderr, r.stderr
    # and the resolved file is the same scenario to the Python loader
    assert sc.load(out).raw == sc.load(src).raw
