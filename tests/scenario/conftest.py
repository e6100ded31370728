"""Fixtures of the scenario-loader parity tests: the mic_controller binary (found through
MIC_BUILD_DIR, the firmware build directory, default build/firmware)."""
from __future__ import annotations

from pathlib import Path

import pytest

from mic_sffr.paths import build_dir

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def controller_exe() -> Path:
    exe = build_dir() / "app" / "mic_controller"
    if not exe.exists():
        pytest.fail(f"{exe}: mic_controller not built (make build, or set MIC_BUILD_DIR)")
    return exe
