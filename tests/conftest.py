"""Which tests `make test-py` may run two at a time (pytest-xdist) and which run alone after them.

A test whose property depends on the machine's timing (a real-time loop's deadlines, a logger
keeping up with a 2-10 kHz stream, the rates a monitor measures, a guest kernel's clock) is
marked ``serial`` here: it
runs in the second, one-at-a-time pass, on a machine as quiet as it was before the split. The
rest (lockstep runs, which are deterministic and bounded only by generous timeouts, and unit
tests) run in the first pass on two workers, a module per worker (``--dist loadscope``, so a
module's fixtures are built once).
"""
from __future__ import annotations

from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent

#: tests/ paths (folders or files) of the serial pass, each with why
SERIAL = {
    "app": "the controller on the wall clock against a fake plant: sensor deadlines and hold/safe timing",
    "telemetry/test_telemetry_log_decode.py": "loggers at 2-10 kHz that must lose nothing",
    "telemetry/test_telemetry_monitor.py": "the monitor's measured message rates",
    "vcan": "the user-mode Linux guest: its boot and its clock under a loaded host",
    "node/test_node_kill.py": "heartbeats and timeouts on the wall clock after a kill",
    "loop/test_loop_realtime_timing.py": "real-time deadlines and timing telemetry",
    "loop/test_loop_restart.py": "a controller restarted in real time",
    "loop/test_loop_faults.py": "real-time runs with a dead or faulty peer, compared with a clean real-time baseline",
}


def pytest_configure(config):
    config.addinivalue_line("markers", "serial: runs alone, after the parallel pass (tests/conftest.py SERIAL)")


def pytest_collection_modifyitems(config, items):
    for item in items:
        rel = Path(str(item.fspath)).resolve().relative_to(HERE).as_posix()
        if any(rel == p or rel.startswith(p + "/") for p in SERIAL):
            item.add_marker(pytest.mark.serial)
