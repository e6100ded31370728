"""Cortex-M7 replay: record, replay on the host and under QEMU, compare, report.

    python -m firmware.arm.report --host-build build/firmware --arm-build build/arm \
        --scenario fig4_mdes_1 --seconds 20 --out runs/arm

1. The measurements (``measurements.bin``): by default (``--source stack``) a
   lockstep run of the whole stack (mic_sffr/stack/run_stack.py: mic_controller and the
   MuJoCo plant over the bus), every cycle's SENSOR_NAV + SENSOR_ARMS from its
   bus log (firmware/arm/buslog.py); the host's double replay must reproduce
   the run's CMD_ACTUATORS to half the bus quantum (5e-4). ``--source record``:
   ``mic_replay_record``, a closed loop of Controller<double> with the core's
   test plant.
2. ``mic_replay_host_{double,float,fixed}`` replay them on the host.
3. ``mic_replay_{double,float}.elf`` replay them on a Cortex-M7 under
   ``qemu-system-arm -M mps2-an500 -icount shift=0`` (semihosting).
4. Comparison per command channel, sizes (arm-none-eabi-size), heap symbols
   (arm-none-eabi-nm), stack (-fstack-usage and the painted stack),
   instructions per step -> ``report.md``. Exit status 1 if double on the
   target differs from double on the host by more than 1e-6 (20 s of fig4_mdes_1:
   1.9e-9 at cycle 18827, 3.7e-13 over the first 1000), if float on the
   target is further from host double than twice host float's own distance,
   or if allocator symbols are linked.

Float on the target against float on the host does not meet 1e-5 at every
cycle. Most of the difference was fused multiply-add: the M7 contracts a * b + c
into VFMA, the x86-64 host does not; the target is now built with
-ffp-contract=off (measured, 20 s of fig4_mdes_1 from the stack's bus log:
within 1e-5 in 99.5 % of the cycles, max 1.1e-4; with contraction 61.6 %, max
1.4e-3). The rest is newlib's vs glibc's sinf/cosf/expf in the last bit, which
the law's task-space terms amplify where they cancel (float itself is 1.6e-3
from double there). Double on the target matches the host to 1e-12.

Tolerance ("relative 1e-5"): |target - host| <= 1e-5 * max(|host|, 1e-2 * limit)
per command, limit = the channel's actuator limit from the scenario: near zero
the relative error of a command is measured against 1 % of its full scale.
"""
from __future__ import annotations

import argparse
import re
import shutil
import statistics
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
TICK_INSNS = 40  # -icount shift=0: 1 insn = 1 virtual ns; SysTick at 25 MHz = 40 ns
CLOCK_HZ = 400e6
HEAP_SYMBOLS = ("_malloc_r", "_free_r", "_calloc_r", "_realloc_r", "_sbrk", "_sbrk_r", "__malloc_av_",
                "_Znwj", "_Znaj", "_ZdlPv", "_ZdaPv", "malloc", "calloc", "realloc")
SCALARS = {0: "double", 1: "float", 2: "fixed"}


@dataclass
class Commands:
    scalar: str
    n_joints: int
    info: np.ndarray  # (n, 4) u32: mode, saturated, ticks, fixed saturations
    cmd: np.ndarray   # (n, 3 + n_joints + 3): Fx, Fy, base torque, joint torques, contact estimate


def read_commands(path: Path) -> Commands:
    raw = path.read_bytes()
    if len(raw) < 24:
        raise SystemExit(f"{path}: too short for a MICC header ({len(raw)} bytes)")
    magic, version, n, nj, scalar, _ = np.frombuffer(raw[:24], dtype="<u4")
    if magic != 0x4343494D or version != 1:
        raise SystemExit(f"{path}: not a MICC version 1 file")
    nd = 3 + int(nj) + 3
    rec = np.dtype([("info", "<u4", (4,)), ("cmd", "<f8", (nd,))])
    body = raw[24:]
    if len(body) != int(n) * rec.itemsize:
        raise SystemExit(f"{path}: {len(body)} bytes of records, expected {int(n)} x {rec.itemsize}")
    a = np.frombuffer(body, dtype=rec)
    return Commands(SCALARS.get(int(scalar), "?"), int(nj), a["info"].copy(), a["cmd"].copy())


def channel_names(nj: int) -> list[str]:
    return (["base Fx", "base Fy", "base torque"] + [f"joint {j + 1} torque" for j in range(nj)] +
            ["F_c est x", "F_c est y", "F_c est n"])


def channel_limits(scenario: Path, nj: int) -> np.ndarray:
    """Actuator limits from the scenario (through mic_sffr's loader); contact estimate: the thrust limit."""
    from mic_sffr.scenario import scenario as scn_mod
    scn = scn_mod.load(str(scenario))
    thrust = list(scn.base.thrust_limit_N)
    lims = [thrust[0], thrust[1], scn.base.torque_limit_Nm]
    for app in scn.appendages:
        lims += list(app.joint_torque_limit_Nm)
    if len(lims) != 3 + nj:
        raise SystemExit(f"{scenario}: {len(lims) - 3} joint limits, the commands have {nj} joints")
    return np.array(lims + [thrust[0], thrust[1], scn.base.torque_limit_Nm], dtype=float)


def compare(a: Commands, b: Commands, limits: np.ndarray) -> dict:
    """Relative difference of a against the reference b, per channel, with the near-zero floor."""
    if a.cmd.shape != b.cmd.shape:
        raise SystemExit(f"command shapes differ: {a.cmd.shape} vs {b.cmd.shape}")
    den = np.maximum(np.abs(b.cmd), 1e-2 * limits[None, :])
    rel = np.abs(a.cmd - b.cmd) / den
    worst = np.unravel_index(int(np.argmax(rel)), rel.shape)
    return {"max_rel": float(rel.max()), "per_channel": rel.max(axis=0), "worst_cycle": int(worst[0]),
            "worst_channel": int(worst[1]), "max_abs": np.abs(a.cmd - b.cmd).max(axis=0),
            "modes_equal": bool(np.array_equal(a.info[:, 0], b.info[:, 0])),
            "sat_equal": bool(np.array_equal(a.info[:, 1], b.info[:, 1]))}


def run(cmd: list, **kw) -> subprocess.CompletedProcess:
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, cmd))}: exit {r.returncode}\n{r.stdout}\n{r.stderr}")
    return r


def qemu_replay(elf: Path, meas: Path, out: Path, timeout: float = 600) -> dict:
    """Runs one ELF under QEMU (cwd = the folder of the files; semihosting paths are relative)."""
    qemu = shutil.which("qemu-system-arm")
    if qemu is None:
        raise SystemExit("qemu-system-arm not found (Debian package qemu-system-arm; make setup installs it)")
    cwd = meas.parent
    cmd = [qemu, "-M", "mps2-an500", "-nographic",
           "-icount", "shift=0", "-kernel", str(elf), "-semihosting-config",
           f"enable=on,target=native,arg=replay,arg={meas.name},arg={out.name}"]
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, timeout=timeout)
    if r.returncode != 0:
        raise SystemExit(f"{elf.name} under QEMU: exit {r.returncode}\n{r.stdout}\n{r.stderr}")
    vals = dict(re.findall(r"^(\w+) (\d+)\r?$", r.stdout + r.stderr, re.M))  # semihosting console: stderr
    return {k: int(v) for k, v in vals.items()}


def cross_build(arm_build: Path, scenario: Path, host_build: Path, jobs: int | None = None) -> subprocess.CompletedProcess:
    """The target's two replay ELFs (mic_replay_{double,float}.elf) configured for one scenario (its
    ControllerConfig as the header mic_config_header generates, law included) in ``arm_build``.
    ``host_build``: build/firmware (for mic_config_header). The result's returncode says whether
    it built; its stdout and stderr say why not."""
    gen = Path(host_build) / "arm" / "mic_config_header"
    cfg = subprocess.run(["cmake", "-S", ROOT / "firmware" / "arm" / "target", "-B", arm_build, "-G", "Ninja",
                          f"-DCMAKE_TOOLCHAIN_FILE={ROOT / 'firmware/arm/target/toolchain-cortex-m7.cmake'}",
                          f"-DMIC_CONFIG_HEADER_TOOL={gen}", f"-DMIC_SCENARIO_FILE={scenario}"],
                         capture_output=True, text=True)
    if cfg.returncode != 0:
        return cfg
    return subprocess.run(["cmake", "--build", arm_build] + ([f"-j{jobs}"] if jobs else []),
                          capture_output=True, text=True)


def instructions_on_target(arm_build: Path, scenario: Path, host_build: Path, work: Path,
                           seconds: float = 2.0) -> dict:
    """Instructions per controller step on the Cortex-M7 (QEMU -icount, SysTick) for one
    scenario: the scenario's own closed loop in the core's test plant (mic_replay_record, the
    scenario's law), replayed on both ELFs. -> {scalar: (median, max, cycles in run)}."""
    work = Path(work)
    work.mkdir(parents=True, exist_ok=True)
    meas = work / "measurements.bin"
    run([Path(host_build) / "arm" / "mic_replay_record", scenario, meas, seconds])
    out = {}
    for s in ("double", "float"):
        cmds = work / f"commands_arm_{s}.bin"
        qemu_replay(Path(arm_build) / f"mic_replay_{s}.elf", meas, cmds)
        c = read_commands(cmds)
        in_run = c.info[:, 0] == 1
        insn = c.info[:, 2].astype(float)[in_run] * TICK_INSNS
        out[s] = (statistics.median(insn), float(insn.max()), int(in_run.sum())) if in_run.any() else None
    return out


def elf_sizes(elf: Path) -> dict:
    out = run(["arm-none-eabi-size", "-A", "-d", elf]).stdout
    sec = {m.group(1): int(m.group(2)) for m in re.finditer(r"^(\.\S+)\s+(\d+)\s+\d+", out, re.M)}
    flash = sum(sec.get(s, 0) for s in (".vectors", ".text", ".ARM.exidx", ".init_array", ".data"))
    ram_static = sec.get(".data", 0) + sec.get(".bss", 0)
    return {"sections": sec, "flash": flash, "ram_static": ram_static, "stack_reserved": sec.get(".stack", 0)}


def heap_symbols(elf: Path) -> list[str]:
    names = set(run(["arm-none-eabi-nm", "--defined-only", elf]).stdout.split())
    return sorted(n for n in HEAP_SYMBOLS if n in names)


def stack_frames(arm_build: Path, scalar: str) -> tuple[int, str]:
    """Largest single frame of the target's objects (-fstack-usage .su files)."""
    best = (0, "")
    for su in arm_build.rglob(f"mic_replay_{scalar}.dir/*.su"):
        for line in su.read_text().splitlines():
            parts = line.rsplit("\t", 2)
            if len(parts) == 3 and parts[1].isdigit() and int(parts[1]) > best[0]:
                best = (int(parts[1]), parts[0].split(":")[-1])
    return best


_CI_NODE = re.compile(r'^node: \{ title: "(?P<title>[^"]+)" label: "(?P<label>(?:[^"\\]|\\.)*)"')
_CI_EDGE = re.compile(r'^edge: \{ sourcename: "(?P<src>[^"]+)" targetname: "(?P<dst>[^"]+)"')
_CI_BYTES = re.compile(r"\\n(\d+) bytes \(([a-z,]+)\)$")


def parse_callgraph(ci_files) -> tuple[dict, dict]:
    """GCC -fcallgraph-info=su files -> (frames, calls): frames[title] = (bytes, qualifier, name),
    calls[title] = callee titles. A node's title is 'file:mangled' for functions local to a
    translation unit and the bare symbol otherwise; edges name titles the same way."""
    frames: dict = {}
    calls: dict = {}
    # a function defined in one file is declared (a node without a size) in its callers' files:
    # read the declarations after the definitions so a definition is never replaced
    for f in ci_files:
        for line in Path(f).read_text().splitlines():
            m = _CI_NODE.match(line)
            if m:
                b = _CI_BYTES.search(m["label"])
                name = m["label"].split("\\n", 1)[0]
                if b:
                    frames[m["title"]] = (int(b[1]), b[2], name)
                else:                 # declared here, defined elsewhere (or library code): no frame
                    frames.setdefault(m["title"], (None, "external", name))
                continue
            m = _CI_EDGE.match(line)
            if m:
                calls.setdefault(m["src"], []).append(m["dst"])
    return frames, calls


def worst_stack_path(frames: dict, calls: dict, entry: str) -> dict:
    """The deepest stack from entry: the maximum over call paths of the sum of the frames on it
    (GCC's static frame sizes). Callees with no node (library code: memset, sin, ...) count 0
    and are listed; recursion makes the depth unbounded and is reported, not summed; a dynamic
    frame (alloca, VLA) is reported as such."""
    by_name: dict = {}
    for t in frames:
        by_name.setdefault(t.rsplit(":", 1)[-1], []).append(t)

    def resolve(t):
        if t in frames and frames[t][0] is not None:
            return t
        c = [x for x in by_name.get(t.rsplit(":", 1)[-1], []) if frames[x][0] is not None]
        return c[0] if len(c) == 1 else None

    memo: dict = {}
    on_path: set = set()
    recursion: list = []
    external: set = set()
    dynamic: set = set()

    def depth(t):
        if t in memo:
            return memo[t]
        if t in on_path:
            recursion.append(frames[t][2])
            return 0, [t]
        on_path.add(t)
        size, qual, _ = frames[t]
        if qual != "static":
            dynamic.add(frames[t][2])
        best, best_path = 0, []
        for c in calls.get(t, []):
            r = resolve(c)
            if r is None:
                external.add(frames[c][2] if c in frames else c)
                continue
            d, pth = depth(r)
            if d > best:
                best, best_path = d, pth
        on_path.discard(t)
        memo[t] = ((size or 0) + best, [t] + best_path)
        return memo[t]

    root = resolve(entry)
    if root is None:
        raise ValueError(f"call graph: no function '{entry}' in the -fcallgraph-info files")
    total, path = depth(root)
    return dict(entry=entry, bytes=total, path=[(frames[t][2], frames[t][0]) for t in path],
                external_callees=sorted(external), recursion=sorted(set(recursion)), dynamic_frames=sorted(dynamic))


def _short(name: str) -> str:
    """'void mic::Controller<S>::step(...) [with S = double]' -> 'mic::Controller::step'."""
    out, depth = [], 0
    for ch in name.split("(")[0] if not name.startswith("(") else name:
        depth += ch == "<"
        if depth == 0:
            out.append(ch)
        depth -= ch == ">" and depth > 0
    return "".join(out).split()[-1] if "".join(out).split() else name


def stack_callgraph(arm_build: Path, scalar: str) -> dict:
    """worst_stack_path from the reset handler over the target's objects of one configuration."""
    ci = sorted(arm_build.rglob(f"mic_replay_{scalar}.dir/*.ci"))
    if not ci:
        raise FileNotFoundError(f"{arm_build}: no mic_replay_{scalar}.dir/*.ci (-fcallgraph-info=su)")
    frames, calls = parse_callgraph(ci)
    return worst_stack_path(frames, calls, "mic_reset_handler")


STACK_CMD_BOUND = 0.5e-3 + 1e-9   # half the CMD_ACTUATORS quantum (1e-3, rounded to nearest)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--host-build", type=Path, required=True)
    ap.add_argument("--arm-build", type=Path, required=True)
    ap.add_argument("--scenario", default="fig4_mdes_1")
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "arm")
    ap.add_argument("--source", choices=("stack", "record"), default="stack",
                    help="stack: a lockstep run of the stack over the bus (controller + MuJoCo plant), its "
                         "sensor frames from the bus log; record: the core's test plant (mic_replay_record)")
    a = ap.parse_args(argv)
    scenario = ROOT / "scenarios" / f"{a.scenario}.toml"
    if not scenario.is_file():
        raise SystemExit(f"scenario {scenario} not found")
    out = a.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    hb = a.host_build.resolve() / "arm"
    meas = out / "measurements.bin"
    stack_cmd = None
    if a.source == "stack":
        from firmware.arm import buslog
        run_dir = out / "stack_run"
        from mic_sffr.stack import stack
        run(stack.command(a.scenario, mode="lockstep", bus="auto", duration=a.seconds, run_dir=run_dir), cwd=ROOT)
        bl = buslog.measurements_from_run(run_dir, meas)
        stack_cmd = bl["commands"]
        rec = (f"a lockstep run of the stack (mic_sffr/stack/run_stack.py, {run_dir}): {bl['n_cycles']} cycles of "
               f"SENSOR_NAV + SENSOR_ARMS from its bus log (firmware/arm/buslog.py)")
    else:
        rec = run([hb / "mic_replay_record", scenario, meas, a.seconds]).stdout.strip()
    print(rec)
    host = {}
    for s in ("double", "float", "fixed"):
        p = out / f"commands_host_{s}.bin"
        run([hb / f"mic_replay_host_{s}", scenario, meas, p])
        host[s] = read_commands(p)
    target, qinfo, sizes, heaps = {}, {}, {}, {}
    for s in ("double", "float"):
        elf = a.arm_build.resolve() / f"mic_replay_{s}.elf"
        p = out / f"commands_arm_{s}.bin"
        qinfo[s] = qemu_replay(elf, meas, p)
        target[s] = read_commands(p)
        sizes[s] = elf_sizes(elf)
        heaps[s] = heap_symbols(elf)
    nj = host["double"].n_joints
    lim = channel_limits(scenario, nj)
    names = channel_names(nj)
    c_float = compare(target["float"], host["float"], lim)
    c_double = compare(target["double"], host["double"], lim)
    c_fixed = compare(host["fixed"], host["double"], lim)
    c_fvd = compare(host["float"], host["double"], lim)
    # the host replay against what the running controller sent (CMD_ACTUATORS, 1e-3 quantum)
    stack_diff = None
    if stack_cmd is not None:
        k = min(len(stack_cmd), host["double"].cmd.shape[0])
        d = np.abs(host["double"].cmd[:k, :stack_cmd.shape[1]] - stack_cmd[:k])
        stack_diff = dict(max=float(np.nanmax(d)), cycles=int((~np.isnan(d)).all(axis=1).sum()), n=k)
    n = host["double"].cmd.shape[0]
    run_cycles = int((host["double"].info[:, 0] == 1).sum())
    from mic_sffr.scenario import scenario as scn_mod
    rate_hz = scn_mod.load(str(scenario)).controller.rate_Hz   # the headroom is against this period

    lines = [f"# Cortex-M7 build of the controller core: {a.scenario}, {n} cycles", "",
             f"Measurements: {rec}", "",
             "Target: Cortex-M7, FPv5-D16 double-precision FPU, hard float, Thumb-2, GCC "
             "arm-none-eabi -O2 -fno-exceptions -fno-rtti, newlib-nano, no heap; QEMU mps2-an500.", "",
             "## Size, stack, instructions per step", "",
             "| configuration | flash (B) | static RAM (B) | stack reserved (B) | stack used, painted (B) "
             "| worst path, call graph (B) | largest frame, -fstack-usage (B) | instructions/step median | p99 | max "
             f"| time/step at 400 MHz (median, max) | headroom at {rate_hz:g} Hz, the scenario's rate (max) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    cg = {s: stack_callgraph(a.arm_build.resolve(), s) for s in ("double", "float")}
    timing = {}
    for s in ("double", "float"):
        ticks = target[s].info[:, 2].astype(float)[target[s].info[:, 0] == 1]
        insn = ticks * TICK_INSNS
        med, p99, mx = statistics.median(insn), float(np.percentile(insn, 99)), float(insn.max())
        timing[s] = (med, p99, mx)
        fr, fn = stack_frames(a.arm_build.resolve(), s)
        z = sizes[s]
        lines.append(f"| {s} | {z['flash']} | {z['ram_static']} | {z['stack_reserved']} | "
                     f"{qinfo[s].get('stack_used_bytes', -1)} | {cg[s]['bytes']} | {fr} ({fn}) | {med:.0f} | {p99:.0f} | {mx:.0f} | "
                     f"{med / CLOCK_HZ * 1e6:.1f} us, {mx / CLOCK_HZ * 1e6:.1f} us | "
                     f"{100 * (1 - mx / CLOCK_HZ * rate_hz):.1f} % |")
    lines += ["", "Worst path by call graph: the deepest sum of GCC's frame sizes (`-fcallgraph-info=su`) from "
              "the reset handler; library callees have no frame in it ("
              + ", ".join(cg["double"]["external_callees"]) + "), and recursion is not summed ("
              + ("; ".join(x.split("(")[0][:90] for x in cg["double"]["recursion"]) or "none")
              + "). The painted figure is the run's measured worst; it must not exceed the call-graph "
              "figure by more than the library frames. Double's path: "
              + " -> ".join(f"{_short(n)} {b}" for n, b in cg["double"]["path"]) + ".", "",
              "Instructions per step are an **estimate**: QEMU with `-icount shift=0` advances its virtual "
              "clock 1 ns per instruction and the step is timed with SysTick (25 MHz board clock, i.e. 40 "
              "instructions per tick, so +-40). Time assumes 1 instruction per cycle at 400 MHz; a real M7 "
              "dual-issues some integer instructions but takes several cycles per double multiply-add and "
              "~30 per double divide or square root, and waits on flash/cache misses: the figure is an "
              "order of magnitude, not a cycle count.", "",
              f"Heap symbols in the ELFs (nm): double {heaps['double'] or 'none'}, float {heaps['float'] or 'none'}.",
              "", "## Target against host", "",
              f"Tolerance: |a - b| <= 1e-5 max(|b|, 1e-2 limit) per command (limit: the channel's actuator "
              f"limit; near zero the error is taken relative to 1 % of full scale). {run_cycles} of {n} "
              "cycles in mode run.", "",
              "| comparison | max relative (floored) | worst channel | cycle | modes equal | saturation bits equal |",
              "|---|---|---|---|---|---|"]
    for label, c in (("float on target vs float on host", c_float), ("double on target vs double on host", c_double),
                     ("float on host vs double on host", c_fvd), ("fixed Q31.32 on host vs double on host", c_fixed)):
        lines.append(f"| {label} | {c['max_rel']:.3g} | {names[c['worst_channel']]} | {c['worst_cycle']} | "
                     f"{c['modes_equal']} | {c['sat_equal']} |")
    sat = host["fixed"].info[:, 3]
    lines += ["", "## Fixed point (Q31.32) against double, per channel", "",
              "| channel | limit | max abs error | max relative (floored) |", "|---|---|---|---|"]
    for i, nm in enumerate(names):
        lines.append(f"| {nm} | {lim[i]:g} | {c_fixed['max_abs'][i]:.3g} | {c_fixed['per_channel'][i]:.3g} |")
    lines += ["", f"Fixed-point saturations: {int(sat.sum())} in total, in {int((sat > 0).sum())} of {n} cycles "
              f"(max {int(sat.max())} in one cycle).", ""]
    (out / "report.md").write_text("\n".join(lines))
    print("\n".join(lines))
    c_ftd = compare(target["float"], host["double"], lim)
    rel = np.abs(target["float"].cmd - host["float"].cmd) / np.maximum(np.abs(host["float"].cmd),
                                                                         1e-2 * lim[None, :])
    (out / "report.md").write_text("\n".join(lines) + (
        f"\nFloat on the target vs float on the host, per command: median {np.median(rel):.3g}, "
        f"p99 {np.percentile(rel, 99):.3g}, max {rel.max():.3g}; cycles within 1e-5: "
        f"{100 * float((rel.max(axis=1) <= 1e-5).mean()):.1f} %. Float on the target vs double on the host: "
        f"{c_ftd['max_rel']:.3g} (host float vs host double: {c_fvd['max_rel']:.3g}).\n"))
    print((out / "report.md").read_text().splitlines()[-1])
    if stack_diff is not None:
        (out / "report.md").write_text((out / "report.md").read_text() + (
            f"\nHost double replay against the running controller's CMD_ACTUATORS in the bus log: max |diff| "
            f"{stack_diff['max']:.3g} N / N m over {stack_diff['cycles']} of {stack_diff['n']} cycles (the "
            f"bus carries 1e-3, rounded: bound {STACK_CMD_BOUND:g}).\n"))
        print((out / "report.md").read_text().splitlines()[-1])
    ok = (c_double["max_rel"] <= 1e-6 and (stack_diff is None or stack_diff["max"] <= STACK_CMD_BOUND) and c_ftd["max_rel"] <= 2 * c_fvd["max_rel"] and not heaps["double"]
          and not heaps["float"])
    if not ok:
        print("FAIL: the host replay does not reproduce the stack's commands to half a bus quantum, "
              "target double differs from host double beyond 1e-6, target float is further from double "
              "than twice host float, or allocator symbols are linked", file=sys.stderr)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
