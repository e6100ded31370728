"""`make campaign-cluster`: a campaign on a real multi-process Dask cluster on this machine.

    python -m mic_sffr.experiments.campaign.cluster CAMPAIGN [--workers 2] [--worker-repo PATH] [--port 8786]
                                     [options of python -m mic_sffr.experiments.campaign: --only, --again]

Starts a Dask scheduler (``distributed.cli.dask_scheduler``) and N workers
(``distributed.cli.dask_worker``, one single-threaded process each) as separate processes, all
in one private network namespace on its loopback (tools/netns-run: no packet leaves the host),
then runs ``python -m mic_sffr.experiments.campaign CAMPAIGN --executor tcp://127.0.0.1:PORT`` against them from
this clone, and stops the workers and the scheduler (SIGTERM, by PID) when it ends.

The workers run from ``--worker-repo`` (default: this clone): their current folder and
``PYTHONPATH`` are that clone, and they use its ``.venv`` when it has one. So a worker executes
the task from its own clone, at another path, as a worker on another machine would: each run's
folder and build folder are relative to the repository (mic_sffr/experiments/campaign/runner.py ``rel`` /
``here``) and resolve against the worker's clone; the results come back through Dask into this
clone's campaign folder; the logs stay in the worker's. Scheduler and worker logs:
``<campaign folder>/cluster/``. Exit: the campaign's (0 all ok, 1 a run failed, 130
interrupted), 2 when the cluster does not come up, naming which process and its log.
"""
from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from . import spec as cs

REPO = cs.REPO
UP_TIMEOUT_S = 60.0


def _python(repo: Path) -> str:
    py = repo / ".venv" / "bin" / "python"
    return str(py if py.exists() else sys.executable)


def _wait_port(port: int, proc: subprocess.Popen, timeout: float) -> bool:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end and proc.poll() is None:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                return True
        except OSError:
            time.sleep(0.1)
    return False


def _wait_log(path: Path, needle: str, proc: subprocess.Popen, timeout: float) -> bool:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end and proc.poll() is None:
        if path.exists() and needle in path.read_text(errors="replace"):
            return True
        time.sleep(0.1)
    return False


def _stop(procs: list[subprocess.Popen]) -> None:
    for p in reversed(procs):
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    for p in reversed(procs):
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mic_sffr.experiments.campaign.cluster", description=__doc__.splitlines()[0])
    ap.add_argument("campaign", type=Path)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--worker-repo", type=Path, default=REPO, help="the clone the workers run from (default: this one)")
    ap.add_argument("--port", type=int, default=8786)
    ap.add_argument("--out", type=Path, default=REPO / "runs" / "campaigns")
    a, rest = ap.parse_known_args(argv)       # the rest: options of python -m mic_sffr.experiments.campaign (--only, --again)
    if a.workers < 1:
        ap.error("--workers must be >= 1")
    wrepo = a.worker_repo.resolve()
    if not (wrepo / "mic_sffr" / "experiments" / "campaign" / "runner.py").is_file():
        print(f"campaign-cluster: {wrepo}: not a clone of this repository (no mic_sffr/experiments/campaign/runner.py)", file=sys.stderr)
        return 2
    if os.environ.get("MIC_NETNS") != "1":   # into a private namespace first: the cluster is on its loopback only
        return subprocess.call([str(REPO / "tools" / "netns-run"), sys.executable, "-m", "mic_sffr.experiments.campaign.cluster",
                                *(argv if argv is not None else sys.argv[1:])], cwd=REPO)
    try:
        c = cs.load(a.campaign)
    except cs.CampaignError as e:
        print(f"campaign-cluster: {e}", file=sys.stderr)
        return 2
    logs = a.out / c.name / "cluster"
    logs.mkdir(parents=True, exist_ok=True)
    addr = f"tcp://127.0.0.1:{a.port}"
    wenv = {k: v for k, v in os.environ.items() if k != "MIC_BUILD_DIR"}   # the task's build folder, in its clone
    wenv["PYTHONPATH"] = str(wrepo)
    procs: list[subprocess.Popen] = []
    try:
        with open(logs / "scheduler.log", "w") as f:
            procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                                           "--port", str(a.port), "--no-dashboard"], stdout=f, stderr=subprocess.STDOUT,
                                          cwd=logs))
        if not _wait_port(a.port, procs[0], UP_TIMEOUT_S):
            print(f"campaign-cluster: the scheduler did not listen on {addr} within {UP_TIMEOUT_S:g} s "
                  f"(exit {procs[0].poll()}; {logs / 'scheduler.log'})", file=sys.stderr)
            return 2
        for k in range(a.workers):
            log = logs / f"worker{k}.log"
            with open(log, "w") as f:
                procs.append(subprocess.Popen(
                    [_python(wrepo), "-m", "distributed.cli.dask_worker", addr, "--nthreads", "1", "--nworkers", "1",
                     "--name", f"worker{k}", "--no-dashboard", "--local-directory", str(logs / f"worker{k}-space")],
                    stdout=f, stderr=subprocess.STDOUT, cwd=wrepo, env=wenv))
        for k, p in enumerate(procs[1:]):
            if not _wait_log(logs / f"worker{k}.log", "Registered to", p, UP_TIMEOUT_S):
                print(f"campaign-cluster: worker {k} did not register with {addr} within {UP_TIMEOUT_S:g} s "
                      f"(exit {p.poll()}; {logs / f'worker{k}.log'})", file=sys.stderr)
                return 2
        print(f"campaign-cluster: scheduler {addr} and {a.workers} workers from {wrepo} (logs {logs})",
              file=sys.stderr, flush=True)
        client = subprocess.Popen([sys.executable, "-m", "mic_sffr.experiments.campaign", str(a.campaign), "--out", str(a.out),
                                   "--executor", addr, *rest], cwd=REPO)
        try:
            return client.wait()
        except KeyboardInterrupt:
            client.send_signal(signal.SIGINT)
            return client.wait()
    finally:
        _stop(procs)


if __name__ == "__main__":
    sys.exit(main())
