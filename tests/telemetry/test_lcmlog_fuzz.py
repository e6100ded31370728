"""The LCM log reader (mic_sffr/telemetry/lcmlog.py) on hostile bytes: the fuzz_lcmlog corpus and
its crash reproducers replayed, and a short atheris run (the `make test` smoke of
`make fuzz`'s Python target).

Property (mic_sffr/fuzz/fuzz_lcmlog.py): ``lcmlog.read`` returns a Log or raises
ValueError, in strict mode and not; it never raises anything else, so that
``python -m mic_sffr.telemetry.lcmlog`` always ends with a message naming the file."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from .telemetry_helpers import REPO

FUZZ = REPO / "firmware" / "fuzz"
INPUTS = sorted((FUZZ / "corpus" / "fuzz_lcmlog").glob("*")) + sorted((FUZZ / "regressions" / "fuzz_lcmlog").glob("*"))


@pytest.mark.parametrize("path", INPUTS, ids=[f"{p.parent.parent.name}/{p.name}" for p in INPUTS])
def test_reader_returns_a_log_or_a_value_error(build, path):
    from mic_sffr.telemetry import lcmlog

    for strict in (False, True):
        try:
            log = lcmlog.read(path, strict=strict)
        except ValueError as e:
            assert str(path) in str(e), f"the error must name the file: {e}"
        else:
            assert all(c.n == len(c.log_utime) for c in log.channels.values())


def test_payload_cut_short_is_undecodable_not_a_crash(build):
    """Regression (fuzz_lcmlog finding, 2026-12-17): an event whose fingerprint is one of ours
    but whose payload is shorter than its type raised struct.error out of the reader. It is
    counted as undecodable (and is an error naming file and event in strict mode)."""
    from mic_sffr.telemetry import lcmlog

    p = FUZZ / "regressions" / "fuzz_lcmlog" / "known_type_payload_cut_short"
    log = lcmlog.read(p)
    # event 1 (NOT_OURS): a known fingerprint, 15 bytes of payload. (Event 0 carries
    # controller_status_t's fingerprint of the finding's day: it decodes only while that type is
    # unchanged, and is undecodable, not a crash, since the governor fields were added.)
    assert log.undecodable.get("NOT_OURS") == 1, log.undecodable
    with pytest.raises(ValueError, match=r"event \d+"):
        lcmlog.read(p, strict=True)


def test_atheris_smoke(build, tmp_path):
    """A few thousand atheris executions from the committed corpus: no finding (rc 0)."""
    pytest.importorskip("atheris", reason="atheris is pinned in requirements.txt: run make setup")
    runs = 3000
    r = subprocess.run([sys.executable, "-m", "mic_sffr.fuzz.fuzz_lcmlog", str(tmp_path),
                        str(FUZZ / "corpus" / "fuzz_lcmlog"), str(FUZZ / "regressions" / "fuzz_lcmlog"),
                        f"-runs={runs}", "-max_len=2048", f"-artifact_prefix={tmp_path}/", "-timeout=10"],
                       cwd=REPO, capture_output=True, text=True, timeout=300)
    tail = "\n".join(line for line in r.stderr.splitlines() if not line.startswith("INFO: Instrumenting"))[-3000:]
    assert r.returncode == 0, tail
    assert f"Done {runs} runs" in r.stderr, tail
    assert not list(Path(tmp_path).glob("crash-*")), tail
