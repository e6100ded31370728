"""Scenario files: load, merge (`extends`), validate against a complete schema,
resolve into typed dataclasses and derive the initial configuration.

A scenario is ``scenarios/NAME.toml`` (or any path). ``extends = "other.toml"``
(relative to the extending file) deep-merges the file over its parent: tables
merge key by key; scalars, arrays and arrays of tables are replaced whole.

Every key of the merged result is checked against ``SCHEMA``: unknown keys,
missing keys, a key with the right stem but another unit suffix ("wrong unit"),
wrong types, wrong array lengths and non-physical values raise
:class:`ScenarioError`, whose message names the file that set the key and the
dotted key, e.g. ``scenarios/x.toml: appendage[1].link_mass_kg[0]: must be > 0, got -4``.
"""
from __future__ import annotations

import copy
import dataclasses
import difflib
import math
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mic_sffr.scenario import kinematics

SCENARIO_DIR = Path(__file__).resolve().parents[2] / "scenarios"


class ScenarioError(ValueError):
    """A scenario file is unreadable, incomplete or non-physical (message names file and key)."""


# --------------------------------------------------------------------------------------------
# Schema
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Key:
    """One leaf key: type ('float', 'int', 'str', 'bool'), optional array length
    (int, or the name of a length rule resolved at check time), and a value rule."""
    kind: str
    length: int | str | None = None        # None: scalar
    rule: str | None = None                # '>0', '>=0', 'finite', '>=1', or None
    choices: tuple[str, ...] | None = None
    doc: str = ""
    max: float | None = None               # inclusive upper bound (a number key), or None


#: The one home of the schema (kinds, lengths, rules, bounds, choices, units): a data file that the
#: controller's key table is generated from as well (firmware/core/gen_scenario_schema.py).
SCHEMA_PATH = Path(__file__).resolve().parents[2] / "scenarios" / "schema" / "keys.toml"


def _schema_tree(table: dict) -> dict[str, Any]:
    """scenarios/schema/keys.toml's [keys] as the validator's tree: a dict is a table, a list with one
    dict an array of tables (a table named "NAME[]"), a Key a leaf (a table with a kind)."""
    out: dict[str, Any] = {}
    for k, v in table.items():
        if "kind" in v and isinstance(v["kind"], str):
            out[k] = Key(v["kind"], v.get("length"), v.get("rule"),
                         tuple(v["choices"]) if "choices" in v else None, v.get("doc", ""), v.get("max"))
        elif k.endswith("[]"):
            out[k[:-2]] = [_schema_tree(v)]
        else:
            out[k] = _schema_tree(v)
    return out


with open(SCHEMA_PATH, "rb") as _f:
    _SCHEMA_FILE = tomllib.load(_f)
#: The complete schema. A dict is a table, a list with one dict is an array of tables.
SCHEMA: dict[str, Any] = _schema_tree(_SCHEMA_FILE["keys"])

_UNIT_TAIL = re.compile(r"^[A-Za-z0-9]{1,6}(_per_[A-Za-z0-9]{1,6})?$")


#: The unit suffixes of key names, in matching order (scenarios/schema/keys.toml).
UNITS: tuple[str, ...] = tuple(_SCHEMA_FILE["units"])


def _unit_stem(key: str) -> tuple[str, str] | None:
    """Split 'link_mass_kg' -> ('link_mass', 'kg') for keys that carry a unit suffix."""
    for unit in UNITS:
        if key.endswith("_" + unit):
            return key[: -len(unit) - 1], unit
    return None


# --------------------------------------------------------------------------------------------
# Loading and merging
# --------------------------------------------------------------------------------------------

def _display(path: Path) -> str:
    try:
        rel = os.path.relpath(path)
    except ValueError:
        return str(path)
    return rel if not rel.startswith("..") else str(path)


def resolve_path(name_or_path: str | os.PathLike) -> Path:
    """One rule, shared with mic_controller (firmware/app/src/options.cpp): anything with a slash
    is a path; a bare ``NAME`` or ``NAME.toml`` is that file if it exists in the working
    directory, else ``scenarios/NAME.toml``."""
    s = str(name_or_path)
    if "/" in s or os.sep in s:
        return Path(s).resolve()
    if s.endswith(".toml") and Path(s).is_file():
        return Path(s).resolve()
    return (SCENARIO_DIR / (s if s.endswith(".toml") else f"{s}.toml")).resolve()


def _read_toml(path: Path) -> dict:
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ScenarioError(f"{_display(path)}: no such scenario file") from None
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{_display(path)}: TOML syntax error: {e}") from None


def deep_merge(parent: dict, child: dict) -> dict:
    """Tables merge key by key (recursively); anything else in ``child`` (scalars, arrays,
    arrays of tables) replaces the parent's value whole."""
    out = copy.deepcopy(parent)
    for k, v in child.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _origins(data: dict, file: str, prefix: tuple = ()) -> dict[tuple, str]:
    """Map every table path and leaf path of ``data`` to ``file``."""
    out: dict[tuple, str] = {prefix: file}
    for k, v in data.items():
        p = prefix + (k,)
        if isinstance(v, dict):
            out.update(_origins(v, file, p))
        else:
            out[p] = file
    return out


def load_merged(path: Path, _chain: tuple = ()) -> tuple[dict, dict[tuple, str], list[str]]:
    """Read ``path`` and its ``extends`` chain. Returns (merged data, origin of every key,
    list of files from the root parent to ``path``)."""
    path = path.resolve()
    if path in _chain:
        raise ScenarioError(f"{_display(path)}: extends: cycle "
                            + " -> ".join(_display(p) for p in _chain + (path,)))
    data = _read_toml(path)
    disp = _display(path)
    parent = data.pop("extends", None)
    robot = data.pop("robot", None)
    if parent is None:
        merged, origin, files = data, _origins(data, disp), [disp]
    else:
        merged, origin, files = _extend(path, disp, parent, data, _chain)
    if robot is not None:
        files = files[:-1] + [_apply_robot(path, disp, robot, data, merged, origin)] + files[-1:]
    return merged, origin, files


def _extend(path: Path, disp: str, parent: Any, data: dict, _chain: tuple) -> tuple[dict, dict, list]:
    if not isinstance(parent, str):
        raise ScenarioError(f"{disp}: extends: must be a string (file name), got {parent!r}")
    ppath = Path(parent if parent.endswith(".toml") else parent + ".toml")
    if not ppath.is_absolute():
        ppath = path.parent / ppath
    if not ppath.exists():
        raise ScenarioError(f"{disp}: extends: no such file {_display(ppath)}")
    pdata, porig, files = load_merged(ppath, _chain + (path,))
    merged = deep_merge(pdata, data)
    origin = dict(porig)
    origin.update(_origins(data, disp))   # what the child sets (arrays: whole) comes from it
    return merged, origin, files + [disp]


def _apply_robot(path: Path, disp: str, robot: Any, data: dict, merged: dict, origin: dict) -> str:
    """``robot = "x.urdf"`` (top level): the URDF (mic_sffr/scenario/urdf.py) sets the base's mass and
    inertia and each appendage's geometry, mass properties and joint torque limits in ``merged``,
    over whatever a parent file said. The file that names the robot may not set those keys
    itself (one source), and its [[appendage]] entries (or its parents') must be the URDF's
    chains, by name. Returns the URDF's display name (for the files list)."""
    from . import urdf
    if not isinstance(robot, str) or not robot.endswith(".urdf"):
        raise ScenarioError(f"{disp}: robot: must be the file name of a URDF (*.urdf), got {robot!r}")
    upath = Path(robot) if Path(robot).is_absolute() else path.parent / robot
    try:
        rb = urdf.read(upath)
    except urdf.UrdfError as e:
        raise ScenarioError(f"{disp}: robot: {e}") from None
    udisp = _display(upath)
    for k, v in rb.tables["base"].items():
        if k in data.get("base", {}):
            raise ScenarioError(f"{disp}: base.{k}: given by the robot {udisp}; remove it here")
        merged.setdefault("base", {})[k] = v
        origin[("base", k)] = udisp
    apps = merged.get("appendage")
    if not isinstance(apps, list) or not all(isinstance(a, dict) for a in apps):
        raise ScenarioError(f"{disp}: appendage: the robot {udisp} has the chains {', '.join(rb.names)}; "
                            "give each an [[appendage]] with its name, role, end_effector and "
                            "initial_joint_angle_rad")
    by_name = {a["name"]: a for a in rb.tables["appendage"]}
    own = isinstance(data.get("appendage"), list)
    for i, a in enumerate(apps):
        where = disp if own else origin.get(("appendage",), disp)
        name = a.get("name")
        if name not in by_name:
            raise ScenarioError(f"{where}: appendage[{i}].name: {name!r} is no chain of the robot {udisp} "
                                f"(its chains, named after their first links: {', '.join(rb.names)})")
        for k, v in by_name[name].items():
            if k == "name":
                continue
            if own and k in a:
                raise ScenarioError(f"{disp}: appendage[{i}].{k}: given by the robot {udisp}; remove it here")
            a[k] = copy.deepcopy(v)
            origin[("appendage", i, k)] = udisp
    missing = [n for n in rb.names if n not in {a.get("name") for a in apps}]
    if missing:
        raise ScenarioError(f"{disp}: appendage: the robot {udisp} has the chain(s) {', '.join(missing)} "
                            "with no [[appendage]] entry (each needs its role, end_effector and "
                            "initial_joint_angle_rad)")
    return udisp


def _get(d: dict, p: tuple) -> Any:
    for k in p:
        d = d[k]
    return d


# --------------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------------

def _dotted(path: tuple) -> str:
    s = ""
    for k in path:
        s += f"[{k}]" if isinstance(k, int) else (f".{k}" if s else k)
    return s


class _Checker:
    def __init__(self, origin: dict[tuple, str], top_file: str):
        self.origin = origin
        self.top = top_file

    def file_of(self, path: tuple) -> str:
        p = tuple(k for k in path)
        while p:
            if p in self.origin:
                return self.origin[p]
            p = p[:-1]
        return self.top

    def fail(self, path: tuple, msg: str) -> None:
        raise ScenarioError(f"{self.file_of(path)}: {_dotted(path)}: {msg}")

    def table(self, data: Any, schema: dict, path: tuple, lengths: dict) -> None:
        if not isinstance(data, dict):
            self.fail(path, f"must be a table, got {type(data).__name__}")
        for k in data:
            if k not in schema:
                self.unknown(k, schema, path)
        for k, spec in schema.items():
            if k == "extends" and not path:
                continue
            p = path + (k,)
            if k not in data:
                where = self.top if not path else self.file_of(path)
                raise ScenarioError(f"{where}: {_dotted(p)}: missing key "
                                    f"(not set in {self.top} or any file it extends)")
            v = data[k]
            if isinstance(spec, dict):
                self.table(v, spec, p, lengths)
            elif isinstance(spec, list):
                if not isinstance(v, list) or not all(isinstance(e, dict) for e in v):
                    self.fail(p, "must be an array of tables ([[...]])")
                if not v:
                    self.fail(p, "must have at least one entry")
                for i, e in enumerate(v):
                    lens = dict(lengths)
                    lr = e.get("link_r_m")
                    if isinstance(lr, list):
                        lens["links"] = len(lr)
                    self.table(e, spec[0], p + (i,), lens)
            else:
                self.leaf(v, spec, p, lengths)

    def unknown(self, k: str, schema: dict, path: tuple) -> None:
        p = path + (k,)
        su = _unit_stem(k)
        for exp in schema:
            es = _unit_stem(exp)
            if es is None:
                continue
            stem, unit = es
            if k.startswith(stem + "_") and _UNIT_TAIL.match(k[len(stem) + 1:]) and (
                    su is None or su[0] == stem):
                self.fail(p, f"wrong unit: expected {exp} (unit {unit}), got {k}")
        close = difflib.get_close_matches(k, [s for s in schema if s != "extends"], n=1)
        self.fail(p, "unknown key" + (f" (did you mean {close[0]}?)" if close else ""))

    def leaf(self, v: Any, spec: Key, p: tuple, lengths: dict) -> None:
        if spec.length is None:
            self.scalar(v, spec, p)
            return
        n = spec.length if isinstance(spec.length, int) else lengths.get(spec.length)
        if not isinstance(v, list):
            self.fail(p, f"must be an array of {n} {spec.kind}, got {type(v).__name__} {v!r}")
        if n is not None and len(v) != n:
            what = {"links": "the number of links (length of link_r_m)",
                    "joints": "the number of joints of all appendages",
                    "end_effectors": "the number of end-effectors"}.get(str(spec.length), "")
            self.fail(p, f"must have {n} elements{' = ' + what if what else ''}, got {len(v)}")
        if spec.length == "links" and len(v) == 0:
            self.fail(p, "must have at least one element")
        for i, e in enumerate(v):
            self.scalar(e, spec, p + (i,))

    def scalar(self, v: Any, spec: Key, p: tuple) -> None:
        kind = spec.kind
        ok = {
            "float": isinstance(v, (int, float)) and not isinstance(v, bool),
            "int": isinstance(v, int) and not isinstance(v, bool),
            "str": isinstance(v, str),
            "bool": isinstance(v, bool),
        }[kind]
        if not ok:
            self.fail(p, f"wrong type: must be {kind}, got {type(v).__name__} {v!r}")
        if spec.choices is not None and v not in spec.choices:
            self.fail(p, f"must be one of {', '.join(map(str, spec.choices))}, got {v!r}")
        if kind in ("float", "int"):
            if not math.isfinite(v):
                self.fail(p, f"must be finite, got {v!r}")
            r = spec.rule
            if r == ">0" and not v > 0:
                self.fail(p, f"must be > 0, got {v!r}")
            if r == ">=0" and not v >= 0:
                self.fail(p, f"must be >= 0, got {v!r}")
            if r == ">=1" and not v >= 1:
                self.fail(p, f"must be >= 1, got {v!r}")
            if spec.max is not None and not v <= spec.max:
                m = int(spec.max) if float(spec.max).is_integer() else spec.max
                self.fail(p, f"must be <= {m}, got {v!r}")


# --------------------------------------------------------------------------------------------
# Typed scenario
# --------------------------------------------------------------------------------------------

V2 = tuple[float, float]


@dataclass(frozen=True)
class Info:
    name: str
    description: str
    duration_s: float


@dataclass(frozen=True)
class Base:
    mass_kg: float
    inertia_kgm2: float
    initial_angle_rad: float
    thrust_limit_N: V2
    torque_limit_Nm: float


@dataclass(frozen=True)
class Appendage:
    name: str
    role: str
    mount_radius_m: float
    mount_angle_deg: float
    link_r_m: tuple[float, ...]
    link_l_m: tuple[float, ...]
    link_mass_kg: tuple[float, ...]
    link_inertia_kgm2: tuple[float, ...]
    joint_torque_limit_Nm: tuple[float, ...]
    initial_joint_angle_rad: tuple[float, ...]
    end_effector: str

    @property
    def n_links(self) -> int:
        return len(self.link_r_m)

    @property
    def mount_body_m(self) -> V2:
        a = math.radians(self.mount_angle_deg)
        return (self.mount_radius_m * math.cos(a), self.mount_radius_m * math.sin(a))


@dataclass(frozen=True)
class MomentumSource:
    mass_kg: float
    offset_m: V2
    angular_momentum_Nms: float


@dataclass(frozen=True)
class Object:
    mass_kg: float
    inertia_kgm2: float
    grasp_offset_m: V2
    initial_angle_rad: float
    momentum_source: MomentumSource


@dataclass(frozen=True)
class Rcc:
    stiffness_N_per_m: V2
    damping_Ns_per_m: V2


@dataclass(frozen=True)
class Obstacle:
    x_m: float
    stiffness_N_per_m: float
    contact_point: str
    contact_bodies: str = "object"


@dataclass(frozen=True)
class BaseDisturbance:
    enabled: bool
    force_N: V2
    torque_Nm: float
    point_body_m: V2
    trigger_base_x_m: float


@dataclass(frozen=True)
class ArmDisturbance:
    enabled: bool
    appendage: str
    joint: int
    force_N: V2
    trigger_base_x_m: float


@dataclass(frozen=True)
class Disturbances:
    base: BaseDisturbance
    arm: ArmDisturbance


@dataclass(frozen=True)
class Trajectory:
    object_start_m: V2
    object_travel_m: V2
    object_rate_per_s: float
    base_start_m: V2
    base_travel_m: V2
    base_rate_per_s: float
    base_angle_rad: float
    antenna_angle_offset_rad: float


@dataclass(frozen=True)
class Controller:
    law: str
    rate_Hz: float
    desired_mass_kg: float
    stiffness_N_per_m: float
    damping_Ns_per_m: float
    contact_estimator: str
    contact_filter_cutoff_Hz: float
    contact_filter_order: int
    contact_force_base_gain: float
    authority_governor: bool
    governor_torque_share: float
    internal_force_N: float
    grasp_weights: V2
    hold_after_missed_cycles: int
    safe_after_missed_cycles: int
    safe_joint_damping_Nms_per_rad: float


@dataclass(frozen=True)
class Supervisor:
    enabled: bool
    object_error_max_m: float
    task_position_error_max_m: float
    task_angle_error_max_rad: float
    base_rate_max_rad_per_s: float
    violation_cycles: int
    hold_window_s: float
    max_holds: int


@dataclass(frozen=True)
class PlantCfg:
    physics_rate_Hz: float
    command_timeout_s: float
    seed: int
    sensor_delay_cycles: int


@dataclass(frozen=True)
class PlantTruth:
    """Model error: the plant's inertial parameters as multiples of the scenario's (which the
    controller's model uses). All 1: the model is exact (the paper's assumption). The initial
    geometry (q0) comes from the model's values, so both sides start from the same pose."""
    base_mass_scale: float
    base_inertia_scale: float
    link_mass_scale: tuple[float, ...]
    link_inertia_scale: tuple[float, ...]
    object_mass_scale: float
    object_inertia_scale: float

    @property
    def exact(self) -> bool:
        return all(v == 1.0 for v in (self.base_mass_scale, self.base_inertia_scale, self.object_mass_scale,
                                      self.object_inertia_scale, *self.link_mass_scale, *self.link_inertia_scale))


@dataclass(frozen=True)
class SensorSpec:
    noise_std: tuple[float, ...]
    bias: tuple[float, ...]
    quantum: tuple[float, ...]


@dataclass(frozen=True)
class Derived:
    """Quantities computed from the scenario (not stored in it)."""
    base_position_m: V2             # system CM at the origin at t = 0
    q0: tuple[float, ...]           # (x0, y0, psi0, th11, th12, th21, th22, th31)
    object_angle_rad: float         # absolute
    object_cm_m: V2
    grasp1_m: V2                    # = arm 1 tip (pivot)
    grasp2_m: V2
    rcc_offset_link_m: V2           # RCC centre relative to arm 2's tip, in arm 2's last-link frame
    total_mass_kg: float


@dataclass(frozen=True)
class Scenario:
    source: str                     # displayed path of the top file
    files: tuple[str, ...]          # extends chain, root first
    scenario: Info
    base: Base
    appendages: tuple[Appendage, ...]
    object: Object
    rcc: Rcc
    obstacle: Obstacle
    disturbance: Disturbances
    trajectory: Trajectory
    controller: Controller
    supervisor: Supervisor
    plant: PlantCfg
    plant_truth: PlantTruth
    sensors: dict[str, SensorSpec]
    derived: Derived
    raw: dict = field(repr=False, compare=False)   # the merged, validated TOML data

    @property
    def n_joints(self) -> int:
        return sum(a.n_links for a in self.appendages)

    def appendage(self, name_or_role: str) -> Appendage:
        for a in self.appendages:
            if a.name == name_or_role:
                return a
        raise KeyError(name_or_role)

    @property
    def pivot_arm(self) -> Appendage:
        return next(a for a in self.appendages if a.end_effector == "pivot")

    @property
    def rcc_arm(self) -> Appendage | None:
        """The manipulator whose grasp is the RCC; None for a robot that holds the object with
        its pivot alone."""
        return next((a for a in self.appendages if a.end_effector == "rcc"), None)

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d.pop("raw")
        return d


def _typed(data: dict, schema: dict) -> dict:
    """Leaf values converted per schema: float keys to float (TOML ints allowed), arrays to tuples."""
    out = {}
    for k, v in data.items():
        spec = schema[k]
        if isinstance(spec, Key):
            conv = float if spec.kind == "float" else (lambda x: x)
            out[k] = tuple(conv(e) for e in v) if spec.length is not None else conv(v)
        else:
            out[k] = v
    return out


def _cross_checks(data: dict, ck: _Checker) -> None:
    apps = data["appendage"]
    names = [a["name"] for a in apps]
    for i, n in enumerate(names):
        if names.index(n) != i:
            ck.fail(("appendage", i, "name"), f"duplicate appendage name {n!r}")
    # A manipulator without a grasp is a valid plant (the bench's N-arm trees, mic_sffr/bench/
    # scaling.py); the controller refuses it (its grasp layout is one or two manipulators).
    for i, a in enumerate(apps):
        if a["role"] in ("antenna", "wheel") and a["end_effector"] != "none":
            ck.fail(("appendage", i, "end_effector"), f'an {a["role"]} has end_effector "none"'
                    if a["role"] == "antenna" else 'a wheel has end_effector "none"')
        if a["role"] == "wheel" and list(a["link_r_m"]) != [0.0]:
            ck.fail(("appendage", i, "link_r_m"), "a wheel has one joint and its CM on its axis: "
                                                  "must be [0.0]")
    for ee in ("pivot", "rcc"):
        # the pivot fixes the object; the plant models one RCC
        idx = [i for i, a in enumerate(apps) if a["end_effector"] == ee]
        if (len(idx) != 1) if ee == "pivot" else (len(idx) > 1):
            ck.fail(("appendage",), f"{'exactly' if ee == 'pivot' else 'at most'} one appendage must have "
                                    f"end_effector = {ee!r}, found {len(idx)}")
        if not idx:
            continue
        if apps[idx[0]]["role"] != "manipulator":
            ck.fail(("appendage", idx[0], "role"), f"the {ee} end-effector needs role 'manipulator'")
    dist = data["disturbance"]["arm"]
    if dist["appendage"] not in names:
        ck.fail(("disturbance", "arm", "appendage"),
                f"no appendage named {dist['appendage']!r} (have {', '.join(names)})")
    n = len(apps[names.index(dist["appendage"])]["link_r_m"])
    if dist["joint"] > n:
        ck.fail(("disturbance", "arm", "joint"), f"appendage {dist['appendage']} has {n} joints, "
                                                 f"got {dist['joint']}")
    c = data["controller"]
    if c["safe_after_missed_cycles"] < c["hold_after_missed_cycles"]:
        ck.fail(("controller", "safe_after_missed_cycles"),
                f"must be >= hold_after_missed_cycles ({c['hold_after_missed_cycles']}), "
                f"got {c['safe_after_missed_cycles']}")


def _derive(scn_kw: dict) -> Derived:
    base: Base = scn_kw["base"]
    apps: tuple[Appendage, ...] = scn_kw["appendages"]
    obj: Object = scn_kw["object"]
    theta = [a for ap in apps for a in ap.initial_joint_angle_rad]
    psi = base.initial_angle_rad
    # system CM as a function of the base position is affine with unit slope:
    # cm(b) = cm(0) + b, so b = -cm(0) puts it at the origin.
    geo0 = kinematics.configuration(apps, base, obj, (0.0, 0.0), psi, theta, obj.initial_angle_rad)
    b = (-geo0.system_cm[0], -geo0.system_cm[1])
    geo = kinematics.configuration(apps, base, obj, b, psi, theta, obj.initial_angle_rad)
    i_rcc = next((i for i, a in enumerate(apps) if a.end_effector == "rcc"), None)
    off = (0.0, 0.0)                # no RCC: one manipulator holds the object by its pivot
    if i_rcc is not None:
        tip, ang = geo.tips[i_rcc], geo.tip_angles[i_rcc]
        dx, dy = geo.grasp2[0] - tip[0], geo.grasp2[1] - tip[1]
        c, s = math.cos(ang), math.sin(ang)
        off = (c * dx + s * dy, -s * dx + c * dy)
    return Derived(
        base_position_m=b,
        q0=(b[0], b[1], psi, *theta),
        object_angle_rad=obj.initial_angle_rad,
        object_cm_m=tuple(geo.object_cm),
        grasp1_m=tuple(geo.grasp1),
        grasp2_m=tuple(geo.grasp2),
        rcc_offset_link_m=off,
        total_mass_kg=geo.total_mass,
    )


def load(name_or_path: str | os.PathLike, overrides: dict | None = None) -> Scenario:
    """Load, merge, validate and resolve a scenario. ``overrides`` (a TOML-shaped dict) is
    deep-merged last, as if it were a file extending the scenario (used by tests)."""
    path = resolve_path(name_or_path)
    data, origin, files = load_merged(path)
    top = files[-1]
    if overrides:
        data = deep_merge(data, overrides)
        for p in _origins(overrides, f"{top} (+overrides)"):
            if p:
                origin[p] = f"{top} (+overrides)"
    ck = _Checker(origin, top)
    # the joint count of all appendages sets the length of the per-joint sensor arrays
    n_joints = n_ee = None
    if isinstance(data.get("appendage"), list):
        try:
            n_joints = sum(len(a["link_r_m"]) for a in data["appendage"])
            n_ee = sum(a["end_effector"] != "none" for a in data["appendage"])
        except (TypeError, KeyError):
            n_joints = n_ee = None
    ck.table(data, SCHEMA, (), {"joints": n_joints, "end_effectors": n_ee})
    _cross_checks(data, ck)

    S = SCHEMA

    def f(*path: str) -> dict:
        d, s = data, S
        for k in path:
            d, s = d[k], s[k]
        return _typed(d, s)

    obj = _typed(data["object"], S["object"])
    obj["momentum_source"] = MomentumSource(**f("object", "momentum_source"))
    kw: dict[str, Any] = dict(
        scenario=Info(**f("scenario")),
        base=Base(**f("base")),
        appendages=tuple(Appendage(**_typed(a, S["appendage"][0])) for a in data["appendage"]),
        object=Object(**obj),
        rcc=Rcc(**f("rcc")),
        obstacle=Obstacle(**f("obstacle")),
        disturbance=Disturbances(base=BaseDisturbance(**f("disturbance", "base")),
                                 arm=ArmDisturbance(**f("disturbance", "arm"))),
        trajectory=Trajectory(**f("trajectory")),
        controller=Controller(**f("controller")),
        supervisor=Supervisor(**f("supervisor")),
        plant=PlantCfg(**f("plant")),
        plant_truth=PlantTruth(**f("plant_truth")),
        sensors={k: SensorSpec(**f("sensors", k)) for k in S["sensors"]},
    )
    return Scenario(source=top, files=tuple(files), derived=_derive(kw), raw=data, **kw)


def resolved_toml(scn: Scenario) -> str:
    """The scenario as one standalone TOML text: its merged, validated keys, with no
    ``extends`` and no ``robot`` (a URDF's values written out). The controller's loader reads
    this for a scenario that names a URDF (it reads no URDF itself)."""
    import tomli_w
    return (f"# {scn.scenario.name}: resolved by python -m mic_sffr.plant resolve from "
            f"{' + '.join(scn.files)}. Generated: do not edit.\n" + tomli_w.dumps(scn.raw))


def initial_geometry(scn: Scenario) -> kinematics.Configuration:
    """Positions of every body, grasp and end-effector point at t = 0."""
    d = scn.derived
    return kinematics.configuration(scn.appendages, scn.base, scn.object, d.base_position_m,
                                    scn.base.initial_angle_rad, d.q0[3:], d.object_angle_rad)


def as_array(v: Any) -> np.ndarray:
    return np.asarray(v, dtype=float)


def joint_tags(scn) -> list[tuple[str, str, int]]:
    """(tag "<a><k>", appendage name, k) per joint in q order: a = the appendage's place (1-based,
    scenario order), k = the joint's within it (1-based). The bus's and the model's joint names
    are made from the tag (Th<tag>_rad, DTh<tag>_rad_per_s, TauTh<tag>_Nm, q name th<tag>)."""
    return [(f"{ia + 1}{k + 1}", ap.name, k + 1) for ia, ap in enumerate(scn.appendages) for k in range(ap.n_links)]
