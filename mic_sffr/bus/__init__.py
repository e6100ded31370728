"""The plant's side of the CAN FD bus: mic.dbc via cantools, E2E, python-can transports.

    from mic_sffr.bus import Codec, open_bus, FrameReceiver
    codec = Codec()                         # firmware/can/mic.dbc
    bus = open_bus("udp")                   # or "vcan0", "auto"
    bus.send(codec.encode("SENSOR_NAV", values))
    rx = FrameReceiver(bus, codec, node="PLANT")
    d = rx.recv(timeout=0.001)              # Decoded(name, frame_id, result, values)
"""
from .codec import Codec, Decoded, round_half_away
from .database import DBC_PATH, Database, load_database
from .e2e import E2EMonitor, E2EProtector, E2EResult, crc16_ccitt_false, e2e_crc
from .transport import UDP_GROUP, UDP_PORT, FrameReceiver, open_bus, resolve_bus_spec

__all__ = ["Codec", "Decoded", "round_half_away", "DBC_PATH", "Database", "load_database",
           "E2EMonitor", "E2EProtector", "E2EResult", "crc16_ccitt_false", "e2e_crc",
           "UDP_GROUP", "UDP_PORT", "FrameReceiver", "open_bus", "resolve_bus_spec"]
