"""How to start the native plant node (plant/, binary mic_plant) for a scenario: compile the
scenario into the plant's MJCF in a run folder, then the node's command line. Used by
mic_sffr/stack/run_stack.py, the tests and the benchmarks.

    argv = plant_command("fig4_mdes_1", run_dir, bus="udp", mode="lockstep", duration=5)
    ... start argv, wait for READY on its stderr ...
"""
from __future__ import annotations

import json
from pathlib import Path

from . import model as mdl
from .native import build_dir, load_plugin
from mic_sffr.scenario.scenario import Scenario, load

READY = "mic_plant: listening"     # the node's first stderr line once model, bus and LCM are open
MODEL_FILE = "plant.xml"
SCENARIO_FILE = "scenario.json"   # the resolved scenario (after extends), beside the MJCF


def plant_binary() -> Path:
    return build_dir() / "plant" / "mic_plant"


def write_run_model(scn: Scenario | str, out_dir: Path) -> Path:
    """Write out_dir/plant.xml (the compiled MJCF) and out_dir/scenario.json; returns the MJCF."""
    if isinstance(scn, str):
        scn = load(scn)
    out_dir.mkdir(parents=True, exist_ok=True)
    load_plugin()
    xml = mdl.build_mjcf(scn)
    path = out_dir / MODEL_FILE
    path.write_text(xml)
    (out_dir / SCENARIO_FILE).write_text(json.dumps(scn.to_dict(), indent=2, default=str) + "\n")
    return path


def plant_command(scn: Scenario | str, out_dir: Path, *, bus: str = "udp", mode: str = "lockstep",
                  duration: float | None = None, lcm_url: str | None = None,
                  extra: tuple[str, ...] = ()) -> list[str]:
    """Write the run's model and return the node's argv."""
    model = write_run_model(scn, out_dir)
    argv = [str(plant_binary()), "--model", str(model), "--bus", bus, "--mode", mode]
    if duration is not None:
        argv += ["--duration", repr(float(duration))]
    if lcm_url:
        argv += ["--lcm-url", lcm_url]
    return argv + list(extra)
