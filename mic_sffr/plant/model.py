"""MJCF generated from a scenario (never a hand-kept XML).

Contract with the controller team (they cross-check their C++ model against this one):

* ``build_mjcf(scn, with_object=True) -> str`` and ``build_model(scn, with_object=True) -> MjModel``.
* q = (x0, y0, psi0, th11, th12, th21, th22, th31): slide x, slide y, hinge z of the base
  (body origin = base CM, so the hinge is at the CM), then each appendage's hinges in
  scenario order. MuJoCo child hinges are relative angles, which is the scenario's
  convention (joint 1 from the base x axis, joint k from link k-1).
* ``with_object=False`` (the robot alone, what the controller's H(q), C(q, qdot) describe):
  ``qpos[0:8] = q`` and ``qvel[0:8] = qdot`` exactly.
* ``with_object=True``: the object is a child body of arm 1's last link with a hinge
  (``object_pivot``) at the tip, *relative* to that link; its absolute angle is
  ``psi0 + th11 + th12 + qpos[object]``. The pivoted grasp is then exact (a tree joint, no
  constraint) and the pivot reaction is a MuJoCo ``force``/``torque`` sensor pair at site
  ``object_grasp1``. MuJoCo numbers dofs in depth-first body order, so a child of arm 1
  necessarily gets the dof right after arm 1's: the layout is
  ``qpos = (x0, y0, psi0, th11, th12, obj, th21, th22, th31)``. Never hard-code it: use
  ``q_indices(model)`` (qpos/qvel indices of q, in q order) and ``object_index(model)``.
* Zero gravity, contacts disabled (the obstacle is computed by the plant), planar motion:
  only z hinges and x/y slides exist, so every body stays in the z = 0 plane.
* Inertia: each body has ``diaginertia = (izz/2, izz/2, izz)`` in a frame with z normal to
  the plane (a flat plate, which satisfies MuJoCo's triangle inequality). The x/y values do
  not matter: with only z rotations the angular velocity is along a principal axis, so
  ``omega x I omega = 0`` and only ``izz`` enters the equations of motion.
* Bodies carry explicit ``<inertial>``; the capsule geoms are for the viewer only
  (``inertiafromgeom="false"``, ``contype = conaffinity = 0``).
* Integrator RK4 at ``plant.physics_rate_Hz``.

Names: bodies ``base``, ``<appendage>_link<k>``, ``object``; joints ``base_x``, ``base_y``,
``base_psi``, ``<appendage>_joint<k>``, ``object_pivot``; actuators named after
the DBC command signals: ``BaseFx_N``, ``BaseFy_N`` (body-fixed, site transmission at the base
CM), ``BaseTau_Nm``, ``TauTh<a><k>_Nm`` (appendage a, joint k); sensors named after the DBC sensor
signals (see ``_write_plant_parts``); sites ``base_cm``, ``base_disturbance``,
``<appendage>_tip``, ``<appendage>_joint<k>`` (joint points), ``rcc_centre``,
``object_grasp1``, ``object_cm``, ``object_grasp2``.
"""
from __future__ import annotations

import math

import mujoco

from mic_sffr.scenario import kinematics
from mic_sffr.scenario.scenario import Scenario, joint_tags  # noqa: F401 (joint_tags: part of this module's API)

def _f(x: float) -> str:
    return repr(float(x))


def _v(*xs: float) -> str:
    return " ".join(_f(x) for x in xs)


def _inertia(izz: float) -> str:
    return _v(izz / 2, izz / 2, izz)


def object_inertial(scn: Scenario) -> tuple[float, tuple[float, float], float]:
    """Mass, CM (object body frame: origin at grasp 1, x along the object) and izz about that
    CM of the object including its internal momentum source (a point mass m_s at r_s from the
    object CM, Eq. 14b), with the plant's model error (plant_truth) applied. L_s is not a mass property: in plane motion omega x L_s = 0, so it
    only adds a constant to the angular momentum (accounted for by the plant)."""
    o = scn.object
    ms = o.momentum_source
    tr = scn.plant_truth
    mo, io = o.mass_kg * tr.object_mass_scale, o.inertia_kgm2 * tr.object_inertia_scale
    c1 = (o.grasp_offset_m[0], 0.0)
    c2 = (o.grasp_offset_m[0] + ms.offset_m[0], ms.offset_m[1])
    m = mo + ms.mass_kg
    cm = ((mo * c1[0] + ms.mass_kg * c2[0]) / m, (mo * c1[1] + ms.mass_kg * c2[1]) / m)
    izz = (io + mo * ((c1[0] - cm[0]) ** 2 + (c1[1] - cm[1]) ** 2)
           + ms.mass_kg * ((c2[0] - cm[0]) ** 2 + (c2[1] - cm[1]) ** 2))
    return m, cm, izz


#: the radius of a link's drawn capsule, which is also its contact radius against the wall
#: (obstacle.contact_bodies = "all")
LINK_RADIUS_M = 0.03


def wall_contact_points(scn: Scenario) -> list[tuple[str, float]]:
    """(site, radius) of every point the wall acts on besides the object's contact point, with
    obstacle.contact_bodies = "all": each link capsule's two ends (its joint site and the next
    joint's, the last its tip) with the capsule's radius, a reaction wheel's centre with its disc's,
    and the base's four corners (radius 0); none for "object" (the paper). The largest x of a
    capsule is at one of its ends, so a link's deepest point is always one of these."""
    if scn.obstacle.contact_bodies != "all":
        return []
    out = [(f"base_corner{k}", 0.0) for k in range(1, 5)]
    for ap in scn.appendages:
        if ap.role == "wheel":
            out.append((f"{ap.name}_joint1", _wheel_radius(ap)))
            continue
        out += [(f"{ap.name}_joint{k + 1}", LINK_RADIUS_M) for k in range(ap.n_links)]
        out.append((f"{ap.name}_tip", LINK_RADIUS_M))
    return out


def _wheel_radius(ap) -> float:
    """The drawn radius of a reaction wheel: that of a uniform disc of its mass and inertia."""
    return math.sqrt(2.0 * ap.link_inertia_kgm2[0] / ap.link_mass_kg[0])


def build_mjcf(scn: Scenario, with_object: bool = True, plant: bool = True) -> str:
    """The MJCF of the scenario. with_object and plant (the default): the plant's complete
    description (plugin, sensors, keyframe, custom data; needs the mic.forces plugin loaded to
    compile, see mic_sffr.plant.native). plant=False: the bodies, joints and actuators only."""
    plant = plant and with_object
    b = scn.base
    dt = 1.0 / scn.plant.physics_rate_Hz
    out: list[str] = []
    w = out.append
    w(f'<mujoco model="sffr_{scn.scenario.name}">')
    w('  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>')
    w(f'  <option timestep="{_f(dt)}" gravity="0 0 0" integrator="RK4" density="0" viscosity="0">')
    w('    <flag contact="disable" gravity="disable"/>')
    w('  </option>')
    if plant:
        w(f'  <size nuser_sensor="{NUSER_SENSOR}"/>')
        _write_extension(scn, w)
    w('  <default><geom contype="0" conaffinity="0" group="1" rgba="0.6 0.6 0.7 1"/></default>')
    w('  <worldbody>')
    w('    <body name="base" pos="0 0 0">')
    w('      <joint name="base_x" type="slide" axis="1 0 0" pos="0 0 0"/>')
    w('      <joint name="base_y" type="slide" axis="0 1 0" pos="0 0 0"/>')
    w('      <joint name="base_psi" type="hinge" axis="0 0 1" pos="0 0 0"/>')
    tr = scn.plant_truth            # model error: the plant's masses and inertias, the model's geometry
    w(f'      <inertial pos="0 0 0" mass="{_f(b.mass_kg * tr.base_mass_scale)}" '
      f'diaginertia="{_inertia(b.inertia_kgm2 * tr.base_inertia_scale)}"/>')
    # the drawn base: a square to the farthest mount (the arms sit on its edge; 0.5 m for the paper's)
    half = max([a.mount_radius_m for a in scn.appendages if a.mount_radius_m > 0] or [0.5])
    w(f'      <geom type="box" size="{_f(half)} {_f(half)} 0.05"/>')
    w('      <site name="base_cm" pos="0 0 0"/>')
    if scn.obstacle.contact_bodies == "all":   # the base's corners touch the wall too
        for k, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, -1), (-1, 1)), start=1):
            w(f'      <site name="base_corner{k}" pos="{_v(sx * half, sy * half, 0)}"/>')
    dp = scn.disturbance.base.point_body_m
    w(f'      <site name="base_disturbance" pos="{_v(dp[0], dp[1], 0)}"/>')
    off = scn.derived.rcc_offset_link_m
    j = 0                           # joint index over all appendages (plant_truth's order)
    for ap in scn.appendages:
        mx, my = ap.mount_body_m
        ind = "      "
        closers = []
        for i in range(ap.n_links):
            r, l = ap.link_r_m[i], ap.link_l_m[i]
            pos = _v(mx, my, 0) if i == 0 else _v(ap.link_r_m[i - 1] + ap.link_l_m[i - 1], 0, 0)
            bn = f"{ap.name}_link{i + 1}"
            w(f'{ind}<body name="{bn}" pos="{pos}">')
            w(f'{ind}  <joint name="{ap.name}_joint{i + 1}" type="hinge" axis="0 0 1" pos="0 0 0"/>')
            w(f'{ind}  <inertial pos="{_v(r, 0, 0)}" mass="{_f(ap.link_mass_kg[i] * tr.link_mass_scale[j])}" '
              f'diaginertia="{_inertia(ap.link_inertia_kgm2[i] * tr.link_inertia_scale[j])}"/>')
            j += 1
            if ap.role == "wheel":      # a rotor on its axis: drawn as a disc with a mark
                rw = _wheel_radius(ap)
                w(f'{ind}  <geom type="cylinder" size="{_f(rw)} 0.02" rgba="0.3 0.3 0.35 1"/>')
                w(f'{ind}  <geom type="box" pos="{_v(rw / 2, 0, 0.021)}" '
                  f'size="{_v(rw / 2, 0.005, 0.001)}" rgba="0.9 0.9 0.2 1"/>')
            else:
                w(f'{ind}  <geom type="capsule" fromto="0 0 0 {_v(r + l, 0, 0)}" size="{_f(LINK_RADIUS_M)}"/>')
            w(f'{ind}  <site name="{ap.name}_joint{i + 1}" pos="0 0 0"/>')
            closers.append(f"{ind}</body>")
            ind += "  "
        tip = ap.link_r_m[-1] + ap.link_l_m[-1]
        w(f'{ind}<site name="{ap.name}_tip" pos="{_v(tip, 0, 0)}"/>')
        if ap.end_effector == "rcc":
            w(f'{ind}<site name="rcc_centre" pos="{_v(tip + off[0], off[1], 0)}"/>')
            w(f'{ind}<geom type="capsule" fromto="{_v(tip, 0, 0)} {_v(tip + off[0], off[1], 0)}" '
              f'size="0.015" rgba="0.9 0.5 0.2 1"/>')
        if ap.end_effector == "pivot" and with_object:
            o = scn.object
            m, cm, izz = object_inertial(scn)
            g0, g1 = o.grasp_offset_m[0], kinematics.far_edge_m(o)
            w(f'{ind}<body name="object" pos="{_v(tip, 0, 0)}">')
            w(f'{ind}  <joint name="object_pivot" type="hinge" axis="0 0 1" pos="0 0 0"/>')
            w(f'{ind}  <inertial pos="{_v(cm[0], cm[1], 0)}" mass="{_f(m)}" diaginertia="{_inertia(izz)}"/>')
            w(f'{ind}  <geom type="box" pos="{_v(g0, 0, 0)}" size="{_v(max((g0 + g1) / 2, 0.05), 0.05, 0.05)}" '
              f'rgba="0.2 0.7 0.3 1"/>')
            w(f'{ind}  <site name="object_grasp1" pos="0 0 0"/>')
            w(f'{ind}  <site name="object_cm" pos="{_v(g0, 0, 0)}"/>')
            w(f'{ind}  <site name="object_grasp2" pos="{_v(g0 + g1, 0, 0)}"/>')
            w(f'{ind}</body>')
        for c in reversed(closers):
            w(c)
    w('    </body>')
    w('  </worldbody>')
    w('  <actuator>')
    tx, ty = b.thrust_limit_N
    # actuators named after the DBC command signals they take (CMD_ACTUATORS)
    w(f'    <motor name="BaseFx_N" site="base_cm" gear="1 0 0 0 0 0" ctrlrange="{_v(-tx, tx)}"/>')
    w(f'    <motor name="BaseFy_N" site="base_cm" gear="0 1 0 0 0 0" ctrlrange="{_v(-ty, ty)}"/>')
    w(f'    <motor name="BaseTau_Nm" joint="base_psi" gear="1" '
      f'ctrlrange="{_v(-b.torque_limit_Nm, b.torque_limit_Nm)}"/>')
    limits = [lim for ap in scn.appendages for lim in ap.joint_torque_limit_Nm]
    for (tag, name, k), lim in zip(joint_tags(scn), limits):
        w(f'    <motor name="TauTh{tag}_Nm" joint="{name}_joint{k}" gear="1" ctrlrange="{_v(-lim, lim)}"/>')
    w('  </actuator>')
    if plant:
        _write_plant_parts(scn, w)
    w('</mujoco>')
    return "\n".join(out) + "\n"


def build_model(scn: Scenario, with_object: bool = True, plant: bool = True) -> mujoco.MjModel:
    if plant and with_object:
        from .native import load_plugin
        load_plugin()
    return mujoco.MjModel.from_xml_string(build_mjcf(scn, with_object, plant))


def q_joint_names(scn: Scenario) -> list[str]:
    """Joint names of q, in q order."""
    return ["base_x", "base_y", "base_psi"] + [f"{ap.name}_joint{i + 1}" for ap in scn.appendages
                                               for i in range(ap.n_links)]


def q_indices(model: mujoco.MjModel, scn: Scenario) -> list[int]:
    """qpos (= qvel: no free/ball joints) indices of q = (x0, y0, psi0, th11, ...), in q order."""
    return [int(model.joint(n).qposadr[0]) for n in q_joint_names(scn)]


def object_index(model: mujoco.MjModel) -> int:
    """qpos/qvel index of the object's pivot hinge."""
    return int(model.joint("object_pivot").qposadr[0])


def initial_qpos(model: mujoco.MjModel, scn: Scenario) -> list[float]:
    """The model's qpos at t = 0: q0 of the scenario and (with the object) the pivot angle
    of the object relative to arm 1's last link."""
    out = [0.0] * model.nq
    for i, v in zip(q_indices(model, scn), scn.derived.q0):
        out[i] = v
    q = list(scn.derived.q0)
    if model.njnt > len(q):
        # absolute angle of the pivot arm's last link
        k = 0
        for ap in scn.appendages:
            if ap.end_effector == "pivot":
                a = scn.base.initial_angle_rad + sum(q[3 + k: 3 + k + ap.n_links])
                break
            k += ap.n_links
        rel = scn.derived.object_angle_rad - a
        out[object_index(model)] = math.atan2(math.sin(rel), math.cos(rel))
    return out


# --------------------------------------------------------------------------------------------
# The plant's complete description (with_object=True): the scenario compiled into one MJCF
# that the native plant node and the reference Plant both load, the way mic.h is the compiled DBC.
# --------------------------------------------------------------------------------------------

PLUGIN = "mic.forces"            # plant/plugin/mic_forces.c
PLUGIN_INSTANCE = "forces"
KEYFRAME = "t0"                  # the initial state
NUSER_SENSOR = 9                 # (bias, noise std, quantum) x 3 components per sensor
# <custom> numerics and texts the plant node reads (names "mic_" + key)
CUSTOM_NUMERIC = ("seed", "command_timeout_s", "duration_s", "control_rate_Hz", "momentum_source_Nms",
                  "sensor_delay_cycles")
CUSTOM_TEXT = ("scenario",)
# components of the plugin's diagnostics sensor (not on the bus; ground truth)
DIAG_COMPONENTS = ("rcc_dx_m", "rcc_dy_m", "rcc_vx_m_per_s", "rcc_vy_m_per_s",
                   "wall_penetration_m", "wall_fx_N", "dist_base_on", "dist_arm_on")
UNUSED = "_"                     # a sensor component that fills no signal


def q_names(scn) -> tuple[str, ...]:
    """Names of q's coordinates: x0, y0, psi0, then th<tag> per joint."""
    return ("x0", "y0", "psi0") + tuple(f"th{tag}" for tag, _, _ in joint_tags(scn))


def joint_signal_names(scn: Scenario) -> list[tuple[str, str, str]]:
    """(joint, angle signal, rate signal) per joint in q order: Th<a><k>_rad, DTh<a><k>_rad_per_s
    (joint_tags; the DBC's naming)."""
    return [(f"{name}_joint{k}", f"Th{tag}_rad", f"DTh{tag}_rad_per_s") for tag, name, k in joint_tags(scn)]


def _user(specs) -> str:
    """user data of a sensor: (bias, std, quantum) per component; None = unused component."""
    vals = []
    for sp in specs:
        vals += [0.0, 0.0, 0.0] if sp is None else list(sp)
    return _v(*vals)


def _write_extension(scn: Scenario, w) -> None:
    rcc_arm, da = scn.rcc_arm, scn.disturbance.arm
    db, ob = scn.disturbance.base, scn.obstacle
    cfg = {   # no RCC (one manipulator holds the object by its pivot): empty rcc_site and rcc_body
        "rcc_site": "rcc_centre" if rcc_arm else "", "grasp_site": "object_grasp2", "object_body": "object",
        "rcc_body": f"{rcc_arm.name}_link{rcc_arm.n_links}" if rcc_arm else "", "base_body": "base",
        "trigger_joint": "base_x", "base_dist_site": "base_disturbance",
        "arm_dist_site": f"{da.appendage}_joint{da.joint}",
        "arm_dist_body": f"{da.appendage}_link{da.joint}",     # joint k is this body's origin
        "rcc_stiffness": _v(*scn.rcc.stiffness_N_per_m), "rcc_damping": _v(*scn.rcc.damping_Ns_per_m),
        "wall_x": _f(ob.x_m), "wall_stiffness": _f(ob.stiffness_N_per_m),
        "base_dist_enabled": "1" if db.enabled else "0", "base_dist_force": _v(*db.force_N),
        "base_dist_torque": _f(db.torque_Nm), "base_dist_trigger_x": _f(db.trigger_base_x_m),
        "arm_dist_enabled": "1" if da.enabled else "0", "arm_dist_force": _v(*da.force_N),
        "arm_dist_trigger_x": _f(da.trigger_base_x_m),
        "wall_site": {"grasp2": "object_grasp2", "cm": "object_cm"}[ob.contact_point],
    }
    extra = wall_contact_points(scn)
    if extra:   # absent for the paper's "object": its MJCF stays as it was
        cfg["wall_extra_sites"] = " ".join(n for n, _ in extra)
        cfg["wall_extra_radii"] = _v(*(r for _, r in extra))
    w('  <extension>')
    w(f'    <plugin plugin="{PLUGIN}">')
    w(f'      <instance name="{PLUGIN_INSTANCE}">')
    for k, v in cfg.items():
        w(f'        <config key="{k}" value="{v}"/>')
    w('      </instance>')
    w('    </plugin>')
    w('  </extension>')


def _write_plant_parts(scn: Scenario, w) -> None:
    """Tendon (object angle), sensors named after the DBC signals, keyframe, custom data."""
    S = scn.sensors
    g = lambda name, i: (S[name].bias[i], S[name].noise_std[i], S[name].quantum[i])  # noqa: E731
    piv = scn.pivot_arm
    w('  <tendon>')
    w('    <fixed name="object_angle">')
    for j in ["base_psi"] + [f"{piv.name}_joint{k + 1}" for k in range(piv.n_links)] + ["object_pivot"]:
        w(f'      <joint joint="{j}" coef="1"/>')
    w('    </fixed>')
    w('  </tendon>')
    w('  <sensor>')
    for i, (j, sig) in enumerate((("base_x", "BaseX_m"), ("base_y", "BaseY_m"), ("base_psi", "BasePsi_rad"))):
        w(f'    <jointpos name="{sig}" joint="{j}" user="{_user([g("base_pose", i)])}"/>')
    for i, (j, sig) in enumerate((("base_x", "BaseVx_m_per_s"), ("base_y", "BaseVy_m_per_s"),
                                  ("base_psi", "BaseOmega_rad_per_s"))):
        w(f'    <jointvel name="{sig}" joint="{j}" user="{_user([g("base_rate", i)])}"/>')
    for i, (j, ang, _) in enumerate(joint_signal_names(scn)):
        w(f'    <jointpos name="{ang}" joint="{j}" user="{_user([g("joint_angle", i)])}"/>')
    for i, (j, _, rate) in enumerate(joint_signal_names(scn)):
        w(f'    <jointvel name="{rate}" joint="{j}" user="{_user([g("joint_rate", i)])}"/>')
    w(f'    <framepos name="ObjX_m+ObjY_m+{UNUSED}" objtype="site" objname="object_cm" '
      f'user="{_user([g("object_pose", 0), g("object_pose", 1), None])}"/>')
    w(f'    <tendonpos name="ObjTheta_rad" tendon="object_angle" user="{_user([g("object_pose", 2)])}"/>')
    w(f'    <framelinvel name="ObjVx_m_per_s+ObjVy_m_per_s+{UNUSED}" objtype="site" objname="object_cm" '
      f'user="{_user([g("object_rate", 0), g("object_rate", 1), None])}"/>')
    w(f'    <tendonvel name="ObjOmega_rad_per_s" tendon="object_angle" '
      f'user="{_user([g("object_rate", 2)])}"/>')
    # EE1: the pivot reaction (arm 1 on the object), site frame in MuJoCo, rotated by the sampler
    w(f'    <force name="Ee1Fx_N+Ee1Fy_N+{UNUSED}" site="object_grasp1" '
      f'user="{_user([g("ee_force", 0), g("ee_force", 1), None])}"/>')
    w(f'    <torque name="{UNUSED}+{UNUSED}+Ee1Nz_Nm" site="object_grasp1" '
      f'user="{_user([None, None, g("ee_force", 2)])}"/>')
    # EE2: the RCC force on the object (with no RCC the plugin's first sensor reads 0 and fills no
    # signal), and the plugin's diagnostics (ground truth only)
    if scn.rcc_arm:
        w(f'    <plugin name="Ee2Fx_N+Ee2Fy_N+Ee2Nz_Nm" instance="{PLUGIN_INSTANCE}" '
          f'user="{_user([g("ee_force", 0), g("ee_force", 1), g("ee_force", 2)])}"/>')
    else:
        w(f'    <plugin name="{UNUSED}+{UNUSED}+{UNUSED}" instance="{PLUGIN_INSTANCE}"/>')
    w(f'    <plugin name="{"+".join(DIAG_COMPONENTS)}" instance="{PLUGIN_INSTANCE}"/>')
    w('  </sensor>')
    w('  <keyframe>')
    # qpos layout of the tree (MuJoCo's depth-first dof order) from the model without these parts
    bare = mujoco.MjModel.from_xml_string(build_mjcf(scn, with_object=True, plant=False))
    w(f'    <key name="{KEYFRAME}" qpos="{_v(*initial_qpos(bare, scn))}"/>')
    w('  </keyframe>')
    w('  <custom>')
    nums = {"seed": scn.plant.seed, "command_timeout_s": scn.plant.command_timeout_s,
            "duration_s": scn.scenario.duration_s, "control_rate_Hz": scn.controller.rate_Hz,
            "momentum_source_Nms": scn.object.momentum_source.angular_momentum_Nms,
            "sensor_delay_cycles": scn.plant.sensor_delay_cycles}
    for k in CUSTOM_NUMERIC:
        w(f'    <numeric name="mic_{k}" data="{_f(nums[k])}"/>')
    w(f'    <text name="mic_scenario" data="{scn.scenario.name}"/>')
    w('  </custom>')
