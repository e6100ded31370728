#!/usr/bin/env python3
"""`make run`: the whole stack in ONE private network namespace (tools/netns-run).

    python -m mic_sffr.stack.run_stack [--scenario NAME|PATH|CAMPAIGN.toml:RUN] [--mode realtime|lockstep] [--duration S]
                              [--bus auto|vcan0|udp] [--run-dir DIR] [--controller auto|standin|PATH]

``--scenario CAMPAIGN.toml:RUN`` runs one run of a campaign (campaigns/paper/trace.toml:NAME): the
standalone scenario its runner writes for it, in RUN_DIR/scenario.toml, with its run options.

Children (each with its stdout/stderr in a log file of the run dir):
  bus logger   build/firmware/bus/mic_bus_logger          -> bus.log (candump -l)   logger.log
  LCM logger   build/firmware/telemetry/mic_lcm_logger    -> telemetry.lcmlog    lcm-logger.log
               (lcm-logger's log format, without liblcm's 30-message queue limit that
               made the wheel's lcm-logger drop telemetry bursts)
  plant        build/firmware/plant/mic_plant on RUN_DIR/plant.xml                 plant.log
               (the scenario compiled by mic_sffr into the plant's MJCF; the resolved
               scenario beside it as scenario.json)
  controller   build/firmware/app/mic_controller (or mic_sffr/stack/standin_controller.py) controller.log
A robot whose bus is not mic.dbc's (another joint or end-effector count) runs on nodes built
against its own DBC, inside the main build (mic_sffr/stack/robot_build.py: build/firmware/robots/<layout>, made
the first time, about half a minute); the run folder keeps the DBC its bus.log is in as bus.dbc.
A live one-line status from the controller's `status ...` lines. The run ends when the
controller and the plant have exited; a child that dies early is reported (exit code, tail of
its log) and the others are stopped. Ctrl-C (SIGINT/SIGTERM): SIGINT to each child by PID, wait,
SIGKILL after a timeout. Then run.json, `mic_sffr/report/plot_run.py RUN_DIR` and `mic_sffr/report/telemetry_mcap.py
RUN_DIR` (telemetry.mcap) when the telemetry log exists (not with --no-plots), and where the
outputs are. Exit 0 (all children 0), 1 (a child failed), 2 (start-up), 130 (Ctrl-C).

Bus: auto = vcan0 if that interface exists on this host, else udp. With vcan0 (any vcan*) the
namespace gets its own (`ip link add vcan0 type vcan`); if the kernel cannot, a start-up error.
Any other name (can0) is a real SocketCAN interface of the host: used as it is, moved into the
run's namespace for the run (root) and back to the host when the namespace ends; a missing one
is a start-up error, never replaced by a virtual one. Run folders are unique (-2, -3 ... for runs
started in the same second); a failed start leaves no empty folder and no stale netns.pid. With
MIC_NETNS=1 already set (tools/netns-run then runs the command as it is: tests/vcan/guest_loop.sh
in the vcan guest) the current namespace's vcan0 is used, so candump there sees the traffic.
Environment: MIC_PLANT_READY_TIMEOUT_S (default 60): how long to wait for the plant node's
ready line before starting the controller (the emulated guest needs minutes).
"""
from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from mic_sffr.paths import build_dir
from mic_sffr.telemetry.telemetry_types import DEFAULT_URL as LCM_URL  # ttl=0, 4 MB receive buffer

REPO = Path(__file__).resolve().parents[2]
PY = REPO / ".venv" / "bin" / "python"
STOP_TIMEOUT_S = 5.0
RESTART_SLACK_S = 1.0


def die(msg: str, rc: int = 2) -> None:
    print(f"run_stack: error: {msg}", file=sys.stderr)
    sys.exit(rc)


def lcm_logger_binary() -> Path:
    """The project's LCM logger (firmware/telemetry/lcm_logger.cc): the wheel's lcm-logger
    keeps liblcm's default of 30 queued messages per subscription and silently drops the
    rest when it is scheduled late, so it lost telemetry at 1 kHz."""
    b = build_dir() / "telemetry" / "mic_lcm_logger"
    if not b.is_file():
        die(f"LCM logger not found at {b} (make build)")
    return b


def wait_for_line(child: "Child", text: str, timeout_s: float, stop=lambda: False) -> bool:
    """True once `text` is in the child's log, False if it exited, `stop()` became true or the
    time ran out."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s and not stop():
        if text in child.log_path.read_text():
            return True
        if child.poll() is not None:
            return False
        time.sleep(0.02)
    return False


def versions(controller: list[str]) -> dict:
    def run(cmd):
        try:
            return subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, timeout=10).stdout.strip()
        except (OSError, subprocess.TimeoutExpired):
            return None
    v = {"git_commit": run(["git", "rev-parse", "HEAD"]),
         "git_dirty": bool(run(["git", "status", "--porcelain", "--untracked-files=no"])),
         "python": platform.python_version(), "kernel": platform.release()}
    # from the installed distributions' metadata, not by importing them (an import of mujoco +
    # cantools costs ~50 s in the emulated vcan guest, tests/vcan)
    from importlib import metadata
    for mod, dist in (("mujoco", "mujoco"), ("can", "python-can"), ("cantools", "cantools"),
                      ("lcm", "lcm"), ("numpy", "numpy")):
        try:
            v[mod] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            v[mod] = None
    exe = Path(controller[0])
    if exe.name.startswith("mic_controller") and exe.exists():
        st = exe.stat()
        v["mic_controller"] = {"path": str(exe), "mtime": dt.datetime.fromtimestamp(st.st_mtime).isoformat(),
                               "size": st.st_size}
    return v


def proc_usage(pid: int) -> dict:
    """Resident set (kB, VmRSS) and open file descriptors of a process, from /proc."""
    rss = None
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                rss = int(line.split()[1])
        fds = len(os.listdir(f"/proc/{pid}/fd"))
    except (FileNotFoundError, ProcessLookupError, PermissionError):
        return dict(rss_kB=None, fds=None)
    return dict(rss_kB=rss, fds=fds)


class Child:
    def __init__(self, name: str, cmd: list[str], log: Path, pipe_stdout: bool = False):
        self.name, self.cmd, self.log_path = name, cmd, log
        self.log = open(log, "w", buffering=1)
        self.log.write("# " + " ".join(cmd) + "\n")
        self.proc = subprocess.Popen(cmd, cwd=REPO, stdin=subprocess.DEVNULL,
                                     stdout=subprocess.PIPE if pipe_stdout else self.log,
                                     stderr=subprocess.STDOUT, text=True, start_new_session=True)
        self.rc = None
        self.killed = False
        self.cpu = None   # {"user_s", "system_s"}: the child's CPU time (its rusage, when reaped)

    def _reap(self, flags: int) -> None:
        """Reap with wait4 so the child's rusage (CPU time of all its threads) is kept."""
        try:
            pid, status, ru = os.wait4(self.proc.pid, flags)
        except ChildProcessError:   # reaped already (not by us): the exit code without the CPU
            self.rc = self.proc.poll()
            return
        if pid == 0:
            return
        self.rc = self.proc.returncode = os.waitstatus_to_exitcode(status)
        self.cpu = {"user_s": round(ru.ru_utime, 4), "system_s": round(ru.ru_stime, 4)}

    def poll(self):
        if self.rc is None:
            self._reap(os.WNOHANG)
        return self.rc

    def interrupt(self):
        if self.poll() is None:
            try:
                os.kill(self.proc.pid, signal.SIGINT)
            except ProcessLookupError:
                pass

    def wait(self, timeout: float):
        end = time.monotonic() + timeout
        while self.poll() is None and time.monotonic() < end:
            time.sleep(0.01)
        if self.rc is None:
            self.killed = True
            try:
                os.kill(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self._reap(0)
        return self.rc

    def tail(self, n: int = 15) -> str:
        self.log.flush()
        try:
            return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-n:])
        except OSError:
            return ""


def campaign_run_name(scenario: str) -> str | None:
    """RUN of a scenario given as one run of a campaign, ``campaigns/paper/trace.toml:RUN``; else None."""
    path, sep, name = str(scenario).rpartition(":")
    return name if sep and path.endswith(".toml") and name else None


def campaign_run_scenario(a, run_dir: Path, created: bool) -> str:
    """``CAMPAIGN.toml:RUN``: that run's standalone scenario (what the campaign runner writes for it),
    written to run_dir/scenario.toml, and its run options where this run has none of its own (a
    fault rule names DBC messages: make faults translates them, so it is refused here by name)."""
    from mic_sffr.experiments.campaign import spec
    path, _, name = a.scenario.rpartition(":")
    try:
        c = spec.load(path)
        run = spec.run_by_name(c, name)
        if run.options.get("faults") and not a.faults:
            raise spec.CampaignError(f"{path}: run {name!r} sets options.faults (rules by DBC message name): "
                                     f"make faults FAULT_CASES={name} runs it")
        out = spec.write_run_scenario(c, run, run_dir / "scenario.toml")
    except spec.CampaignError as e:
        if created:
            cleanup_failed_start(run_dir, created)
        die(f"scenario: {e}")
    if a.attack is None:
        a.attack = run.options.get("attack")
    if a.restart_controller_at is None:
        a.restart_controller_at = run.options.get("restart_controller_at_s")
    if a.lockstep_timeout_s is None:
        a.lockstep_timeout_s = run.options.get("lockstep_timeout_s")
    return str(out)


def outer(a) -> int:
    """Outside the namespace: decide bus and run dir, re-exec inside tools/netns-run."""
    from mic_sffr.bus.transport import resolve_bus_spec
    bus = resolve_bus_spec(a.bus)
    if not is_udp(bus) and not is_virtual(bus) and not _has_interface(bus):
        die(f"BUS={bus}: no such network interface on this host; a real SocketCAN interface is used "
            "as it is (moved into the run's namespace), never created (vcan* and udp are the virtual buses)")
    if a.run_dir:
        run_dir = Path(a.run_dir)
        if not run_dir.is_absolute():
            run_dir = REPO / run_dir
        created = not run_dir.exists()
        run_dir.mkdir(parents=True, exist_ok=True)
    else:
        run_dir, created = new_run_dir(REPO / "runs", campaign_run_name(a.scenario) or Path(a.scenario).stem), True
    if campaign_run_name(a.scenario):
        a.scenario = campaign_run_scenario(a, run_dir, created)
    argv = [str(PY if PY.exists() else sys.executable), "-m", "mic_sffr.stack.run_stack", "--inside",
            "--scenario", a.scenario, "--mode", a.mode, "--bus", bus, "--run-dir", str(run_dir),
            "--controller", a.controller]
    if a.no_plots:
        argv += ["--no-plots"]
    if a.faults:
        argv += ["--faults", a.faults]
    if a.attack:
        argv += ["--attack", a.attack]
    if a.restart_controller_at is not None:
        argv += ["--restart-controller-at", repr(a.restart_controller_at)]
    if a.no_secoc:
        argv += ["--no-secoc"]
    if a.proc_sample_s > 0:
        argv += ["--proc-sample-s", str(a.proc_sample_s)]
    if a.rate_hz is not None:
        argv += ["--rate-hz", str(a.rate_hz)]
    if a.duration is not None:
        argv += ["--duration", str(a.duration)]
    if a.lockstep_timeout_s is not None:
        argv += ["--lockstep-timeout-s", str(a.lockstep_timeout_s)]
    netns = REPO / "tools" / "netns-run"
    # Ctrl-C reaches the whole foreground group, a `kill -INT` / `kill -TERM` of this process only
    # this process: both are passed on to the inner run_stack (netns-run execs it: its PID is
    # p's), which stops its children and ends with 130; we wait for it
    p = subprocess.Popen([str(netns), *argv])

    def forward(signum, frame):
        try:
            p.send_signal(signum)
        except ProcessLookupError:
            pass
    signal.signal(signal.SIGINT, forward)
    signal.signal(signal.SIGTERM, forward)
    rc = None
    if not is_udp(bus) and not is_virtual(bus):
        rc = move_interface(bus, run_dir / "netns.pid", p)
    rc = p.wait() if rc is None else rc
    if rc != 0:
        cleanup_failed_start(run_dir, created)
    return rc


def is_udp(bus: str) -> bool:
    return bus == "udp" or bus.startswith("udp:")


def is_virtual(bus: str) -> bool:
    """A vcan interface: the run creates its own inside the namespace (if it has none)."""
    return bus.startswith("vcan")


def new_run_dir(parent: Path, stem: str) -> Path:
    """A run folder that no other run has: SCENARIO-YYYYmmdd-HHMMSS, with -2, -3, ... when
    another run started in the same second. mkdir without exist_ok is the atomic claim."""
    stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    parent.mkdir(parents=True, exist_ok=True)
    for n in range(1, 10000):
        d = parent / (f"{stem}-{stamp}" if n == 1 else f"{stem}-{stamp}-{n}")
        try:
            d.mkdir()
            return d
        except FileExistsError:
            continue
    die(f"{parent}: cannot find a free run folder name for {stem}-{stamp}")


#: the running stacks, wherever their run folders are: one file per stack, named by the PID of a
#: process of its namespace, holding the run folder (tools/join-stack and tools/spy.sh read them)
LIVE_DIR = REPO / "runs" / ".live"


def register_live(run_dir: Path, pid: int) -> None:
    (run_dir / "netns.pid").write_text(f"{pid}\n")
    LIVE_DIR.mkdir(parents=True, exist_ok=True)
    (LIVE_DIR / str(pid)).write_text(f"{run_dir.resolve()}\n")


def unregister_live(run_dir: Path) -> None:
    f = run_dir / "netns.pid"
    try:
        pid = f.read_text().strip()
    except OSError:
        return
    f.unlink(missing_ok=True)
    if pid.isdigit():
        (LIVE_DIR / pid).unlink(missing_ok=True)


def cleanup_failed_start(run_dir: Path, created: bool) -> None:
    """After a failed run: the namespace is gone, so its netns.pid is stale (removed); a folder
    this run created and left with only its start-up files (key, bus database, resolved
    scenario) is removed too."""
    unregister_live(run_dir)
    startup = {"secoc.key", "bus.dbc", "scenario.toml"}   # written before the nodes start
    if created and run_dir.is_dir() and {p.name for p in run_dir.iterdir()} <= startup:
        for name in startup:
            (run_dir / name).unlink(missing_ok=True)
    if created and run_dir.is_dir() and not any(run_dir.iterdir()):
        run_dir.rmdir()


def move_interface(bus: str, pid_file: Path, child: subprocess.Popen, timeout_s: float = 20.0):
    """Move the host's SocketCAN interface `bus` into the run's namespace once the inner
    run_stack has written its PID (the namespace returns a physical interface to the host when
    it ends). Returns the child's exit code if it ended first, else None."""
    t_end = time.monotonic() + timeout_s
    while not pid_file.exists():
        if child.poll() is not None:
            return child.returncode
        if time.monotonic() > t_end:
            child.terminate()
            child.wait()
            print(f"run_stack: error: BUS={bus}: the run's namespace did not start within {timeout_s:g} s",
                  file=sys.stderr)
            return 2
        time.sleep(0.05)
    pid = pid_file.read_text().strip()
    r = subprocess.run(["ip", "link", "set", "dev", bus, "netns", pid], capture_output=True, text=True)
    if r.returncode != 0:
        child.terminate()
        child.wait()
        print(f"run_stack: error: BUS={bus}: cannot move the interface into the run's namespace "
              f"({r.stderr.strip()}); needs root", file=sys.stderr)
        return 2
    return None


def _has_interface(name: str) -> bool:
    """mic_sffr.bus.transport.has_interface: per network namespace (seen in the vcan guest,
    tests/vcan), the C++ side's if_nametoindex rule."""
    from mic_sffr.bus.transport import has_interface
    return has_interface(name)


def inside(a) -> int:
    if os.environ.get("MIC_NETNS") != "1":
        die("--inside is only for the copy run by tools/netns-run")
    run_dir = Path(a.run_dir)
    # Ctrl-C or SIGTERM from here on, even during the start-up's imports: the run stops cleanly
    # (whatever has started is stopped, run.json written, exit 130), never a traceback
    stop = {"flag": False}

    def on_signal(signum, frame):
        stop["flag"] = True
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    # A process of this namespace, for tools that must join it (make spy, mic_sffr/live/monitor.py via
    # nsenter), also under runs/.live for a run folder anywhere: removed at the end of the run.
    register_live(run_dir, os.getpid())
    bus = a.bus
    # the nodes' bus: with --faults, their drivers inject faults on reception (the logger's does not)
    node_bus = f"{bus}+faults={a.faults}" if a.faults else bus
    if is_virtual(bus):
        if not _has_interface(bus):
            r = subprocess.run(f"ip link add dev {bus} type vcan && ip link set {bus} mtu 72 up",
                               shell=True, capture_output=True, text=True)
            if r.returncode != 0:
                die(f"BUS={bus}: cannot create {bus} in the private namespace ({r.stderr.strip()}); "
                    "this kernel has no vcan: use BUS=udp")
    elif not is_udp(bus):
        # a real interface: the outer run_stack moves the host's one in (never a stand-in)
        t_end = time.monotonic() + 10.0
        while not _has_interface(bus) and time.monotonic() < t_end:
            time.sleep(0.05)
        if not _has_interface(bus):
            die(f"BUS={bus}: the host's interface did not arrive in the run's namespace")
        r = subprocess.run(["ip", "link", "set", bus, "up"], capture_output=True, text=True)
        if r.returncode != 0:
            die(f"BUS={bus}: cannot bring it up in the run's namespace ({r.stderr.strip()})")
    from mic_sffr.scenario.scenario import ScenarioError, load
    try:
        scn = load(a.scenario)
    except ScenarioError as e:
        die(f"scenario: {e}")
    duration = a.duration if a.duration is not None else scn.scenario.duration_s
    restart_at = a.restart_controller_at
    if restart_at is not None and not 0 < restart_at < duration:
        die(f"--restart-controller-at {restart_at}: must lie inside the run (0 < S < {duration:g})")
    from mic_sffr.scenario.scenario import resolve_path, resolved_toml
    scen_path = resolve_path(a.scenario)
    if any(f.endswith(".urdf") for f in scn.files):
        # the controller's loader reads no URDF (docs/robots.md): it gets the scenario resolved
        scen_path = run_dir / "scenario.toml"
        scen_path.write_text(resolved_toml(scn))

    # a robot whose bus is not mic.dbc's runs on nodes built against its own DBC (mic_sffr/stack/robot_build.py)
    from mic_sffr.bus.database import DBC_PATH, DatabaseError
    from mic_sffr.stack.robot_build import RobotBuildError, for_scenario
    try:
        build = for_scenario(scn, build_dir())
    except (DatabaseError, RobotBuildError) as e:
        die(f"robot bus: {e}")
    os.environ["MIC_BUILD_DIR"] = str(build)   # the plant's command, the loggers, plots and MCAP follow
    if a.controller == "standin":
        ctl = [str(PY), "-m", "mic_sffr.stack.standin_controller"]
    else:
        exe = build / "app" / "mic_controller" if a.controller == "auto" else Path(a.controller)
        if not exe.exists():
            die(f"controller {exe} not found (make build; or CONTROLLER=standin for the Python stand-in)")
        ctl = [str(exe)]
    # the bus database bus.log is in, beside it (a start refused above leaves no folder)
    shutil.copyfile(build / "robot.dbc" if (build / "robot.dbc").exists() else DBC_PATH, run_dir / "bus.dbc")
    # SecOC (firmware/bus/include/mic/bus/secoc.hpp): a fresh 128-bit key per run, mode 0600 in
    # the run folder, given to both nodes; every frame is then signed and verified, so a node on
    # the bus without the key cannot steer the plant (--no-secoc: unauthenticated)
    if not a.no_secoc:
        from mic_sffr.bus.secoc import write_key_file
        node_bus += f"+secoc={write_key_file(run_dir / 'secoc.key')}"
    ctl += ["--scenario", str(scen_path), "--bus", node_bus, "--mode", a.mode, "--duration", str(duration),
            "--lcm-url", LCM_URL]
    if a.lockstep_timeout_s is not None:
        ctl += ["--lockstep-timeout-s", str(a.lockstep_timeout_s)]
    if a.rate_hz is not None:
        ctl += ["--rate-hz", str(a.rate_hz)]
    env_py = [str(PY)]

    t_start = dt.datetime.now().isoformat(timespec="seconds")
    t_mono0 = time.monotonic()
    children: dict[str, Child] = {}
    loggers = ("bus_logger", "lcm_logger")
    from mic_sffr.plant.launch import READY, plant_command
    from mic_sffr.plant.native import NativeLibraryError
    try:
        # real time with a controller restart: the plant's clock runs on through the restart's gap
        # (about 0.3 s of wall time), so it gets RESTART_SLACK_S more to outlast the second controller
        plant_duration = duration + (RESTART_SLACK_S if restart_at is not None and a.mode == "realtime" else 0.0)
        plant_cmd = plant_command(scn, run_dir, bus=node_bus, mode=a.mode, duration=plant_duration, lcm_url=LCM_URL)
    except NativeLibraryError as e:
        die(str(e))
    if not Path(plant_cmd[0]).is_file():
        die(f"plant node {plant_cmd[0]} not found (make build)")
    children["bus_logger"] = Child("bus_logger", [str(build / "bus" / "mic_bus_logger"), "--bus", bus,
                                                  "-o", str(run_dir / "bus.log")], run_dir / "logger.log")
    wait_for_line(children["bus_logger"], "mic_bus_logger: listening", 10.0, lambda: stop["flag"])
    # real time, as root: the LCM logger at SCHED_FIFO 60 (below the plant's 70 and the
    # controller's 80) so a plant that takes a whole core cannot starve it into dropping telemetry
    rt_prefix = ["chrt", "-f", "60"] if a.mode == "realtime" and os.geteuid() == 0 and shutil.which("chrt") else []
    children["lcm_logger"] = Child("lcm_logger", rt_prefix + [str(lcm_logger_binary()), "-f", "-l", LCM_URL,
                                                  str(run_dir / "telemetry.lcmlog")], run_dir / "lcm-logger.log")
    # the LCM logger subscribes before the plant publishes its first message
    wait_for_line(children["lcm_logger"], "mic_lcm_logger: listening", 10.0, lambda: stop["flag"])
    children["plant"] = Child("plant", plant_cmd, run_dir / "plant.log")
    # wait until the plant node is listening (its first stderr line), or it died
    ready_timeout_s = float(os.environ.get("MIC_PLANT_READY_TIMEOUT_S", "60"))  # emulated guest: more
    wait_for_line(children["plant"], READY, ready_timeout_s, lambda: stop["flag"])
    if a.attack:
        import shlex
        # it stops attacking 0.3 s of cycles before the end, so that both nodes still read and count
        # everything it sent (its listener may lag the bus by tens of ms while it floods)
        rate = a.rate_hz or scn.controller.rate_Hz
        last = int(round(duration * rate))
        children["attacker"] = Child("attacker", [str(PY), "-m", "mic_sffr.stack.attack", "--bus", bus, "--until-cycle",
                                                  str(max(0, last - int(0.3 * rate))), *shlex.split(a.attack)],
                                     run_dir / "attacker.log")
        time.sleep(0.3)    # listening before the first SYNC: it captures from the start
    failed = None
    for n, c in children.items():
        if c.poll() is not None:
            failed = failed or n
    status = {"line": "", "summary": None}
    # --restart-controller-at S: the first controller runs S s of its time and exits, a second one
    # (a restart: it joins the plant under way) runs the rest; the plant runs the whole duration
    di = ctl.index("--duration") + 1
    first_ctl = list(ctl)
    if restart_at is not None:
        first_ctl[di] = str(restart_at)
    summaries: list = []

    def start_controller(cmd: list[str], log: Path) -> None:
        children["controller"] = Child("controller", cmd, log, pipe_stdout=True)
        cproc = children["controller"]

        def reader():
            for line in cproc.proc.stdout:
                cproc.log.write(line)
                if line.startswith("status "):
                    status["line"] = line.strip()
                elif line.startswith("summary "):
                    try:
                        status["summary"] = json.loads(line[8:])
                    except ValueError:
                        pass
        threading.Thread(target=reader, daemon=True).start()

    if failed is None and not stop["flag"]:
        start_controller(first_ctl, run_dir / "controller.log")
    tty = sys.stdout.isatty()
    last_print = 0.0
    controller_done_at = plant_done_at = None
    print(f"run_stack: {a.scenario}, {a.mode}, bus {bus}, {duration:g} s -> {run_dir}", flush=True)
    proc_samples: list[dict] = []
    next_sample = time.monotonic()
    while failed is None and not stop["flag"]:
        time.sleep(0.05)
        if a.proc_sample_s > 0 and time.monotonic() >= next_sample:
            next_sample += a.proc_sample_s
            t_rel = time.monotonic() - t_mono0
            for n, c in children.items():
                if c.poll() is None:
                    proc_samples.append(dict(t_s=round(t_rel, 3), child=n, **proc_usage(c.proc.pid)))
        for n, c in children.items():
            rc = c.poll()
            if rc is None:
                continue
            if n in loggers or rc != 0:
                failed = n
                break
        if failed:
            break
        ctl_rc = children["controller"].poll()
        if ctl_rc == 0 and restart_at is not None and not summaries:
            time.sleep(0.2)          # its summary line read; the plant notices the silence (SyncMissing)
            summaries.append(status["summary"])
            children["controller_first"] = children.pop("controller")
            second = list(ctl)
            second[di] = repr(duration - restart_at)
            start_controller(second, run_dir / "controller-restarted.log")
            print(f"run_stack: controller restarted after {restart_at:g} s of its time", flush=True)
            continue
        plant_rc = children["plant"].poll()
        if ctl_rc is not None and controller_done_at is None:
            controller_done_at = time.monotonic()
        if ctl_rc is not None and plant_rc is not None:
            break
        if plant_rc is not None and plant_done_at is None:
            plant_done_at = time.monotonic()
        for who, other, t_done in (("plant", "controller", controller_done_at),
                                   ("controller", "plant", plant_done_at)):
            if t_done is not None and time.monotonic() - t_done > 10:
                failed = who       # still running 10 s after the other one ended
                print(f"\nrun_stack: the {who} did not end within 10 s of the {other}", file=sys.stderr)
        if failed:
            break
        now = time.monotonic()
        if status["line"] and now - last_print >= (0.2 if tty else 2.0):
            line = _short(status["line"])
            print(("\r" + line.ljust(100)) if tty else line, end="" if tty else "\n", flush=True)
            last_print = now
    if tty:
        print()
    interrupted = stop["flag"]
    if failed:
        c = children[failed]
        print(f"run_stack: {failed} ended early with exit code {c.poll()}; its log ({c.log_path}):\n"
              f"{c.tail()}", file=sys.stderr)
    # stop: controller, plant (and the attacker), then the loggers (they must see the last frames)
    for group in (("controller", "plant", "attacker"), loggers):
        time.sleep(0.0 if group[0] == "controller" else 0.3)
        for n in group:
            if n in children:
                children[n].interrupt()
        for n in group:
            if n in children:
                children[n].wait(STOP_TIMEOUT_S)
    # a logger stopped by SIGINT exits 0 once its file is complete; anything else (events not
    # logged, a failed write, killed after the stop timeout) means the run's record is not whole
    bad_loggers = [n for n in loggers if n in children and n != failed and children[n].rc != 0]
    for n in bad_loggers:
        c = children[n]
        print(f"run_stack: {n} exited {c.rc} at the stop{' (killed after the timeout)' if c.killed else ''}: "
              f"its log file may be incomplete; its log ({c.log_path}):\n{c.tail()}", file=sys.stderr)
    for c in children.values():
        c.log.close()
    plant_summary = None
    for line in (run_dir / "plant.log").read_text(errors="replace").splitlines():
        if line.startswith("summary "):
            try:
                plant_summary = json.loads(line[8:])
            except ValueError:
                pass
    attack = None
    if (run_dir / "attacker.log").exists():
        for line in (run_dir / "attacker.log").read_text(errors="replace").splitlines():
            if line.startswith("attack "):
                attack = json.loads(line[7:])
    info = {"scenario": a.scenario, "mode": a.mode, "bus": bus, "faults": a.faults, "secoc": not a.no_secoc,
            "attack": {"spec": a.attack, **(attack or {})} if a.attack else None,
            "duration_s": duration,
            "run_dir": str(run_dir), "started": t_start,
            "ended": dt.datetime.now().isoformat(timespec="seconds"), "interrupted": interrupted,
            "failed_child": failed,
            "exit_codes": {n: c.rc for n, c in children.items()},
            "cpu": cpu_load({n: c.cpu for n, c in children.items()},
                            sum((x or {}).get("cycles") or 0 for x in summaries + [status["summary"]]),
                            (status["summary"] or {}).get("period_s"), os.cpu_count()),
            "killed_after_timeout": [n for n, c in children.items() if c.killed],
            "commands": {n: c.cmd for n, c in children.items()},
            "controller_summary": status["summary"], "plant_summary": plant_summary,
            "restart_controller_at_s": restart_at,
            "controller_summary_before_restart": summaries[0] if summaries else None,
            "versions": versions(ctl)}
    if a.proc_sample_s > 0:
        (run_dir / "proc.json").write_text(json.dumps(proc_samples) + "\n")
        info["proc_samples"] = {"file": "proc.json", "period_s": a.proc_sample_s, "count": len(proc_samples)}
    (run_dir / "run.json").write_text(json.dumps(info, indent=2) + "\n")
    unregister_live(run_dir)
    plot_rc = None
    if not a.no_plots and not interrupted and (run_dir / "telemetry.lcmlog").exists():
        with open(run_dir / "plot.log", "w") as f:
            plot_rc = subprocess.run([str(PY), "-m", "mic_sffr.report.plot_run", str(run_dir)], cwd=REPO, stdout=f,
                                     stderr=subprocess.STDOUT).returncode
        if plot_rc != 0:
            print(f"run_stack: mic_sffr/report/plot_run.py failed (exit {plot_rc}), see {run_dir / 'plot.log'}",
                  file=sys.stderr)
        with open(run_dir / "mcap.log", "w") as f:   # the telemetry for Foxglove / PlotJuggler
            mcap_rc = subprocess.run([str(PY), "-m", "mic_sffr.report.telemetry_mcap", str(run_dir)], cwd=REPO, stdout=f,
                                     stderr=subprocess.STDOUT).returncode
        if mcap_rc != 0:
            print(f"run_stack: mic_sffr/report/telemetry_mcap.py failed (exit {mcap_rc}), see {run_dir / 'mcap.log'}",
                  file=sys.stderr)
    if interrupted and not a.no_plots:
        print(f"run_stack: interrupted: plots and summary.json skipped; make them from the log with\n"
              f"  .venv/bin/python -m mic_sffr.report.plot_run {run_dir}", file=sys.stderr)
    print(f"run_stack: outputs in {run_dir}:")
    for p in sorted(run_dir.iterdir()):
        print(f"  {p.name:20s} {p.stat().st_size:>10d} B")
    print(f"run_stack: {run_verdict(status['summary'], plant_summary)}")
    if plot_rc == 0 and (run_dir / "summary.json").exists():
        scn_json = run_dir / "scenario.json"
        for line in control_lines(json.loads((run_dir / "summary.json").read_text()),
                                  json.loads(scn_json.read_text()) if scn_json.exists() else None):
            print(f"run_stack: {line}")
    for line in realtime_verdict(a.mode, status["summary"], plant_summary, info["cpu"]):
        print(f"run_stack: {line}", file=sys.stderr)
    if interrupted:
        return 130
    if failed or bad_loggers or any(c.rc != 0 for n, c in children.items() if n not in loggers):
        return 1
    return 0


DEADLINE_SHARE_OK = 0.9   # below this a real-time run does not show the controller's behaviour


def control_lines(summary: dict | None, scn: dict | None) -> list[str]:
    """What the run did as control, from its summary.json (mic_sffr/report/plot_run.py, the telemetry log)
    and its resolved scenario (scenario.json): the contact (time, axis), the steady contact force
    against the impedance's Kp e + Kd e' (Eq. 27 at rest), the clipped share of each actuator
    group after contact, the object's largest attitude change; then each entry into safe with its
    time, reason and the supervisor bound its last cycle was beyond; then the bodies that passed
    the wall unopposed (mic_sffr/analysis/obstacle_reach.py). Empty without a summary."""
    if not summary:
        return []
    c = summary.get("contact") or {}
    parts = []
    if c.get("time_s") is None:
        parts.append("no contact")
    else:
        parts.append(f"contact at {c['time_s']:.3f} s on {c.get('axis')}")
        st = summary.get("steady_contact")
        ctl = (scn or {}).get("controller") or {}
        if st and ctl.get("stiffness_N_per_m") is not None:
            imp = ctl["stiffness_N_per_m"] * st["error_m"] + ctl["damping_Ns_per_m"] * st["error_rate_m_per_s"]
            parts.append(f"at the end F_c = {st['force_N']:+.1f} N against -(Kp e + Kd e') = {-imp:+.1f} N "
                         f"(Eq. 27 at rest; e = {st['error_m']:+.3f} m)")
        elif not st:
            parts.append("not in contact at the end")
        sat = summary.get("saturation_share_after_contact") or {}
        if sat:
            parts.append("clipped after contact: " + ", ".join(
                f"{k.replace('_', ' ')} {v:.1%}" for k, v in sat.items() if v is not None))
    o = summary.get("orientation_error_rad") or {}
    if o.get("max_abs") is not None:
        parts.append(f"object attitude changed by at most {o['max_abs']:.2f} rad")
    out = ["control: " + "; ".join(parts)]
    sup = (scn or {}).get("supervisor") or {}
    for ch in summary.get("mode_changes") or []:
        if ch.get("mode") != "SAFE":
            continue
        line = f"safe at t = {ch['t_s']:.3f} s ({ch.get('reason')})"
        b = ch.get("before") or {}
        beyond = []
        for i, e in enumerate(b.get("object_error_m") or []):
            if sup.get("object_error_max_m") and abs(e) > sup["object_error_max_m"]:
                beyond.append(f"object e_{'xy'[i]} {e:+.3f} m beyond {sup['object_error_max_m']:g}")
        from mic_sffr.analysis.run_analysis import TASK_NAMES, task_names_of
        names = task_names_of(scn["appendages"]) if (scn or {}).get("appendages") else TASK_NAMES
        for name, e in zip(names, b.get("task_error") or []):
            angle = name.startswith(("psi", "phi"))
            lim = sup.get("task_angle_error_max_rad" if angle else "task_position_error_max_m")
            if lim and abs(e) > lim:
                beyond.append(f"X~ {name} {e:+.3f} {'rad' if angle else 'm'} beyond {lim:g}")
        r = b.get("base_rate_rad_per_s")
        if r is not None and sup.get("base_rate_max_rad_per_s") and abs(r) > sup["base_rate_max_rad_per_s"]:
            beyond.append(f"base rate {r:+.3f} rad/s beyond {sup['base_rate_max_rad_per_s']:g}")
        if ch.get("reason") == "loss_of_control":
            line += ": in its last run cycle " + (", ".join(beyond) if beyond else "no bound was beyond (it was "
                                                  "beyond for the cycles before)")
        out.append(line)
    from mic_sffr.analysis.obstacle_reach import verdict_line
    past = verdict_line(summary.get("past_obstacle"))
    if past:
        out.append(past)
    return out


def run_verdict(ctl: dict | None, plant: dict | None = None) -> str:
    """The one line every run ends with: the controller's final mode and the reason it entered
    it, the sensor-deadline share, the final object error and the clipped sensor frames; first,
    when the plant's simulation diverged (and ended the run), the plant time it did."""
    diverged = (plant or {}).get("physics_diverged_at_s")
    head = (f"verdict: the plant's simulation diverged at t = {diverged:.4f} s (MuJoCo: NaN, Inf or huge "
            f"state; the run ended there); " if diverged is not None else "verdict: ")
    if not ctl:
        return head + "no controller summary (the controller did not end cleanly: see controller.log)"
    share = ctl.get("deadline_share_met")
    err = ctl.get("final_error_m") or [float("nan")] * 2
    reason = ctl.get("final_reason")
    return (head + f"final mode {ctl.get('final_mode')}" + (f" ({reason})" if reason else "") +
            (f", sensor deadline met in {share:.2%} of {ctl.get('cycles')} cycles" if share is not None else "") +
            f", final object error ({err[0]:+.4g}, {err[1]:+.4g}) m, "
            f"clipped sensor frames {ctl.get('saturated_sensor_frames', 0)}")


def cpu_load(cpu: dict, cycles: int, period_s: float | None, cpus: int | None) -> dict:
    """The CPU each child used (its rusage when reaped: every thread, user + system), per control
    cycle the controller ran, and their sum against what the machine has per cycle (period x
    CPUs): a sum near or above it means the stack needs more CPU than the machine has at this
    rate, so no scheduling can hold it (one vCPU of user-mode Linux, section 7 of make bench)."""
    out = {"per_child_s": cpu, "cycles": cycles, "cpus": cpus, "per_cycle_us": None,
           "total_per_cycle_us": None, "capacity_per_cycle_us": None, "share_of_capacity": None}
    known = {n: c["user_s"] + c["system_s"] for n, c in cpu.items() if c}
    if not cycles or not known:
        return out
    out["per_cycle_us"] = {n: round(v / cycles * 1e6, 1) for n, v in known.items()}
    out["total_per_cycle_us"] = round(sum(known.values()) / cycles * 1e6, 1)
    if period_s and cpus:
        out["capacity_per_cycle_us"] = round(period_s * cpus * 1e6, 1)
        out["share_of_capacity"] = round(out["total_per_cycle_us"] / out["capacity_per_cycle_us"], 4)
    return out


def realtime_verdict(mode: str, ctl: dict | None, plant: dict | None, cpu: dict | None = None) -> list[str]:
    """Lines that say, after a real-time run, that the machine did not keep the loop's timing
    (so the maneuver it shows is that of a loop missing its sensor deadline), with the figures
    and what to do. Empty when the deadline was met or the run was not real time. With `cpu`
    (cpu_load), the CPU per cycle of each process against the machine's."""
    if mode != "realtime" or not ctl or ctl.get("deadline_share_met") is None:
        return []
    share = float(ctl["deadline_share_met"])
    if share >= DEADLINE_SHARE_OK:
        return []
    out = [f"WARNING: the sensor frames met the controller's deadline in only {share:.1%} of the "
           f"cycles (final mode {ctl.get('final_mode')}, overruns {ctl.get('overruns')}, sensor "
           f"timeouts {ctl.get('sensor_timeouts')}): this machine did not keep real time, so this "
           f"run shows the loss handling, not the paper's maneuver."]
    lat = ctl.get("lateness_us") or {}
    s2s = ctl.get("sync_to_last_sensor_us") or {}
    out.append(f"  controller wake-up lateness p50/p99 {lat.get('p50')}/{lat.get('p99')} us; SYNC to last "
               f"sensor frame p50/p99 {s2s.get('p50')}/{s2s.get('p99')} us (deadline "
               f"{ctl.get('sensor_deadline_frac', 0.6)} of the {ctl.get('period_s')} s period)")
    if plant:
        s2s = plant.get("sync_to_sensors_us") or {}
        out.append(f"  plant: CPU {plant.get('cpu_per_sync_ms', float('nan')):.3f} ms per SYNC, SYNC to "
                   f"sensors sent p50/p99 {s2s.get('p50')}/{s2s.get('p99')} us, worst lag behind the wall "
                   f"clock {plant.get('realtime_lag_max_ms')} ms")
    if cpu and cpu.get("total_per_cycle_us") is not None:
        parts = ", ".join(f"{n} {v:g}" for n, v in cpu["per_cycle_us"].items())
        cap = cpu.get("capacity_per_cycle_us")
        out.append(f"  CPU per control cycle: {parts} us; {cpu['total_per_cycle_us']:g} us in all" +
                   (f" of the {cap:g} us the machine has ({cpu['cpus']} CPU x the period: "
                    f"{cpu['share_of_capacity']:.0%})" if cap else "") +
                   ("; the stack needs more CPU than this machine has at this rate" if
                    (cpu.get("share_of_capacity") or 0) >= 0.9 else ""))
    out.append("  MODE=lockstep runs the same binaries over the same bus "
               "deterministically; `make bench` measures this machine's timer latency "
               "(cyclictest) beside the loop's; `mic_sffr/stack/run_stack.py --rate-hz` lowers the control rate.")
    return out


def _short(status_line: str) -> str:
    """`status t=.. cycle=.. mode=.. ex=.. ey=.. overruns=..` -> a compact line."""
    kv = dict(p.split("=", 1) for p in status_line.split()[1:] if "=" in p)
    return (f"t={kv.get('t', '?')} s  ex={kv.get('ex', '?')} ey={kv.get('ey', '?')} m  "
            f"mode={kv.get('mode', '?')}  overruns={kv.get('overruns', '?')}  missed={kv.get('missed', '?')}  "
            f"e2e={kv.get('e2e', '?')}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--version", action="version",
                    version=f"run_stack (mic-sffr {(REPO / 'VERSION').read_text().strip()})")
    ap.add_argument("--scenario", default="fig4_mdes_1")
    ap.add_argument("--mode", choices=("realtime", "lockstep"), default="realtime",
                    help="realtime (default: the wall clock at the control rate, SCHED_FIFO; the run "
                         "ends with a verdict on the deadline share) or lockstep (deterministic: the "
                         "plant advances one period per SYNC; make paper and the determinism tests)")
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--bus", default="auto", help="auto | vcan0 | udp")
    ap.add_argument("--run-dir", default=None)
    ap.add_argument("--controller", default="auto",
                    help="auto (build/firmware/app/mic_controller) | standin | PATH")
    ap.add_argument("--lockstep-timeout-s", type=float, default=None,
                    help="passed to the controller: lockstep wait for the sensor frames after SYNC "
                         "(its default 2 s; the emulated vcan guest needs more)")
    ap.add_argument("--rate-hz", type=float, default=None,
                    help="control rate passed to the controller (default: scenario controller.rate_Hz)")
    ap.add_argument("--faults", default=None, metavar="RULES",
                    help="bus fault injection in both nodes' receive path, e.g. 0x180:drop:0.01,seed=7 "
                         "(firmware/bus/include/mic/bus/fault_driver.hpp; make faults); the bus logger "
                         "records the wire untouched")
    ap.add_argument("--attack", default=None, metavar="ATTACKS",
                    help="a rogue node without the key on the bus from the plant's start: mic_sffr/stack/attack.py "
                         "with these attacks, e.g. \"replay:all:1000 forge-sensor\" (make faults)")
    ap.add_argument("--restart-controller-at", type=float, default=None, metavar="S",
                    help="the controller exits after S s of its time and a new one joins the plant under "
                         "way for the rest (a restart; make faults, tests/loop)")
    ap.add_argument("--no-secoc", action="store_true",
                    help="run unauthenticated (default: a per-run SecOC key signs every frame)")
    ap.add_argument("--proc-sample-s", type=float, default=0.0, metavar="S",
                    help="every S s record each child's RSS and open file descriptors (/proc) -> proc.json "
                         "(make soak); 0: off")
    ap.add_argument("--no-plots", action="store_true",
                    help="skip mic_sffr/report/plot_run.py at the end (tests; the log is still written)")
    ap.add_argument("--inside", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.duration is not None and not a.duration > 0:
        die("--duration must be > 0")
    if not a.inside and shutil.which("unshare") is None:
        die("unshare (util-linux) not found: the stack must run in a private network namespace")
    return inside(a) if a.inside else outer(a)


if __name__ == "__main__":
    sys.exit(main())
