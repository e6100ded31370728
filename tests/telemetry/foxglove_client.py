"""A Foxglove WebSocket client for the live-bridge test (foxglove.sdk.v1, formerly foxglove.websocket.v1: the protocol
Foxglove's app speaks: text frames serverInfo / advertise, the client's subscribe, binary
message-data frames of opcode 1: uint32 subscription id, uint64 log time in ns, payload).

    python -m tests.telemetry.foxglove_client --port P --out RESULT.json [--timeout S] [--min N]

Connects (retrying until the server is up), subscribes to every advertised channel and decodes
every message by the schema its advertisement carries: JSON Schema channels with json +
jsonschema, protobuf channels with the FileDescriptorSet (base64 in the advertisement) through
protobuf's message factory. Stops when every channel has at least --min messages or at
--timeout, and writes per topic: the count, decode or validation failures, the schema name, and
for the test's cross-check the base frame's (x, y) of each /tf and the truth's (x0, y0).
"""
from __future__ import annotations

import argparse
import base64
import json
import struct
import sys
import time


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument("--min", type=int, default=3)
    a = ap.parse_args(argv)
    import jsonschema
    from google.protobuf import descriptor_pb2, message_factory
    from websockets.sync.client import connect

    t_end = time.monotonic() + a.timeout
    ws = None
    while ws is None:
        try:
            ws = connect(f"ws://127.0.0.1:{a.port}", subprotocols=["foxglove.sdk.v1"], open_timeout=2)
        except OSError:
            if time.monotonic() > t_end:
                raise
            time.sleep(0.2)
    result = {"subprotocol": ws.subprotocol, "server": None, "topics": {}, "tf_base_xy": [], "truth_xy": []}
    subs: dict[int, dict] = {}
    next_id = 1
    with ws:
        while time.monotonic() < t_end:
            try:
                frame = ws.recv(timeout=max(0.05, t_end - time.monotonic()))
            except TimeoutError:
                break
            if isinstance(frame, str):
                op = json.loads(frame)
                if op.get("op") == "serverInfo":
                    result["server"] = op.get("name")
                elif op.get("op") == "advertise":
                    want = []
                    for ch in op["channels"]:
                        enc = ch.get("schemaEncoding") or ch["encoding"]
                        if ch["encoding"] == "json":
                            decode = (lambda schema: (lambda b: _json(b, schema, jsonschema)))(json.loads(ch["schema"]))
                        elif ch["encoding"] == "protobuf":
                            fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(ch["schema"]))
                            cls = message_factory.GetMessages(fds.file)[ch["schemaName"]]
                            decode = (lambda c: (lambda b: c.FromString(b)))(cls)
                        else:
                            raise SystemExit(f"channel {ch['topic']}: encoding {ch['encoding']} unknown to this client")
                        subs[next_id] = {"topic": ch["topic"], "decode": decode}
                        result["topics"][ch["topic"]] = {"schema": ch["schemaName"], "schema_encoding": enc,
                                                         "count": 0, "failures": []}
                        want.append({"id": next_id, "channelId": ch["id"]})
                        next_id += 1
                    ws.send(json.dumps({"op": "subscribe", "subscriptions": want}))
                continue
            if frame[0] != 1:
                continue
            sub_id, _t_ns = struct.unpack_from("<IQ", frame, 1)
            s = subs.get(sub_id)
            if s is None:
                continue
            rec = result["topics"][s["topic"]]
            try:
                msg = s["decode"](bytes(frame[13:]))
            except Exception as e:   # the test asserts there are none; record what it was
                rec["failures"].append(f"{type(e).__name__}: {e}"[:200])
                continue
            rec["count"] += 1
            if s["topic"] == "/tf":
                base = next(t for t in msg.transforms if t.child_frame_id == "base")
                result["tf_base_xy"].append([base.translation.x, base.translation.y])
            elif s["topic"] == "MIC_PLANT_TRUTH":
                result["truth_xy"].append(msg["q"][:2])
            if result["topics"] and all(r["count"] >= a.min for r in result["topics"].values()):
                break
    with open(a.out, "w") as f:
        json.dump(result, f)
    return 0


def _json(b: bytes, schema: dict, jsonschema):
    d = json.loads(b)
    jsonschema.validate(d, schema)
    return d


if __name__ == "__main__":
    sys.exit(main())
