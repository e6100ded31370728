"""The nodes of a robot whose bus is not mic.dbc's: built against the robot's own DBC.

The controller's frame code and the plant's q follow the DBC they are compiled with
(firmware/can/README.md, MicField). A scenario whose robot has other joints or end-effectors
than the paper's gets its DBC from ``python -m mic_sffr.plant dbc`` and a build of the run's
programs against it (controller, plant, loggers, the plant's libraries, the Python LCM types),
inside the main build: ``<MIC_BUILD_DIR>/robots/<layout>``, where <layout> names the
DBC's content (two scenarios of one robot share a build). The first run of a robot configures
and builds it (about half a minute on 2 cores); later runs only check it is current.

    python -m mic_sffr.stack.robot_build --scenario NAME     prints the build folder (builds it if needed)
"""
from __future__ import annotations

import argparse
import fcntl
import os
import shutil
import subprocess
import sys
from pathlib import Path

from mic_sffr.paths import build_dir

REPO = Path(__file__).resolve().parents[2]
TARGETS = ("mic_controller", "mic_plant", "mic_bus_logger", "mic_lcm_logger", "mic_forces", "mic_sampler",
           "mic_lcm_types_py")


class RobotBuildError(RuntimeError):
    pass


def main_build() -> Path:
    return build_dir().resolve()


def _cache_value(build: Path, key: str, default: str) -> str:
    cache = build / "CMakeCache.txt"
    if cache.exists():
        for line in cache.read_text().splitlines():
            if line.startswith(key + ":"):
                return line.split("=", 1)[1]
    return default


def for_scenario(scn, base: Path | None = None, log=sys.stderr) -> Path:
    """The build folder whose programs speak scenario `scn`'s bus: `base` (the main build) when
    the robot's DBC is mic.dbc's layout, else the robot's own build, made current first."""
    from mic_sffr.bus.robot_dbc import layout_id, robot_database
    base = (base or main_build()).resolve()
    db = robot_database(scn)
    layout = layout_id(db)
    if layout == "mic":
        return base
    text = db.as_dbc_string()
    out = base / "robots" / layout   # inside the main build: a sanitizer build keeps its own
    out.mkdir(parents=True, exist_ok=True)
    # one builder at a time per robot (runs of a campaign may start together)
    with open(out / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        return _build(scn, base, out, text, log)


def _build(scn, base: Path, out: Path, text: str, log) -> Path:
    dbc = out / "robot.dbc"
    if not dbc.exists() or dbc.read_bytes() != text.encode():
        dbc.write_bytes(text.encode())   # only when it changed: the codec's rebuild follows its time stamp
    if _cache_value(out, "CMAKE_HOME_DIRECTORY", None) not in (None, str(REPO)):
        # configured from another source folder (firmware/ before the root CMakeLists.txt)
        for stale in ("CMakeCache.txt", "build.ninja"):
            (out / stale).unlink(missing_ok=True)
        shutil.rmtree(out / "CMakeFiles", ignore_errors=True)
    if not (out / "build.ninja").exists():
        print(f"robot_build: {scn.scenario.name}: configuring the nodes for its bus in {out}", file=log)
        r = subprocess.run(["cmake", "-S", str(REPO), "-B", str(out), "-G", "Ninja",
                            f"-DCMAKE_BUILD_TYPE={_cache_value(base, 'CMAKE_BUILD_TYPE', 'Release')}",
                            f"-DPython3_EXECUTABLE={sys.executable}", f"-DMIC_DBC={dbc}"],
                           capture_output=True, text=True)
        if r.returncode != 0:
            raise RobotBuildError(f"{out}: cmake configure failed:\n{r.stdout[-2000:]}{r.stderr[-2000:]}")
    r = subprocess.run(["cmake", "--build", str(out), "-j", str(os.cpu_count() or 2), "--target", *TARGETS],
                       capture_output=True, text=True)
    if r.returncode != 0:
        raise RobotBuildError(f"{out}: build of the robot's nodes failed:\n{r.stdout[-3000:]}{r.stderr[-2000:]}")
    if "no work to do" not in r.stdout:
        print(f"robot_build: {scn.scenario.name}: built the nodes for its bus in {out}", file=log)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", required=True, help="scenario name (scenarios/NAME.toml) or path")
    a = ap.parse_args(argv)
    from mic_sffr.bus.database import DatabaseError
    from mic_sffr.scenario.scenario import ScenarioError, load
    try:
        print(for_scenario(load(a.scenario)))
    except (ScenarioError, DatabaseError, RobotBuildError) as e:
        print(f"robot_build: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
