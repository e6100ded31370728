"""python-can buses for the two transports of the project (see firmware/bus/README.md).

  "vcan0", "can0", <ifname>  -> socketcan, CAN FD
  "udp"[:GROUP[:PORT]]       -> udp_multicast, IPv4 239.74.163.2:43113, hop_limit 0
  "auto" / ""                -> vcan0 if it exists, else udp (the firmware's rule)

python-can's udp_multicast bus receives its own transmissions (one socket,
IP_MULTICAST_LOOP on, no filter); SocketCAN does not. `FrameReceiver` gives
both the SocketCAN semantics by dropping frames whose DBC sender is this node,
and turns datagrams python-can cannot unpack into a counted MALFORMED result
instead of an exception.
"""
from __future__ import annotations

import socket
import time

import can

from .codec import Codec, Decoded
from .e2e import E2EResult

UDP_GROUP = "239.74.163.2"   # python-can UdpMulticastBus.DEFAULT_GROUP_IPv4
UDP_PORT = 43113             # python-can's default port


def has_interface(name: str) -> bool:
    """Whether network interface `name` exists in THIS process's network namespace
    (if_nametoindex, the rule of the C++ side, firmware/bus/src/factory.cpp). Not
    /sys/class/net: sysfs shows the namespace it was mounted in, so after `unshare -n` it still
    lists the parent's vcan0."""
    try:
        socket.if_nametoindex(name)
        return True
    except OSError:
        return False


def resolve_bus_spec(spec: str | None) -> str:
    """'auto' (or nothing): vcan0 when this namespace has it, else udp; anything else as is."""
    if not spec or spec == "auto":
        return "vcan0" if has_interface("vcan0") else "udp"
    return spec


def open_bus(spec: str | None = "auto", **kwargs) -> can.BusABC:
    """A python-can bus for `spec` (CAN FD on both transports)."""
    spec = resolve_bus_spec(spec)
    if spec == "udp" or spec.startswith("udp:"):
        parts = spec.split(":")
        group = parts[1] if len(parts) > 1 and parts[1] else UDP_GROUP
        port = int(parts[2]) if len(parts) > 2 else UDP_PORT
        return can.Bus(interface="udp_multicast", channel=group, port=port, hop_limit=0,
                       fd=True, **kwargs)
    return can.Bus(interface="socketcan", channel=spec, fd=True, **kwargs)


class FrameReceiver:
    """Receive, filter own frames, E2E-check and decode, counting every outcome."""

    def __init__(self, bus: can.BusABC, codec: Codec, node: str):
        self.bus = bus
        self.codec = codec
        self.own_ids = codec.database.sent_by(node)
        self.own_dropped = 0

    def recv(self, timeout: float | None, fresh=None) -> Decoded | None:
        """Next frame (accepted or rejected, see Decoded.result), None at timeout. fresh: the
        node's freshness rule (E2EMonitor.check)."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            left = None if deadline is None else max(0.0, deadline - time.monotonic())
            try:
                msg = self.bus.recv(left)
            except can.CanOperationError:
                # python-can raises this for a datagram it cannot unpack
                self.codec.monitor.count_malformed()
                return Decoded("?", -1, E2EResult.MALFORMED, None)
            if msg is None:
                return None
            if not msg.is_extended_id and msg.arbitration_id in self.own_ids:
                self.own_dropped += 1
                continue
            return self.codec.check(msg, fresh)
