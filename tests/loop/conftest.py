"""System tests of issue 4: the real controller (build/firmware/app/mic_controller) and the real
plant node (build/firmware/plant/mic_plant) as separate processes on one bus, started by
tools/run_stack.py (the `make run` orchestrator) inside a private network namespace."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PY = REPO / ".venv" / "bin" / "python"
BUILD = Path(os.environ.get("MIC_BUILD_DIR", REPO / "build" / "firmware"))
CONTROLLER = BUILD / "app" / "mic_controller"
CONTROLLER_FIXED = BUILD / "app" / "mic_controller_fixed"   # Controller<mic::Fixed>, Q31.32


def netns_unavailable() -> str | None:
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return "unshare / ip not installed"
    flags = ["-n"] if os.geteuid() == 0 else ["-r", "-n"]
    if subprocess.run(["unshare", *flags, "true"], capture_output=True).returncode != 0:
        return "cannot create a private network namespace (needs root or user namespaces)"
    return None


@pytest.fixture(scope="session")
def stack():
    """run(scenario, mode, duration, run_dir, extra=(run_stack options)) -> run_dir: one
    tools/run_stack.py run; asserts that every child exited 0 (with ``expect_ok=False`` it
    asserts nothing and leaves run_stack's stdout and stderr in run_dir/run_stack.out)."""
    why = netns_unavailable()
    if why:
        pytest.skip(why)
    assert CONTROLLER.exists(), f"{CONTROLLER} missing: the firmware build must precede these tests"

    def run(scenario: str, mode: str, duration: float, run_dir: Path, bus: str = "udp",
            plots: bool = False, rate_hz: float | None = None, controller: Path | None = None,
            extra: tuple[str, ...] = (), expect_ok: bool = True) -> Path:
        cmd = [str(PY), str(REPO / "tools" / "run_stack.py"), "--scenario", scenario, "--mode", mode,
               "--duration", str(duration), "--bus", bus, "--run-dir", str(run_dir)]
        if not plots:
            cmd.append("--no-plots")
        if rate_hz is not None:
            cmd += ["--rate-hz", str(rate_hz)]
        if controller is not None:
            cmd += ["--controller", str(controller)]
        cmd += list(extra)
        env = dict(os.environ, MIC_BUILD_DIR=str(BUILD))
        r = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=600)
        if not expect_ok:
            run_dir.mkdir(parents=True, exist_ok=True)
            (run_dir / "run_stack.out").write_text(f"exit {r.returncode}\n{r.stdout}{r.stderr}")
            return run_dir
        info = json.loads((run_dir / "run.json").read_text()) if (run_dir / "run.json").exists() else {}
        assert r.returncode == 0 and all(c == 0 for c in info.get("exit_codes", {"?": 1}).values()), (
            f"run_stack failed ({r.returncode}): {info.get('exit_codes')}\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}")
        return run_dir

    return run
