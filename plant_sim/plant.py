"""The plant: MuJoCo physics of the free-flyer plus everything MuJoCo does not model natively
(the RCC spring-damper, the obstacle, the disturbances, the sensors, the actuator limits).

Interface for the bus layer (all times in simulated seconds):

* ``reset()``            back to the scenario's t = 0 state (and the noise generator's seed);
* ``apply_command(cmd)`` zero-order hold from now on; every channel is clipped to its limit;
* ``step_to(t_s)``       integrate up to ``t_s`` (rounded to the physics step);
* ``sample(t_s)``        step to ``t_s`` if given, then one noisy :class:`SensorSample`;
* ``ground_truth()``     the true state and forces, for telemetry and tests.

Forces computed here (RCC, obstacle, disturbances) are evaluated inside every integrator
stage: MuJoCo's passive-force callback writes them to ``xfrc_applied`` (applied in the
same ``mj_forward`` pass, after ``mj_passive``), so RK4 sees them as smooth functions of the
state and the pivot ``force`` sensor (which subtracts ``xfrc_applied`` from the object's
Newton-Euler balance) reports the true reaction. The callback is process-global in MuJoCo;
it is installed only around the plant's own mj_step/mj_forward calls (see
``_callback_scope``) and a dispatcher routes it to the plant that owns the ``MjData``.
"""
from __future__ import annotations

import ctypes
import math
import os
import threading
import weakref
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Sequence

import mujoco
import numpy as np

from . import model as mdl
from .scenario import Scenario

# MuJoCo 4 times every stage of a step with clock_gettime (mjData.timer, statistics only). Where
# that is a real system call (user-mode Linux has no vDSO: ~100-200 us a call, 5-9 ms a step;
# tools/vcan/README.md) MIC_MJ_TIMERS=0 gives MuJoCo a constant clock instead: the timer
# statistics read 0, the physics is the same (tests/vcan/test_mj_timers.py).
if os.environ.get("MIC_MJ_TIMERS") == "0":
    mujoco.set_mjcb_time(lambda: 0.0)

# --------------------------------------------------------------------------------------------
# Per-data dispatch of MuJoCo's global passive callback
# --------------------------------------------------------------------------------------------

_handlers: dict[int, "weakref.WeakMethod"] = {}
_lock = threading.RLock()
_outer_cb = None


_last: list = [None, None]       # (MjData, handler) of the last dispatch, within one scope only


def _dispatch(m: mujoco.MjModel, d: mujoco.MjData) -> None:
    if d is _last[0]:               # 4 calls per RK4 step on the same data: skip the lookup
        _last[1](m, d)
        return
    ref = _handlers.get(d._address)
    h = ref() if ref is not None else None
    if h is not None:
        _last[0], _last[1] = d, h
        h(m, d)
    elif _outer_cb is not None:
        _outer_cb(m, d)


class _callback_scope:
    """Install a passive callback as MuJoCo's (process-global) one only while a plant calls
    mj_step/mj_forward, and restore whatever was installed before (scopes nest). Installed
    permanently, any Python passive callback makes MuJoCo's model compiler fail in this
    process ("Python exception raised": its temporary mjData has no Python wrapper), so
    nobody else could build a model while a plant exists. Not for concurrent use with
    threads that compile or step other MuJoCo models.

    ``cb`` is the Python dispatcher (default) or the native callback of plant_sim/native
    (a ctypes function pointer, which MuJoCo's bindings call without entering Python).
    ``after`` runs on exit (the native plants copy the RCC and wall state back)."""

    def __init__(self, cb=None, after=None):
        self.cb = cb if cb is not None else _dispatch
        self.after = after

    def __enter__(self):
        global _outer_cb
        _lock.acquire()
        prev = mujoco.get_mjcb_passive()
        if not _stack:
            _outer_cb = prev if prev is not _dispatch and prev is not _native_cb() else None
        _stack.append(prev)
        if prev is not self.cb:
            mujoco.set_mjcb_passive(self.cb)

    def __exit__(self, *exc):
        global _outer_cb
        prev = _stack.pop()
        if prev is not self.cb:
            mujoco.set_mjcb_passive(prev)
        if not _stack:
            _last[0] = _last[1] = None      # no reference to a plant outlives its call
            _outer_cb = None
        _lock.release()
        if self.after is not None:
            self.after()
        return False


_stack: list = []
_scope = _callback_scope()


# --------------------------------------------------------------------------------------------
# The native force callback (plant_sim/native/forces.c), when built
# --------------------------------------------------------------------------------------------

# indices into MjData's arrays, each the Plant attribute "_" + name (Plant._bind_views)
_CTX_INDICES = ("ix_rcc", "ix_g2", "ix_c0", "iv_rcc", "iv_obj", "im_rcc",
                "ix_obj", "ix_arm", "ix_base", "ix_adb", "ix_bdist", "ix_adist",
                "if_obj", "if_arm", "if_base", "if_adist")
# constants, in the order of Plant._consts
_CTX_CONSTS = ("kx", "ky", "bx", "by", "xw", "kw", "dbx", "dby", "dbn", "dax", "day")


class _NativeCtx(ctypes.Structure):
    """Mirror of mic_forces_ctx in plant_sim/native/forces.c (checked by size at load)."""
    _fields_ = [(n, ctypes.c_int) for n in _CTX_INDICES + ("adist_is_arm", "dist_base_on", "dist_arm_on")] \
        + [(n, ctypes.c_double) for n in _CTX_CONSTS] \
        + [("rcc", ctypes.c_double * 6), ("wall", ctypes.c_double * 2)]


FORCES_ENV = "MIC_PLANT_FORCES"     # auto (default) | native | python
_native: dict = {}


class NativeForcesError(RuntimeError):
    pass


def native_library_path() -> Path:
    build = os.environ.get("MIC_BUILD_DIR") or str(Path(__file__).resolve().parents[1] / "build" / "firmware")
    return Path(build) / "plant_native" / "libmic_plant_forces.so"


def _native_lib():
    """The loaded library, or None (not built, or MIC_PLANT_FORCES=python). With
    MIC_PLANT_FORCES=native a missing or mismatched library is an error."""
    if "lib" in _native:
        return _native["lib"]
    mode = os.environ.get(FORCES_ENV, "auto")
    if mode not in ("auto", "native", "python"):
        raise NativeForcesError(f"{FORCES_ENV}={mode!r}: expected auto, native or python")
    lib = None
    why = f"{FORCES_ENV}=python"
    if mode != "python":
        path = native_library_path()
        try:
            lib = ctypes.CDLL(str(path))
            lib.mic_forces_abi.restype = ctypes.c_int
            if lib.mic_forces_abi() != ctypes.sizeof(_NativeCtx):
                raise OSError(f"mic_forces_ctx is {lib.mic_forces_abi()} bytes, "
                              f"_NativeCtx {ctypes.sizeof(_NativeCtx)} (rebuild: make build)")
            lib.mic_forces_register.argtypes = [ctypes.c_void_p, ctypes.POINTER(_NativeCtx)]
            lib.mic_forces_register.restype = ctypes.c_int
            lib.mic_forces_unregister.argtypes = [ctypes.c_void_p]
            lib.mic_forces_unregister.restype = None
            _native["cb"] = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)(
                ("mic_forces_passive", lib))
        except (OSError, AttributeError) as e:
            if mode == "native":
                raise NativeForcesError(f"{FORCES_ENV}=native but {path} cannot be used: {e}") from e
            why = f"{path}: {e}"
            lib = None
    _native["lib"] = lib
    _native["why"] = None if lib is not None else why
    return lib


def _native_cb():
    return _native.get("cb")


def forces_implementation() -> str:
    """'native' or 'python (reason)': which passive-force callback new plants use."""
    return "native" if _native_lib() is not None else f"python ({_native['why']})"


def _register(data: mujoco.MjData, method) -> None:
    with _lock:
        _handlers[data._address] = weakref.WeakMethod(method)


def _unregister(address: int) -> None:
    with _lock:
        _handlers.pop(address, None)


# --------------------------------------------------------------------------------------------
# Interface records
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Command:
    """Actuator command: body-frame base thrust [N], base torque [N m], joint torques [N m]
    (joints in q order: th11, th12, th21, th22, th31)."""
    thrust_body_N: tuple[float, float] = (0.0, 0.0)
    base_torque_Nm: float = 0.0
    joint_torque_Nm: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)

    def as_vector(self) -> np.ndarray:
        return np.array([*self.thrust_body_N, self.base_torque_Nm, *self.joint_torque_Nm], float)

    @classmethod
    def from_vector(cls, v: Sequence[float]) -> "Command":
        v = [float(x) for x in v]
        return cls((v[0], v[1]), v[2], tuple(v[3:]))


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
    ee_force: tuple[tuple[float, float, float], tuple[float, float, float]]

    def to_dict(self) -> dict:
        return asdict(self)


NOISE_BUFFER = 256          # samples of sensor noise drawn from the generator at once

_SENSOR_GROUPS = ("base_pose", "base_rate", "joint_angle", "joint_rate", "object_pose",
                  "object_rate")


# --------------------------------------------------------------------------------------------
# The plant
# --------------------------------------------------------------------------------------------

class Plant:
    def __init__(self, scn: Scenario, *, watchdog: bool = True, forces: str | None = None):
        """``forces``: 'native' (plant_sim/native, an error if not built), 'python' (the
        reference callback, Plant._passive) or None: the MIC_PLANT_FORCES environment
        variable, default auto = native when built."""
        self.scn = scn
        self.model = mdl.build_model(scn, with_object=True)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.dt = float(m.opt.timestep)
        self.rate_Hz = scn.plant.physics_rate_Hz
        self.watchdog = watchdog
        self.qi = np.array(mdl.q_indices(m, scn))
        self.oi = mdl.object_index(m)
        pivot_arm = scn.pivot_arm
        rcc_arm = scn.rcc_arm
        site = lambda n: int(m.site(n).id)   # noqa: E731
        body = lambda n: int(m.body(n).id)   # noqa: E731
        self.s_cm = site("object_cm")
        self.s_g1 = site("object_grasp1")
        self.s_g2 = site("object_grasp2")
        self.s_rcc = site("rcc_centre")
        self.s_bdist = site("base_disturbance")
        self.s_tips = [site(f"{a.name}_tip") for a in scn.appendages]
        self.b_base = body("base")
        self.b_obj = body("object")
        self.b_rcc = body(f"{rcc_arm.name}_link{rcc_arm.n_links}")
        da = scn.disturbance.arm
        self.b_adist = body(f"{da.appendage}_link{da.joint}")   # joint k is this body's origin
        self.s_adist = site(f"{da.appendage}_joint{da.joint}")
        # pivot-arm joints in q: the object's absolute angle is psi0 + their sum + qpos[oi]
        k = 3
        for a in scn.appendages:
            if a is pivot_arm:
                self._piv_q = list(range(k, k + a.n_links))
            k += a.n_links
        self.limits = np.array([*scn.base.thrust_limit_N, scn.base.torque_limit_Nm,
                                *[x for a in scn.appendages for x in a.joint_torque_limit_Nm]])
        assert m.nu == len(self.limits)
        self._sid_force = int(m.sensor("pivot_force").adr[0])
        self._sid_torque = int(m.sensor("pivot_torque").adr[0])
        self._vel = np.zeros(6)
        self._vel2 = np.zeros(6)
        self._kr = scn.rcc.stiffness_N_per_m
        self._br = scn.rcc.damping_Ns_per_m
        self._dist_base_on = self._dist_arm_on = False
        self._bind_views()
        self._sensor_layout()
        _register(self.data, self._passive)
        weakref.finalize(self, _unregister, self.data._address)
        self._ctx = self._bind_native(forces)
        self.forces = "native" if self._ctx is not None else "python"
        self._phys = _callback_scope(_native_cb(), self._pull_native) if self._ctx is not None \
            else _scope
        self.reset()

    # ---------------------------------------------------------------- state
    def reset(self) -> None:
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[:] = mdl.initial_qpos(m, self.scn)
        d.qvel[:] = 0.0
        self._k = 0                      # physics steps since t = 0
        self.rng = np.random.default_rng(self.scn.plant.seed)
        self._nbuf = None               # noise buffer (sample()): refilled from self.rng
        self._npos = 0
        self.requested = np.zeros(m.nu)
        self.applied = np.zeros(m.nu)
        self._cmd_time = 0.0
        self.watchdog_tripped = False
        db, da = self.scn.disturbance.base, self.scn.disturbance.arm
        self._dist_on = {"base": False, "arm": False}
        self._dist_t = {"base": None, "arm": None}
        self._dist_pending = [n for n, c in (("base", db), ("arm", da)) if c.enabled]
        self._dist_base_on = self._dist_arm_on = False
        self._rcc = (0.0,) * 6          # deflection (2), deflection rate (2), force on object (2)
        self._wall = (0.0, 0.0)                                # penetration, force x on object
        self._push_native()
        with self._phys:
            mujoco.mj_forward(m, d)

    @property
    def t_s(self) -> float:
        return self._k * self.dt

    def set_velocity(self, qvel: Sequence[float]) -> None:
        """Set the model's qvel directly (tests: free-floating runs with random velocities)."""
        self.data.qvel[:] = qvel
        with self._phys:
            mujoco.mj_forward(self.model, self.data)

    # ---------------------------------------------------------------- forces inside every stage
    def _bind_views(self) -> None:
        """numpy views into MjData used by the callback (valid for the data's lifetime)."""
        d = self.data
        self._xf = d.xfrc_applied
        self._sx = d.site_xpos
        self._sm = d.site_xmat
        self._xi = d.xipos
        self._cv = d.cvel
        self._c0 = d.subtree_com[int(self.model.body_rootid[self.b_base])]
        self._owned = sorted({self.b_obj, self.b_rcc, self.b_base, self.b_adist})
        ob = self.scn.obstacle
        db, da = self.scn.disturbance.base, self.scn.disturbance.arm
        flat = lambda a: memoryview(a).cast("B").cast("d")   # noqa: E731  (C-contiguous float64)
        for a in (d.site_xpos, d.site_xmat, d.xipos, d.cvel, d.subtree_com, d.xfrc_applied):
            assert a.flags.c_contiguous and a.dtype == np.float64
        self._msx, self._msm, self._mxi = flat(d.site_xpos), flat(d.site_xmat), flat(d.xipos)
        self._mcv, self._msc, self._mxf = flat(d.cvel), flat(d.subtree_com), flat(d.xfrc_applied)
        self._ix_rcc, self._ix_g2 = 3 * self.s_rcc, 3 * self.s_g2
        self._ix_bdist, self._ix_adist = 3 * self.s_bdist, 3 * self.s_adist
        self._ix_c0 = 3 * int(self.model.body_rootid[self.b_base])
        self._im_rcc = 9 * self.s_rcc
        self._iv_rcc, self._iv_obj = 6 * self.b_rcc, 6 * self.b_obj
        self._ix_obj, self._ix_arm = 3 * self.b_obj, 3 * self.b_rcc
        self._ix_base, self._ix_adb = 3 * self.b_base, 3 * self.b_adist
        self._if_obj, self._if_arm = 6 * self.b_obj, 6 * self.b_rcc
        self._if_base, self._if_adist = 6 * self.b_base, 6 * self.b_adist
        self._consts = (self._kr[0], self._kr[1], self._br[0], self._br[1], ob.x_m,
                        ob.stiffness_N_per_m, db.force_N[0], db.force_N[1], db.torque_Nm,
                        da.force_N[0], da.force_N[1])

    def _bind_native(self, forces: str | None):
        """The native callback's context for this plant, or None (Python callback)."""
        if forces not in (None, "native", "python"):
            raise ValueError(f"forces={forces!r}: expected 'native', 'python' or None")
        if forces == "python":
            return None
        lib = _native_lib()
        if lib is None:
            if forces == "native":
                raise NativeForcesError(f"native forces requested but not available: {_native['why']}")
            return None
        c = _NativeCtx()
        for name in _CTX_INDICES:
            setattr(c, name, getattr(self, "_" + name))
        c.adist_is_arm = int(self.b_adist == self.b_rcc)
        for name, v in zip(_CTX_CONSTS, self._consts, strict=True):
            setattr(c, name, float(v))
        if lib.mic_forces_register(self.data._address, ctypes.byref(c)) != 0:
            if forces == "native":
                raise NativeForcesError("native forces: registration table full")
            return None
        weakref.finalize(self, lib.mic_forces_unregister, self.data._address)
        return c

    def _push_native(self) -> None:
        """Disturbance switches to the native context (they change at step boundaries)."""
        if self._ctx is not None:
            self._ctx.dist_base_on = int(self._dist_base_on)
            self._ctx.dist_arm_on = int(self._dist_arm_on)

    def _pull_native(self) -> None:
        """RCC and wall state of the last integrator stage, from the native context."""
        c = self._ctx
        self._rcc = tuple(c.rcc)
        self._wall = tuple(c.wall)

    def _passive(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        """RCC, obstacle and disturbances as body wrenches, at the current integrator stage.
        (Runs 4 times per RK4 step: plain Python floats, read and written through flat
        memoryviews of the MjData arrays (~40 ns per element, a numpy row access costs ~0.4-2
        us); only the x, y force and z torque entries of xfrc_applied are ever non-zero.)"""
        kx, ky, bx, by, xw, kw, dbx, dby, dbn, dax, day = self._consts
        sx, cv, xi, xf = self._msx, self._mcv, self._mxi, self._mxf
        i = self._ix_rcc
        pcx, pcy = sx[i], sx[i + 1]
        i = self._ix_g2
        pgx, pgy = sx[i], sx[i + 1]
        i = self._ix_c0
        cx, cy = self._msc[i], self._msc[i + 1]
        # point velocities from the com-based spatial velocities: v(p) = v + w x (p - c0)
        i = self._iv_rcc
        wa, vax, vay = cv[i + 2], cv[i + 3], cv[i + 4]
        i = self._iv_obj
        wb, vbx, vby = cv[i + 2], cv[i + 3], cv[i + 4]
        vx = (vbx - wb * (pgy - cy)) - (vax - wa * (pcy - cy))
        vy = (vby + wb * (pgx - cx)) - (vay + wa * (pcx - cx))
        dx, dy = pgx - pcx, pgy - pcy
        # RCC axes: arm 2's last-link frame (site frame of rcc_centre; xmat row-major)
        i = self._im_rcc
        c, s = self._msm[i], self._msm[i + 3]
        flx = -(kx * (c * dx + s * dy) + bx * (c * vx + s * vy))
        fly = -(ky * (-s * dx + c * dy) + by * (-s * vx + c * vy))
        fx, fy = c * flx - s * fly, s * flx + c * fly
        self._rcc = (dx, dy, vx, vy, fx, fy)
        # obstacle: unilateral spring on x at the object's right grasp edge point (frictionless)
        pen = pgx - xw
        fw = -kw * pen if pen > 0.0 else 0.0
        self._wall = (pen if pen > 0.0 else 0.0, fw)
        # wrenches about each body's CM (world axes): rows of xfrc_applied [f; torque]
        i = self._ix_obj
        ox, oy = xi[i], xi[i + 1]
        i = self._ix_arm
        ax, ay = xi[i], xi[i + 1]
        # RCC: equal and opposite, on the same line of action (through grasp point 2): the
        # RCC's moving plate is massless and pivoted, so the arm receives -F through that point
        fox = fx + fw
        i = self._if_obj
        xf[i] = fox
        xf[i + 1] = fy
        xf[i + 5] = (pgx - ox) * fy - (pgy - oy) * fox
        arm0, arm1, arm2 = -fx, -fy, -((pgx - ax) * fy - (pgy - ay) * fx)
        # disturbances (inertial-frame steps), latched at step boundaries by _advance
        i = self._if_base
        if self._dist_base_on:
            j = self._ix_bdist
            px, py = sx[j], sx[j + 1]
            j = self._ix_base
            bx0, by0 = xi[j], xi[j + 1]
            xf[i] = dbx
            xf[i + 1] = dby
            xf[i + 5] = dbn + (px - bx0) * dby - (py - by0) * dbx
        else:
            xf[i] = xf[i + 1] = xf[i + 5] = 0.0
        if self._dist_arm_on:
            j = self._ix_adist
            px, py = sx[j], sx[j + 1]
            j = self._ix_adb
            qx, qy = xi[j], xi[j + 1]
            tz = (px - qx) * day - (py - qy) * dax
            if self.b_adist == self.b_rcc:
                arm0, arm1, arm2 = arm0 + dax, arm1 + day, arm2 + tz
            else:
                i = self._if_adist
                xf[i] = dax
                xf[i + 1] = day
                xf[i + 5] = tz
        elif self.b_adist != self.b_rcc:
            i = self._if_adist
            xf[i] = xf[i + 1] = xf[i + 5] = 0.0
        i = self._if_arm
        xf[i] = arm0
        xf[i + 1] = arm1
        xf[i + 5] = arm2

    # ---------------------------------------------------------------- commands and time
    def apply_command(self, cmd: Command | Sequence[float]) -> np.ndarray:
        """Hold ``cmd`` from now on, each channel clipped to +-limit. Returns the applied vector.
        Non-finite channels are applied as 0."""
        v = cmd.as_vector() if isinstance(cmd, Command) else np.asarray(cmd, float).reshape(-1)
        if v.shape != (self.model.nu,):
            raise ValueError(f"command needs {self.model.nu} channels, got {v.shape}")
        self.requested = v.copy()
        v = np.where(np.isfinite(v), v, 0.0)
        self.applied = np.clip(v, -self.limits, self.limits)
        self.data.ctrl[:] = self.applied
        self._cmd_time = self.t_s
        self.watchdog_tripped = False
        return self.applied.copy()

    def step_to(self, t_s: float) -> None:
        """Integrate up to t_s (nearest physics step). Going back in time is an error."""
        target = int(round(t_s * self.rate_Hz))
        if target < self._k:
            raise ValueError(f"step_to({t_s}): plant time is already {self.t_s}")
        self._advance(target - self._k)

    def _advance(self, n: int) -> None:
        m, d = self.model, self.data
        timeout_k = int(math.floor((self._cmd_time + self.scn.plant.command_timeout_s)
                                   * self.rate_Hz + 1e-9))
        while n > 0:
            if self.watchdog and not self.watchdog_tripped and self._k >= timeout_k \
                    and np.any(self.applied != 0.0):
                self.applied = np.zeros(m.nu)
                d.ctrl[:] = 0.0
                self.watchdog_tripped = True
            if self._dist_pending:
                x0 = d.qpos[self.qi[0]]
                for name in list(self._dist_pending):
                    cfg = getattr(self.scn.disturbance, name)
                    if x0 >= cfg.trigger_base_x_m:
                        self._dist_on[name] = True
                        self._dist_base_on = self._dist_on["base"]
                        self._dist_arm_on = self._dist_on["arm"]
                        self._push_native()
                        self._dist_t[name] = self.t_s
                        self._dist_pending.remove(name)
                chunk = 1
            else:
                chunk = n
                if self.watchdog and not self.watchdog_tripped and self._k < timeout_k:
                    chunk = min(n, timeout_k - self._k)
            with self._phys:
                mujoco.mj_step(m, d, nstep=chunk)
            self._k += chunk
            n -= chunk

    # ---------------------------------------------------------------- measurements
    def _true_values(self) -> dict:
        """True sensor values at the current state (calls mj_forward)."""
        m, d = self.model, self.data
        with self._phys:
            mujoco.mj_forward(m, d)
        q = d.qpos[self.qi]
        qd = d.qvel[self.qi]
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, self.s_cm, self._vel, 0)
        theta = q[2] + sum(q[i] for i in self._piv_q) + d.qpos[self.oi]
        theta_d = qd[2] + sum(qd[i] for i in self._piv_q) + d.qvel[self.oi]
        pcm = d.site_xpos[self.s_cm]
        # pivot reaction: MuJoCo's force/torque sensor at object_grasp1 gives the wrench of the
        # parent (arm 1) on the child (object) in the site frame; rotated to the inertial frame.
        # Sign and value checked by test_ee_forces_balance_object_newton.
        R = d.site_xmat[self.s_g1].reshape(3, 3)
        f1 = R @ d.sensordata[self._sid_force:self._sid_force + 3]
        n1 = R @ d.sensordata[self._sid_torque:self._sid_torque + 3]
        f2 = self._rcc[4:6]
        return {
            "base_pose": q[0:3].copy(), "base_rate": qd[0:3].copy(),
            "joint_angle": q[3:].copy(), "joint_rate": qd[3:].copy(),
            "object_pose": np.array([pcm[0], pcm[1], theta]),
            "object_rate": np.array([self._vel[3], self._vel[4], theta_d]),
            "ee_force": [np.array([f1[0], f1[1], n1[2]]), np.array([f2[0], f2[1], 0.0])],
        }

    def _sensor_layout(self) -> None:
        """The sensor channels as one vector (groups in _SENSOR_GROUPS order, then EE1, EE2):
        bias, noise std and quantum per channel, and the index arrays that fill the true vector."""
        S = self.scn.sensors
        groups = (*_SENSOR_GROUPS, "ee_force", "ee_force")
        self._s_groups = groups
        self._s_bounds = []
        bias, std, qn = [], [], []
        k = 0
        for g in groups:
            n = len(S[g].bias)
            self._s_bounds.append((k, k + n))
            bias += S[g].bias
            std += S[g].noise_std
            qn += S[g].quantum
            k += n
        self._s_n = k
        self._s_bias = np.array(bias, float)
        self._s_std = np.array(std, float)
        qn = np.array(qn, float)
        self._s_qmask = qn > 0
        self._s_qn = qn
        self._s_qden = np.where(self._s_qmask, qn, 1.0)
        self._s_anyq = bool(self._s_qmask.any())
        self._tv = np.zeros(k)
        qi = self.qi
        self._s_src_pos = np.concatenate([qi[0:3], qi[3:]])         # base pose, joint angles
        self._s_dst_pos = np.r_[0:3, 6:11]
        self._s_dst_vel = np.r_[3:6, 11:16]
        self._s_piv = [int(qi[i]) for i in self._piv_q]             # object angle terms
        self._s_psi = int(qi[2])
        assert k == 28, k               # 3+3+5+5+3+3 + 2 x 3 (the DBC's sensor frames)

    def _noise(self) -> np.ndarray:
        """The next standard-normal vector for one sample, from a buffer of NOISE_BUFFER samples
        drawn at once from self.rng (the same stream as drawing sample by sample)."""
        n = self._s_n
        buf = self._nbuf
        if buf is None or self._npos + n > len(buf):
            self._nbuf = buf = self.rng.standard_normal(n * NOISE_BUFFER)
            self._npos = 0
        i = self._npos
        self._npos = i + n
        return buf[i:i + n]

    def _true_vector(self) -> np.ndarray:
        """The 28 true sensor channels at the current state (calls mj_forward), as _true_values()
        but written into a preallocated vector (no dicts, no copies). Sets self._vel (object CM
        velocity), which the node's TruthReader reads."""
        m, d = self.model, self.data
        with self._phys:
            mujoco.mj_forward(m, d)
        tv = self._tv
        qpos, qvel = d.qpos, d.qvel
        tv[self._s_dst_pos] = qpos[self._s_src_pos]
        tv[self._s_dst_vel] = qvel[self._s_src_pos]
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, self.s_cm, self._vel, 0)
        piv, oi, ps = self._s_piv, self.oi, self._s_psi
        tv[16:18] = d.site_xpos[self.s_cm, 0:2]
        tv[18] = qpos[ps] + sum(qpos[i] for i in piv) + qpos[oi]    # as _true_values(), same sums
        tv[19:21] = self._vel[3:5]
        tv[21] = qvel[ps] + sum(qvel[i] for i in piv) + qvel[oi]
        R = d.site_xmat[self.s_g1].reshape(3, 3)
        sd = d.sensordata
        tv[22:24] = (R @ sd[self._sid_force:self._sid_force + 3])[0:2]
        tv[24] = R[2] @ sd[self._sid_torque:self._sid_torque + 3]
        tv[25:27] = self._rcc[4:6]
        tv[27] = 0.0
        return tv

    def sample_vector(self) -> list[float]:
        """One noisy sample of the 28 channels as a flat list (base_pose, base_rate, joint_angle,
        joint_rate, object_pose, object_rate, EE1 (fx, fy, nz), EE2): what sample() returns,
        without building the record. Channel by channel `quantise(true + bias + std * z)`, z from
        self.rng in channel order (the same numbers as drawing group by group)."""
        v = self._true_vector() + self._s_bias + self._noise() * self._s_std
        if self._s_anyq:
            v = np.where(self._s_qmask, np.round(v / self._s_qden) * self._s_qn, v)
        return v.tolist()

    def sample(self, t_s: float | None = None) -> SensorSample:
        if t_s is not None:
            self.step_to(t_s)
        v = self.sample_vector()
        return SensorSample(t_s=self.t_s, base_pose=tuple(v[0:3]), base_rate=tuple(v[3:6]),
                            joint_angle=tuple(v[6:11]), joint_rate=tuple(v[11:16]),
                            object_pose=tuple(v[16:19]), object_rate=tuple(v[19:22]),
                            ee_force=(tuple(v[22:25]), tuple(v[25:28])))

    def momentum(self) -> dict:
        """System CM, its velocity, linear momentum and angular momentum about the system CM
        (z), computed body by body from MuJoCo's CM velocities (plus the object's internal L_s)."""
        m, d = self.model, self.data
        with self._phys:
            mujoco.mj_forward(m, d)
        P = np.zeros(2)
        mc = np.zeros(2)
        M = 0.0
        L0 = 0.0
        vel = np.zeros(6)
        for b in range(1, m.nbody):
            mb = m.body_mass[b]
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, b, vel, 0)
            r = d.xipos[b]
            P += mb * vel[3:5]
            mc += mb * r[0:2]
            M += mb
            L0 += mb * (r[0] * vel[4] - r[1] * vel[3]) + m.body_inertia[b, 2] * vel[2]
        c = mc / M
        L = L0 - (c[0] * P[1] - c[1] * P[0]) + self.scn.object.momentum_source.angular_momentum_Nms
        return {"system_cm_m": c, "cm_velocity_m_per_s": P / M, "linear_momentum_Ns": P,
                "angular_momentum_about_cm_Nms": float(L), "total_mass_kg": M}

    def points(self) -> dict:
        """World positions of the named points (current state)."""
        d = self.data
        with self._phys:
            mujoco.mj_forward(self.model, d)
        xy = lambda s: d.site_xpos[s][0:2].copy()   # noqa: E731
        out = {"object_grasp1": xy(self.s_g1), "object_cm": xy(self.s_cm),
               "object_grasp2": xy(self.s_g2), "rcc_centre": xy(self.s_rcc),
               "base_disturbance_point": xy(self.s_bdist),
               "arm_disturbance_point": xy(self.s_adist)}
        for a, s in zip(self.scn.appendages, self.s_tips):
            out[f"{a.name}_tip"] = xy(s)
        out["bodies_cm"] = {self.model.body(b).name: d.xipos[b][0:2].copy()
                            for b in range(1, self.model.nbody)}
        return out

    def ground_truth(self) -> dict:
        tv = self._true_values()
        d = self.data
        psi = d.qpos[self.qi[2]]
        c, s = math.cos(psi), math.sin(psi)
        af = d.actuator_force.copy()
        mom = self.momentum()
        r = self._rcc
        rd, rv, rf = np.array(r[0:2]), np.array(r[2:4]), np.array(r[4:6])
        pen, fw = self._wall
        db, da = self.scn.disturbance.base, self.scn.disturbance.arm
        return {
            "t_s": self.t_s,
            "q": d.qpos[self.qi].copy(), "qdot": d.qvel[self.qi].copy(),
            "object_pivot_rad": float(d.qpos[self.oi]),
            "object_pose": tv["object_pose"], "object_rate": tv["object_rate"],
            "actuator_requested": self.requested.copy(),
            "actuator_applied": af,
            "thrust_world_N": np.array([c * af[0] - s * af[1], s * af[0] + c * af[1]]),
            "watchdog_tripped": self.watchdog_tripped,
            "contact": {"force_on_object_N": np.array([fw, 0.0]), "penetration_m": pen,
                        "in_contact": fw != 0.0},
            "disturbance": {
                "base": {"active": self._dist_on["base"], "since_s": self._dist_t["base"],
                         "force_N": np.array(db.force_N) if self._dist_on["base"] else np.zeros(2),
                         "torque_Nm": db.torque_Nm if self._dist_on["base"] else 0.0},
                "arm": {"active": self._dist_on["arm"], "since_s": self._dist_t["arm"],
                        "force_N": np.array(da.force_N) if self._dist_on["arm"] else np.zeros(2)},
            },
            "rcc": {"deflection_m": rd.copy(), "deflection_rate_m_per_s": rv.copy(),
                    "force_on_object_N": rf.copy()},
            "ee_force_on_object": [f.copy() for f in tv["ee_force"]],
            **mom,
        }
