"""Checks of the closed loop's bus traffic captured on real SocketCAN vcan0 in the guest
(tests/vcan/guest_loop.sh records, tests/vcan/test_vcan_guest.py calls these on the host).

Input: frames as (timestamp_s, can_id, extended, fd, flags, data), the form of
test_vcan_guest.parse_candump_l, plus the DBC (firmware/can/mic.dbc) loaded with cantools.
Every rule checked is one of the DBC's comment (BO_ "" CM_) or of DESIGN.md section 2:
  - frame format: every ID is in the DBC, 11-bit, CAN FD with BRS (ESI clear), DBC length;
  - E2E profile 5: bytes 0-1 = CRC-16/CCITT-FALSE over bytes 2.. then the data ID (low byte
    first, DBC attribute E2EDataID); byte 2 alive counter +1 per transmission of that ID, mod 256;
  - the cycle: SYNC Cycle 0, 1, 2, ... without gaps, Lockstep = 1, one Period_s; every sensor
    and command frame carries the Cycle of the latest SYNC; each cycle has exactly one
    SENSOR_NAV, SENSOR_ARMS and CMD_ACTUATORS, the command after both sensor frames;
  - lockstep time: SENSOR_NAV's SampleTime_s (the sample time of both sensor frames) =
    Cycle * Period_s (the plant advances exactly Period_s per SYNC), to the signal's 1 us resolution;
  - capture timestamps never decrease.
"""
from __future__ import annotations

from dataclasses import dataclass, field

CANFD_BRS, CANFD_ESI = 0x01, 0x02
SYNC, CMD, NAV, ARMS = 0x080, 0x100, 0x180, 0x181


def crc16_ccitt_false(data: bytes) -> int:
    """CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, xorout 0 (check 0x29B1)."""
    crc = 0xFFFF
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


def e2e_crc(data: bytes, data_id: int) -> int:
    return crc16_ccitt_false(bytes(data[2:]) + bytes((data_id & 0xFF, data_id >> 8)))


@dataclass
class LoopCheck:
    frames: int = 0
    per_id: dict[int, int] = field(default_factory=dict)
    cycles: int = 0                 # SYNCs seen
    complete_cycles: int = 0        # cycles with NAV, ARMS and CMD
    span_s: float = 0.0             # first SYNC to last frame
    violations: list[str] = field(default_factory=list)


def check_capture(frames: list[tuple], db, secoc=None) -> LoopCheck:
    """secoc: the run's mic_sffr.bus.secoc.SecOc (its key): SYNC and CMD_ACTUATORS must carry
    the right MAC, and their E2E CRC is checked with the MAC field zeroed (as it was protected)."""
    r = LoopCheck(frames=len(frames))
    v = r.violations
    by_id = {m.frame_id: m for m in db.messages}
    last_counter: dict[int, int] = {}
    sync_cycle = period_ns = None
    seen: dict[int, set] = {}       # cycle -> IDs answered in it
    prev_ts = None
    first_sync_ts = None
    for i, (ts, ident, ext, fd, flags, data) in enumerate(frames):
        where = f"frame {i} (ID 0x{ident:03X}, t={ts:.6f})"
        r.per_id[ident] = r.per_id.get(ident, 0) + 1
        if prev_ts is not None and ts < prev_ts:
            v.append(f"{where}: timestamp {ts:.6f} before the previous {prev_ts:.6f}")
        prev_ts = ts
        m = by_id.get(ident)
        if m is None or ext:
            v.append(f"{where}: unknown ID (not in mic.dbc)" + (" / 29-bit" if ext else ""))
            continue
        if not fd or not flags & CANFD_BRS or flags & CANFD_ESI:
            v.append(f"{where}: not CAN FD with BRS and ESI clear (fd={fd}, flags={flags:#x})")
        if len(data) != m.length:
            v.append(f"{where}: {len(data)} bytes, {m.name} has {m.length}")
            continue
        if secoc is not None and ident in secoc.offsets:
            stripped = secoc.verify_and_strip(ident, bytes(data))
            if stripped is None:
                v.append(f"{where}: {m.name}: wrong SecOC MAC")
                continue
            data = stripped
        data_id = m.dbc.attributes["E2EDataID"].value
        crc = int.from_bytes(data[0:2], "little")
        if crc != e2e_crc(data, data_id):
            v.append(f"{where}: E2E CRC {crc:#06x}, expected {e2e_crc(data, data_id):#06x} "
                     f"(data ID {data_id:#06x})")
        if ident in last_counter and data[2] != (last_counter[ident] + 1) % 256:
            v.append(f"{where}: {m.name} alive counter {last_counter[ident]} -> {data[2]}")
        last_counter[ident] = data[2]
        sig = m.decode(data, decode_choices=False, scaling=False)
        if ident == SYNC:
            c = sig["Cycle"]
            if c != (0 if sync_cycle is None else sync_cycle + 1):
                v.append(f"{where}: SYNC Cycle {c} after {sync_cycle}")
            if sync_cycle is not None and seen.get(sync_cycle) != {NAV, ARMS, CMD}:
                v.append(f"cycle {sync_cycle}: incomplete before the next SYNC "
                         f"(got {sorted(hex(x) for x in seen.get(sync_cycle, ()))})")
            if sig["Lockstep"] != 1:
                v.append(f"{where}: SYNC Lockstep bit 0 in a lockstep run")
            if period_ns is None:
                period_ns = sig["Period_s"]
            elif sig["Period_s"] != period_ns:
                v.append(f"{where}: Period_s {sig['Period_s']} ns, earlier {period_ns} ns")
            sync_cycle = c
            seen[c] = set()
            r.cycles += 1
            if first_sync_ts is None:
                first_sync_ts = ts
        elif ident in (NAV, ARMS, CMD):
            c = sig["Cycle"]
            if sync_cycle is None or c != sync_cycle:
                v.append(f"{where}: {m.name} answers cycle {c}, the latest SYNC was {sync_cycle}")
                continue
            if ident in seen[c]:
                v.append(f"{where}: second {m.name} in cycle {c}")
            if ident == CMD and not {NAV, ARMS} <= seen[c]:
                v.append(f"{where}: CMD_ACTUATORS of cycle {c} before both sensor frames")
            seen[c].add(ident)
            if ident == NAV:      # SENSOR_NAV carries the sample time of both sensor frames
                want_us = c * period_ns // 1000
                if sig["SampleTime_s"] != want_us:
                    v.append(f"{where}: {m.name} SampleTime {sig['SampleTime_s']} us, lockstep "
                             f"Cycle * Period_s = {want_us} us")
    r.complete_cycles = sum(1 for s in seen.values() if s == {NAV, ARMS, CMD})
    if r.cycles and seen.get(sync_cycle) != {NAV, ARMS, CMD}:
        v.append(f"cycle {sync_cycle} (the last): incomplete")
    if first_sync_ts is not None:
        r.span_s = prev_ts - first_sync_ts
    if len(v) > 20:
        r.violations = v[:20] + [f"... {len(v) - 20} more"]
    return r


def parse_bus_log(text: str) -> list[tuple[float, int, bytes]]:
    """(timestamp, id, data) of the project's bus logger file (candump -l form; python-can adds a
    direction field 'T'/'R', ignored)."""
    out = []
    for line in text.splitlines():
        parts = line.split()
        if not parts:
            continue
        if len(parts) < 3 or not parts[0].startswith("("):
            raise ValueError(f"not a candump -l line: {line!r}")
        ident, _, rest = parts[2].partition("#")
        data = rest[2:] if rest.startswith("#") else rest
        out.append((float(parts[0].strip("()")), int(ident, 16), bytes.fromhex(data)))
    return out
