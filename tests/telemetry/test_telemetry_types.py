"""The .lcm files follow the project's telemetry conventions, and the
generated Python classes round-trip every field exactly."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
LCM_FILES = sorted((REPO / "lcm_types").glob("*.lcm"))
FIELD = re.compile(r"^\s*(boolean|byte|int8_t|int16_t|int32_t|int64_t|float|double|string)\s+(\w+)((?:\[[^\]]*\])*)\s*;")


def _fields(path: Path):
    """[(type, name, dims, comment block immediately above)] of one .lcm file."""
    out, block = [], []
    for line in path.read_text().splitlines():
        s = line.strip()
        if s.startswith("//"):
            block.append(s)
            continue
        m = FIELD.match(line)
        if m:
            out.append((m.group(1), m.group(2), re.findall(r"\[([^\]]*)\]", m.group(3)), " ".join(block)))
        block = []
    return out


@pytest.mark.parametrize("path", LCM_FILES, ids=lambda p: p.name)
def test_lcm_conventions(path):
    """Drake/LCM habit (STYLE.md): utime first, every field commented, every non-boolean field's
    comment carries its [unit]; arrays of a fixed size, or robot-sized: a dimension that names an
    integer count field n_* declared before it (lcm_types/README.md)."""
    fields = _fields(path)
    assert fields, f"{path}: no fields parsed"
    assert fields[0][:2] == ("int64_t", "utime"), f"{path}: first field must be int64_t utime"
    counts = set()
    for tname, name, dims, comment in fields:
        assert tname != "string", f"{path}: {name}: strings are variable-length"
        for d in dims:
            assert d.isdigit() or d in counts, \
                f"{path}: {name}{dims}: a dimension is a number or a count field n_* declared before it"
        if name.startswith("n_") and not dims and tname.startswith("int"):
            counts.add(name)
        assert comment, f"{path}: field {name} has no comment"
        if tname != "boolean":
            assert re.search(r"\[[^\]]+\]", comment), f"{path}: field {name}: comment names no [unit]"


def test_channels_cover_every_type(build):
    from mic_sffr.telemetry import telemetry_types as tt

    chans = tt.channels()
    assert set(cls.__name__ for cls in chans.values()) == set(tt.types()), \
        "every type in lcm_types/ is published on some channel of channels.txt"
    assert {p.stem for p in LCM_FILES} == set(tt.types())


def test_python_round_trip_every_field(build):
    """decode(encode(m)) == m field by field, with every field set to a
    distinct value; fingerprints are distinct (lcm-spy's lookup key)."""
    from mic_sffr.telemetry import telemetry_types as tt

    fps = set()
    for name, cls in tt.types().items():
        m = tt.sample_message(cls, seed=5)
        back = cls.decode(m.encode())
        for f in cls.__slots__:
            np.testing.assert_array_equal(np.asarray(getattr(back, f)), np.asarray(getattr(m, f)), err_msg=f"{name}.{f}")
        fps.add(cls._get_packed_fingerprint())
    assert len(fps) == len(tt.types())


def test_lcm_modes_are_the_dbc_node_states():
    """controller_status_t MODE_* carry the numbers of the DBC's NodeState table (SYNC Mode,
    heartbeat State, node_health_t.state): one numbering, read from the DBC with cantools."""
    from mic_sffr.telemetry import telemetry_types as tt

    cls = tt.types()["controller_status_t"]
    lcm_modes = {n[len("MODE_"):]: getattr(cls, n) for n in dir(cls) if n.startswith("MODE_")}
    assert lcm_modes == tt.node_states()


def test_generated_types_import_once_across_threads(build):
    """Threads that ask for the generated types at the same time all get every type: the
    package is registered before it runs (for its relative imports), and a second thread used
    to take it half-imported and find no types (seen from the campaign's thread executor)."""
    import subprocess
    import sys

    code = """
import threading
from mic_sffr.telemetry import telemetry_types as tt
n = 8
bar = threading.Barrier(n)
got = []
def ask():
    bar.wait()
    try:
        got.append(len(tt.channels()))
    except Exception as e:
        got.append(repr(e))
ts = [threading.Thread(target=ask) for _ in range(n)]
[t.start() for t in ts]
[t.join() for t in ts]
print(got)
assert len(set(got)) == 1 and isinstance(got[0], int) and got[0] > 0, got
"""
    for _ in range(5):     # a fresh interpreter each time: the import happens once per process
        r = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True)
        assert r.returncode == 0, r.stdout + r.stderr
