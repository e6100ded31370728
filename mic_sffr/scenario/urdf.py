"""URDF import: a planar free-flyer's URDF -> the scenario's robot tables.

A scenario names its robot with the top-level key ``robot = "path/to/robot.urdf"`` (relative
to the file that sets it; see mic_sffr/scenario/scenario.py). The URDF then gives, and is the only
source of, the base's mass and inertia and each appendage's geometry, mass properties and
joint torque limits; the scenario keeps what a URDF cannot say (each appendage's role, grasp
and initial angles, the thrusters, the object, the gains). docs/robots.md is the user's guide.

The URDF is read with MuJoCo's own URDF parser (``mujoco.MjSpec.from_file``: no XML parser
here); this module only checks that the parsed tree has the planar form and reads it:

    root link (massless, the inertial frame; "world" or any name)
      -> prismatic, axis 1 0 0 -> massless link
      -> prismatic, axis 0 1 0 -> massless link
      -> revolute or continuous, axis 0 0 1 -> the base (its CM at its frame's origin)
           -> per appendage a serial chain of 1-4 revolute/continuous joints, axis 0 0 1,
              origin rpy 0 0 0 (joint 1 is measured from the base's x axis, joint k from
              link k-1), each link's CM on its x axis, the next joint on that axis too,
              and the last link ending in a fixed joint to a massless tip link.

Anything else raises :class:`UrdfError` naming the file and the URDF element (link or joint).
Only the motion in the plane enters the dynamics: z offsets of origins and CMs are allowed
and ignored, and of each inertia only its moment about the world z axis is kept.

Reading (Table 2's convention, scenarios/base.toml): the mount of chain a on the base is the
first joint's origin (x, y) in polar form (mount_radius_m, mount_angle_deg); link k's
``r`` is its CM's x in its own frame, its ``l`` the next joint's (or the tip's) x minus r;
``joint_torque_limit_Nm`` is each joint's ``<limit effort>``. An appendage is named after
its chain's first link.

    python -m mic_sffr.plant urdf-import ROBOT.urdf     the robot tables it gives, as TOML
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

#: Joints per appendage that the tree accepts (issue 21's robot tree; the controller's
#: capacity is checked again where it is configured).
MAX_CHAIN_JOINTS = 4
_TOL = 1e-9          # of a unit axis, a quaternion or a length in m: "is zero" / "is equal"


class UrdfError(ValueError):
    """The URDF cannot be read as a planar free-flyer (message names the file and element)."""


@dataclass(frozen=True)
class UrdfRobot:
    """What the URDF gives, in the scenario's TOML shape, and the URDF names behind it."""
    path: Path
    tables: dict                       # {"base": {...}, "appendage": [{...}, ...]}
    base_joints: tuple[str, str, str]  # URDF joints of x0, y0, psi0
    joints: dict[str, tuple[str, ...]]  # appendage name -> its URDF joints, base to tip

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(a["name"] for a in self.tables["appendage"])


def _display(path: Path) -> str:
    rel = os.path.relpath(path)
    return rel if not rel.startswith("..") else str(path)


def _rot(quat) -> np.ndarray:
    w, x, y, z = (float(v) for v in quat)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _is_identity(quat) -> bool:
    return bool(np.allclose(_rot(quat), np.eye(3), atol=_TOL))


def _izz(body) -> float:
    """The moment of inertia about the z axis through the CM, in the body frame (which the
    planar form keeps parallel to the world's)."""
    fi = np.asarray(body.fullinertia, dtype=float)
    if np.isnan(fi[0]):
        i = np.diag(np.asarray(body.inertia, dtype=float))
    else:
        ixx, iyy, izz, ixy, ixz, iyz = fi
        i = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    r = _rot(body.iquat)
    return float((r @ i @ r.T)[2, 2])


class _Reader:
    def __init__(self, path: Path):
        self.path = path
        self.disp = _display(path)

    def fail(self, element: str, msg: str) -> None:
        raise UrdfError(f"{self.disp}: {element}: {msg}")

    def one_joint(self, body, kinds: tuple, what: str):
        js = list(body.joints)
        if len(js) != 1:
            self.fail(f"link '{body.name}'", f"expected one joint into it ({what}), found {len(js)}")
        j = js[0]
        if j.type not in kinds:
            self.fail(f"joint '{j.name}'", f"type {_type_name(j.type)}: must be {what}")
        return j

    def axis(self, j, want: tuple[float, float, float]) -> None:
        a = np.asarray(j.axis, dtype=float)
        n = np.linalg.norm(a)
        if n == 0 or not np.allclose(a / n, want, atol=_TOL):
            self.fail(f"joint '{j.name}'", f"axis {_fmt(a)}: must be {_fmt(want)} (the planar form)")

    def massless(self, body, why: str) -> None:
        if body.mass != 0:
            self.fail(f"link '{body.name}'", f"mass {body.mass:g} kg: must be massless ({why})")

    def children(self, body) -> list:
        return list(body.bodies)

    def read(self, spec) -> UrdfRobot:
        roots = self.children(spec.worldbody)
        world = spec.worldbody
        # a root link other than "world" is a static child of MuJoCo's world body
        if len(roots) == 1 and not list(roots[0].joints) and roots[0].mass == 0:
            world = roots[0]
            roots = self.children(world)
        if len(roots) != 1:
            self.fail(f"link '{world.name}'", "the root link must have exactly one child, the x slider "
                      f"(found {len(roots)}: {', '.join(b.name for b in roots) or 'none'})")
        sx = roots[0]
        jx = self.one_joint(sx, (_SLIDE,), "prismatic along x")
        self.axis(jx, (1.0, 0.0, 0.0))
        self.massless(sx, "the link between the x and y sliders")
        sy = self._only_child(sx, "the y slider")
        jy = self.one_joint(sy, (_SLIDE,), "prismatic along y")
        self.axis(jy, (0.0, 1.0, 0.0))
        self.massless(sy, "the link between the y slider and the base's rotation")
        base = self._only_child(sy, "the base's revolute joint about z")
        jz = self.one_joint(base, (_HINGE,), "revolute or continuous about z (the base's rotation)")
        self.axis(jz, (0.0, 0.0, 1.0))
        for b, j in ((sx, jx), (sy, jy), (base, jz)):
            if not _is_identity(b.quat):
                self.fail(f"joint '{j.name}'", "origin rpy must be 0 0 0 (the planar form)")
        if base.mass <= 0:
            self.fail(f"link '{base.name}'", "the base needs an <inertial> with a mass > 0")
        if not np.allclose(np.asarray(base.ipos, dtype=float)[:2], 0.0, atol=_TOL):
            self.fail(f"link '{base.name}'", f"inertial origin xyz {_fmt(base.ipos)}: the base's CM must be at "
                      "its frame's origin (the base's revolute joint is at its CM)")
        tables = {"base": {"mass_kg": float(base.mass), "inertia_kgm2": _izz(base)}, "appendage": []}
        joints: dict[str, tuple[str, ...]] = {}
        for first in self.children(base):
            if not list(first.joints):
                self._frame(first, f"fixed to the base '{base.name}'")
                continue
            name, table, names = self.chain(first)
            if name in joints:
                self.fail(f"link '{first.name}'", "two chains have this name")
            tables["appendage"].append(table)
            joints[name] = names
        if not joints:
            self.fail(f"link '{base.name}'", "no appendage: the base has no revolute child joint")
        return UrdfRobot(self.path, tables, (jx.name, jy.name, jz.name), joints)

    def _only_child(self, body, what: str):
        cs = self.children(body)
        if len(cs) != 1:
            self.fail(f"link '{body.name}'", f"must have exactly one child, {what} "
                      f"(found {len(cs)}: {', '.join(c.name for c in cs) or 'none'})")
        return cs[0]

    def _frame(self, body, where: str) -> None:
        """A link fixed to its parent: a massless frame with nothing moving below it."""
        self.massless(body, f"it is {where}; put its mass into that link's <inertial>")
        for c in self.children(body):
            if list(c.joints):
                self.fail(f"link '{c.name}'", f"a joint below the fixed link '{body.name}': "
                          "an appendage starts at a revolute joint on the base or on its previous link")
            self._frame(c, f"fixed to '{body.name}'")

    def chain(self, first) -> tuple[str, dict, tuple[str, ...]]:
        name = first.name
        pos = np.asarray(first.pos, dtype=float)
        links: list = []
        jnames: list[str] = []
        body = first
        while True:
            j = self.one_joint(body, (_HINGE,), "revolute or continuous about z")
            self.axis(j, (0.0, 0.0, 1.0))
            if not _is_identity(body.quat):
                self.fail(f"joint '{j.name}'", "origin rpy must be 0 0 0 (joint 1 is measured from the base's "
                          "x axis, joint k from link k-1)")
            if len(links) > 0 and abs(float(body.pos[1])) > _TOL:
                self.fail(f"joint '{j.name}'", f"origin y = {float(body.pos[1]):g} m: the joint must be on the "
                          "previous link's x axis (a link is straight: joint, CM, next joint)")
            lo, hi = (float(v) for v in j.actfrcrange)
            if not hi > 0 or lo != -hi:
                self.fail(f"joint '{j.name}'", "needs <limit effort=\"...\"> > 0 (the joint's torque limit)")
            if body.mass <= 0:
                self.fail(f"link '{body.name}'", "a link of an appendage needs an <inertial> with a mass > 0")
            ipos = np.asarray(body.ipos, dtype=float)
            if abs(ipos[1]) > _TOL:
                self.fail(f"link '{body.name}'", f"inertial origin y = {ipos[1]:g} m: the CM must be on the "
                          "link's x axis (Table 2's r along the link)")
            if not ipos[0] > 0:
                self.fail(f"link '{body.name}'", f"inertial origin x = {ipos[0]:g} m: must be > 0 "
                          "(r, the joint to the link's CM)")
            izz = _izz(body)
            if not izz > 0:
                self.fail(f"link '{body.name}'", f"moment of inertia about z {izz:g}: must be > 0")
            jnames.append(j.name)
            links.append([body, j, float(ipos[0]), izz, hi])
            if len(links) > MAX_CHAIN_JOINTS:
                self.fail(f"joint '{j.name}'", f"chain '{name}' has more than {MAX_CHAIN_JOINTS} joints")
            moving = [c for c in self.children(body) if list(c.joints)]
            fixed = [c for c in self.children(body) if not list(c.joints)]
            if len(moving) > 1:
                self.fail(f"link '{body.name}'", "two joints below it: an appendage is a serial chain "
                          f"({', '.join(c.name for c in moving)})")
            if moving:
                for f in fixed:
                    self._frame(f, f"fixed to '{body.name}'")
                nxt = moving[0]
                links[-1].append(float(nxt.pos[0]))
                body = nxt
                continue
            if len(fixed) != 1:
                self.fail(f"link '{body.name}'", "the last link of a chain needs exactly one fixed joint to a "
                          f"massless tip link (found {len(fixed)}: {', '.join(c.name for c in fixed) or 'none'})")
            tip = fixed[0]
            self._frame(tip, f"the tip of chain '{name}'")
            if not _is_identity(tip.quat) or abs(float(tip.pos[1])) > _TOL:
                self.fail(f"link '{tip.name}'", "the tip must be on the last link's x axis, origin rpy 0 0 0")
            links[-1].append(float(tip.pos[0]))
            break
        r = [lk[2] for lk in links]
        end = [lk[5] for lk in links]
        for lk, e in zip(links, end):
            if not e - lk[2] > 0:
                self.fail(f"link '{lk[0].name}'", f"the next joint or tip (x = {e:g} m) must lie beyond the CM "
                          f"(x = {lk[2]:g} m): Table 2's l > 0")
        table = {
            "name": name,
            "mount_radius_m": math.hypot(pos[0], pos[1]),
            "mount_angle_deg": math.degrees(math.atan2(pos[1], pos[0])),
            "link_r_m": r,
            "link_l_m": [e - ri for e, ri in zip(end, r)],
            "link_mass_kg": [float(lk[0].mass) for lk in links],
            "link_inertia_kgm2": [lk[3] for lk in links],
            "joint_torque_limit_Nm": [lk[4] for lk in links],
        }
        return name, table, tuple(jnames)


_SLIDE = mujoco.mjtJoint.mjJNT_SLIDE
_HINGE = mujoco.mjtJoint.mjJNT_HINGE


def _type_name(t) -> str:
    return {mujoco.mjtJoint.mjJNT_FREE: "floating", mujoco.mjtJoint.mjJNT_BALL: "ball",
            _SLIDE: "prismatic", _HINGE: "revolute/continuous"}.get(t, str(t))


def _fmt(v) -> str:
    return " ".join(f"{float(x):g}" for x in v)


def read(path: str | os.PathLike) -> UrdfRobot:
    """Parse ``path`` with MuJoCo's URDF parser and read it as a planar free-flyer."""
    p = Path(path).resolve()
    if not p.is_file():
        raise UrdfError(f"{_display(p)}: no such URDF file")
    try:
        spec = mujoco.MjSpec.from_file(str(p))
    except Exception as e:  # MuJoCo's parser: XML syntax, unknown joint type, missing link ...
        raise UrdfError(f"{_display(p)}: MuJoCo's URDF parser: {str(e).strip()}") from None
    return _Reader(p).read(spec)
