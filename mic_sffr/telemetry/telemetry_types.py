"""The project's generated LCM types (package ``mic_lcm``) and channel map.

The Python classes are generated at build time by lcm-gen (``make build``:
target ``mic_lcm_types_py``) into ``<build>/lcm_types/python``; nothing
generated is committed. This module finds that folder, imports the
package from it by file location (``sys.path`` is left alone) and reads
``lcm_types/channels.txt``, the one list of channels.

Where the generated package is looked for, first match wins:
``$MIC_LCM_PYTHON_DIR``; ``$MIC_BUILD_DIR/lcm_types/python``;
``<repo>/build/firmware/lcm_types/python``.

API: ``DEFAULT_URL``, ``channels()`` -> {channel: class}, ``types()`` ->
{type name: class}, ``class_for_fingerprint(data)``, ``decode(channel, data)``,
``field_arrays_spec(cls, sizes)``, ``count_fields(cls)``, ``sizes_of(msg)``, ``sample_message(cls, seed, sizes)``.
"""
from __future__ import annotations

import functools
import importlib.util
import os
import sys
import threading
from pathlib import Path

from mic_sffr.paths import build_dir

REPO = Path(__file__).resolve().parents[2]
CHANNELS_TXT = REPO / "lcm_types" / "channels.txt"


def _default_url() -> str:
    urls = [ln.split()[1] for ln in CHANNELS_TXT.read_text().splitlines()
            if ln.startswith("url") and len(ln.split()) >= 2]
    if len(urls) != 1 or "ttl=0" not in urls[0]:
        raise RuntimeError(f"{CHANNELS_TXT}: want exactly one 'url udpm://...?ttl=0' line, found {urls}")
    return urls[0]


#: the project's default LCM URL, channels.txt's 'url' line (LCM's group and port, ttl=0)
DEFAULT_URL = _default_url()


def node_states() -> dict[str, int]:
    """The NodeState value table of firmware/can/mic.dbc, {name: number} (INIT, RUN, HOLD,
    SAFE, FAULT, STOPPED): the numbers of controller_status_t.mode (MODE_*), node_health_t.state
    and the SYNC / heartbeat frames. Read with cantools, never retyped; the DBC is read once per
    process (a copy is returned)."""
    return dict(_node_states())


@functools.lru_cache(maxsize=1)
def _node_states() -> tuple[tuple[str, int], ...]:
    import cantools

    db = cantools.database.load_file(str(REPO / "firmware" / "can" / "mic.dbc"))
    choices = db.get_message_by_name("SYNC").get_signal_by_name("Mode").choices
    return tuple((str(name), int(num)) for num, name in choices.items())


def mode_reasons() -> dict[int, str]:
    """{number: name} of controller_status_t's REASON_* constants (lcm_types/), lower case
    (``loss_of_control``): the mode_reason field's values, read from the generated type."""
    cls = types()["controller_status_t"]
    return {int(getattr(cls, n)): n[len("REASON_"):].lower() for n in dir(cls) if n.startswith("REASON_")}


class TelemetryTypesError(RuntimeError):
    """The generated types or the channel list cannot be loaded."""


def python_dir() -> Path:
    if os.environ.get("MIC_LCM_PYTHON_DIR"):
        return Path(os.environ["MIC_LCM_PYTHON_DIR"])
    build = build_dir()
    return build / "lcm_types" / "python"


_module = None
_module_lock = threading.Lock()


def module():
    """The generated ``mic_lcm`` package (imported once). Thread-safe: the package is in
    sys.modules before it has run (for its relative imports), so without the lock a second
    thread took the half-imported package and found no types (the campaign's local executor)."""
    global _module
    if _module is not None:
        return _module
    with _module_lock:
        return _import_module()


def _import_module():
    global _module
    if _module is None:
        d = python_dir()
        if not (d / "mic_lcm" / "__init__.py").is_file():
            raise TelemetryTypesError(
                f"generated LCM types not found: {d}/mic_lcm (run `make build`, or set "
                "MIC_BUILD_DIR / MIC_LCM_PYTHON_DIR)")
        if "mic_lcm" in sys.modules:
            _module = sys.modules["mic_lcm"]
        else:
            pkg = d / "mic_lcm"
            spec = importlib.util.spec_from_file_location(
                "mic_lcm", pkg / "__init__.py", submodule_search_locations=[str(pkg)])
            m = importlib.util.module_from_spec(spec)
            sys.modules["mic_lcm"] = m   # before exec: its relative imports resolve through it
            try:
                spec.loader.exec_module(m)
            except Exception:
                del sys.modules["mic_lcm"]
                raise
            _module = m
    return _module


def types() -> dict[str, type]:
    """{type name: generated class} of every type in lcm_types/*.lcm."""
    m = module()
    return {n: getattr(m, n) for n in dir(m) if n.endswith("_t") and isinstance(getattr(m, n), type)}


def channels() -> dict[str, type]:
    """{channel: generated class}, from lcm_types/channels.txt."""
    ts = types()
    out: dict[str, type] = {}
    for lineno, line in enumerate(CHANNELS_TXT.read_text().splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        if parts[0] == "url":
            continue
        if len(parts) < 2 or parts[1] not in ts:
            raise TelemetryTypesError(
                f"{CHANNELS_TXT}:{lineno}: want 'CHANNEL type_t rate', type one of {sorted(ts)}: {line!r}")
        out[parts[0]] = ts[parts[1]]
    return out


def class_for_fingerprint(data: bytes):
    """The generated class whose fingerprint opens ``data``, or None."""
    head = bytes(data[:8])
    for cls in types().values():
        if cls._get_packed_fingerprint() == head:
            return cls
    return None


def decode(channel: str, data: bytes):
    """Decode one message; the channel's type must match the fingerprint.

    Raises KeyError for a channel not in channels.txt and ValueError when the
    payload is not that channel's type (wrong fingerprint or truncated)."""
    cls = channels()[channel]
    return cls.decode(data)


_NUMPY_DTYPE = {"int8_t": "int8", "int16_t": "int16", "int32_t": "int32", "int64_t": "int64",
                "float": "float32", "double": "float64", "boolean": "bool", "byte": "uint8"}


def field_arrays_spec(cls, sizes: dict[str, int] | None = None) -> list[tuple[str, str, tuple[int, ...]]]:
    """[(field, numpy dtype, shape)] of a generated class. A robot-sized array's dimension is the
    name of its count field (lcm_types/: n_task, n_joints, n_ee, n_q), resolved from ``sizes``
    ({count field: value}, e.g. a message's own counts); without it such a field is an error."""
    spec = []
    for name, tname, dims in zip(cls.__slots__, cls.__typenames__, cls.__dimensions__):
        if tname not in _NUMPY_DTYPE:
            raise TelemetryTypesError(f"{cls.__name__}.{name}: type {tname} has no numpy form")
        shape = []
        for d in dims or ():
            if isinstance(d, int):
                shape.append(d)
            elif sizes is not None and d in sizes:
                shape.append(int(sizes[d]))
            else:
                raise TelemetryTypesError(f"{cls.__name__}.{name}: dimension {d!r} needs its count "
                                          f"(have {sorted(sizes or {})})")
        spec.append((name, _NUMPY_DTYPE[tname], tuple(shape)))
    return spec


def count_fields(cls) -> list[str]:
    """The count fields of a class's robot-sized arrays, in declaration order."""
    out: list[str] = []
    for dims in cls.__dimensions__:
        for d in dims or ():
            if not isinstance(d, int) and d not in out:
                out.append(d)
    return out


def sizes_of(msg) -> dict[str, int]:
    """{count field: value} of one message."""
    return {c: int(getattr(msg, c)) for c in count_fields(type(msg))}


#: the counts sample_message gives a robot-sized array unless told: the paper's robot's
PAPER_SIZES = {"n_task": 8, "n_q": 8, "n_joints": 5, "n_ee": 2}


def sample_message(cls, seed: int = 0, sizes: dict[str, int] | None = None):
    """A message with every field set to a distinct value derived from the
    field index and ``seed`` (exactly representable), for round-trip tests; its robot-sized
    arrays of ``sizes`` (default PAPER_SIZES), their count fields set to match."""
    import numpy as np

    sizes = {c: (sizes or PAPER_SIZES).get(c, 3) for c in count_fields(cls)}
    msg = cls()
    for i, (name, dtype, shape) in enumerate(field_arrays_spec(cls, sizes)):
        if name in sizes:
            setattr(msg, name, sizes[name])
            continue
        base = (seed * 97 + i * 7 + 1)
        n = int(np.prod(shape)) if shape else 1
        vals = np.arange(base, base + n).reshape(shape) if shape else np.array(base)
        if dtype == "bool":
            v = (vals % 2 == 1)
        elif dtype.startswith("float"):
            v = vals * 0.25 - 3.0
        else:
            info = np.iinfo(dtype)
            v = (vals % int(info.max)).astype(dtype)
        setattr(msg, name, v.tolist())
    return msg
