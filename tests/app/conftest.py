"""Fixtures of the controller application's end-to-end tests: the firmware
build (MIC_BUILD_DIR, default build/firmware) and a runner for a bash script
inside a private network namespace with multicast on lo (nothing leaves it)."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from mic_sffr.paths import build_dir

REPO = Path(__file__).resolve().parents[2]

NETNS_SETUP = "ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo; "


@pytest.fixture(scope="session")
def build() -> Path:
    """The firmware build folder; fails (not skips) when mic_controller is missing."""
    b = build_dir()
    exe = b / "app" / "mic_controller"
    if not exe.exists():
        pytest.fail(f"{exe} missing (run `make build` or set MIC_BUILD_DIR)")
    os.environ["MIC_BUILD_DIR"] = str(b)
    return b


@pytest.fixture(scope="session")
def netns():
    """run(script, timeout) -> CompletedProcess inside `unshare -n`; skips when not root / no unshare."""
    if os.geteuid() != 0:
        pytest.skip("multicast needs a private network namespace: `unshare -n` needs root")
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        pytest.skip("unshare / ip (util-linux, iproute2) not installed")
    if subprocess.run(["unshare", "-n", "true"], capture_output=True).returncode != 0:
        pytest.skip("cannot create a network namespace (unshare -n)")

    def run(script: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
        return subprocess.run(["unshare", "-n", "bash", "-c", NETNS_SETUP + script], capture_output=True,
                              text=True, timeout=timeout, cwd=REPO)
    return run
