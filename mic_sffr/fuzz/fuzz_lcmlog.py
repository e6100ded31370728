"""Fuzz target (atheris): the LCM log reader, mic_sffr/telemetry/lcmlog.py, on arbitrary bytes
written as a log file (what a truncated or corrupted telemetry.lcmlog is).

Property: ``lcmlog.read`` either returns a Log or raises one of the errors its
callers handle (ValueError, the only kind lcmlog.main() reports as a clear
message), never another exception, never a crash of the native reader. In
strict mode as well. Run by mic_sffr/fuzz/run.py; by hand:
``python -m mic_sffr.fuzz.fuzz_lcmlog DIR -runs=1000``.
"""
from __future__ import annotations

import os
import sys
import tempfile

import atheris

with atheris.instrument_imports():
    from mic_sffr.telemetry import lcmlog

_FD, _PATH = tempfile.mkstemp(prefix="fuzz_lcmlog_", suffix=".lcmlog")
os.close(_FD)


def one_input(data: bytes) -> None:
    with open(_PATH, "wb") as f:
        f.write(data)
    for strict in (False, True):
        try:
            lcmlog.read(_PATH, strict=strict)
        except ValueError:
            pass


def main() -> None:
    atheris.Setup(sys.argv, one_input)
    try:
        atheris.Fuzz()
    finally:
        os.unlink(_PATH)


if __name__ == "__main__":
    main()
