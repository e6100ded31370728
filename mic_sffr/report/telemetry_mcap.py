"""A run's telemetry as MCAP, for Foxglove, PlotJuggler and any MCAP reader.

    python -m mic_sffr.report.telemetry_mcap RUN_DIR|LOG [--out FILE.mcap]      (make mcap RUN_DIR=...)

Converts the LCM log (RUN_DIR/telemetry.lcmlog) into RUN_DIR/telemetry.mcap: one MCAP channel
per LCM channel, message encoding ``json``, each with a JSON Schema (schema encoding
``jsonschema``) generated from its LCM type (lcm_types/*.lcm, through the generated class:
field names, element types and their ranges, fixed array dimensions), so a viewer decodes every
channel by its schema. A NaN or infinite float, which JSON cannot carry, is ``null`` (the schema
allows it for float fields). A message's log time is the logger's receive time; its publish
time the message's own ``utime`` when it has one. Every event of the LCM log becomes one message
in the same order; events that do not decode (lcmlog.decode_event, the one rule) are counted and named, as mic_sffr/telemetry/lcmlog.py counts
them, and none is dropped silently. `make run` leaves the MCAP beside the LCM log (not with
``--no-plots``: campaigns and tests). Exit 0, or 1 with a message naming the file.

When the run folder holds the plant model (plant.xml), the file also carries the robot for
Foxglove's 3D panel (mic_sffr/report/foxglove_scene.py, Foxglove's own protobuf schemas): ``/tf``, one
``foxglove.FrameTransforms`` (world -> every body) per MIC_PLANT_TRUTH message at its log time,
and ``/scene``, a ``foxglove.SceneUpdate`` of the bodies' geometry and the wall at the first
truth message and then once per second of log time. ``--no-scene`` leaves both out.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from mic_sffr.telemetry import lcmlog
from mic_sffr.telemetry import telemetry_types as tt

_INT_RANGE = {"int8_t": (-2 ** 7, 2 ** 7 - 1), "int16_t": (-2 ** 15, 2 ** 15 - 1),
              "int32_t": (-2 ** 31, 2 ** 31 - 1), "int64_t": (-2 ** 63, 2 ** 63 - 1), "byte": (0, 255)}


def _element_schema(lcm_type: str) -> dict:
    if lcm_type in _INT_RANGE:
        lo, hi = _INT_RANGE[lcm_type]
        return {"type": "integer", "minimum": lo, "maximum": hi}
    if lcm_type in ("float", "double"):
        return {"type": ["number", "null"]}
    if lcm_type == "boolean":
        return {"type": "boolean"}
    raise tt.TelemetryTypesError(f"LCM type {lcm_type} has no JSON Schema form")


def json_schema(cls) -> dict:
    """The JSON Schema of one generated LCM class: every field required, no others; arrays of
    their fixed dimensions, or of any length for a robot-sized one (its count is the field that
    names it, n_task, n_ee, ...; lcm_types/)."""
    props = {}
    for name, lcm_type, dims in zip(cls.__slots__, cls.__typenames__, cls.__dimensions__):
        s = _element_schema(lcm_type)
        for d in reversed(dims or ()):
            s = ({"type": "array", "items": s, "minItems": d, "maxItems": d} if isinstance(d, int) else
                 {"type": "array", "items": s, "description": f"{d} elements"})
        props[name] = s
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": cls.__name__,
            "description": f"mic_lcm.{cls.__name__}, generated from lcm_types/{cls.__name__}.lcm "
                           "(null in a float field: NaN or infinite in the LCM message)",
            "type": "object", "properties": props, "required": list(props), "additionalProperties": False}


def _plain(v):
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, bytes):
        return list(v)
    return v


def message_dict(msg) -> dict:
    return {name: _plain(getattr(msg, name)) for name in msg.__slots__}


SCENE_PERIOD_NS = 1_000_000_000


def truth_channel() -> str:
    """The channel of plant_truth_t in lcm_types/channels.txt."""
    names = [c for c, cls in tt.channels().items() if cls.__name__ == "plant_truth_t"]
    if len(names) != 1:
        raise tt.TelemetryTypesError(f"lcm_types/channels.txt: want one plant_truth_t channel, found {names}")
    return names[0]


def convert(log_path: Path, out: Path, scene=None) -> dict:
    """LCM log -> MCAP. Returns {"messages": {channel: n}, "undecodable": {channel: n}}; with a
    mic_sffr.report.foxglove_scene.Scene, the robot's /tf and /scene topics too (counted in "messages")."""
    import lcm
    from mcap.writer import Writer

    listed = tt.channels()
    truth = truth_channel() if scene is not None else None
    next_scene_ns = None
    counts: dict[str, int] = {}
    bad: dict[str, int] = {}
    schemas: dict[str, int] = {}
    chans: dict[str, int] = {}
    tmp = out.with_name(out.name + ".part")
    with open(tmp, "wb") as f:
        w = Writer(f)
        w.start(profile="", library="mic-sffr mic_sffr/report/telemetry_mcap.py")
        for ev in lcm.EventLog(str(log_path), "r"):
            try:
                cls, msg = lcmlog.decode_event(ev, listed)   # the decode rule of lcmlog.read
            except ValueError:
                bad[ev.channel] = bad.get(ev.channel, 0) + 1
                continue
            name = cls.__name__
            if name not in schemas:
                schemas[name] = w.register_schema(name=f"mic_lcm.{name}", encoding="jsonschema",
                                                  data=json.dumps(json_schema(cls)).encode())
            if ev.channel not in chans:
                chans[ev.channel] = w.register_channel(topic=ev.channel, message_encoding="json",
                                                       schema_id=schemas[name])
            d = message_dict(msg)
            log_ns = int(ev.timestamp) * 1000
            pub_ns = int(d["utime"]) * 1000 if isinstance(d.get("utime"), int) and d["utime"] >= 0 else log_ns
            n = counts.get(ev.channel, 0)
            w.add_message(channel_id=chans[ev.channel], log_time=log_ns, publish_time=pub_ns, sequence=n,
                          data=json.dumps(d, separators=(",", ":"), allow_nan=False).encode())
            counts[ev.channel] = n + 1
            if ev.channel == truth:
                if not schemas.get("/tf"):
                    from mic_sffr.report import foxglove_scene as fs
                    for topic, sch in fs.schemas().items():
                        schemas[topic] = w.register_schema(name=sch.name, encoding=sch.encoding, data=sch.data)
                        chans[topic] = w.register_channel(topic=topic, message_encoding="protobuf",
                                                          schema_id=schemas[topic])
                        counts[topic] = 0
                    next_scene_ns = log_ns
                if log_ns >= next_scene_ns:
                    _add(w, chans, counts, "/scene", scene.update(log_ns).encode(), log_ns)
                    next_scene_ns = log_ns + SCENE_PERIOD_NS
                tf = scene.transforms(msg.q, msg.object_angle_rad, log_ns)
                _add(w, chans, counts, "/tf", tf.encode(), log_ns)
        w.finish()
    tmp.replace(out)
    return {"messages": counts, "undecodable": bad}


def _add(w, chans: dict, counts: dict, topic: str, data: bytes, t_ns: int) -> None:
    w.add_message(channel_id=chans[topic], log_time=t_ns, publish_time=t_ns, sequence=counts[topic], data=data)
    counts[topic] += 1


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mic_sffr.report.telemetry_mcap", description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="run folder (its telemetry.lcmlog) or an LCM log file")
    ap.add_argument("--out", type=Path, default=None, help="default: telemetry.mcap beside the log")
    ap.add_argument("--no-scene", action="store_true", help="leave out /tf and /scene (the robot in 3D)")
    a = ap.parse_args(argv)
    log = a.run / "telemetry.lcmlog" if a.run.is_dir() else a.run
    if not log.is_file():
        print(f"telemetry_mcap: {log}: no such LCM log", file=sys.stderr)
        return 1
    out = a.out or log.with_name("telemetry.mcap")
    try:
        scene = None
        if not a.no_scene and (log.parent / "plant.xml").is_file():
            from mic_sffr.report.foxglove_scene import Scene
            scene = Scene.for_run(log.parent)
        r = convert(log, out, scene)
    except (OSError, ValueError, tt.TelemetryTypesError) as e:
        print(f"telemetry_mcap: {log}: {e}", file=sys.stderr)
        return 1
    total = sum(r["messages"].values())
    print(f"telemetry_mcap: {out}: {total} messages on {len(r['messages'])} channels"
          + (f"; undecodable (not converted): {r['undecodable']}" if r["undecodable"] else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
