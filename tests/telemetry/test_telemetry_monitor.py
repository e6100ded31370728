"""mic_sffr/live/monitor.py, live, without a display: inside a private namespace it
receives the C++ Publisher's stream at the rate it is sent and shows mode,
errors, forces, timing and bus health."""
from __future__ import annotations

import re

from .telemetry_helpers import PY, URL


def test_monitor_shows_live_stream(build, netns):
    script = f"""
      '{PY}' -m mic_sffr.live.monitor --url '{URL}' --period 0.5 --duration 2.6 > "$OUT" &
      mp=$!
      sleep 0.8
      '{PY}' -m tests.telemetry.sample_pub --url '{URL}' --sample >/dev/null
      '{build}/telemetry/mic_telemetry_bench' --url '{URL}' --cycles 1500 --rate-hz 1000 >/dev/null
      wait $mp
      cat "$OUT"
    """
    import tempfile

    with tempfile.NamedTemporaryFile(suffix=".txt") as out:
        r = netns(script, env={"OUT": out.name})
    assert r.returncode == 0, r.stdout + r.stderr
    text = r.stdout
    for needle in ("mode RUN", "object      err", "forces", "timing", "counters", "bus controller",
                   "bus plant", "plant "):
        assert needle in text, f"monitor output lacks {needle!r}:\n{text}"
    # Blocks taken while the bench ran at 1 kHz show ~1000 status messages/s.
    rates = [float(m) for m in re.findall(r"MIC_CONTROLLER_STATUS (\d+)/s", text)]
    assert max(rates) > 900 and max(rates) < 1100, rates
    total = re.search(r"MIC_CONTROLLER_STATUS (\d+),", text.splitlines()[-1])
    assert total and int(total.group(1)) == 1500 + 1, text.splitlines()[-1]


def test_monitor_names_only_the_task_coordinates_the_robot_has(build):
    """A robot with fewer task coordinates than MIC_CONTROLLER_STATUS holds sends NaN in the others
    (two_arm_fig4: no antenna, no phi3): the monitor's task line names the ones it has, by
    run_analysis's names (the one list), and leaves the NaN slot out."""
    import math

    from mic_sffr.live import monitor
    from mic_sffr.analysis.run_analysis import TASK_NAMES

    m = monitor.Monitor()
    cls = m.chan["MIC_CONTROLLER_STATUS"]
    msg = cls()
    msg.task_error = [0.001 * (i + 1) for i in range(7)] + [math.nan]
    m.on_message("MIC_CONTROLLER_STATUS", msg.encode())
    line = next(ln for ln in m.render().splitlines() if ln.startswith("task e~"))
    assert [w for w in line.split()[2::2]] == list(TASK_NAMES[:7]), line
    assert "phi3" not in line and "nan" not in line
