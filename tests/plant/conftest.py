"""Shared helpers of the plant tests (``mic_sffr`` is installed: make setup)."""
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

from mic_sffr.scenario import scenario
from mic_sffr.plant.plant import Plant


@pytest.fixture
def load():
    """load(overrides=None, name='base') -> Scenario"""
    def _load(overrides=None, name="base"):
        return scenario.load(name, overrides)
    return _load


@pytest.fixture
def make_plant(load):
    def _make(overrides=None, name="base", **kw):
        return Plant(load(overrides, name), **kw)
    return _make


@pytest.fixture
def write_scenario(tmp_path):
    """write_scenario(text, name='x') -> path of a file extending scenarios/base.toml"""
    def _write(text, name="x", extends=True):
        p = tmp_path / f"{name}.toml"
        head = f'extends = "{ROOT / "scenarios" / "base.toml"}"\n' if extends else ""
        p.write_text(head + text)
        return p
    return _write
