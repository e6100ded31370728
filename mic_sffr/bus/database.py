"""The message database: firmware/can/mic.dbc, loaded once with cantools.

Everything about the bus (IDs, lengths, scaling, ranges, senders, E2E data
IDs) comes from the DBC; this module only checks the layout every frame must
have (E2E fields, one freshness value, SecOcMac last; as gen_db_header.py) and
exposes it as MessageSpec records. ``Database.fields`` reads the signal attribute MicField
("GROUP INDEX": which controller quantity a signal carries; firmware/can/README.md), the same
table the controller's frame code is generated from.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import cantools

#: The single source of truth of the bus.
DBC_PATH = Path(__file__).resolve().parents[2] / "firmware" / "can" / "mic.dbc"


@dataclass(frozen=True)
class MessageSpec:
    name: str
    frame_id: int
    length: int
    data_id: int          # E2E profile 5 data ID (DBC attribute E2EDataID)
    cycle_time_ms: int
    sender: str           # "CONTROLLER" or "PLANT"
    message: cantools.database.can.Message
    fresh_offset: int = 4       # byte offset of the 32-bit freshness value (Cycle or Freshness)
    fresh_counter: bool = False  # Freshness: +1 per transmission, written by the E2E protector
    mac_offset: int = 0         # byte offset of SecOcMac (the frame's last 8 bytes)


class DatabaseError(ValueError):
    pass


def _spec(path: Path, m) -> MessageSpec:
    where = f"{path}: frame {m.name} (0x{m.frame_id:03X})"
    if m.is_extended_frame or not m.is_fd:
        raise DatabaseError(f"{where}: must be a standard-ID CAN FD frame")
    sigs = {s.name: s for s in m.signals}
    for name, start, length in (("E2eCrc", 0, 16), ("E2eCounter", 16, 8)):
        s = sigs.get(name)
        if s is None or s.start != start or s.length != length or s.is_signed \
                or s.byte_order != "little_endian":
            raise DatabaseError(f"{where}: {name} must be unsigned {start}|{length}@1+")
    attrs = m.dbc.attributes
    if "E2EDataID" not in attrs:
        raise DatabaseError(f"{where}: no E2EDataID attribute")
    if len(m.senders) != 1:
        raise DatabaseError(f"{where}: exactly one sender expected")
    fresh = [sigs[n] for n in ("Cycle", "Freshness") if n in sigs]
    if len(fresh) != 1 or fresh[0].length != 32 or fresh[0].start % 8 or fresh[0].is_signed \
            or fresh[0].byte_order != "little_endian":
        raise DatabaseError(f"{where}: exactly one freshness value, Cycle or Freshness, unsigned 32 bits, "
                            "byte-aligned, little endian")
    mac = sigs.get("SecOcMac")
    if mac is None or mac.length != 64 or mac.start % 8 or mac.start // 8 + 8 != m.length:
        raise DatabaseError(f"{where}: SecOcMac must be 64 bits in the frame's last 8 bytes")
    return MessageSpec(m.name, m.frame_id, m.length, int(attrs["E2EDataID"].value),
                       int(m.cycle_time or 0), m.senders[0], m, fresh[0].start // 8,
                       fresh[0].name == "Freshness", mac.start // 8)


class Database:
    """mic.dbc with its E2E metadata, indexed by name and by frame ID."""

    def __init__(self, path: Path | str = DBC_PATH, db: cantools.database.Database | None = None):
        """The DBC at `path`, or the already loaded `db` (path then only names it in messages)."""
        self.path = Path(path)
        self.db = db if db is not None else cantools.database.load_file(str(self.path), strict=True)
        self.specs = [_spec(self.path, m) for m in sorted(self.db.messages, key=lambda m: m.frame_id)]
        self.by_name = {s.name: s for s in self.specs}
        self.by_id = {s.frame_id: s for s in self.specs}
        ids = [s.data_id for s in self.specs]
        if len(set(ids)) != len(ids):
            raise DatabaseError(f"{self.path}: E2EDataID values are not unique")

    def spec(self, name: str) -> MessageSpec:
        try:
            return self.by_name[name]
        except KeyError:
            raise KeyError(f"{self.path}: no message named {name!r}") from None

    def fields(self, name: str) -> dict[str, list[str]]:
        """The MicField groups of message `name`, each the list of its signal names in index
        order ({"joint_angle": ["Th11_rad", ...], ...}); the generator checks the indices."""
        out: dict[str, dict[int, str]] = {}
        for s in self.spec(name).message.signals:
            a = s.dbc.attributes.get("MicField") if s.dbc is not None else None
            if a is not None and a.value:
                group, index = a.value.split()
                out.setdefault(group, {})[int(index)] = s.name
        return {g: [idx[i] for i in sorted(idx)] for g, idx in out.items()}

    def sent_by(self, node: str) -> set[int]:
        """Frame IDs the DBC lists as sent by `node`."""
        return {s.frame_id for s in self.specs if s.sender == node}


@functools.lru_cache(maxsize=None)
def load_database(path: str | None = None) -> Database:
    return Database(path or DBC_PATH)
