"""System tests of issue 4: the real controller (build/firmware/app/mic_controller) and the real
plant node (build/firmware/plant/mic_plant) as separate processes on one bus, started by
mic_sffr/stack/run_stack.py (the `make run` orchestrator) inside a private network namespace."""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

from mic_sffr.paths import build_dir
from mic_sffr.stack import stack as tools_stack

REPO = Path(__file__).resolve().parents[2]
PY = REPO / ".venv" / "bin" / "python"
BUILD = build_dir()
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
    mic_sffr/stack/run_stack.py run; asserts that every child exited 0 (with ``expect_ok=False`` it
    asserts nothing and leaves run_stack's stdout and stderr in run_dir/run_stack.out)."""
    why = netns_unavailable()
    if why:
        pytest.skip(why)
    assert CONTROLLER.exists(), f"{CONTROLLER} missing: the firmware build must precede these tests"

    def run(scenario: str, mode: str, duration: float, run_dir: Path, bus: str = "udp",
            plots: bool = False, rate_hz: float | None = None, controller: Path | None = None,
            extra: tuple[str, ...] = (), expect_ok: bool = True) -> Path:
        r = tools_stack.run(scenario, mode=mode, duration=duration, bus=bus, run_dir=run_dir, plots=plots,
                            rate_hz=rate_hz, controller=controller, options=extra, build=BUILD, timeout=600)
        if not expect_ok:
            (run_dir / "run_stack.out").write_text(f"exit {r.returncode}\n{r.output}")
            return run_dir
        assert r.ok, f"run_stack failed ({r.returncode}): {r.info.get('exit_codes')}\n{r.output[-4000:]}"
        return run_dir

    return run
