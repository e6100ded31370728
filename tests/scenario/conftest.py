"""Fixtures of the scenario-loader parity tests: the mic_controller binary (found through
MIC_BUILD_DIR, the firmware build directory, default build/firmware)."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def controller_exe() -> Path:
    exe = Path(os.environ.get("MIC_BUILD_DIR", REPO / "build" / "firmware")) / "app" / "mic_controller"
    if not exe.exists():
        pytest.fail(f"{exe}: mic_controller not built (make build, or set MIC_BUILD_DIR)")
    return exe
