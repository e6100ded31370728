"""The reference plant: the plant's compiled MJCF (mic_sffr/plant/model.py), its mic.forces engine
plugin and the C sensor sampler (mic_sffr/plant/native.py), driven from Python. The native plant node
(plant/) runs the same MJCF, plugin and sampler; this class is what tests, ``describe`` and
``simulate`` use, and the oracle the node's bus payloads are checked against.

Interface (all times in simulated seconds):

* ``reset()``            back to the keyframe t0 (and the sampler's seed);
* ``apply_command(cmd)`` zero-order hold from now on (MuJoCo clamps ctrl to ctrlrange);
* ``step_to(t_s)``       integrate up to ``t_s`` (rounded to the physics step);
* ``sample(t_s)``        step to ``t_s`` if given, then one noisy :class:`SensorSample`;
* ``sensor_values()``    one noisy sample of the bus's sensor signals, in DBC order;
* ``ground_truth()``     the true state and forces, for telemetry and tests.

The RCC, obstacle and disturbance forces are the plugin's (inside every integrator stage, as
body wrenches in xfrc_applied); their state (RCC deflection, wall, disturbance switches) is read
from the plugin's diagnostics sensor and state.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Sequence

import mujoco
import numpy as np

from . import model as mdl
from mic_sffr.bus import load_database
from mic_sffr.bus.robot_dbc import grasping
from .native import Sampler, load_plugin, momentum_of
from mic_sffr.scenario.scenario import Scenario

SENSORS_OFF = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
UNSTABLE_WARNINGS = tuple(int(w) for w in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                                           mujoco.mjtWarning.mjWARN_BADQACC))

# MuJoCo 4 times every stage of a step with clock_gettime (mjData.timer, statistics only). Where
# that is a real system call (user-mode Linux has no vDSO: ~100-200 us a call, 5-9 ms a step;
# tools/vcan/README.md) MIC_MJ_TIMERS=0 gives MuJoCo a constant clock instead: the timer
# statistics read 0, the physics is the same (tests/vcan/test_mj_timers.py). The native node
# always runs with a constant clock.
if os.environ.get("MIC_MJ_TIMERS") == "0":
    mujoco.set_mjcb_time(lambda: 0.0)

# Signals of a sensor frame that the node fills, not the sensors.
FRAME_SIGNALS = ("E2eCrc", "E2eCounter", "Saturated", "Cycle", "SampleTime_s", "SecOcMac")


def sensor_frames(db=None) -> list[str]:
    """The DBC's sensor frames: PLANT-sent messages that answer a SYNC (carry its Cycle), by frame ID."""
    db = db or load_database()
    return [s.name for s in db.specs
            if s.sender == "PLANT" and any(g.name == "Cycle" for g in s.message.signals)]


def sensor_signals(db=None) -> list[str]:
    """The sensor-filled signals of the sensor frames, in DBC order (frame ID, then layout)."""
    db = db or load_database()
    return [g.name for f in sensor_frames(db) for g in db.spec(f).message.signals
            if g.name not in FRAME_SIGNALS]


@dataclass(frozen=True)
class Command:
    """Actuator command: body-frame base thrust [N], base torque [N m], joint torques [N m]
    (joints in q order: th11, th12, th21, th22, th31)."""
    thrust_body_N: tuple[float, float] = (0.0, 0.0)
    base_torque_Nm: float = 0.0
    joint_torque_Nm: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)

    def as_vector(self) -> np.ndarray:
        return np.array([*self.thrust_body_N, self.base_torque_Nm, *self.joint_torque_Nm], float)


@dataclass(frozen=True)
class SensorSample:
    """One sensor sample (noise, bias and quantisation applied). Inertial frame unless noted.
    ``ee_force[i] = (fx, fy, nz)``: the force and moment end-effector i exerts ON the object,
    at its grasp point (EE1: the pivot reaction, EE2: the RCC force)."""
    t_s: float
    base_pose: tuple[float, float, float]        # x0, y0 [m], psi0 [rad]
    base_rate: tuple[float, float, float]        # [m/s, m/s, rad/s]
    joint_angle: tuple[float, ...]               # [rad], q order
    joint_rate: tuple[float, ...]                # [rad/s]
    object_pose: tuple[float, float, float]      # xG, yG [m], theta [rad] (absolute)
    object_rate: tuple[float, float, float]
    ee_force: tuple[tuple[float, float, float], ...]   # per end-effector


def _groups(scn: Scenario) -> dict[str, tuple[str, ...]]:
    """SensorSample fields -> the DBC signals that fill them (names as model.py writes them)."""
    joints = mdl.joint_signal_names(scn)
    return {
        "base_pose": ("BaseX_m", "BaseY_m", "BasePsi_rad"),
        "base_rate": ("BaseVx_m_per_s", "BaseVy_m_per_s", "BaseOmega_rad_per_s"),
        "joint_angle": tuple(a for _, a, _ in joints),
        "joint_rate": tuple(r for _, _, r in joints),
        "object_pose": ("ObjX_m", "ObjY_m", "ObjTheta_rad"),
        "object_rate": ("ObjVx_m_per_s", "ObjVy_m_per_s", "ObjOmega_rad_per_s"),
        # one group per end-effector (the grasping appendages: ee1 the pivot, ee2 the RCC)
        **{f"ee{e}": (f"Ee{e}Fx_N", f"Ee{e}Fy_N", f"Ee{e}Nz_Nm")
           for e in range(1, 1 + len(grasping(scn)))},
    }


class Plant:
    def __init__(self, scn: Scenario, *, watchdog: bool = True):
        self.scn = scn
        self.mjcf = mdl.build_mjcf(scn)
        load_plugin()
        self.model = m = mujoco.MjModel.from_xml_string(self.mjcf)
        self.data = mujoco.MjData(m)
        self.dt = float(m.opt.timestep)
        self.rate_Hz = scn.plant.physics_rate_Hz
        self.watchdog = watchdog
        self.qi = np.array(mdl.q_indices(m, scn))
        self.oi = mdl.object_index(m)
        site = lambda n: int(m.site(n).id)   # noqa: E731
        body = lambda n: int(m.body(n).id)   # noqa: E731
        self.s_cm = site("object_cm")
        self.s_g1 = site("object_grasp1")
        self.s_g2 = site("object_grasp2")
        self.s_rcc = site("rcc_centre") if scn.rcc_arm else None
        self.s_bdist = site("base_disturbance")
        self.s_tips = [site(f"{a.name}_tip") for a in scn.appendages]
        self.b_base = body("base")
        self.b_obj = body("object")
        da = scn.disturbance.arm
        self.s_adist = site(f"{da.appendage}_joint{da.joint}")
        self.limits = np.array(m.actuator_ctrlrange[:, 1])
        self.key = int(m.key(mdl.KEYFRAME).id)
        from mic_sffr.bus.robot_dbc import robot_bus
        self.signals = sensor_signals(robot_bus(scn))   # the robot's bus (mic.dbc for the paper's)
        self.sampler = Sampler(m, self.data, self.signals, scn.plant.seed)
        self.truth_sampler = Sampler(m, self.data, [n for g in _groups(scn).values() for n in g], 0)
        self._index = {n: i for i, n in enumerate(self.signals)}
        diag = next(i for i in range(m.nsensor) if m.sensor(i).name == "+".join(mdl.DIAG_COMPONENTS))
        self._diag = int(m.sensor_adr[diag])
        # the RCC force: the plugin's first sensor (it reads 0 on a robot with no RCC)
        self._ee2 = int(m.sensor_adr[next(i for i in range(m.nsensor)
                                          if m.sensor_type[i] == mujoco.mjtSensor.mjSENS_PLUGIN)])
        self._state = int(m.plugin_stateadr[0])
        self._groups = _groups(scn)
        self.reset()

    # ---------------------------------------------------------------- state
    def reset(self) -> None:
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, self.key)
        self._k = 0                      # physics steps since t = 0
        self.sampler.reseed()
        self.requested = np.zeros(m.nu)
        self.applied = np.zeros(m.nu)
        self._cmd_time = 0.0
        self.watchdog_tripped = False
        mujoco.mj_forward(m, d)

    @property
    def t_s(self) -> float:
        return self._k * self.dt

    @property
    def diverged(self) -> bool:
        """MuJoCo found a NaN, Inf or huge position, velocity or acceleration and reset the state to
        qpos0: what follows is not the robot's (the native node ends its run there)."""
        return any(self.data.warning[w].number > 0 for w in UNSTABLE_WARNINGS)

    def set_velocity(self, qvel: Sequence[float]) -> None:
        """Set the model's qvel directly (tests: free-floating runs with random velocities)."""
        self.data.qvel[:] = qvel
        mujoco.mj_forward(self.model, self.data)

    # ---------------------------------------------------------------- plugin state
    @property
    def _diag_values(self) -> np.ndarray:
        return self.data.sensordata[self._diag:self._diag + len(mdl.DIAG_COMPONENTS)]

    @property
    def rcc_state(self) -> tuple[float, ...]:
        """RCC deflection (x, y) [m], its rate (x, y) [m/s], force on the object (x, y) [N]: at the
        state of the last mj_forward."""
        dv = self._diag_values
        f = self.data.sensordata[self._ee2:self._ee2 + 2]
        return (float(dv[0]), float(dv[1]), float(dv[2]), float(dv[3]), float(f[0]), float(f[1]))

    @property
    def wall_state(self) -> tuple[float, float]:
        """Wall penetration [m] (>= 0) and wall force x on the object [N]."""
        dv = self._diag_values
        return float(dv[4]), float(dv[5])

    def disturbance_state(self) -> dict:
        s = self.data.plugin_state[self._state:self._state + 4]
        return {"base": (bool(s[0]), float(s[2]) if s[0] else None),
                "arm": (bool(s[1]), float(s[3]) if s[1] else None)}

    # ---------------------------------------------------------------- commands and time
    def apply_command(self, cmd: Command | Sequence[float]) -> np.ndarray:
        """Hold ``cmd`` from now on. Non-finite channels are applied as 0; MuJoCo clamps each
        channel to its ctrlrange. Returns the applied vector."""
        v = cmd.as_vector() if isinstance(cmd, Command) else np.asarray(cmd, float).reshape(-1)
        if v.shape != (self.model.nu,):
            raise ValueError(f"command needs {self.model.nu} channels, got {v.shape}")
        self.requested = v.copy()
        v = np.where(np.isfinite(v), v, 0.0)
        self.data.ctrl[:] = v
        self.applied = np.clip(v, -self.limits, self.limits)
        self._cmd_time = self.t_s
        self.watchdog_tripped = False
        return self.applied.copy()

    def saturation_mask(self) -> int:
        """Bit i: the requested channel i was clipped to its ctrlrange, or not finite."""
        mask = 0
        for i, r in enumerate(self.requested):
            if not (abs(r) <= self.limits[i]):
                mask |= 1 << i
        return mask

    def step_to(self, t_s: float) -> None:
        """Integrate up to t_s (nearest physics step). Going back in time is an error."""
        target = int(round(t_s * self.rate_Hz))
        if target < self._k:
            raise ValueError(f"step_to({t_s}): plant time is already {self.t_s}")
        self._advance(target - self._k)

    def _advance(self, n: int) -> None:
        """n physics steps; the watchdog zeroes the actuators once plant time since the last
        command reaches command_timeout_s (checked at step boundaries)."""
        m, d = self.model, self.data
        timeout_k = int(math.floor((self._cmd_time + self.scn.plant.command_timeout_s)
                                   * self.rate_Hz + 1e-9))
        while n > 0:
            if self.watchdog and not self.watchdog_tripped and self._k >= timeout_k \
                    and np.any(self.applied != 0.0):
                self.applied = np.zeros(m.nu)
                d.ctrl[:] = 0.0
                self.watchdog_tripped = True
            chunk = n
            if self.watchdog and not self.watchdog_tripped and self._k < timeout_k:
                chunk = min(n, timeout_k - self._k)
            # sensors are read only at sample time: skip them inside the steps (no feedback)
            m.opt.disableflags |= SENSORS_OFF
            mujoco.mj_step(m, d, nstep=chunk)
            m.opt.disableflags &= ~SENSORS_OFF
            self._k += chunk
            n -= chunk

    # ---------------------------------------------------------------- measurements
    def sensor_values(self) -> np.ndarray:
        """One noisy sample of the sensor signals (self.signals, DBC order) at the current state."""
        mujoco.mj_forward(self.model, self.data)
        return self.sampler.sample()

    def sample(self, t_s: float | None = None) -> SensorSample:
        if t_s is not None:
            self.step_to(t_s)
        v = self.sensor_values()
        g = {k: tuple(float(v[self._index[n]]) for n in names) for k, names in self._groups.items()}
        return SensorSample(t_s=self.t_s, base_pose=g["base_pose"], base_rate=g["base_rate"],
                            joint_angle=g["joint_angle"], joint_rate=g["joint_rate"],
                            object_pose=g["object_pose"], object_rate=g["object_rate"],
                            ee_force=tuple(g[k] for k in g if k.startswith("ee")))

    def _true_groups(self) -> dict:
        mujoco.mj_forward(self.model, self.data)
        t = self.truth_sampler.truth()
        out, k = {}, 0
        for name, names in self._groups.items():
            out[name] = t[k:k + len(names)]
            k += len(names)
        return out

    def momentum(self) -> dict:
        """System CM, its velocity, linear momentum, angular momentum about the system CM and about
        the inertial origin (z, each plus the object's internal L_s) and kinetic energy: the native
        node's one definition (plant/sampler/mic_sampler.h mic_momentum_of)."""
        m, d = self.model, self.data
        mujoco.mj_forward(m, d)
        mo = momentum_of(m, d, self.scn.object.momentum_source.angular_momentum_Nms)
        P = np.array(mo.p[:])
        return {"system_cm_m": np.array(mo.cm[:]), "cm_velocity_m_per_s": P / mo.mass, "linear_momentum_Ns": P,
                "angular_momentum_about_cm_Nms": float(mo.l_cm),
                "angular_momentum_about_origin_Nms": float(mo.l_origin),
                "kinetic_energy_J": float(mo.kinetic_energy), "total_mass_kg": float(mo.mass)}

    def points(self) -> dict:
        """World positions of the named points (current state)."""
        d = self.data
        mujoco.mj_forward(self.model, d)
        xy = lambda s: d.site_xpos[s][0:2].copy()   # noqa: E731
        out = {"object_grasp1": xy(self.s_g1), "object_cm": xy(self.s_cm),
               "object_grasp2": xy(self.s_g2),
               **({"rcc_centre": xy(self.s_rcc)} if self.s_rcc is not None else {}),
               "base_disturbance_point": xy(self.s_bdist),
               "arm_disturbance_point": xy(self.s_adist)}
        for a, s in zip(self.scn.appendages, self.s_tips):
            out[f"{a.name}_tip"] = xy(s)
        out["bodies_cm"] = {self.model.body(b).name: d.xipos[b][0:2].copy()
                            for b in range(1, self.model.nbody)}
        return out

    def ground_truth(self) -> dict:
        tv = self._true_groups()
        d = self.data
        psi = d.qpos[self.qi[2]]
        c, s = math.cos(psi), math.sin(psi)
        af = d.actuator_force.copy()
        mom = self.momentum()
        r = self.rcc_state
        pen, fw = self.wall_state
        db, da = self.scn.disturbance.base, self.scn.disturbance.arm
        ds = self.disturbance_state()
        bon, aon = ds["base"][0], ds["arm"][0]
        return {
            "t_s": self.t_s,
            "q": d.qpos[self.qi].copy(), "qdot": d.qvel[self.qi].copy(),
            "object_pivot_rad": float(d.qpos[self.oi]),
            "object_pose": np.array(tv["object_pose"]), "object_rate": np.array(tv["object_rate"]),
            "actuator_requested": self.requested.copy(),
            "actuator_applied": af,
            "thrust_world_N": np.array([c * af[0] - s * af[1], s * af[0] + c * af[1]]),
            "watchdog_tripped": self.watchdog_tripped,
            "contact": {"force_on_object_N": np.array([fw, 0.0]), "penetration_m": pen,
                        "in_contact": fw != 0.0},
            "disturbance": {
                "base": {"active": bon, "since_s": ds["base"][1],
                         "force_N": np.array(db.force_N) if bon else np.zeros(2),
                         "torque_Nm": db.torque_Nm if bon else 0.0},
                "arm": {"active": aon, "since_s": ds["arm"][1],
                        "force_N": np.array(da.force_N) if aon else np.zeros(2)},
            },
            "rcc": {"deflection_m": np.array(r[0:2]), "deflection_rate_m_per_s": np.array(r[2:4]),
                    "force_on_object_N": np.array(r[4:6])},
            "ee_force_on_object": [np.array(tv[k]) for k in tv if k.startswith("ee")],
            **mom,
        }
