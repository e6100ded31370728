"""Planar forward kinematics of the free-flyer, independent of MuJoCo.

Used to derive the initial configuration from the scenario and, in the tests, as
an independent cross-check of the generated MuJoCo model.

Conventions (scenarios/base.toml): joint 1 of each appendage is measured from the
base x axis, each further joint from the previous link; a link has its CM at
``r`` from its joint and its next joint (or tip) at ``r + l``. The object is
pivoted at arm 1's tip (grasp 1); its CM is at ``+grasp_offset[0]`` along the
object x axis from grasp 1, grasp 2 at ``+grasp_offset[1]`` beyond the CM.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence


def _u(a: float) -> tuple[float, float]:
    return (math.cos(a), math.sin(a))


def _add(p, v, s=1.0):
    return (p[0] + s * v[0], p[1] + s * v[1])


@dataclass
class Configuration:
    base_position: tuple[float, float]
    base_angle: float
    joints: list[list[tuple[float, float]]]        # per appendage: each joint's position
    link_cms: list[list[tuple[float, float]]]      # per appendage: each link's CM
    link_angles: list[list[float]]                 # per appendage: absolute link angles
    tips: list[tuple[float, float]]
    tip_angles: list[float]
    object_angle: float
    grasp1: tuple[float, float]
    object_cm: tuple[float, float]
    grasp2: tuple[float, float]
    source_position: tuple[float, float]
    bodies: list[tuple[str, float, tuple[float, float]]] = field(default_factory=list)
    total_mass: float = 0.0
    system_cm: tuple[float, float] = (0.0, 0.0)


def far_edge_m(obj) -> float:
    """Distance from the object's CM to its point 2 along its x axis: grasp 2 of a two-manipulator
    robot; with one manipulator the mirror of grasp 1 (the object's far edge, where the wall
    touches it with obstacle.contact_point = "grasp2")."""
    g = obj.grasp_offset_m
    return g[1] if len(g) > 1 else g[0]


def configuration(appendages: Sequence, base, obj, base_position: Sequence[float],
                  base_angle: float, joint_angles: Sequence[float],
                  object_angle: float) -> Configuration:
    """All points of the system for base pose, joint angles (all appendages, in order) and
    the object's absolute angle. ``appendages``/``base``/``obj`` are the scenario dataclasses."""
    b = (float(base_position[0]), float(base_position[1]))
    bodies = [("base", base.mass_kg, b)]
    joints, cms, angs, tips, tip_angs = [], [], [], [], []
    k = 0
    for ap in appendages:
        mx, my = ap.mount_body_m
        c, s = math.cos(base_angle), math.sin(base_angle)
        j = (b[0] + c * mx - s * my, b[1] + s * mx + c * my)
        a = base_angle
        js, cs, ans = [], [], []
        for i in range(ap.n_links):
            a += joint_angles[k]
            k += 1
            js.append(j)
            cm = _add(j, _u(a), ap.link_r_m[i])
            cs.append(cm)
            ans.append(a)
            bodies.append((f"{ap.name}_link{i + 1}", ap.link_mass_kg[i], cm))
            j = _add(j, _u(a), ap.link_r_m[i] + ap.link_l_m[i])
        joints.append(js)
        cms.append(cs)
        angs.append(ans)
        tips.append(j)
        tip_angs.append(a)
    i_piv = next(i for i, ap in enumerate(appendages) if ap.end_effector == "pivot")
    g1 = tips[i_piv]
    ux = _u(object_angle)
    ocm = _add(g1, ux, obj.grasp_offset_m[0])
    g2 = _add(ocm, ux, far_edge_m(obj))
    ms = obj.momentum_source
    c, s = math.cos(object_angle), math.sin(object_angle)
    src = (ocm[0] + c * ms.offset_m[0] - s * ms.offset_m[1],
           ocm[1] + s * ms.offset_m[0] + c * ms.offset_m[1])
    bodies.append(("object", obj.mass_kg, ocm))
    if ms.mass_kg > 0:
        bodies.append(("momentum_source", ms.mass_kg, src))
    mtot = sum(m for _, m, _ in bodies)
    cmx = sum(m * p[0] for _, m, p in bodies) / mtot
    cmy = sum(m * p[1] for _, m, p in bodies) / mtot
    return Configuration(b, base_angle, joints, cms, angs, tips, tip_angs, object_angle,
                         g1, ocm, g2, src, bodies, mtot, (cmx, cmy))
