"""Where this clone keeps its build: the one rule every Python caller follows (the plant's
native libraries, the generated LCM types, mic_sffr/stack/stack.py's runs, the tests).

``build_dir()``: ``$MIC_BUILD_DIR`` when set, else ``<repo>/build/firmware`` (what ``make build``
writes). No import beyond the standard library, so any module may use it.
"""
from __future__ import annotations

import os
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def build_dir() -> Path:
    """$MIC_BUILD_DIR, else <repo>/build/firmware."""
    return Path(os.environ.get("MIC_BUILD_DIR") or REPO / "build" / "firmware")
