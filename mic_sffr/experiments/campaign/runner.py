"""Run a campaign's runs on an executor, skip the finished ones, collect one table.

Each run is one `mic_sffr/stack/run_stack.py --mode lockstep` over udp, which makes its own private
network namespace (runs cannot hear each other), on the run's resolved scenario file. The
task (``run_one``) is a plain function of a dict, so the same task runs on:

- the local executor (default): ``concurrent.futures`` with one run per core (each run is a
  pair of processes that take turns, about one core);
- a Dask cluster: ``DASK_SCHEDULER=tcp://host:8786`` (``distributed.Client``), or
  ``--dask local:N`` (a ``distributed.LocalCluster`` of N single-threaded worker processes).
  A worker needs a clone of this repository at the same commit, built (``make build``), at any
  path, and runs the task from its own clone: a task's run folder and build folder are relative
  to the repository (``runs/campaigns/NAME/runs/rNNNN``, ``build/firmware``) when the campaign's
  folder is inside it, and each clone resolves them against itself (docs: campaigns/README.md,
  "On a Dask cluster"). The table and each run's result come back through Dask and are written
  into the client's run folders too; the logs stay on the worker.

Layout: runs/campaigns/NAME/{campaign.toml, results.csv, results.json, report.md, *.png} and
runs/NAME/runs/RUN/{scenario.toml, result.json, run.json, ...}, RUN the run's name or rNNNN;
result.json's "run" is the run's record (spec.RunSpec.record: campaign, name, base scenario,
parameters, labels, seed), what a report reads. A run is finished when its
result.json says ``ok`` for the same run key (scenario, parameters, seed); a re-run skips it.
Ctrl-C stops the campaign: queued runs are cancelled, running ones get SIGINT (run_stack
stops its stack and cleans up) and are not marked finished, so the next run resumes there.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from pathlib import Path

from mic_sffr.stack import stack

from . import spec as cs

REPO = cs.REPO
_LOGS = ("telemetry.lcmlog", "bus.log")

# the running run_stack processes of this (client or worker) process, for Ctrl-C
_children: dict[int, subprocess.Popen] = {}
_children_lock = threading.Lock()
_stopping = threading.Event()      # set by interrupt_children: what ends now is interrupted, not failed


def rel(p: Path) -> str:
    """p relative to the repository when inside it (every clone resolves it against itself: `here`),
    else absolute."""
    p = Path(os.path.abspath(p))         # not resolve(): a build folder may be a link, kept as the link
    try:
        return p.relative_to(REPO).as_posix()
    except ValueError:
        return str(p)


def here(p: str) -> Path:
    """A task's path on this machine: relative ones against this clone of the repository."""
    q = Path(p)
    return q if q.is_absolute() else REPO / q


def run_one(task: dict) -> dict:
    """One campaign run (a picklable task: the local executor's and Dask's). ``task``: run_id,
    key, scenario_toml (text), duration_s, run_dir, keep_logs, build_dir, timeout_s; the two
    folders relative to the repository or absolute (`rel`). Returns the result dict (also written
    to run_dir/result.json), whose run_dir is as the task gave it and whose messages name paths
    relative to the repository, so results from workers in other clones read the same; ``repo``
    says which clone ran it."""
    import tomllib

    from mic_sffr.scenario import scenario as sc

    run_dir = here(task["run_dir"])
    run_dir.mkdir(parents=True, exist_ok=True)
    for stale in ("result.json", "run.json", *_LOGS):
        (run_dir / stale).unlink(missing_ok=True)
    scn_path = run_dir / "scenario.toml"
    scn_path.write_text(task["scenario_toml"])
    t0 = time.monotonic()
    res = dict(run_id=task["run_id"], key=task["key"], status="failed", error=None, metrics=None,
               host=os.uname().nodename, repo=str(REPO), run_dir=task["run_dir"], run=task.get("record"))

    def done(**kw) -> dict:
        if kw.get("error"):
            kw["error"] = kw["error"].replace(f"{REPO}/", "")
        res.update(kw, wall_s=round(time.monotonic() - t0, 3))
        (run_dir / "result.json").write_text(json.dumps(res, indent=1, default=float) + "\n")
        return res

    if _stopping.is_set():
        return done(status="not run", error="interrupted before it started")
    try:
        sc.load(scn_path)
    except sc.ScenarioError as e:
        return done(error=f"scenario: {e}")
    duration = task.get("duration_s") or tomllib.loads(task["scenario_toml"])["scenario"]["duration_s"]
    # Each run in its own private namespace, also when this worker runs inside one (MIC_NETNS=1:
    # make campaign-cluster): two runs sharing one would hear each other's bus and telemetry.
    env = {k: v for k, v in os.environ.items() if k != "MIC_NETNS"}
    p = stack.start(scn_path, log=run_dir / "run_stack.out", build=here(task["build_dir"]), env=env,
                    new_session=True, mode=task.get("mode", "lockstep"), duration=duration, bus=task.get("bus", "udp"),
                    run_dir=run_dir, options=task.get("argv", ()), plots=task.get("plots", False))
    with _children_lock:
        _children[p.pid] = p
    try:
        rc = p.wait(timeout=task.get("timeout_s", 120 + 10 * duration))
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGINT)
        rc = p.wait()
        return done(error=f"run_stack timed out after {task.get('timeout_s')} s")
    finally:
        with _children_lock:
            _children.pop(p.pid, None)
    if _stopping.is_set():
        return done(status="interrupted", error=f"interrupted (run_stack exit {rc})")
    tail = " | ".join((run_dir / "run_stack.out").read_text(errors="replace").strip().splitlines()[-6:])
    rj = run_dir / "run.json"
    if not rj.exists():
        return done(status="interrupted" if rc in (130, -2) else "failed",
                    error=f"run_stack exit {rc}, no run.json: {tail}")
    info = json.loads(rj.read_text())
    if info.get("interrupted"):
        return done(status="interrupted", error="interrupted")
    if rc != 0 and not info.get("controller_summary"):
        return done(error=f"run_stack exit {rc} (exit codes {info.get('exit_codes')}): {tail}")
    try:
        from . import metrics
        m = metrics.extract(run_dir, scn_path) if task.get("measure", True) else None
    except Exception as e:        # a run whose logs cannot be measured is a failed run, named
        return done(error=f"metrics: {type(e).__name__}: {e}")
    if not task.get("keep_logs"):
        for name in _LOGS:
            (run_dir / name).unlink(missing_ok=True)
    return done(status="ok", metrics=m, exit_codes=info.get("exit_codes"), run_stack_rc=rc)


def interruptible() -> None:
    """SIGINT and SIGTERM stop a campaign as Ctrl-C does (running runs stopped, queued ones
    cancelled, exit 130, resumable), also when it was started as a background job of a
    non-interactive shell, which inherits SIGINT ignored (Python then never raises for it)."""
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.default_int_handler)


def interrupt_children() -> int:
    """SIGINT to every running run_stack of this process (each stops its stack and cleans up)."""
    _stopping.set()
    with _children_lock:
        ps = list(_children.values())
    for p in ps:
        try:
            os.killpg(p.pid, signal.SIGINT)
        except ProcessLookupError:
            pass
    return len(ps)


def _interrupt_worker() -> int:      # runs on each Dask worker
    return interrupt_children()


class Progress:
    def __init__(self, total: int, skipped: int, out=sys.stderr):
        self.total, self.skipped, self.out = total, skipped, out
        self.done = self.failed = 0
        self.t0 = time.monotonic()

    def update(self, res: dict) -> None:
        if res["status"] == "ok":
            self.done += 1
        else:
            self.failed += 1
        n = self.done + self.failed
        todo = self.total - self.skipped - n
        el = time.monotonic() - self.t0
        eta = el / n * todo if n else float("nan")
        err = f": {str(res.get('error'))[:120]}" if res["status"] != "ok" else ""
        print(f"campaign: {self.skipped + n}/{self.total} runs (done {self.done}, failed {self.failed}, "
              f"skipped {self.skipped}), elapsed {el:.0f} s, ETA {eta:.0f} s  ({res['run_id']} {res['status']}{err})",
              file=self.out, flush=True)


def _local(tasks: list[dict], workers: int, progress: Progress) -> tuple[list[dict], bool]:
    results, interrupted = [], False
    ex = ThreadPoolExecutor(max_workers=workers)
    futs = {ex.submit(run_one, t) for t in tasks}
    try:
        while futs:
            fin, futs = wait(futs, return_when=FIRST_COMPLETED)
            for f in fin:
                r = f.result()
                results.append(r)
                progress.update(r)
    except KeyboardInterrupt:
        interrupted = True
        for f in futs:
            f.cancel()
        n = interrupt_children()
        print(f"campaign: interrupted: {n} running run(s) stopped, queued ones cancelled", file=sys.stderr, flush=True)
        for f in futs:
            if not f.cancelled():
                try:
                    results.append(f.result())
                except Exception:
                    pass
    finally:
        ex.shutdown(wait=True, cancel_futures=True)
    return results, interrupted


def _keep_here(res: dict, task: dict) -> None:
    """A result that came back from a Dask worker, kept in this clone's run folder too (with the
    run's scenario file, for its replay command): a worker in another clone or on another machine
    wrote its own copy there, and the next campaign here resumes from this one."""
    rd = here(res["run_dir"])
    rd.mkdir(parents=True, exist_ok=True)
    if not (rd / "scenario.toml").exists():
        (rd / "scenario.toml").write_text(task["scenario_toml"])
    (rd / "result.json").write_text(json.dumps(res, indent=1, default=float) + "\n")


def _dask(tasks: list[dict], address: str, progress: Progress) -> tuple[list[dict], bool]:
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    if address.startswith("local:"):
        n = int(address.split(":", 1)[1])
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                               host="127.0.0.1", silence_logs=40)
        client = Client(cluster)
    else:
        client = Client(address)
    results, interrupted = [], False
    try:
        futs = [client.submit(run_one, t, key=f"{t['campaign']}-{t['run_id']}-{t['key']}", pure=False) for t in tasks]
        by_id = {t["run_id"]: t for t in tasks}
        try:
            for f in as_completed(futs):
                r = f.result()
                _keep_here(r, by_id[r["run_id"]])
                results.append(r)
                progress.update(r)
        except KeyboardInterrupt:
            interrupted = True
            client.cancel(futs)
            client.run(_interrupt_worker)
            print("campaign: interrupted: the cluster's running runs stopped, queued ones cancelled",
                  file=sys.stderr, flush=True)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return results, interrupted


def remeasure(res: dict) -> dict | None:
    """A finished run's metrics measured again from its kept logs (after mic_sffr/experiments/campaign/metrics.py
    changed); None when its logs were not kept (the run must run again)."""
    from . import metrics
    rd = here(res["run_dir"])
    if not all((rd / name).exists() for name in ("telemetry.lcmlog", "run.json", "scenario.toml")):
        return None
    res = dict(res, metrics=metrics.extract(rd, rd / "scenario.toml"))
    (rd / "result.json").write_text(json.dumps(res, indent=1, default=float) + "\n")
    return res


def _previous(result_json: Path) -> dict:
    """A run's earlier result.json, {} when it has none or it cannot be read (cut short)."""
    try:
        return json.loads(result_json.read_text()) if result_json.exists() else {}
    except json.JSONDecodeError:
        return {}


def run_and_report(c: cs.Campaign, out_root: Path, build_dir: Path, **kw) -> tuple[dict, Path]:
    """run_campaign, then the campaign's own table and report (report.write_report) with what
    this invocation did (runs made, wall time, executor, interrupted): (run_campaign's result,
    the report's path). ``kw``: run_campaign's options."""
    from . import report

    t0 = time.monotonic()
    res = run_campaign(c, out_root, build_dir, **kw)
    info = dict(ran=res["ran"], wall_s=time.monotonic() - t0, executor=kw.get("executor", "local"),
                interrupted=res["interrupted"])
    return res, report.write_report(res["out"], c, res["results"], info)


def replay(r: cs.RunSpec, c: cs.Campaign, rd: Path) -> str:
    """The command that makes run ``r`` again from its folder's scenario file, relative to the
    repository: make run, or run_stack itself for a run with run options."""
    scn = rel(rd / "scenario.toml")
    if not r.argv():
        return f"make run SCENARIO={scn} MODE={c.mode}" + (f" DURATION={c.duration_s:g}" if c.duration_s else "")
    import shlex
    return (f"python -m mic_sffr.stack.run_stack --scenario {scn} --mode {c.mode}"
            + (f" --duration {c.duration_s:g}" if c.duration_s else "") + " " + shlex.join(r.argv()))


def run_campaign(c: cs.Campaign, out_root: Path, build_dir: Path, executor: str = "local",
                 workers: int | None = None, only: list[int] | None = None, again: bool = False,
                 bus: str = "udp", timeout_s: float | None = None, measure: bool = True,
                 reuse: bool = True) -> dict:
    """Run (or resume) a campaign; returns dict(results=[...], interrupted=bool, out=Path).
    executor: 'local', 'serial', 'local:N' (Dask LocalCluster) or a Dask scheduler address.
    again: every finished run is measured again from its kept logs, or run again without them.
    only: run these run numbers, again if they finished before (asked for by number: never a
    silent reuse); every other run of the grid keeps its earlier result, or is "not run", so the
    report still covers the whole campaign and says what it lacks. bus: run_stack's --bus; udp
    and vcan give each run its own bus in its own namespace, so runs go side by side; a real
    interface (can0) is one bus for all: one run at a time, as two on it would hear each other.
    A real-time campaign (mode "realtime") runs one run at a time, on the local executor only.
    timeout_s: each run's limit (default 120 s + 10 x its duration). measure: the metrics of
    mic_sffr/experiments/campaign/metrics.py per run (the paper's claims); off for a caller that measures its own.
    reuse: keep finished runs of the same key (resume); False runs every run again."""
    import tomli_w

    out = out_root / c.name
    (out / "runs").mkdir(parents=True, exist_ok=True)
    (out / "campaign.toml").write_text(c.path.read_text())
    runs = cs.expand(c)
    if only is not None:
        unknown = sorted(set(only) - {r.index for r in runs})
        if unknown:
            raise cs.CampaignError(f"{c.path}: --only {', '.join(map(str, unknown))}: no such run "
                                   f"(the campaign has runs 0..{len(runs) - 1})")
    tasks, finished, skipped = [], [], []
    for r in runs:
        rd = out / "runs" / r.run_id
        prev = rd / "result.json"
        selected = only is None or r.index in only
        if not selected:
            pr = _previous(prev)
            if pr.get("status") in ("ok", "failed") and pr.get("key") == r.key():
                finished.append(pr)   # its earlier result, whatever it was
            else:
                skipped.append(r.run_id)
            continue
        if only is None and reuse:
            pr = _previous(prev)
            if pr.get("status") == "ok" and pr.get("key") == r.key():
                pr = remeasure(dict(pr, run_dir=rel(rd))) if again else pr
                if pr is not None:
                    finished.append(pr)
                    continue
        data = cs.resolved_scenario(r, c)
        text = (f"# campaign {c.name}, run {r.index} (key {r.key()}, seed {r.seed}): standalone, replay with\n"
                f"# {replay(r, c, rd)}\n" + tomli_w.dumps(data))
        tasks.append(dict(campaign=c.name, run_id=r.run_id, key=r.key(), record=r.record(c), scenario_toml=text,
                          duration_s=c.duration_s, mode=c.mode, argv=r.argv(), measure=measure, plots=c.plots,
                          run_dir=rel(rd), keep_logs=c.keep_logs, build_dir=rel(build_dir), bus=bus,
                          timeout_s=timeout_s or 120 + 10 * (c.duration_s or 20.0)))
    progress = Progress(len(runs) - len(skipped), len(finished))
    if only is not None:
        print(f"campaign {c.name}: --only: {len(tasks)} run(s) asked for, run again if they finished before; "
              f"{len(skipped)} other run(s) have no result and stay 'not run'", file=sys.stderr, flush=True)
    print(f"campaign {c.name}: {len(runs)} runs, {len(finished)} finished before, {len(tasks)} to run on "
          f"{executor if executor != 'local' else f'local ({workers or os.cpu_count()} at a time)'}",
          file=sys.stderr, flush=True)
    t0 = time.monotonic()
    if not tasks:
        new, interrupted = [], False
    elif c.mode == "realtime" and executor not in ("local", "serial"):
        raise cs.CampaignError(f"{c.path}: campaign.mode realtime: runs on the local executor only "
                               f"(one at a time: its timing is what it measures), not {executor}")
    elif executor in ("local", "serial"):
        shared = c.mode == "realtime" or not (bus in ("auto", "udp") or bus.startswith(("udp:", "vcan")))
        new, interrupted = _local(tasks, 1 if executor == "serial" or shared else (workers or os.cpu_count() or 1), progress)
    else:
        new, interrupted = _dask(tasks, executor, progress)
    wall = time.monotonic() - t0
    by_id = {r["run_id"]: r for r in finished + new}
    results = []
    for r in runs:
        res = by_id.get(r.run_id)
        if res is None:
            why = "not asked for (--only) and no earlier result" if r.run_id in skipped else "interrupted before it started"
            res = dict(run_id=r.run_id, key=r.key(), status="not run", error=why)
        res = dict(res, index=r.index, scenario=r.scenario, params=r.params, seed=r.seed, labels=r.labels,
                   run=r.record(c),
                   replay=replay(r, c, out / "runs" / r.run_id))
        results.append(res)
    return dict(results=results, interrupted=interrupted, out=out, wall_s=wall, ran=len(new))
