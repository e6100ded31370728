"""One name and one version: VERSION is the only place the version is typed. The Python
distribution (pyproject.toml reads VERSION), CITATION.cff and every user-facing binary's
--version (a header generated from VERSION at build time) say the same, under the one name
mic-sffr."""
from __future__ import annotations

import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

from mic_sffr.paths import build_dir

REPO = Path(__file__).resolve().parents[2]
BUILD = build_dir()
VERSION = (REPO / "VERSION").read_text().strip()
BINARIES = ("app/mic_controller", "app/mic_controller_float", "app/mic_controller_fixed", "plant/mic_plant",
            "telemetry/mic_lcm_logger")


def test_the_distribution_and_the_citation_carry_versions_version():
    assert metadata.version("mic-sffr") == VERSION
    cff = (REPO / "CITATION.cff").read_text()
    assert f'\nversion: "{VERSION}"\n' in cff


@pytest.mark.parametrize("exe", BINARIES)
def test_every_binary_prints_the_version(exe):
    path = BUILD / exe
    assert path.exists(), f"{path} missing: the build must precede these tests"
    r = subprocess.run([str(path), "--version"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"{path.name} (mic-sffr {VERSION}"), r.stdout


def test_run_stack_prints_the_version():
    r = subprocess.run([sys.executable, "-m", "mic_sffr.stack.run_stack", "--version"], cwd=REPO, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.strip() == f"run_stack (mic-sffr {VERSION})", (r.stdout, r.stderr)
