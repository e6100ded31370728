"""`make foxglove`: the running stack live in Foxglove, through a Foxglove WebSocket server on
this host's loopback (ws://127.0.0.1:8765; foxglove-sdk).

    tools/join-stack python -m mic_sffr.live.foxglove_bridge [--port 8765] [--rate-hz 50] [--duration S]

Every LCM channel of lcm_types/channels.txt becomes one WebSocket channel of the same name,
message encoding ``json``, under the JSON Schema generated from its LCM type (the schemas of
telemetry.mcap: mic_sffr/report/telemetry_mcap.py), NaN as null. From MIC_PLANT_TRUTH the bridge also
sends the robot for the 3D panel (mic_sffr/report/foxglove_scene.py): ``/tf`` (foxglove.FrameTransforms,
world -> every body of the run's plant.xml) with each forwarded truth message, and ``/scene``
(foxglove.SceneUpdate: bodies and wall) once a second. Open Foxglove, "Open connection",
Foxglove WebSocket, ws://localhost:8765.

Namespaces: the stack's LCM traffic exists only in its private network namespace. Started by
tools/join-stack, the bridge opens its LCM socket there and then returns to the namespace it came
from (join-stack passes it as an open descriptor, MIC_OUTER_NETNS_FD) to open the WebSocket
server, so a Foxglove app on this host connects to 127.0.0.1. Nothing listens beyond loopback
unless --host says so.

Rate: a 1 kHz stack sends about 3000 messages a second; a Python bridge that forwarded all of
them as JSON would take CPU from the real-time loop on a 2-core machine. So each channel is
forwarded at most --rate-hz times a second (default 50; 0 = every message), and what is not
forwarded is counted, not hidden: at exit the bridge prints, per channel, messages received,
forwarded, skipped by the rate and undecodable (received = forwarded + skipped + undecodable).
Stops on SIGINT / SIGTERM or after --duration seconds; exit 0, or 2 naming what is missing.
"""
from __future__ import annotations

import argparse
import ctypes
import json
import os
import signal
import sys
import time
from pathlib import Path

from mic_sffr.telemetry import telemetry_types as tt
from mic_sffr.report.telemetry_mcap import json_schema, message_dict, truth_channel

CLONE_NEWNET = 0x40000000
SCENE_PERIOD_S = 1.0


def _setns(fd: int) -> None:
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.setns(fd, CLONE_NEWNET) != 0:
        e = ctypes.get_errno()
        raise OSError(e, f"setns(MIC_OUTER_NETNS_FD={fd}): {os.strerror(e)}")


class Bridge:
    """LCM -> Foxglove channels, at most rate_hz per channel (0: all), counted."""

    def __init__(self, rate_hz: float, run_dir: Path | None):
        self.min_gap_s = 1.0 / rate_hz if rate_hz > 0 else 0.0
        self.run_dir = run_dir
        self.listed = tt.channels()
        self.truth = truth_channel()
        self.counts = {ch: {"received": 0, "forwarded": 0, "skipped": 0, "undecodable": 0} for ch in self.listed}
        self.last = {ch: -1e18 for ch in self.listed}
        self.channels = {}
        self.scene = None
        self.scene_note = None
        self.next_scene = 0.0
        self.tf = self.scene_ch = None

    def open_channels(self) -> None:
        import foxglove
        from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel
        for ch, cls in self.listed.items():
            sch = foxglove.Schema(name=f"mic_lcm.{cls.__name__}", encoding="jsonschema",
                                  data=json.dumps(json_schema(cls)).encode())
            self.channels[ch] = foxglove.Channel(ch, schema=sch, message_encoding="json")
        from mic_sffr.report.foxglove_scene import SCENE_TOPIC, TF_TOPIC
        self.tf = FrameTransformsChannel(TF_TOPIC)
        self.scene_ch = SceneUpdateChannel(SCENE_TOPIC)

    def _load_scene(self) -> None:
        if self.scene is not None or self.scene_note is not None:
            return
        if self.run_dir is None:
            self.scene_note = "no run folder known (--run-dir): /tf and /scene not sent"
        else:
            from mic_sffr.report.foxglove_scene import Scene
            try:
                self.scene = Scene.for_run(self.run_dir)
            except (OSError, ValueError) as e:
                self.scene_note = f"{e}: /tf and /scene not sent"
        if self.scene_note:
            print(f"foxglove_bridge: {self.scene_note}", file=sys.stderr, flush=True)

    def on_message(self, channel: str, data: bytes) -> None:
        c = self.counts.get(channel)
        if c is None:
            return
        c["received"] += 1
        now = time.monotonic()
        if now - self.last[channel] < self.min_gap_s:
            c["skipped"] += 1
            return
        try:
            msg = self.listed[channel].decode(data)
        except Exception:        # a hostile or cut message: counted, never fatal (lcm decode raises ValueError or struct.error)
            c["undecodable"] += 1
            return
        self.last[channel] = now
        t_ns = time.time_ns()
        self.channels[channel].log(json.dumps(message_dict(msg), separators=(",", ":"), allow_nan=False).encode(),
                                   log_time=t_ns)
        c["forwarded"] += 1
        if channel == self.truth:
            self._load_scene()
            if self.scene is not None:
                if now >= self.next_scene:
                    self.scene_ch.log(self.scene.update(t_ns), log_time=t_ns)
                    self.next_scene = now + SCENE_PERIOD_S
                self.tf.log(self.scene.transforms(msg.q, msg.object_angle_rad, t_ns), log_time=t_ns)

    def report(self) -> str:
        rows = [f"  {ch:24s} received {c['received']:7d}  forwarded {c['forwarded']:6d}  "
                f"skipped {c['skipped']:7d}  undecodable {c['undecodable']}" for ch, c in self.counts.items()]
        return "foxglove_bridge: per channel\n" + "\n".join(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mic_sffr.live.foxglove_bridge", description=__doc__.splitlines()[0])
    ap.add_argument("--url", default=tt.DEFAULT_URL, help="LCM URL (default: lcm_types/channels.txt's, ttl=0)")
    ap.add_argument("--host", default="127.0.0.1", help="WebSocket address (default 127.0.0.1: this host only)")
    ap.add_argument("--port", type=int, default=8765)
    ap.add_argument("--rate-hz", type=float, default=50.0, help="per channel; 0 = every message")
    ap.add_argument("--run-dir", type=Path, default=None,
                    help="the running stack's folder, for the robot's model (default: $MIC_STACK_RUN_DIR, set by "
                         "tools/join-stack)")
    ap.add_argument("--duration", type=float, default=0.0, help="seconds, then stop (0 = until SIGINT/SIGTERM)")
    a = ap.parse_args(argv)
    if a.rate_hz < 0:
        ap.error("--rate-hz must be >= 0")
    run_dir = a.run_dir or (Path(os.environ["MIC_STACK_RUN_DIR"]) if os.environ.get("MIC_STACK_RUN_DIR") else None)
    try:
        import foxglove
        import lcm
    except ImportError as e:
        print(f"foxglove_bridge: {e.name} is not installed (make setup installs the pinned foxglove-sdk and lcm)",
              file=sys.stderr)
        return 2
    try:
        bridge = Bridge(a.rate_hz, run_dir)
    except tt.TelemetryTypesError as e:
        print(f"foxglove_bridge: {e}", file=sys.stderr)
        return 2
    lc = lcm.LCM(a.url)
    lc.subscribe(".*", bridge.on_message)
    lc.fileno()                          # the receive socket exists from here on, in this namespace
    outer = os.environ.get("MIC_OUTER_NETNS_FD")
    if outer:
        _setns(int(outer))               # back to join-stack's caller's namespace for the server
        os.close(int(outer))
    foxglove.set_log_level("WARN")
    bridge.open_channels()
    server = foxglove.start_server(name="mic-sffr", host=a.host, port=a.port)
    print(f"foxglove_bridge: ws://{a.host}:{server.port} serving {', '.join(bridge.listed)}, /tf, /scene "
          f"(at most {a.rate_hz:g} per channel per second)" if a.rate_hz else
          f"foxglove_bridge: ws://{a.host}:{server.port} serving every message", flush=True)
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.append(1))
    t_end = time.monotonic() + a.duration if a.duration > 0 else None
    rc, failures = 0, 0
    try:
        while not stop and (t_end is None or time.monotonic() < t_end):
            try:
                lc.handle_timeout(100)
                failures = 0
            except OSError as e:
                # A signal interrupts the wait (EINTR, which liblcm reports as -1; the Python handler
                # runs after this): the loop's condition decides. A lasting failure stops the bridge.
                failures += 1
                if failures >= 3:
                    print(f"foxglove_bridge: LCM receive failed {failures} times in a row: {e}", file=sys.stderr)
                    rc = 1
                    break
    finally:
        server.stop()
        print(bridge.report(), flush=True)
    return rc


if __name__ == "__main__":
    sys.exit(main())
