"""Constants of the telemetry tests."""
from __future__ import annotations

import sys
from pathlib import Path

from mic_sffr.telemetry.telemetry_types import DEFAULT_URL

REPO = Path(__file__).resolve().parents[2]
PY = sys.executable
URL = DEFAULT_URL  # lcm_types/channels.txt (ttl=0)
NETNS_SETUP = "set -e; ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo;"
