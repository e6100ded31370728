"""Fixtures of the controller-core cross-checks: the mic_probe binary (found through
MIC_BUILD_DIR, the firmware build directory, default build/firmware)."""
from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from mic_sffr.paths import build_dir

REPO = Path(__file__).resolve().parents[2]


def probe_path() -> Path:
    build = build_dir()
    return build / "core" / "mic_probe"


def run_probe(requests: list[dict]) -> list[dict]:
    """Send JSON lines to one probe process, return its JSON answers (one per request)."""
    exe = probe_path()
    if not exe.exists():
        pytest.fail(f"{exe}: mic_probe not built (make build, or set MIC_BUILD_DIR)")
    text = "".join(json.dumps(r) + "\n" for r in requests)
    res = subprocess.run([str(exe)], input=text, capture_output=True, text=True, timeout=300)
    lines = [json.loads(s) for s in res.stdout.splitlines() if s.strip()]
    assert len(lines) == len(requests), res.stderr
    return lines


@pytest.fixture(scope="session")
def probe():
    return run_probe
