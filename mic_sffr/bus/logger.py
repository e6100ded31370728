"""Bus logger: every frame on the bus, in candump -l format.

    python -m mic_sffr.bus.logger --bus udp -o runs/x/bus.log [--duration 5]

Uses python-can's CanutilsLogWriter, which writes candump's log line
`(1700000000.123456) vcan0 180##1<hex>` for CAN FD (flags nibble after `##`)
plus candump's newer direction suffix ` R`; `cantools decode`, `canplayer` and
python-can's log reader read it. Malformed datagrams are counted, not logged.
Stops on SIGINT/SIGTERM or after --duration, flushing the file.
"""
from __future__ import annotations

import argparse
import signal
import sys
import time

import can

from .transport import open_bus, resolve_bus_spec


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mic_sffr.bus.logger", description=__doc__.splitlines()[0])
    ap.add_argument("--bus", default="auto", help="vcan0 | <ifname> | udp[:GROUP[:PORT]] | auto")
    ap.add_argument("-o", "--output", required=True, help="candump -l log file to write")
    ap.add_argument("--channel", default=None, help="channel name in the log (default: the bus name, 'udp' -> vcan0)")
    ap.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    ap.add_argument("--count", type=int, default=None, help="stop after this many frames")
    args = ap.parse_args(argv)

    spec = resolve_bus_spec(args.bus)
    channel = args.channel or ("vcan0" if spec.startswith("udp") else spec)
    stop = False

    def on_signal(signum, frame):
        nonlocal stop
        stop = True
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)

    try:
        bus = open_bus(spec)
    except (can.CanError, OSError, ValueError) as e:
        print(f"logger: cannot open bus {spec!r}: {e}", file=sys.stderr)
        return 2
    writer = can.CanutilsLogWriter(args.output, channel=channel)
    frames = malformed = 0
    end = None if args.duration is None else time.monotonic() + args.duration
    print(f"logger: {spec} -> {args.output}", file=sys.stderr, flush=True)
    try:
        while not stop and (end is None or time.monotonic() < end) \
                and (args.count is None or frames < args.count):
            try:
                msg = bus.recv(0.05)
            except can.CanOperationError:
                malformed += 1
                continue
            if msg is None:
                continue
            msg.channel = channel
            writer.on_message_received(msg)
            frames += 1
    finally:
        writer.stop()
        bus.shutdown()
    print(f"logger: {frames} frames, {malformed} malformed datagrams", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
