"""Fixtures of the plant-node tests: a runner for the scenarios of
netns_node.py inside a private network namespace (udp multicast and LCM never leave it)."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

NETNS_SETUP = "ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo"


def _can_unshare() -> str | None:
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return "unshare / ip (util-linux, iproute2) not installed"
    flags = ["-n"] if os.geteuid() == 0 else ["-r", "-n"]
    if subprocess.run(["unshare", *flags, "true"], capture_output=True).returncode != 0:
        return ("cannot create a private network namespace (unshare -n needs root or user "
                "namespaces): the node's bus and LCM traffic is multicast and must stay inside one")
    return None


@pytest.fixture(scope="session")
def node_netns():
    """run(scenario, *args) -> dict: `python -m tests.node.netns_node SCENARIO ARGS` in a netns."""
    why = _can_unshare()
    if why:
        pytest.skip(why)
    flags = ["-n"] if os.geteuid() == 0 else ["-r", "-n"]

    def run(scenario: str, *args: str, timeout: float = 240.0) -> dict:
        cmd = f"{NETNS_SETUP}; exec {sys.executable} -m tests.node.netns_node {scenario} {' '.join(args)}"
        r = subprocess.run(["unshare", *flags, "bash", "-c", cmd], capture_output=True, text=True,
                           timeout=timeout, cwd=REPO)
        lines = [ln for ln in r.stdout.splitlines() if ln.startswith("{")]
        if r.returncode != 0 or not lines:
            raise AssertionError(f"netns_node.py {scenario} failed (rc {r.returncode}):\n"
                                 f"stdout:\n{r.stdout[-3000:]}\nstderr:\n{r.stderr[-3000:]}")
        return json.loads(lines[-1])
    return run
