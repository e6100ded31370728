"""Compute baseline: Pinocchio (PyPI ``pin``) on the same planar tree as the controller's
model, timed, and cross-checked against the plant's MuJoCo mass matrix.

Model (from the scenario, ``mic_sffr.scenario.scenario.load``): joint PX (x0), PY (y0), RZ (psi0) at
the base CM, the base's mass/inertia on the RZ body; for each appendage in scenario order a
chain of RZ joints, the first at the mount point ``mount_body_m`` of the base frame, joint
k+1 at ``r_k + l_k`` along link k, link CM at ``r_k`` along the link; an operational frame at
each tip (``<appendage>_tip``, the end-effector). Inertia tensors diag(izz/2, izz/2, izz) as
in mic_sffr/plant/model.py (only izz acts in plane motion). q is the scenario's
q = (x0, y0, psi0, th11, ...); without the object (the robot the controller's H, C describe).

Timed (median / p99 / p99.9 / max of ``--calls`` calls each, after a warm-up), at the initial
q and a fixed non-zero qdot:
- ``crba``: the joint-space inertia matrix (Composite Rigid Body Algorithm);
- ``nle``: nonlinear effects C(q, qdot) qdot (+ gravity, zero here), RNEA-based;
- ``jacobians``: computeJointJacobians + updateFramePlacements + getFrameJacobian of every
  tip frame (LOCAL_WORLD_ALIGNED);
- ``all``: the three together, the per-cycle work comparable to the controller's model step.

Two implementations: ``python`` (the bindings; each call pays the Python overhead, about a
microsecond) and ``cpp`` (the wheel ships Pinocchio's C++ headers and CMake config under
``site-packages/cmeel.prefix``; mic_sffr/bench/pin_cpp/ is built at bench time into
``build/bench/pin_cpp``, Release, outside the firmware's -Werror flags). ``--impl auto``
builds the C++ one when it can and falls back to Python, saying so.

Cross-check: ``crba`` equals MuJoCo's ``mj_fullM`` of ``mic_sffr.plant.model.build_model(scn,
with_object=False)`` to 1e-9 (max abs entry) at the initial q and at random q.

Usage::

    python -m mic_sffr.bench.pin_baseline [--scenario base] [--calls 20000] [--impl auto|python|cpp]
        [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
CPP_SRC = Path(__file__).resolve().parent / "pin_cpp"
CPP_BUILD = REPO / "build" / "bench" / "pin_cpp"


class PinBaselineError(RuntimeError):
    pass


def _scenario(name_or_path):
    from mic_sffr.scenario import scenario
    return scenario.load(name_or_path)


def tree(scn) -> list[dict]:
    """The planar tree as a list of joints (parent index, type, placement in the parent body
    frame, body inertia: mass, CM in the body frame, izz), q order."""
    b = scn.base
    J = [dict(name="base_x", parent=-1, type="PX", pos=(0.0, 0.0), mass=0.0, com=(0.0, 0.0), izz=0.0),
         dict(name="base_y", parent=0, type="PY", pos=(0.0, 0.0), mass=0.0, com=(0.0, 0.0), izz=0.0),
         dict(name="base_psi", parent=1, type="RZ", pos=(0.0, 0.0), mass=b.mass_kg, com=(0.0, 0.0),
              izz=b.inertia_kgm2)]
    tips = []
    for ap in scn.appendages:
        parent = 2
        for k in range(ap.n_links):
            pos = ap.mount_body_m if k == 0 else (ap.link_r_m[k - 1] + ap.link_l_m[k - 1], 0.0)
            J.append(dict(name=f"{ap.name}_joint{k + 1}", parent=parent, type="RZ", pos=tuple(pos),
                          mass=ap.link_mass_kg[k], com=(ap.link_r_m[k], 0.0), izz=ap.link_inertia_kgm2[k]))
            parent = len(J) - 1
        tips.append(dict(name=f"{ap.name}_tip", joint=parent, pos=(ap.link_r_m[-1] + ap.link_l_m[-1], 0.0)))
    return J + [dict(tip=t) for t in tips]


def build_pin(scn):
    import pinocchio as pin
    model = pin.Model()
    ids = []
    tips = []
    for j in tree(scn):
        if "tip" in j:
            t = j["tip"]
            jid = ids[t["joint"]]
            frame = pin.Frame(t["name"], jid, pin.SE3(np.eye(3), np.array([*t["pos"], 0.0])),
                              pin.FrameType.OP_FRAME)
            tips.append(model.addFrame(frame))
            continue
        jm = {"PX": pin.JointModelPX, "PY": pin.JointModelPY, "RZ": pin.JointModelRZ}[j["type"]]()
        parent = 0 if j["parent"] < 0 else ids[j["parent"]]
        jid = model.addJoint(parent, jm, pin.SE3(np.eye(3), np.array([*j["pos"], 0.0])), j["name"])
        I = pin.Inertia(j["mass"], np.array([*j["com"], 0.0]), np.diag([j["izz"] / 2, j["izz"] / 2, j["izz"]]))
        model.appendBodyToJoint(jid, I, pin.SE3.Identity())
        ids.append(jid)
    model.gravity.setZero()
    return model, tips


def crba_full(model, data, q) -> np.ndarray:
    import pinocchio as pin
    M = np.array(pin.crba(model, data, q))
    return np.triu(M) + np.triu(M, 1).T           # Pinocchio fills the upper triangle


def mujoco_mass(scn, q) -> np.ndarray:
    import mujoco
    from mic_sffr.plant.model import build_model
    m = build_model(scn, with_object=False)
    d = mujoco.MjData(m)
    if m.nq != len(q):
        raise PinBaselineError(f"MuJoCo model has nq = {m.nq}, the scenario's q has {len(q)}")
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)                      # MuJoCo 4 signature (m, d, dst)
    return M


def crosscheck(scn, n_random: int = 20, seed: int = 0) -> dict:
    model, _ = build_pin(scn)
    data = model.createData()
    rng = np.random.default_rng(seed)
    q0 = np.array(scn.derived.q0)
    qs = [q0] + [q0 + rng.uniform(-np.pi, np.pi, q0.size) for _ in range(n_random)]
    err = max(float(np.abs(crba_full(model, data, q) - mujoco_mass(scn, q)).max()) for q in qs)
    return dict(max_abs_diff=err, tolerance=1e-9, configurations=len(qs), ok=err <= 1e-9)


def _stats(ns: np.ndarray) -> dict:
    from mic_sffr.bench.jitter import summary
    return summary(ns)


def time_python(scn, calls: int) -> dict:
    import pinocchio as pin
    model, tips = build_pin(scn)
    data = model.createData()
    q = np.array(scn.derived.q0)
    v = np.linspace(0.1, 0.8, model.nv)
    RF = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

    def crba():
        pin.crba(model, data, q)

    def nle():
        pin.nonLinearEffects(model, data, q, v)

    def jac():
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        for f in tips:
            pin.getFrameJacobian(model, data, f, RF)

    def both():
        crba(); nle(); jac()

    out = {}
    clock = time.perf_counter_ns
    for name, fn in (("crba", crba), ("nle", nle), ("jacobians", jac), ("all", both)):
        for _ in range(min(1000, calls)):
            fn()
        t = np.empty(calls, dtype=np.int64)
        for i in range(calls):
            t0 = clock()
            fn()
            t[i] = clock() - t0
        out[name] = _stats(t)
    return out


def cmeel_prefix() -> Path | None:
    try:
        import cmeel
        p = Path(cmeel.__file__).resolve().parent.parent / "cmeel.prefix"
    except ImportError:
        return None
    return p if (p / "lib" / "cmake" / "pinocchio").is_dir() and (p / "include" / "pinocchio").is_dir() else None


def build_cpp(log=sys.stderr) -> Path:
    """Configure and build mic_sffr/bench/pin_cpp against the wheel's Pinocchio. Returns the binary."""
    prefix = cmeel_prefix()
    if prefix is None:
        raise PinBaselineError("the pin wheel ships no C++ headers / CMake config (cmeel.prefix)")
    if not shutil.which("cmake"):
        raise PinBaselineError("cmake not found")
    exe = CPP_BUILD / "pin_bench"
    gen = ["-G", "Ninja"] if shutil.which("ninja") else []
    cfg = ["cmake", "-S", str(CPP_SRC), "-B", str(CPP_BUILD), *gen, "-DCMAKE_BUILD_TYPE=Release",
           f"-DCMAKE_PREFIX_PATH={prefix}"]
    for cmd in (cfg, ["cmake", "--build", str(CPP_BUILD), "-j", "2"]):
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
        if p.returncode != 0:
            raise PinBaselineError(f"{' '.join(cmd)} failed:\n{(p.stdout + p.stderr)[-3000:]}")
    if not exe.exists():
        raise PinBaselineError(f"{exe}: not built")
    return exe


def model_text(scn) -> str:
    """The tree for the C++ baseline: one line per joint 'J name parent type px py mass cx cy izz',
    one per tip 'F name joint px py', then 'Q q0...'."""
    L = []
    for j in tree(scn):
        if "tip" in j:
            t = j["tip"]
            L.append(f"F {t['name']} {t['joint']} {t['pos'][0]!r} {t['pos'][1]!r}")
        else:
            L.append(f"J {j['name']} {j['parent']} {j['type']} {j['pos'][0]!r} {j['pos'][1]!r} "
                     f"{j['mass']!r} {j['com'][0]!r} {j['com'][1]!r} {j['izz']!r}")
    L.append("Q " + " ".join(repr(float(x)) for x in scn.derived.q0))
    return "\n".join(L) + "\n"


def time_cpp(scn, calls: int, exe: Path, workdir: Path) -> dict:
    workdir.mkdir(parents=True, exist_ok=True)
    mf = workdir / f"pin_model_{scn.scenario.name}.txt"
    mf.write_text(model_text(scn))
    env = dict(os.environ)
    prefix = cmeel_prefix()
    if prefix:
        env["LD_LIBRARY_PATH"] = f"{prefix / 'lib'}:{env.get('LD_LIBRARY_PATH', '')}"
    p = subprocess.run([str(exe), str(mf), str(calls)], capture_output=True, text=True, timeout=600, env=env)
    if p.returncode != 0:
        raise PinBaselineError(f"{exe} failed (rc {p.returncode}): {p.stderr.strip()}")
    raw = json.loads(p.stdout)
    out = {k: _stats(np.array(v, dtype=np.int64)) for k, v in raw["samples_ns"].items()}
    out["_crba"] = raw.get("crba")
    return out


def run(scenario: str = "base", calls: int = 20000, impl: str = "auto",
        workdir: Path | None = None) -> dict:
    import pinocchio as pin
    scn = _scenario(scenario)
    workdir = workdir or (REPO / "build" / "bench")
    res = dict(tool="mic_sffr/bench/pin_baseline.py", scenario=scn.scenario.name, pinocchio=pin.__version__,
               nq=len(scn.derived.q0), calls=calls, cmeel_prefix=str(cmeel_prefix()),
               cpp_headers_in_wheel=cmeel_prefix() is not None)
    try:
        res["crosscheck_mujoco"] = crosscheck(scn)
    except ImportError as e:
        res["crosscheck_mujoco"] = dict(ok=None, reason=f"not available: {e}")
    res["python"] = time_python(scn, calls)
    res["impl"] = "python"
    if impl in ("auto", "cpp"):
        try:
            exe = build_cpp()
            cpp = time_cpp(scn, calls, exe, workdir)
            crba_cpp = np.array(cpp.pop("_crba"))
            model, _ = build_pin(scn)
            ref = crba_full(model, model.createData(), np.array(scn.derived.q0))
            res["cpp_vs_python_crba_max_abs_diff"] = float(np.abs(crba_cpp - ref).max())
            res["cpp"] = cpp
            res["impl"] = "cpp"
        except (PinBaselineError, subprocess.TimeoutExpired, json.JSONDecodeError) as e:
            if impl == "cpp":
                raise
            res["cpp_unavailable"] = str(e)[-1500:]
            print(f"pin_baseline: C++ baseline unavailable, using Python: {str(e)[-300:]}", file=sys.stderr)
    res["headline"] = res[res["impl"]]
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Pinocchio compute baseline (CRBA, NLE, frame Jacobians)")
    ap.add_argument("--scenario", default="base")
    ap.add_argument("--calls", type=int, default=20000)
    ap.add_argument("--impl", choices=("auto", "python", "cpp"), default="auto")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    if a.calls < 1:
        print("pin_baseline: --calls must be >= 1", file=sys.stderr)
        return 2
    try:
        res = run(a.scenario, a.calls, a.impl)
    except Exception as e:  # noqa: BLE001 - a CLI: report and exit non-zero
        print(f"pin_baseline: {type(e).__name__}: {e}", file=sys.stderr)
        return 2
    h = res["headline"]
    print(f"pinocchio {res['pinocchio']} ({res['impl']}), scenario {res['scenario']}, nq {res['nq']}: " +
          ", ".join(f"{k} median {h[k]['median']:.2f} us p99 {h[k]['p99']:.2f} us" for k in ("crba", "nle", "jacobians", "all")))
    cc = res["crosscheck_mujoco"]
    print(f"CRBA vs MuJoCo mass matrix: max |diff| = {cc.get('max_abs_diff')} (ok: {cc.get('ok')})")
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(res, indent=2) + "\n")
    return 0 if cc.get("ok") is not False else 1


if __name__ == "__main__":
    sys.exit(main())
