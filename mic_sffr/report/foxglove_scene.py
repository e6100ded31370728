"""The robot as Foxglove's own 3D messages: every body's pose as ``foxglove.FrameTransforms`` and
its geometry as ``foxglove.SceneUpdate``, from the run's own plant.xml, so Foxglove's 3D panel
draws base, arms, object and wall for any robot the plant ran (mic_sffr/report/telemetry_mcap.py writes
them into telemetry.mcap; mic_sffr/live/foxglove_bridge.py sends them live).

    scene = Scene.for_run(RUN_DIR)          # RUN_DIR/plant.xml and scenario.json
    scene.transforms(truth_msg, t_ns)       # -> foxglove.messages.FrameTransforms
    scene.update(t_ns)                      # -> foxglove.messages.SceneUpdate

Frames: ``world`` (the plant's inertial frame) -> one frame per MuJoCo body, named as the body
(``base``, ``arm1_link1``, ..., ``object``), its translation and rotation MuJoCo's kinematics of
one MIC_PLANT_TRUTH record (q in the DBC's order and the object's absolute angle:
obstacle_reach.pose_setter, the rule `make view` replays). Entities: one per body, locked to its
frame, with a primitive per geom (box -> cube, sphere -> sphere, capsule -> cylinder and two
end spheres, cylinder -> cylinder; another type is drawn as its bounding box) in the geom's
colour, and the scenario's wall ([obstacle] x_m) as a grey slab in ``world``. Schemas and
encodings are the foxglove-sdk's (protobuf), so no Foxglove schema is retyped here.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

TF_TOPIC = "/tf"
SCENE_TOPIC = "/scene"
WORLD = "world"
WALL_THICKNESS_M = 0.05     # drawing only: the plant's wall is a half-plane x > x_m
WALL_HEIGHT_M = 8.0         # its drawn extent along y, centred on the base's start


def _fm():
    from foxglove import messages
    return messages


def schemas() -> dict[str, object]:
    """{topic: foxglove.Schema} of the two topics (protobuf, from the foxglove-sdk)."""
    fm = _fm()
    return {TF_TOPIC: fm.FrameTransforms.get_schema(), SCENE_TOPIC: fm.SceneUpdate.get_schema()}


def _stamp(t_ns: int):
    return _fm().Timestamp(sec=int(t_ns // 1_000_000_000), nsec=int(t_ns % 1_000_000_000))


def _pose(pos, quat_wxyz):
    fm = _fm()
    return fm.Pose(position=fm.Vector3(x=float(pos[0]), y=float(pos[1]), z=float(pos[2])),
                   orientation=fm.Quaternion(x=float(quat_wxyz[1]), y=float(quat_wxyz[2]),
                                             z=float(quat_wxyz[3]), w=float(quat_wxyz[0])))


class Scene:
    """A compiled plant model and its obstacle, posed from truth records."""

    def __init__(self, model, wall_x_m: float | None = None, wall_y_m: float = 0.0):
        import mujoco

        from mic_sffr.analysis.obstacle_reach import pose_setter
        if isinstance(model, (str, Path)):
            from mic_sffr.plant.native import load_plugin
            load_plugin()
            model = mujoco.MjModel.from_xml_path(str(model))
        self.m = model
        self.d = mujoco.MjData(model)
        self._set_pose = pose_setter(model)
        self.bodies = [model.body(b).name for b in range(1, model.nbody)]
        self.wall_x_m = wall_x_m
        self.wall_y_m = wall_y_m

    @classmethod
    def for_run(cls, run_dir) -> "Scene":
        """The Scene of a run folder: its plant.xml, and the wall of its scenario.json if any.
        FileNotFoundError naming the file when plant.xml is missing."""
        run_dir = Path(run_dir)
        model = run_dir / "plant.xml"
        if not model.is_file():
            raise FileNotFoundError(f"{model}: no plant model (a run folder of `make run` holds one)")
        wall = None
        scn = run_dir / "scenario.json"
        if scn.is_file():
            ob = json.loads(scn.read_text()).get("obstacle") or {}
            wall = ob.get("x_m")
        sc = cls(model, None if wall is None else float(wall))
        sc.wall_y_m = float(sc.m.key_qpos[0][1]) if sc.m.nkey else 0.0
        return sc

    def pose(self, q, object_angle_rad: float) -> None:
        """MuJoCo's kinematics of one truth state (positions only) into self.d."""
        import mujoco
        self._set_pose(self.d, np.asarray(q, float), float(object_angle_rad))
        mujoco.mj_kinematics(self.m, self.d)

    def transforms(self, q, object_angle_rad: float, t_ns: int):
        """foxglove FrameTransforms world -> every body, at t_ns."""
        fm = _fm()
        self.pose(q, object_angle_rad)
        ts = _stamp(t_ns)
        out = []
        for b, name in enumerate(self.bodies, start=1):
            p, qw = self.d.xpos[b], self.d.xquat[b]
            out.append(fm.FrameTransform(
                timestamp=ts, parent_frame_id=WORLD, child_frame_id=name,
                translation=fm.Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                rotation=fm.Quaternion(x=float(qw[1]), y=float(qw[2]), z=float(qw[3]), w=float(qw[0]))))
        return fm.FrameTransforms(transforms=out)

    def _geom_primitives(self, g: int, prims: dict) -> None:
        import mujoco
        fm = _fm()
        m = self.m
        t = int(m.geom_type[g])
        G = mujoco.mjtGeom
        BOX, SPHERE, CAPSULE, CYLINDER = (int(G.mjGEOM_BOX), int(G.mjGEOM_SPHERE), int(G.mjGEOM_CAPSULE),
                                          int(G.mjGEOM_CYLINDER))
        s = m.geom_size[g]
        r = m.geom_rgba[g]
        color = fm.Color(r=float(r[0]), g=float(r[1]), b=float(r[2]), a=float(r[3]))
        pos, quat = m.geom_pos[g], m.geom_quat[g]
        if t == BOX:
            prims["cubes"].append(fm.CubePrimitive(pose=_pose(pos, quat), color=color,
                                                   size=fm.Vector3(x=2 * s[0], y=2 * s[1], z=2 * s[2])))
        elif t == SPHERE:
            prims["spheres"].append(fm.SpherePrimitive(pose=_pose(pos, quat), color=color,
                                                       size=fm.Vector3(x=2 * s[0], y=2 * s[0], z=2 * s[0])))
        elif t in (CAPSULE, CYLINDER):
            prims["cylinders"].append(fm.CylinderPrimitive(pose=_pose(pos, quat), color=color, bottom_scale=1.0,
                                                           top_scale=1.0,
                                                           size=fm.Vector3(x=2 * s[0], y=2 * s[0], z=2 * s[1])))
            if t == CAPSULE:   # its round ends: spheres at +-half length on local z
                R = np.empty(9)
                mujoco.mju_quat2Mat(R, quat)
                axis = R.reshape(3, 3)[:, 2]
                for sign in (-1.0, 1.0):
                    prims["spheres"].append(fm.SpherePrimitive(
                        pose=_pose(pos + sign * s[1] * axis, quat), color=color,
                        size=fm.Vector3(x=2 * s[0], y=2 * s[0], z=2 * s[0])))
        else:                                       # mesh, ellipsoid, ...: its local bounding box
            aabb = m.geom_aabb[g]
            prims["cubes"].append(fm.CubePrimitive(pose=_pose(pos + aabb[:3], quat), color=color,
                                                   size=fm.Vector3(x=2 * aabb[3], y=2 * aabb[4], z=2 * aabb[5])))

    def update(self, t_ns: int):
        """foxglove SceneUpdate: one entity per body (frame-locked, its geoms) and the wall."""
        fm = _fm()
        ts = _stamp(t_ns)
        entities = []
        for b, name in enumerate(self.bodies, start=1):
            prims = {"cubes": [], "spheres": [], "cylinders": []}
            for g in range(self.m.ngeom):
                if int(self.m.geom_bodyid[g]) == b:
                    self._geom_primitives(g, prims)
            if any(prims.values()):
                entities.append(fm.SceneEntity(timestamp=ts, frame_id=name, id=name, frame_locked=True, **prims))
        if self.wall_x_m is not None:
            entities.append(fm.SceneEntity(
                timestamp=ts, frame_id=WORLD, id="wall", frame_locked=False,
                cubes=[fm.CubePrimitive(
                    pose=_pose((self.wall_x_m + WALL_THICKNESS_M / 2, self.wall_y_m, 0.0), (1, 0, 0, 0)),
                    size=fm.Vector3(x=WALL_THICKNESS_M, y=WALL_HEIGHT_M, z=0.2),
                    color=fm.Color(r=0.5, g=0.5, b=0.5, a=0.6))]))
        return fm.SceneUpdate(entities=entities)
