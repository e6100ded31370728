"""Fixtures of the bus tests: the firmware build, and a
runner for commands inside a private network namespace (multicast never leaves it)."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from mic_sffr.paths import build_dir

REPO = Path(__file__).resolve().parents[2]

NETNS_SETUP = "ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo"


def _build_dir() -> Path:
    return build_dir()


@pytest.fixture(scope="session")
def bus_build() -> Path:
    """firmware/bus build products; fails (not skips) when missing: `make test` builds them."""
    b = _build_dir() / "bus"
    need = [b / "mic_bus_probe", b / "mic_bus_tests", b / "mic_bus_pingpong"]
    missing = [str(p) for p in need if not p.exists()]
    if missing:
        pytest.fail(f"bus build products missing (run `make build` or set MIC_BUILD_DIR): {missing}")
    return b


@pytest.fixture(scope="session")
def netns():
    """run(cmd: str, timeout) -> CompletedProcess, inside `unshare -n` with lo multicast.
    Skips when not root (unshare -n needs CAP_SYS_ADMIN; CI runs as root)."""
    if os.geteuid() != 0:
        pytest.skip("multicast tests need a private network namespace: `unshare -n` needs root (CI runs as root)")
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        pytest.skip("unshare / ip (util-linux, iproute2) not installed")

    def run(cmd: str, timeout: float = 60.0, env: dict | None = None) -> subprocess.CompletedProcess:
        e = dict(os.environ, **(env or {}))
        return subprocess.run(["unshare", "-n", "bash", "-c", f"set -e; {NETNS_SETUP}; {cmd}"],
                              capture_output=True, text=True, timeout=timeout, env=e, cwd=REPO)
    return run
