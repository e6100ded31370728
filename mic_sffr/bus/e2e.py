"""E2E protection of mic.dbc frames, AUTOSAR profile 5, and the receiver's checks (the same
rules and order as firmware/bus/include/mic/bus/e2e.hpp).

Bytes 0-1 E2eCrc (little endian) = CRC-16/CCITT-FALSE over bytes 2..len-1
followed by the 16-bit data ID, low byte first; byte 2 E2eCounter, +1 per
transmission; a 32-bit freshness value (Cycle, written by the node, or Freshness,
+1 per transmission, written by the protector). The receiver checks: known ID,
addressed to it, length, CRC, freshness (the node's rule; default: later than the
last accepted value), counter (a repeat is rejected, a gap accepted and counted).
A rejected frame changes nothing but the counts.
"""
from __future__ import annotations

import binascii
import enum
from collections import Counter

from .database import Database


class E2EResult(enum.IntEnum):
    """Outcome of a check; values equal mic::bus::E2EResult."""
    OK = 0
    UNKNOWN_ID = 1
    WRONG_LENGTH = 2
    BAD_CRC = 3
    REPEATED = 4
    STALE = 5
    NOT_RECEIVER = 6
    # Python side only: a datagram python-can could not unpack (firmware counts
    # these in DriverStats::rx_malformed).
    MALFORMED = 7
    # a frame whose SecOC MAC is wrong (secoc.py; firmware: DriverStats::rx_auth_failed)
    AUTH_FAILED = 8


def crc16_ccitt_false(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE (binascii.crc_hqx is this CRC with a given start value)."""
    return binascii.crc_hqx(bytes(data), crc)


def e2e_crc(data: bytes, data_id: int) -> int:
    return crc16_ccitt_false(bytes(data[2:]) + data_id.to_bytes(2, "little"))


class E2EProtector:
    """One alive counter per message."""

    def __init__(self, database: Database):
        self.database = database
        self.counters = {s.frame_id: 0 for s in database.specs}
        self.freshness = {s.frame_id: 0 for s in database.specs}

    def protect(self, frame_id: int, data: bytearray) -> bytearray:
        """Write the next counter (and Freshness) and the CRC into `data` (the DBC length) in place."""
        spec = self.database.by_id[frame_id]
        if len(data) != spec.length:
            raise ValueError(f"frame 0x{frame_id:03X} ({spec.name}): {len(data)} bytes, DBC says {spec.length}")
        data[2] = self.counters[frame_id]
        self.counters[frame_id] = (self.counters[frame_id] + 1) & 0xFF
        if spec.fresh_counter:
            o = spec.fresh_offset
            data[o:o + 4] = self.freshness[frame_id].to_bytes(4, "little")
            self.freshness[frame_id] = (self.freshness[frame_id] + 1) & 0xFFFFFFFF
        data[0:2] = e2e_crc(data, spec.data_id).to_bytes(2, "little")
        return data


def freshness_value(spec, data: bytes) -> int:
    return int.from_bytes(data[spec.fresh_offset:spec.fresh_offset + 4], "little")


def later(value: int, last: int | None) -> bool:
    """The default freshness rule: later than the last accepted value (modulo 2**32, less than
    2**31 ahead), or any value as the first of a sequence."""
    return last is None or 0 < ((value - last) & 0xFFFFFFFF) < 0x80000000


class E2EMonitor:
    """Checks and counts received frames: stats[(message name or None, E2EResult)].

    node: "CONTROLLER" or "PLANT" (messages it sends itself are NOT_RECEIVER); None: an observer.
    """

    def __init__(self, database: Database, node: str | None = None):
        self.database = database
        self.node = node
        self.last: dict[int, tuple[int, int]] = {}   # frame ID -> (counter, freshness value)
        self.gap: Counter = Counter()                # message name -> frames missing before accepted ones
        self.stats: Counter = Counter()

    def check(self, frame_id: int, data: bytes, is_fd: bool = True,
              is_extended_id: bool = False, fresh=None) -> E2EResult:
        """fresh(spec, value, last) -> bool: the node's freshness rule (default: later())."""
        spec = None if is_extended_id else self.database.by_id.get(frame_id)
        if spec is None:
            return self._count(None, E2EResult.UNKNOWN_ID)
        if self.node is not None and spec.sender == self.node:
            return self._count(spec.name, E2EResult.NOT_RECEIVER)
        if len(data) != spec.length or not is_fd:
            return self._count(spec.name, E2EResult.WRONG_LENGTH)
        if int.from_bytes(data[0:2], "little") != e2e_crc(data, spec.data_id):
            return self._count(spec.name, E2EResult.BAD_CRC)
        counter, value = data[2], freshness_value(spec, data)
        prev = self.last.get(frame_id)
        last_value = prev[1] if prev else None
        if not (fresh(spec, value, last_value) if fresh else later(value, last_value)):
            return self._count(spec.name, E2EResult.STALE)
        if prev is not None:
            delta = (counter - prev[0]) & 0xFF
            if delta == 0:
                return self._count(spec.name, E2EResult.REPEATED)
            self.gap[spec.name] += delta - 1
        self.last[frame_id] = (counter, value)
        return self._count(spec.name, E2EResult.OK)

    def count_malformed(self) -> None:
        self._count(None, E2EResult.MALFORMED)

    def resync(self, frame_id: int | None = None) -> None:
        if frame_id is None:
            self.last.clear()
        else:
            self.last.pop(frame_id, None)

    def total(self, result: E2EResult) -> int:
        return sum(n for (_, r), n in self.stats.items() if r == result)

    def rejected(self) -> int:
        return sum(n for (_, r), n in self.stats.items() if r != E2EResult.OK)

    def _count(self, name, result: E2EResult) -> E2EResult:
        self.stats[(name, result)] += 1
        return result
