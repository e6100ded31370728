"""Encode and decode mic.dbc frames with cantools, E2E-protected and checked.

Rounding and saturation match the firmware's generated C codec
(`cantools generate_c_source --use-round`): raw = round_half_away((value -
offset) / scale), computed in IEEE double exactly as the C code does, then
clamped to the signal's [min|max] range; the frame's Saturated bit is set when
a value was clipped. cantools does the bit packing (raw values,
scaling=False), so both sides produce identical bytes for identical values.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import can

from .database import Database, load_database
from .e2e import E2EMonitor, E2EProtector, E2EResult

E2E_SIGNALS = ("E2eCrc", "E2eCounter")


def round_half_away(x: float) -> int:
    """C's round(): nearest integer, ties away from zero (Python's round() ties to even)."""
    t = math.trunc(x)
    frac = x - t  # exact for |x| < 2**52
    if frac >= 0.5:
        t += 1
    elif frac <= -0.5:
        t -= 1
    return int(t)


@dataclass
class Decoded:
    name: str
    frame_id: int
    result: E2EResult
    values: dict | None    # physical values (None unless result is OK)
    counter: int | None = None


class Codec:
    """Frames of one DBC, one E2E protector (sender) and one monitor (receiver)."""

    def __init__(self, database: Database | None = None, secoc_key: bytes | None = None,
                 node: str | None = None):
        """secoc_key: 16 bytes to sign every frame and verify every received one
        (mic_sffr/bus/secoc.py); None: frames carry a zero MAC and none is checked.
        node: the node this codec receives for (its own messages are NOT_RECEIVER); None: an
        observer."""
        self.database = database or load_database()
        from .secoc import SecOc
        self.secoc = SecOc(self.database, secoc_key) if secoc_key is not None else None
        self.auth_failed = 0
        self.protector = E2EProtector(self.database)
        self.monitor = E2EMonitor(self.database, node)
        self._raw_ranges = {}
        for spec in self.database.specs:
            for s in spec.message.signals:
                lo = round_half_away((s.minimum - s.offset) / s.scale)
                hi = round_half_away((s.maximum - s.offset) / s.scale)
                self._raw_ranges[(spec.name, s.name)] = (lo, hi)

    # ---- sender ----------------------------------------------------------
    def encode_payload(self, name: str, values: dict, counter: int | None = None) -> bytearray:
        """Payload bytes of message `name` with E2E counter and CRC.

        `values`: physical value of every signal except E2eCrc, E2eCounter (and
        Saturated, which is computed when absent). `counter` overrides the
        protector's next alive counter (tests, golden frames).
        """
        spec = self.database.spec(name)
        raw = {}
        saturated = False
        for s in spec.message.signals:
            if s.name in E2E_SIGNALS or s.name == "SecOcMac" or (s.name == "Saturated" and s.name not in values) \
                    or (s.name == "Freshness" and spec.fresh_counter):
                continue
            if s.name not in values:
                raise KeyError(f"{self.database.path}: {name} (0x{spec.frame_id:03X}): no value for signal {s.name}")
            v = float(values[s.name])
            if math.isnan(v):
                raise ValueError(f"{name} (0x{spec.frame_id:03X}): signal {s.name} is NaN")
            lo, hi = self._raw_ranges[(name, s.name)]
            if math.isinf(v):
                r = hi if v > 0 else lo
            else:
                r = round_half_away((v - s.offset) / s.scale)
            if r < lo or r > hi:
                r = min(max(r, lo), hi)
                saturated = True
            raw[s.name] = r
        if "Saturated" in {s.name for s in spec.message.signals} and "Saturated" not in raw:
            raw["Saturated"] = 1 if saturated else 0
        raw["E2eCrc"] = 0
        raw["E2eCounter"] = 0
        raw["SecOcMac"] = 0              # E2E protects the frame with the MAC field 0 (secoc.py)
        if spec.fresh_counter:
            raw["Freshness"] = 0         # written by the protector
        data = bytearray(self.database.db.encode_message(spec.frame_id, raw, scaling=False,
                                                         padding=False, strict=True))
        if counter is not None:
            self.protector.counters[spec.frame_id] = counter & 0xFF
        if spec.fresh_counter and "Freshness" in values:   # an explicit freshness value (tests, rogues)
            self.protector.freshness[spec.frame_id] = int(values["Freshness"]) & 0xFFFFFFFF
        data = self.protector.protect(spec.frame_id, data)
        return self.secoc.sign(spec.frame_id, data) if self.secoc else data

    def encode(self, name: str, values: dict, counter: int | None = None) -> can.Message:
        """A python-can message (CAN FD, BRS, standard ID) ready for bus.send()."""
        spec = self.database.spec(name)
        return can.Message(arbitration_id=spec.frame_id, is_extended_id=False, is_fd=True,
                           bitrate_switch=True, data=self.encode_payload(name, values, counter))

    # ---- receiver --------------------------------------------------------
    def check(self, msg: can.Message, fresh=None) -> Decoded:
        """The receiver's checks (MAC, then E2EMonitor's, with the freshness rule `fresh`) and the
        decoded values when the message passes (counts every outcome)."""
        data = bytes(msg.data)
        if self.secoc is not None and not msg.is_extended_id:
            stripped = self.secoc.verify_and_strip(msg.arbitration_id, data)
            if stripped is None:
                self.auth_failed += 1
                spec = self.database.by_id.get(msg.arbitration_id)
                return Decoded(spec.name, msg.arbitration_id, E2EResult.AUTH_FAILED, None)
            data = stripped
        result = self.monitor.check(msg.arbitration_id, data, msg.is_fd, msg.is_extended_id, fresh)
        spec = None if msg.is_extended_id else self.database.by_id.get(msg.arbitration_id)
        name = spec.name if spec else f"0x{msg.arbitration_id:X}"
        if result != E2EResult.OK:
            return Decoded(name, msg.arbitration_id, result, None)
        values = self.decode_payload(msg.arbitration_id, data)
        return Decoded(name, msg.arbitration_id, result, values, data[2])

    def decode_payload(self, frame_id: int, data: bytes) -> dict:
        """Physical values, no E2E check (C: value * scale + offset, the same doubles)."""
        return self.database.db.decode_message(frame_id, data, decode_choices=False, scaling=True)
