"""Fixtures of the telemetry tests: build products, the lcm wheel, and a
private network namespace for LCM multicast (ttl=0)."""
from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from mic_sffr.paths import build_dir

from .telemetry_helpers import NETNS_SETUP, REPO


@pytest.fixture(scope="session")
def build():
    """The firmware build folder; fails (not skips) when the telemetry products
    are missing: `make test` builds them first."""
    b = build_dir()
    need = [b / "lcm_types" / "python" / "mic_lcm" / "__init__.py",
            b / "lcm_types" / "mic_lcm_types.jar",
            b / "telemetry" / "mic_telemetry_bench", b / "telemetry" / "mic_lcm_logger"]
    missing = [str(p) for p in need if not p.exists()]
    if missing:
        pytest.fail(f"telemetry build products missing (run `make build` or set MIC_BUILD_DIR): {missing}")
    os.environ["MIC_BUILD_DIR"] = str(b)
    return b


@pytest.fixture(scope="session")
def wheel() -> Path:
    import lcm

    return Path(lcm.__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def netns():
    """Runs a bash script inside a fresh private network namespace with
    multicast on lo; skips when none can be created (no root/user namespaces)."""
    if subprocess.run(["unshare", "-n", "true"], capture_output=True).returncode != 0:
        pytest.skip("cannot create a network namespace (unshare -n): LCM multicast tests need one")

    def run(script: str, timeout: float = 60.0, env=None) -> subprocess.CompletedProcess:
        e = dict(os.environ, **(env or {}))
        return subprocess.run(["unshare", "-n", "bash", "-c", NETNS_SETUP + script], cwd=REPO,
                              capture_output=True, text=True, timeout=timeout, env=e)
    return run
