"""The one way to start a stack run from Python, and the one rule for which Python and which
build folder. Every caller that runs the stack (campaigns, `make paper`, the bench, the soak, the
gallery, `make robots`, the ARM replay, the tests) goes through here, so a run started from any
of them is the `make run` a user types (mic_sffr/stack/run_stack.py), with the same options.

    from mic_sffr.stack import stack
    r = stack.run("fig4_mdes_1", mode="lockstep", duration=10, run_dir=d, log=d / "run_stack.out")
    r.returncode, r.ok, r.info (run.json), r.output (when not logged to a file), r.wall_s, r.command

``python()``: this clone's ``.venv`` Python when it has one, else the running interpreter.
``build_dir()``: ``$MIC_BUILD_DIR``, else ``<repo>/build/firmware`` (mic_sffr.plant.native's rule, the
one the nodes' loaders follow). ``command(...)`` is the argv; ``start(...)`` the same run in the
background (a ``subprocess.Popen``), for callers that stop or watch it.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from mic_sffr.paths import build_dir as _build_dir

REPO = Path(__file__).resolve().parents[2]
#: the outputs a new run in an old folder must not be mistaken for
STALE = ("run.json", "telemetry.lcmlog", "bus.log", "summary.json")


def python(repo: Path = REPO) -> str:
    """The Python that runs this project's tools: the clone's .venv's, else this one."""
    py = Path(repo) / ".venv" / "bin" / "python"
    return str(py if py.exists() else sys.executable)


def build_dir() -> Path:
    """$MIC_BUILD_DIR, else <repo>/build/firmware."""
    return _build_dir()


def command(scenario, *, mode: str = "lockstep", duration: float | None = None, bus: str = "udp",
            run_dir: Path | None = None, plots: bool = False, rate_hz: float | None = None,
            controller: Path | None = None, options: tuple | list = ()) -> list[str]:
    """The argv of one mic_sffr/stack/run_stack.py run. ``options``: more run_stack options as they are
    typed (``("--faults", "0x180:drop:0.01")``)."""
    cmd = [python(), "-m", "mic_sffr.stack.run_stack", "--scenario", str(scenario), "--mode", mode, "--bus", bus]
    if duration is not None:
        cmd += ["--duration", f"{float(duration):g}"]
    if run_dir is not None:
        cmd += ["--run-dir", str(run_dir)]
    if not plots:
        cmd.append("--no-plots")
    if rate_hz is not None:
        cmd += ["--rate-hz", f"{float(rate_hz):g}"]
    if controller is not None:
        cmd += ["--controller", str(controller)]
    return cmd + [str(o) for o in options]


def environment(build: Path | None = None, env: dict | None = None) -> dict:
    """The run's environment: ``env`` (default this process's) with MIC_BUILD_DIR set."""
    e = dict(os.environ if env is None else env)
    e["MIC_BUILD_DIR"] = str(build or build_dir())
    return e


@dataclass
class StackRun:
    returncode: int
    command: list[str]
    run_dir: Path | None
    wall_s: float
    stdout: str = ""                 # when captured (neither logged nor shown)
    stderr: str = ""
    info: dict = field(default_factory=dict)   # run_dir/run.json, {} when the run wrote none
    log: Path | None = None          # the file stdout + stderr went to

    @property
    def ok(self) -> bool:
        """run_stack and every child exited 0."""
        codes = self.info.get("exit_codes")
        return self.returncode == 0 and bool(codes) and all(c == 0 for c in codes.values())

    @property
    def output(self) -> str:
        """stdout then stderr, as captured."""
        return self.stdout + self.stderr

    def tail(self, n: int = 8) -> str:
        """The last n lines of the run's output (its log file or the captured output), for an
        error message."""
        text = self.output
        if not text and self.log is not None and self.log.exists():
            text = self.log.read_text(errors="replace")
        return " | ".join(text.strip().splitlines()[-n:])


def _prepare(run_dir: Path | None) -> None:
    if run_dir is not None:
        Path(run_dir).mkdir(parents=True, exist_ok=True)
        for name in STALE:
            (Path(run_dir) / name).unlink(missing_ok=True)


def start(scenario, *, log: Path, build: Path | None = None, env: dict | None = None,
          new_session: bool = False, **kw) -> subprocess.Popen:
    """The run in the background, stdout and stderr to ``log``; ``kw``: command()'s options."""
    _prepare(kw.get("run_dir"))
    Path(log).parent.mkdir(parents=True, exist_ok=True)
    with open(log, "w") as f:
        return subprocess.Popen(command(scenario, **kw), stdout=f, stderr=subprocess.STDOUT, cwd=REPO,
                                env=environment(build, env), start_new_session=new_session)


def run(scenario, *, log: Path | None = None, capture: bool = True, timeout: float | None = None,
        build: Path | None = None, env: dict | None = None, **kw) -> StackRun:
    """One run to its end: stdout and stderr to ``log`` when given, else kept in ``stdout``
    (``capture=False``: shown on this terminal as it runs); ``kw``: command()'s options. A timeout
    raises subprocess.TimeoutExpired (the stack is stopped)."""
    cmd = command(scenario, **kw)
    run_dir = kw.get("run_dir")
    _prepare(run_dir)
    t0 = time.monotonic()
    if log is not None:
        Path(log).parent.mkdir(parents=True, exist_ok=True)
        with open(log, "w") as f:
            p = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT, cwd=REPO, env=environment(build, env),
                               timeout=timeout)
        out = err = ""
    else:
        p = subprocess.run(cmd, capture_output=capture, text=True, cwd=REPO, env=environment(build, env),
                           timeout=timeout)
        out, err = p.stdout or "", p.stderr or ""
    info = {}
    if run_dir is not None and (Path(run_dir) / "run.json").exists():
        info = json.loads((Path(run_dir) / "run.json").read_text())
    return StackRun(p.returncode, cmd, Path(run_dir) if run_dir is not None else None,
                    time.monotonic() - t0, out, err, info, Path(log) if log is not None else None)
