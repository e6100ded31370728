"""run_stack's exit rule for the loggers: a logger stopped with SIGINT at the end of a run exits 0
once its file is complete (firmware/telemetry/lcm_logger.cc: 1 when events were not logged or a
write failed). A logger that exits non-zero at the stop makes the run exit 1 with a message that
names it and its exit code: an incomplete record is never a silent success.

One 0.3 s lockstep run (a few seconds of wall time): the real LCM logger behind a wrapper that
forwards the stop and then exits 1, as the logger does when it drops events."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from mic_sffr.stack import stack

from .conftest import PY, netns_unavailable

WRAPPER = """#!{py}
import signal, subprocess, sys
p = subprocess.Popen([{real!r}] + sys.argv[1:])
signal.signal(signal.SIGINT, lambda *_: p.send_signal(signal.SIGINT))
rc = p.wait()
print(f"wrapped mic_lcm_logger: the logger exited {{rc}}; exiting 1 (as on events not logged)", file=sys.stderr)
sys.exit(1)
"""


def _build_dir() -> str:
    return str(stack.build_dir())


def _run(tmp_path, build: str):
    run_dir = tmp_path / "run"
    r = stack.run("fig4_mdes_1", bus="udp", mode="lockstep", duration=0.3, run_dir=run_dir, build=Path(build),
                  timeout=120)
    return r, run_dir


def test_a_logger_failing_at_the_stop_fails_the_run(tmp_path):
    why = netns_unavailable()
    if why:
        pytest.skip(why)
    real = os.path.join(_build_dir(), "telemetry", "mic_lcm_logger")
    if not os.path.isfile(real):
        pytest.skip(f"{real} not built")
    fake = tmp_path / "build"
    fake.mkdir()
    for e in os.listdir(_build_dir()):
        if e != "telemetry":
            (fake / e).symlink_to(os.path.join(_build_dir(), e))
    (fake / "telemetry").mkdir()
    w = fake / "telemetry" / "mic_lcm_logger"
    w.write_text(WRAPPER.format(py=PY, real=real))
    w.chmod(0o755)
    r, run_dir = _run(tmp_path, str(fake))
    assert r.returncode == 1, (r.returncode, r.stdout[-2000:], r.stderr[-2000:])
    assert "run_stack: lcm_logger exited 1 at the stop" in r.stderr, r.stderr[-2000:]
    assert (run_dir / "telemetry.lcmlog").stat().st_size > 0       # the run itself went through
    # the same run with the logger itself: exit 0 (the rule does not fail a clean stop)
    r0, _ = _run(tmp_path / "clean", _build_dir())
    assert r0.returncode == 0, (r0.stdout[-2000:], r0.stderr[-2000:])
    assert "at the stop" not in r0.stderr
