"""tools/monitor.py, live, without a display: inside a private namespace it
receives the C++ Publisher's stream at the rate it is sent and shows mode,
errors, forces, timing and bus health."""
from __future__ import annotations

import re

from .telemetry_helpers import PY, URL


def test_monitor_shows_live_stream(build, netns):
    script = f"""
      '{PY}' -m tools.monitor --url '{URL}' --period 0.5 --duration 2.6 > "$OUT" &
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
