"""The live Foxglove bridge (mic_sffr/live/foxglove_bridge.py, `make foxglove`) as a user runs it: a
lockstep stack in its own private namespace (mic_sffr/stack/run_stack.py), the bridge started through
tools/join-stack into that namespace, and a Foxglove WebSocket client (foxglove_client.py) in the
namespace join-stack was called from, where the bridge's server listens on 127.0.0.1. Everything
runs inside one outer private namespace, so no packet reaches the host's network.

Properties checked:
- the server speaks Foxglove's WebSocket protocol (foxglove.sdk.v1) and advertises every LCM channel of
  lcm_types/channels.txt under its generated JSON Schema, plus /tf and /scene under Foxglove's
  protobuf schemas;
- the client receives messages of every channel while the run goes, and each one decodes by its
  advertised schema (JSON Schema validation; protobuf parse) with no failure;
- /tf is posed from the plant's truth: every base frame's (x, y) is exactly the (x0, y0) of a
  MIC_PLANT_TRUTH message of the run (its telemetry log holds every one; the client may not have
  received that truth message itself: the WebSocket server drops messages for a client that
  falls behind, and this client validates every JSON message against its schema);
- the bridge's own counts balance: received = forwarded + skipped + undecodable per channel, with
  messages received on every channel.
"""
from __future__ import annotations

import json
import re

from .telemetry_helpers import PY


def test_a_foxglove_client_decodes_every_channel_of_a_running_lockstep_stack(build, netns, tmp_path):
    from mic_sffr.telemetry import telemetry_types as tt
    run, res = tmp_path / "run", tmp_path / "client.json"
    port = 18765
    script = f"""
      '{PY}' mic_sffr/stack/run_stack.py --scenario fig4_mdes_1 --mode lockstep --duration 20 --no-plots \\
          --run-dir '{run}' > '{tmp_path}/stack.out' 2>&1 &
      sp=$!
      for i in $(seq 200); do [ -s '{run}/netns.pid' ] && break; sleep 0.05; done
      MIC_NETNS_PID=$(cat '{run}/netns.pid') tools/join-stack '{PY}' -m mic_sffr.live.foxglove_bridge \\
          --port {port} --run-dir '{run}' --rate-hz 40 --duration 60 > '{tmp_path}/bridge.out' 2>&1 &
      bp=$!
      '{PY}' -m tests.telemetry.foxglove_client --port {port} --out '{res}' --min 2 --timeout 60
      kill -TERM $bp; wait $bp
      wait $sp
      cat '{tmp_path}/bridge.out'
    """
    r = netns(script, timeout=180)
    bridge_out = (tmp_path / "bridge.out").read_text() if (tmp_path / "bridge.out").exists() else ""
    assert r.returncode == 0, r.stdout + r.stderr + bridge_out + (tmp_path / "stack.out").read_text()
    got = json.loads(res.read_text())
    assert got["subprotocol"] == "foxglove.sdk.v1" and got["server"] == "mic-sffr"
    topics = got["topics"]
    want = {ch: f"mic_lcm.{cls.__name__}" for ch, cls in tt.channels().items()}
    want.update({"/tf": "foxglove.FrameTransforms", "/scene": "foxglove.SceneUpdate"})
    assert {t: v["schema"] for t, v in topics.items()} == want
    for t, v in topics.items():
        assert v["schema_encoding"] == ("protobuf" if t.startswith("/") else "jsonschema"), (t, v)
        assert v["failures"] == [], (t, v["failures"][:3])
        assert v["count"] >= 2, (t, v["count"], bridge_out)
    from mic_sffr.telemetry import lcmlog
    q = lcmlog.read(run / "telemetry.lcmlog", ["MIC_PLANT_TRUTH"])["MIC_PLANT_TRUTH"]["q"]
    truth = {(float(x), float(y)) for x, y in q[:, :2]}
    assert got["tf_base_xy"] and all(tuple(xy) in truth for xy in got["tf_base_xy"]), \
        [xy for xy in got["tf_base_xy"] if tuple(xy) not in truth][:3]
    assert got["truth_xy"] and all(tuple(xy) in truth for xy in got["truth_xy"])   # the JSON carries q exactly
    rows = re.findall(r"^\s+(\S+)\s+received\s+(\d+)\s+forwarded\s+(\d+)\s+skipped\s+(\d+)\s+undecodable (\d+)$",
                      bridge_out, re.M)
    assert {row[0] for row in rows} == set(tt.channels()), bridge_out
    for ch, rec, fwd, skip, bad in rows:
        assert int(rec) == int(fwd) + int(skip) + int(bad) and int(rec) > 0 and int(bad) == 0, (ch, rec, fwd, skip, bad)
