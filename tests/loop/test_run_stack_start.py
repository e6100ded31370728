"""run_stack's start-up rules (no closed loop is run; each test takes well under a second):
- run folders are unique: two runs started in the same second get two folders;
- a failed start leaves neither an empty run folder nor a stale netns.pid;
- BUS=<name> that is not udp and not vcan* is a real SocketCAN interface of the host: a missing
  one is a start-up error naming it, never a virtual interface created in its place.
"""
from __future__ import annotations

import subprocess

import pytest

from mic_sffr.stack import run_stack
from .conftest import PY, REPO, netns_unavailable


def test_run_folders_started_in_the_same_second_are_distinct(tmp_path):
    dirs = [run_stack.new_run_dir(tmp_path, "fig4_mdes_1") for _ in range(3)]
    assert len({d.name for d in dirs}) == 3, dirs
    assert all(d.is_dir() for d in dirs)
    assert all(d.name.startswith("fig4_mdes_1-") for d in dirs)


def test_missing_real_interface_is_an_error_not_a_virtual_one(tmp_path):
    run_dir = tmp_path / "run"
    r = subprocess.run([str(PY), "-m", "mic_sffr.stack.run_stack", "--scenario", "fig4_mdes_1", "--bus", "mic_nosuch0",
                        "--run-dir", str(run_dir), "--duration", "0.1"],
                       cwd=REPO, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert "mic_nosuch0" in r.stderr and "no such network interface" in r.stderr, r.stderr
    assert not run_dir.exists(), "a refused start must not leave a run folder"


def test_failed_start_leaves_no_folder_and_no_stale_pid(tmp_path):
    why = netns_unavailable()
    if why:
        pytest.skip(why)
    run_dir = tmp_path / "run"
    r = subprocess.run([str(PY), "-m", "mic_sffr.stack.run_stack", "--scenario", "fig4_mdes_1", "--bus", "udp",
                        "--run-dir", str(run_dir), "--duration", "0.1", "--controller", str(tmp_path / "none")],
                       cwd=REPO, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert "not found" in r.stderr, r.stderr
    assert not (run_dir / "netns.pid").exists(), "stale netns.pid after a failed start"
    assert not run_dir.exists(), "empty run folder left after a failed start"


def test_a_stack_whose_run_folder_is_outside_runs_is_found_by_join_stack(tmp_path):
    """make monitor / make spy join the newest running stack's network namespace: a stack started
    with RUN_DIR anywhere registers under runs/.live while it runs, and join-stack runs its
    command in that stack's namespace (not the host's); the entry goes with the run."""
    import os
    import time

    why = netns_unavailable()
    if why:
        pytest.skip(why)
    run_dir = tmp_path / "elsewhere"
    p = subprocess.Popen([str(PY), "-m", "mic_sffr.stack.run_stack", "--scenario", "fig4_mdes_1", "--mode", "lockstep",
                          "--bus", "udp", "--run-dir", str(run_dir), "--duration", "20", "--no-plots"],
                         cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        live = None
        t0 = time.monotonic()
        while live is None and time.monotonic() - t0 < 60 and p.poll() is None:
            for f in (run_stack.LIVE_DIR.glob("*") if run_stack.LIVE_DIR.is_dir() else []):
                if f.read_text().strip() == str(run_dir.resolve()):
                    live = f
            time.sleep(0.05)
        assert live is not None, "the running stack did not register under runs/.live"
        ns = os.readlink(f"/proc/{live.name}/ns/net")
        assert ns != os.readlink("/proc/self/ns/net"), "the stack runs in its own namespace"
        r = subprocess.run([str(REPO / "tools" / "join-stack"), "readlink", "/proc/self/ns/net"],
                           capture_output=True, text=True, timeout=30, env=dict(os.environ, MIC_NETNS_PID=""))
        assert r.returncode == 0 and r.stdout.strip() == ns, (r.stdout, r.stderr)
        assert str(run_dir.resolve()) in r.stderr
    finally:
        p.send_signal(__import__("signal").SIGINT)   # Ctrl-C: the stack stops its children and ends
        p.wait(timeout=120)
    assert p.returncode == 130, p.stderr.read()[-2000:]
    assert not live.exists(), "runs/.live keeps a stack that ended"


def test_a_campaign_run_by_name_is_refused_by_name_when_it_has_no_such_run(tmp_path):
    """SCENARIO=CAMPAIGN.toml:RUN (one run of a campaign, the scenario its runner writes): an unknown
    run is a start-up error naming the campaign file and the run, and leaves no run folder."""
    run_dir = tmp_path / "run"
    r = subprocess.run([str(PY), "-m", "mic_sffr.stack.run_stack", "--scenario", "campaigns/paper/trace.toml:no_such_run",
                        "--bus", "udp", "--run-dir", str(run_dir), "--duration", "0.1"],
                       cwd=REPO, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert "campaigns/paper/trace.toml" in r.stderr and "no run 'no_such_run'" in r.stderr, r.stderr
    assert not run_dir.exists(), "a refused start must not leave a run folder"


def test_a_campaign_run_by_name_runs_the_scenario_its_campaign_runs(tmp_path):
    """make run SCENARIO=campaigns/paper/governor.toml:fig4_mdes_1_unsat_gov: the run's folder holds the
    same standalone scenario the campaign runner writes for that run (the base with the keys the
    run sets), and the stack runs it."""
    import tomllib

    from mic_sffr.experiments.campaign import spec

    why = netns_unavailable()
    if why:
        pytest.skip(why)
    run_dir = tmp_path / "run"
    r = subprocess.run([str(PY), "-m", "mic_sffr.stack.run_stack", "--scenario",
                        "campaigns/paper/governor.toml:fig4_mdes_1_unsat_gov", "--mode", "lockstep", "--bus", "udp",
                        "--run-dir", str(run_dir), "--duration", "0.5", "--no-plots"],
                       cwd=REPO, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, (r.stdout[-2000:], r.stderr[-2000:])
    want = spec.write_run_scenario(REPO / "campaigns" / "paper" / "governor.toml", "fig4_mdes_1_unsat_gov",
                                   tmp_path / "want.toml")
    assert tomllib.loads((run_dir / "scenario.toml").read_text()) == tomllib.loads(want.read_text())
    assert tomllib.loads(want.read_text())["controller"]["authority_governor"] is True
