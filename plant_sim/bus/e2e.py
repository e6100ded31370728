"""E2E protection of mic.dbc frames, AUTOSAR profile 5 (same rules as firmware/bus/e2e.hpp).

Bytes 0-1 E2eCrc (little endian) = CRC-16/CCITT-FALSE over bytes 2..len-1
followed by the 16-bit data ID, low byte first; byte 2 E2eCounter, +1 per
transmission. The receiver accepts only counter delta 1; the first frame and
the first after a skip resynchronise.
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
    SKIPPED = 5
    # Python side only: a datagram python-can could not unpack (firmware counts
    # these in DriverStats::rx_malformed).
    MALFORMED = 6
    # a secured frame (SYNC, CMD_ACTUATORS) whose SecOC MAC is wrong (secoc.py; firmware:
    # DriverStats::rx_auth_failed)
    AUTH_FAILED = 7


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

    def protect(self, frame_id: int, data: bytearray) -> bytearray:
        """Write the next counter and the CRC into `data` (the DBC length) in place."""
        spec = self.database.by_id[frame_id]
        if len(data) != spec.length:
            raise ValueError(f"frame 0x{frame_id:03X} ({spec.name}): {len(data)} bytes, DBC says {spec.length}")
        data[2] = self.counters[frame_id]
        self.counters[frame_id] = (self.counters[frame_id] + 1) & 0xFF
        data[0:2] = e2e_crc(data, spec.data_id).to_bytes(2, "little")
        return data


class E2EMonitor:
    """Checks and counts received frames: stats[(message name or None, E2EResult)]."""

    def __init__(self, database: Database):
        self.database = database
        self.last: dict[int, int] = {}
        self.stats: Counter = Counter()

    def check(self, frame_id: int, data: bytes, is_fd: bool = True,
              is_extended_id: bool = False) -> E2EResult:
        spec = None if is_extended_id else self.database.by_id.get(frame_id)
        if spec is None:
            return self._count(None, E2EResult.UNKNOWN_ID)
        if len(data) != spec.length or not is_fd:
            return self._count(spec.name, E2EResult.WRONG_LENGTH)
        if int.from_bytes(data[0:2], "little") != e2e_crc(data, spec.data_id):
            return self._count(spec.name, E2EResult.BAD_CRC)
        counter = data[2]
        last = self.last.get(frame_id)
        if last is None:
            self.last[frame_id] = counter
            return self._count(spec.name, E2EResult.OK)
        delta = (counter - last) & 0xFF
        if delta == 0:
            return self._count(spec.name, E2EResult.REPEATED)
        self.last[frame_id] = counter
        return self._count(spec.name, E2EResult.OK if delta == 1 else E2EResult.SKIPPED)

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
