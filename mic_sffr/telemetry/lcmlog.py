"""Read a telemetry LCM log into numpy arrays, one table per channel.

The only input of the plotting and report tools: they read ``telemetry.lcmlog``
through this module and nothing else.

    from mic_sffr.telemetry.lcmlog import read      # the project is installed: make setup
    log = read("runs/x/telemetry.lcmlog")
    st = log["MIC_CONTROLLER_STATUS"]  # a Channel
    st.n, st["utime"], st["object_error_m"][:, 0], st.log_utime

Each Channel has one array per field of its generated type, shape
(n, *field dims) (``ee_force_measured_N``: (n, E, 2) for a robot of E end-effectors: a
robot-sized array takes its message's count, n_task, n_ee, ...), and ``log_utime`` (n,),
the logger's receive time in microseconds. Channels not listed in
lcm_types/channels.txt are decoded when their fingerprint is one of ours
(``Log.unlisted``), else counted in ``Log.undecodable`` {channel: count};
``strict=True`` makes either an error naming the file, event and channel.

Command line: ``python -m mic_sffr.telemetry.lcmlog LOG [--npz OUT.npz] [--csv DIR]`` prints a summary
per channel (count, mean rate, cycle gaps) and optionally saves the arrays.
"""
from __future__ import annotations

import argparse
import struct
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mic_sffr.telemetry import telemetry_types as tt


@dataclass
class Channel:
    name: str
    type_name: str
    fields: dict[str, np.ndarray]
    log_utime: np.ndarray

    @property
    def n(self) -> int:
        return int(self.log_utime.shape[0])

    def __getitem__(self, key: str) -> np.ndarray:
        try:
            return self.fields[key]
        except KeyError:
            raise KeyError(f"channel {self.name} ({self.type_name}) has no field {key!r}; "
                           f"fields: {', '.join(self.fields)}") from None


@dataclass
class Log:
    path: Path
    channels: dict[str, Channel]
    unlisted: set[str] = field(default_factory=set)
    undecodable: dict[str, int] = field(default_factory=dict)

    def __getitem__(self, channel: str) -> Channel:
        if channel not in self.channels:
            raise KeyError(f"{self.path}: no messages on channel {channel!r}; "
                           f"channels in the log: {', '.join(sorted(self.channels)) or 'none'}")
        return self.channels[channel]

    def __contains__(self, channel: str) -> bool:
        return channel in self.channels


def decode_event(ev, listed: dict) -> tuple[type, object]:
    """One event of an LCM log decoded by the one rule: the type its channel has in
    lcm_types/channels.txt (``listed``, telemetry_types.channels()), else the type whose
    fingerprint its payload starts with. ValueError (naming why) when no type decodes it: an
    unknown fingerprint, a payload that does not parse, or one cut short of its type's size."""
    cls = listed.get(ev.channel) or tt.class_for_fingerprint(ev.data)
    if cls is None:
        raise ValueError("no mic_lcm type has this fingerprint")
    try:
        return cls, cls.decode(ev.data)
    except struct.error as e:   # a payload cut short of its type's size
        raise ValueError(f"cut short: {e}") from None


def read(path, channels: list[str] | None = None, strict: bool = False) -> Log:
    """Decode the log at ``path`` (optionally only ``channels``)."""
    import lcm

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"LCM log not found: {path}")
    listed = tt.channels()
    rows: dict[str, list] = {}
    times: dict[str, list] = {}
    cls_of: dict[str, type] = {}
    log = Log(path=path, channels={})
    for ev in lcm.EventLog(str(path), "r"):
        ch = ev.channel
        if channels is not None and ch not in channels:
            continue
        if ch not in listed:
            unlisted = tt.class_for_fingerprint(ev.data)
            if unlisted is not None:
                log.unlisted.add(ch)
                if strict:
                    raise ValueError(f"{path}: event {ev.eventnum}: channel {ch!r} is not in "
                                     f"{tt.CHANNELS_TXT} (type {unlisted.__name__})")
        try:
            cls, msg = decode_event(ev, listed)
        except ValueError as e:
            if strict:
                raise ValueError(f"{path}: event {ev.eventnum} on channel {ch!r} does not decode: {e}") from None
            log.undecodable[ch] = log.undecodable.get(ch, 0) + 1
            continue
        cls_of[ch] = cls
        rows.setdefault(ch, []).append(msg)
        times.setdefault(ch, []).append(ev.timestamp)
    for ch, msgs in rows.items():
        cls = cls_of[ch]
        # a robot-sized array has one length in a log (one robot): its count from the first
        # message, and a message with other counts is an error naming it
        counts = tt.count_fields(cls)
        sizes = tt.sizes_of(msgs[0])
        first = [sizes[c] for c in counts]
        for k, m in enumerate(msgs):
            if [getattr(m, c) for c in counts] != first:
                raise ValueError(f"{path}: channel {ch!r}: message {k} has counts {tt.sizes_of(m)}, the first "
                                 f"{sizes}: one log holds one robot")
        arrays = {}
        for name, dtype, shape in tt.field_arrays_spec(cls, sizes):
            arrays[name] = np.array([getattr(m, name) for m in msgs], dtype=dtype).reshape((len(msgs),) + shape)
        log.channels[ch] = Channel(ch, cls.__name__, arrays, np.array(times[ch], dtype=np.int64))
    return log


def summary(log: Log) -> str:
    lines = [f"{log.path}"]
    for ch in sorted(log.channels):
        c = log.channels[ch]
        span = (c.log_utime[-1] - c.log_utime[0]) * 1e-6 if c.n > 1 else 0.0
        rate = (c.n - 1) / span if span > 0 else float("nan")
        extra = ""
        key = "cycle" if "cycle" in c.fields else ("sync_cycle" if "sync_cycle" in c.fields else None)
        if key and c.n > 1:
            d = np.diff(c[key])
            extra = f"  {key} {c[key][0]}..{c[key][-1]}, gaps {int(np.sum(d > 1))}, non-increasing {int(np.sum(d < 1))}"
        lines.append(f"  {ch:24s} {c.type_name:20s} n={c.n:8d}  {rate:9.1f} Hz{extra}")
    for ch in sorted(log.unlisted):
        lines.append(f"  note: channel {ch} is not in lcm_types/channels.txt (decoded by fingerprint)")
    for ch, k in sorted(log.undecodable.items()):
        lines.append(f"  UNDECODABLE: {k} events on {ch}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("log", help="LCM log file (telemetry.lcmlog)")
    ap.add_argument("--npz", help="also save every channel's arrays to this .npz (keys CHANNEL.field)")
    ap.add_argument("--csv", metavar="DIR", help="also write one CSV per channel into DIR (CHANNEL.csv: "
                    "log_utime, then every field, arrays as field[i] / field[i][j] columns)")
    ap.add_argument("--strict", action="store_true", help="fail on unlisted or undecodable events")
    a = ap.parse_args(argv)
    try:
        log = read(a.log, strict=a.strict)
    except (FileNotFoundError, ValueError, tt.TelemetryTypesError) as e:
        print(f"lcmlog: {e}", file=sys.stderr)
        return 1
    print(summary(log))
    if a.npz:
        np.savez(a.npz, **{f"{ch}.{k}": v for ch, c in log.channels.items()
                           for k, v in list(c.fields.items()) + [("log_utime", c.log_utime)]})
        print(f"wrote {a.npz}")
    if a.csv:
        for f in write_csv(log, Path(a.csv)):
            print(f"wrote {f}")
    return 1 if log.undecodable else 0


def csv_columns(c: Channel) -> tuple[list[str], np.ndarray]:
    """A channel as a table: its column names (log_utime first, then every field, an array field
    as one column per element: name[i], name[i][j]) and its rows (n x columns, float64; strings,
    which the telemetry types do not have, would not fit)."""
    names, cols = ["log_utime"], [c.log_utime.astype(np.float64)[:, None]]
    for k, v in c.fields.items():
        v = np.asarray(v)
        if v.dtype.kind not in "biuf":
            raise ValueError(f"{c.name}.{k}: {v.dtype} values do not fit a numeric CSV column")
        flat = v.reshape(v.shape[0], -1).astype(np.float64)
        if v.ndim == 1:
            names.append(k)
        else:
            names += [k + "".join(f"[{i}]" for i in idx) for idx in np.ndindex(*v.shape[1:])]
        cols.append(flat)
    return names, np.hstack(cols) if cols else np.zeros((c.n, 0))


def write_csv(log: Log, out: Path) -> list[Path]:
    """One CHANNEL.csv per channel of the log in `out` (created); the files written."""
    out.mkdir(parents=True, exist_ok=True)
    files = []
    for ch, c in sorted(log.channels.items()):
        names, rows = csv_columns(c)
        f = out / f"{ch}.csv"
        np.savetxt(f, rows, delimiter=",", header=",".join(names), comments="", fmt="%.17g")
        files.append(f)
    return files


if __name__ == "__main__":
    sys.exit(main())
