"""A rogue node on the bus, as a user would attack it: it knows the DBC, listens, and has no key.

    python -m mic_sffr.stack.attack [--bus udp|vcan0] [--capture-s 0.5] [--until-cycle K] [--seed 1] ATTACK [ATTACK ...]

ATTACK (several run at once):
  replay:MSGS[:RATE]    random picks of the frames captured in the first --capture-s seconds, sent
                        back at RATE Hz (default 1000); MSGS = all, or DBC names joined by '+'
  burst:MSGS[:N]        every 100 ms, N captured frames (default 100) back to back (10 kHz class)
  forge-sensor          after each genuine SENSOR_NAV / SENSOR_ARMS of cycle c, the same message for
                        cycle c + 1 (the cycle the controller's next SYNC makes current) with the
                        next alive counter, base x + 5 cm (SENSOR_NAV), a valid CRC, no MAC
  forge-hb              after each genuine heartbeat, one with the next counter and Freshness,
                        State SAFE, a valid CRC, no MAC
  random[:RATE]         random payloads of the DBC length on every DBC ID, CRC made valid (default
                        1000 Hz)
  garbage[:RATE]        udp: datagrams python-can cannot unpack on the bus's group; SocketCAN:
                        extended-ID and classic frames (default 200 Hz)
  decoy[:RATE]          the control experiment (udp): datagrams of a frame's size to the bus's group on
                        another port, which no node reads (default 1000 Hz): the rogue's own CPU and
                        network cost without any frame reaching a node

It attacks until it has seen a SYNC of Cycle >= --until-cycle (run_stack: 0.3 s of cycles before the
run's end, so that both nodes still read and count every rogue frame), and runs until
SIGINT/SIGTERM, then prints one line `attack {json}` (frames sent by attack, frames captured)
and exits 0. Run it only inside the stack's private network namespace
(`mic_sffr/stack/run_stack.py --attack "..."`): udp multicast never leaves it.
"""
from __future__ import annotations

import argparse
import json
import random
import signal
import socket
import sys
import threading
import time

import can

from mic_sffr.bus import UDP_GROUP, UDP_PORT, Codec, open_bus
from mic_sffr.bus.e2e import e2e_crc

CAPTURE_MAX = 20000
BURST_PERIOD_S = 0.1


class Attack:
    def __init__(self, spec: str):
        kind, _, rest = spec.partition(":")
        args = rest.split(":") if rest else []
        self.kind = kind
        self.name = spec
        self.ids: set[int] | None = None
        if kind in ("replay", "burst"):
            if not args:
                raise SystemExit(f"attack: {spec!r}: which messages? ({kind}:all or {kind}:SYNC+CMD_ACTUATORS)")
            self.msgs = args[0]
            self.value = float(args[1]) if len(args) > 1 else (1000.0 if kind == "replay" else 100.0)
        elif kind in ("random", "garbage", "decoy"):
            self.value = float(args[0]) if args else (200.0 if kind == "garbage" else 1000.0)
        elif kind in ("forge-sensor", "forge-hb"):
            self.value = 0.0
        else:
            raise SystemExit(f"attack: unknown attack {spec!r} (replay, burst, forge-sensor, forge-hb, random, garbage, "
                             "decoy)")
        if self.value < 0 or (kind != "burst" and kind not in ("forge-sensor", "forge-hb") and self.value <= 0):
            raise SystemExit(f"attack: {spec!r}: the rate must be > 0")
        self.sent = 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bus", default="udp")
    ap.add_argument("--capture-s", type=float, default=0.5)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--until-cycle", type=int, default=None,
                    help="stop attacking once a SYNC of this Cycle or later was seen (default: never)")
    ap.add_argument("attacks", nargs="+")
    a = ap.parse_args(argv)
    attacks = [Attack(s) for s in a.attacks]
    codec = Codec()                      # no key: a node that knows the DBC only
    db = codec.database
    for at in attacks:
        if at.kind in ("replay", "burst") and at.msgs != "all":
            names = at.msgs.split("+")
            bad = [n for n in names if n not in db.by_name]
            if bad:
                raise SystemExit(f"attack: {at.name!r}: no message {bad[0]!r} in {db.path}")
            at.ids = {db.spec(n).frame_id for n in names}
    rnd = random.Random(a.seed)
    bus = open_bus(a.bus)
    udp = a.bus == "udp" or a.bus.startswith("udp:")
    raw = None
    if udp:
        raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        raw.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 0)
    stop = threading.Event()
    done = threading.Event()           # --until-cycle reached: listen on, send nothing more
    sync_id = db.spec("SYNC").frame_id
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    lock = threading.Lock()
    captured: list[can.Message] = []
    t0 = time.monotonic()
    forge_sensor = [x for x in attacks if x.kind == "forge-sensor"]
    forge_hb = [x for x in attacks if x.kind == "forge-hb"]

    mine: set[bytes] = set()           # what this node sent: python-can hands a node its own frames back

    def send(msg: can.Message, at: Attack) -> None:
        if done.is_set():
            return
        if len(mine) > 100000:
            mine.clear()
        mine.add(bytes(msg.data))
        try:
            bus.send(msg)
            at.sent += 1
        except can.CanError:
            pass                         # a full socket buffer: the attack goes on

    def message(frame_id: int, data: bytes) -> can.Message:
        return can.Message(arbitration_id=frame_id, is_extended_id=False, is_fd=True, bitrate_switch=True, data=data)

    def forge(msg: can.Message) -> None:
        spec = db.by_id.get(msg.arbitration_id)
        if spec is None:
            return
        v = codec.decode_payload(spec.frame_id, bytes(msg.data))
        if forge_sensor and spec.name in ("SENSOR_NAV", "SENSOR_ARMS"):
            v["Cycle"] = (int(v["Cycle"]) + 1) & 0xFFFFFFFF
            if spec.name == "SENSOR_NAV":
                v["SampleTime_s"] += 1e-3
                v["BaseX_m"] += 0.05
            send(message(spec.frame_id, bytes(codec.encode_payload(spec.name, v, counter=msg.data[2] + 1))),
                 forge_sensor[0])
        elif forge_hb and spec.name.startswith("HB_"):
            v["Freshness"] = int(v["Freshness"]) + 1
            v["State"] = 3
            send(message(spec.frame_id, bytes(codec.encode_payload(spec.name, v, counter=msg.data[2] + 1))),
                 forge_hb[0])

    def listen() -> None:
        while not stop.is_set():
            try:
                msg = bus.recv(0.05)
            except can.CanOperationError:
                continue
            if msg is None or msg.is_extended_id or msg.arbitration_id not in db.by_id or bytes(msg.data) in mine:
                continue
            if msg.arbitration_id == sync_id and a.until_cycle is not None and \
                    int.from_bytes(bytes(msg.data[4:8]), "little") >= a.until_cycle:
                done.set()
            if time.monotonic() - t0 <= a.capture_s and len(captured) < CAPTURE_MAX:
                with lock:
                    captured.append(msg)
            if forge_sensor or forge_hb:
                forge(msg)

    th = threading.Thread(target=listen, daemon=True)
    th.start()
    specs = db.specs
    nxt = {id(x): t0 + a.capture_s for x in attacks if x.kind not in ("forge-sensor", "forge-hb")}
    while not stop.is_set():
        if not nxt or done.is_set():
            stop.wait(0.1)
            continue
        at = min((x for x in attacks if id(x) in nxt), key=lambda x: nxt[id(x)])
        delay = nxt[id(at)] - time.monotonic()
        if delay > 0:
            stop.wait(min(delay, 0.05))
            continue
        if at.kind in ("replay", "burst"):
            with lock:
                pool = [m for m in captured if at.ids is None or m.arbitration_id in at.ids]
            picks = [] if not pool else [rnd.choice(pool) for _ in range(1 if at.kind == "replay" else int(at.value))]
            for m in picks:
                send(message(m.arbitration_id, bytes(m.data)), at)
            nxt[id(at)] += 1.0 / at.value if at.kind == "replay" else BURST_PERIOD_S
        elif at.kind == "random":
            spec = rnd.choice(specs)
            data = bytearray(rnd.getrandbits(8) for _ in range(spec.length))
            data[0:2] = e2e_crc(data, spec.data_id).to_bytes(2, "little")
            send(message(spec.frame_id, bytes(data)), at)
            nxt[id(at)] += 1.0 / at.value
        elif at.kind == "decoy":
            if raw is None:
                raise SystemExit("attack: decoy needs the udp bus")
            if not done.is_set():
                raw.sendto(bytes(rnd.getrandbits(8) for _ in range(90)), (UDP_GROUP, UDP_PORT + 1))
                at.sent += 1
            nxt[id(at)] += 1.0 / at.value
        elif at.kind == "garbage":
            n = rnd.randrange(0, 80)
            if raw is not None:
                if not done.is_set():
                    raw.sendto(bytes(rnd.getrandbits(8) for _ in range(n)), (UDP_GROUP, UDP_PORT))
                    at.sent += 1
            else:
                send(can.Message(arbitration_id=rnd.getrandbits(29), is_extended_id=True, is_fd=False,
                                 data=bytes(rnd.getrandbits(8) for _ in range(min(n, 8)))), at)
            nxt[id(at)] += 1.0 / at.value
        if time.monotonic() - nxt[id(at)] > 1.0:   # fell behind (a stalled host): no catch-up burst
            nxt[id(at)] = time.monotonic()
    th.join(1.0)
    print("attack " + json.dumps({"sent": {x.name: x.sent for x in attacks}, "captured": len(captured),
                                  "capture_s": a.capture_s, "until_cycle": a.until_cycle,
                                  "stopped_at_until_cycle": done.is_set()}), flush=True)
    bus.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
