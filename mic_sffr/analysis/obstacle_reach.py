"""What reaches past the wall. The plant's wall ([obstacle] x_m) acts on one point of the object
([obstacle] contact_point: its grasp edge or its CM), and with [obstacle] contact_bodies = "all"
on every link and the base too; with the paper's "object" nothing else feels it. A body whose geometry
passes the wall anyway (an arm link that swings past it while the object is held off) moves
through it unopposed: this module finds such bodies in a run, from its ground truth, so the run's
summary and verdict say so instead of letting a drawing show it.

    reach(model_path, truth, x_wall_m, stride=10) -> {...}

Pose of each logged sample from MIC_PLANT_TRUTH (q in the DBC's order and the object's absolute
angle, as `make view` replays it: set_pose), MuJoCo's kinematics on the run's own plant.xml, and
the largest x of each geom in the world: exact for the writer's capsules and boxes (mic_sffr/plant/
model.py), the oriented bounding box for any other type. A body "passes" when that x exceeds the
wall by more than `tol_m` (default 1 mm); the body that carries the contact point is named as
the modeled one (its geometry may pass by the contact's own penetration).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

CONTACT_SITE = {"grasp2": "object_grasp2", "cm": "object_cm"}   # [obstacle] contact_point -> site


def pose_setter(m):
    """set(d, q, object_angle): the plant's state of one truth record (positions only): q in the
    order of the model's joint-position sensors (the DBC's), the object's pivot from its
    absolute angle minus the joints above it (the object_angle tendon). Truth's q has room for 8
    coordinates; the model's sensors say how many are this robot's."""
    import mujoco
    q_sensors = [i for i in range(m.nsensor) if m.sensor_type[i] == mujoco.mjtSensor.mjSENS_JOINTPOS]
    qadr = [int(m.jnt_qposadr[m.sensor_objid[i]]) for i in q_sensors]
    piv = int(m.jnt_qposadr[m.joint("object_pivot").id])
    ten = m.tendon("object_angle").id
    adr, num = int(m.tendon_adr[ten]), int(m.tendon_num[ten])
    others = [int(m.jnt_qposadr[m.wrap_objid[adr + k]]) for k in range(num)]
    others = [j for j in others if j != piv]

    def set_pose(d, q, object_angle: float) -> None:
        d.qpos[qadr] = q[:len(qadr)]   # the truth's q holds 8; a robot with fewer joints: NaN after its own
        d.qpos[piv] = object_angle - sum(d.qpos[j] for j in others)
    return set_pose


def geom_max_x(m, d, g: int) -> float:
    """The largest world x of geom g's surface (planar robot: the z extent does not matter)."""
    import mujoco
    R = d.geom_xmat[g].reshape(3, 3)
    c = d.geom_xpos[g]
    size = m.geom_size[g]
    t = m.geom_type[g]
    if t == mujoco.mjtGeom.mjGEOM_SPHERE:
        return float(c[0] + size[0])
    if t == mujoco.mjtGeom.mjGEOM_CAPSULE:    # segment along the local z axis, half length size[1]
        return float(c[0] + abs(R[0, 2]) * size[1] + size[0])
    if t == mujoco.mjtGeom.mjGEOM_BOX:
        return float(c[0] + np.abs(R[0, :]) @ size[:3])
    lo, hi = m.geom_aabb[g][:3], m.geom_aabb[g][3:]   # local box: centre, half sizes
    return float(c[0] + R[0, :] @ lo + np.abs(R[0, :]) @ hi)


def reach(model, truth, x_wall_m: float, contact_point: str = "grasp2", stride: int = 10,
          tol_m: float = 1e-3, contact_bodies: str = "object") -> dict:
    """Every body whose geometry passes x_wall_m by more than tol_m in the truth samples (every
    `stride`-th): first and last time, deepest pass and when, the share of sampled time. `model`:
    the plant's MjModel or the path of its MJCF (a run's plant.xml); `truth`: MIC_PLANT_TRUTH
    columns (utime, q, object_angle_rad). contact_bodies = "all" ([obstacle]): every body is a
    modeled contact (the wall pushes it back; its pass is the spring's penetration)."""
    import mujoco
    if isinstance(model, (str, Path)):
        from mic_sffr.plant.native import load_plugin
        load_plugin()
        model = mujoco.MjModel.from_xml_path(str(model))
    m = model
    d = mujoco.MjData(m)
    set_pose = pose_setter(m)
    t_s = np.asarray(truth["utime"], float) * 1e-6
    idx = np.arange(0, len(t_s), max(1, stride))
    site = CONTACT_SITE.get(contact_point)
    modeled = int(m.site_bodyid[m.site(site).id]) if site else -1
    bodies = {}
    for k in idx:
        set_pose(d, truth["q"][k], truth["object_angle_rad"][k])
        mujoco.mj_kinematics(m, d)
        depth = {}
        for g in range(m.ngeom):
            b = int(m.geom_bodyid[g])
            if b == 0:
                continue
            x = geom_max_x(m, d, g) - x_wall_m
            depth[b] = max(depth.get(b, -np.inf), x)
        for b, x in depth.items():
            if x <= tol_m:
                continue
            e = bodies.setdefault(b, {"first_t_s": float(t_s[k]), "last_t_s": float(t_s[k]), "max_m": x,
                                      "max_at_s": float(t_s[k]), "samples": 0})
            e["last_t_s"] = float(t_s[k])
            e["samples"] += 1
            if x > e["max_m"]:
                e["max_m"], e["max_at_s"] = x, float(t_s[k])
    out = {"x_wall_m": x_wall_m, "contact_point": contact_point, "modeled_body": m.body(modeled).name
           if modeled >= 0 else None, "tolerance_m": tol_m, "stride": int(max(1, stride)),
           "sampled": int(len(idx)), "bodies": {}}
    for b, e in sorted(bodies.items(), key=lambda kv: kv[1]["first_t_s"]):
        out["bodies"][m.body(b).name] = dict(e, max_m=round(e["max_m"], 4),
                                             share=round(e["samples"] / len(idx), 4),
                                             modeled=(b == modeled or contact_bodies == "all"))
    out["contact_bodies"] = contact_bodies
    return out


def verdict_line(r: dict | None) -> str | None:
    """One line for the run's verdict: the bodies that pass the wall unopposed (not the modeled
    one), or with contact_bodies = "all" the bodies the wall pushed back; None when nothing does."""
    if not r:
        return None
    if r.get("contact_bodies") == "all":
        hit = sorted(r["bodies"].items(), key=lambda ne: -ne[1]["max_m"])
        if not hit:
            return None
        parts = ", ".join(f"{n} from t = {e['first_t_s']:.2f} s (pressed {1e3 * e['max_m']:.1f} mm in at "
                          f"{e['max_at_s']:.2f} s)" for n, e in hit[:3])
        more = f" and {len(hit) - 3} more (summary.json past_obstacle)" if len(hit) > 3 else ""
        return f"wall at x = {r['x_wall_m']:g} m touched (contact_bodies = all: every body feels it): {parts}{more}"
    free = sorted(((n, e) for n, e in r["bodies"].items() if not e["modeled"]), key=lambda ne: -ne[1]["max_m"])
    if not free:
        return None
    parts = ", ".join(f"{n} from t = {e['first_t_s']:.2f} s (up to {1e3 * e['max_m']:.0f} mm at {e['max_at_s']:.2f} s)"
                      for n, e in free[:3])
    more = f" and {len(free) - 3} more (summary.json past_obstacle)" if len(free) > 3 else ""
    return (f"past the wall at x = {r['x_wall_m']:g} m, unopposed: {parts}{more}; the plant's wall acts "
            f"on the {r['modeled_body']}'s {r['contact_point']} point only")


def for_run(run_dir: Path, truth) -> dict | None:
    """reach() of a run folder (its plant.xml and scenario.json), or None when either is missing
    or the scenario has no obstacle."""
    import json
    run_dir = Path(run_dir)
    model, scn = run_dir / "plant.xml", run_dir / "scenario.json"
    if not model.is_file() or not scn.is_file() or truth is None or truth.n == 0:
        return None
    ob = json.loads(scn.read_text()).get("obstacle")
    if not ob or ob.get("x_m") is None:
        return None
    return reach(model, truth, float(ob["x_m"]), ob.get("contact_point", "grasp2"),
                 contact_bodies=ob.get("contact_bodies", "object"))
