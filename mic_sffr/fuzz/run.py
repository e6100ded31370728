"""`make fuzz` and the fuzz smoke of `make test`: build the libFuzzer targets with
clang-14 (build/fuzz, -fsanitize=fuzzer,address,undefined), run each one, write
runs/fuzz/report.md.

    python -m mic_sffr.fuzz.run                    # each target to 1e7 runs, 900 s cap each (make fuzz: 6000 s)
    python -m mic_sffr.fuzz.run --smoke 3          # each target for 3 s (make test)
    python -m mic_sffr.fuzz.run --only fuzz_scenario --runs 1000000 --seconds 120

Each C++ target starts from its committed seed corpus (firmware/fuzz/corpus/T)
plus the crash reproducers (firmware/fuzz/regressions/T) and grows a working
corpus under runs/fuzz/corpus/T (not committed). A finding (crash, sanitizer
report, leak, timeout) leaves its input in runs/fuzz/crashes/T/ and fails the
run: copy it into firmware/fuzz/regressions/T/ with the fix, so that ctest's
fuzz_replay.T keeps it as a regression test. The Python target (the LCM log
reader, mic_sffr/fuzz/fuzz_lcmlog.py) runs under atheris the same way.
Exit 0 only when every target ran without a finding (and, outside --smoke,
reached its run count).
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FUZZ_SRC = ROOT / "firmware" / "fuzz"
CPP_TARGETS = ("fuzz_msgpack_wire", "fuzz_codec_e2e", "fuzz_frames", "fuzz_scenario")
PY_TARGETS = ("fuzz_lcmlog",)
# max_len per target: a datagram / frame stream is short; a scenario file is a few kB.
MAX_LEN = {"fuzz_msgpack_wire": 512, "fuzz_codec_e2e": 1024, "fuzz_frames": 1024,
           "fuzz_scenario": 4096, "fuzz_lcmlog": 2048}


def have_clang() -> str | None:
    for cc in ("clang++-14", "clang++"):
        if shutil.which(cc):
            return cc
    return None


def build(build_dir: Path, py: str, jobs: int) -> None:
    cxx = have_clang()
    cc = cxx.replace("clang++", "clang")
    cfg = ["cmake", "-S", str(ROOT), "-B", str(build_dir), "-G", "Ninja",
           "-DCMAKE_BUILD_TYPE=RelWithDebInfo", f"-DCMAKE_C_COMPILER={cc}", f"-DCMAKE_CXX_COMPILER={cxx}",
           "-DMIC_FUZZ=ON", f"-DPython3_EXECUTABLE={py}"]
    subprocess.run(cfg, check=True, stdout=subprocess.DEVNULL)
    subprocess.run(["cmake", "--build", str(build_dir), "-j", str(jobs), "--target", *CPP_TARGETS], check=True)


STAT = re.compile(r"stat::(\w+):\s+(\d+)")


def run_cpp(t: str, binary: Path, out: Path, runs: int, seconds: float) -> dict:
    corpus = out / "corpus" / t
    crashes = out / "crashes" / t
    corpus.mkdir(parents=True, exist_ok=True)
    crashes.mkdir(parents=True, exist_ok=True)
    seeds = [FUZZ_SRC / "corpus" / t]
    if (FUZZ_SRC / "regressions" / t).is_dir():
        seeds.append(FUZZ_SRC / "regressions" / t)
    cmd = [str(binary), str(corpus), *map(str, seeds), f"-runs={runs}", f"-max_total_time={int(seconds)}",
           f"-max_len={MAX_LEN[t]}", "-print_final_stats=1", f"-artifact_prefix={crashes}/",
           "-timeout=10", "-rss_limit_mb=2048"]
    env = dict(os.environ, UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1",
               ASAN_OPTIONS="detect_leaks=1")
    t0 = time.monotonic()
    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.monotonic() - t0
    stats = {k: int(v) for k, v in STAT.findall(p.stderr)}
    (out / f"{t}.log").write_text(p.stderr[-200000:])
    found = sorted(x.name for x in crashes.iterdir())
    return dict(target=t, rc=p.returncode, execs=stats.get("number_of_executed_units", 0),
                rate=stats.get("average_exec_per_sec", 0), wall=wall, findings=found,
                corpus=len(list(corpus.iterdir())), cov=cov_of(p.stderr))


def cov_of(log: str) -> str:
    m = re.findall(r"cov: (\d+) ft: (\d+)", log)
    return f"cov {m[-1][0]}, ft {m[-1][1]}" if m else "-"


def run_py(t: str, py: str, out: Path, runs: int, seconds: float) -> dict:
    crashes = out / "crashes" / t
    corpus = out / "corpus" / t
    crashes.mkdir(parents=True, exist_ok=True)
    corpus.mkdir(parents=True, exist_ok=True)
    seeds = [FUZZ_SRC / "corpus" / t]
    if (FUZZ_SRC / "regressions" / t).is_dir():
        seeds.append(FUZZ_SRC / "regressions" / t)
    cmd = [py, "-m", f"mic_sffr.fuzz.{t}", str(corpus), *map(str, seeds), f"-runs={runs}",
           f"-max_total_time={int(seconds)}", f"-max_len={MAX_LEN[t]}", "-print_final_stats=1",
           f"-artifact_prefix={crashes}/", "-timeout=10"]
    t0 = time.monotonic()
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    wall = time.monotonic() - t0
    stats = {k: int(v) for k, v in STAT.findall(p.stderr)}
    (out / f"{t}.log").write_text(p.stderr[-200000:])
    if p.returncode != 0 and "No module named 'atheris'" in p.stderr:
        return dict(target=t, rc=-1, execs=0, rate=0, wall=wall, findings=[], corpus=0, cov="-",
                    skipped="atheris not installed")
    return dict(target=t, rc=p.returncode, execs=stats.get("number_of_executed_units", 0),
                rate=stats.get("average_exec_per_sec", 0), wall=wall,
                findings=sorted(x.name for x in crashes.iterdir()), corpus=len(list(corpus.iterdir())),
                cov=cov_of(p.stderr))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=10_000_000, help="executions per target (default 1e7)")
    ap.add_argument("--seconds", type=float, default=900.0, help="time cap per target (default 900 s)")
    ap.add_argument("--smoke", type=float, metavar="S", help="run each target for S seconds only")
    ap.add_argument("--only", nargs="*", help="targets to run (default all)")
    ap.add_argument("--build-dir", default=str(ROOT / "build" / "fuzz"))
    ap.add_argument("--out", default=str(ROOT / "runs" / "fuzz"))
    ap.add_argument("--jobs", type=int, default=int(os.environ.get("JOBS", os.cpu_count() or 1)))
    a = ap.parse_args(argv)
    py = str(ROOT / ".venv" / "bin" / "python") if (ROOT / ".venv" / "bin" / "python").exists() else sys.executable
    if not have_clang():
        print("fuzz: SKIP: clang++-14 not installed (tools/fuzz/apt-packages.txt)")
        return 0 if a.smoke else 1
    targets = a.only or list(CPP_TARGETS + PY_TARGETS)
    runs, seconds = (a.runs, a.seconds) if a.smoke is None else (2**31 - 1, a.smoke)
    out = Path(a.out) / ("smoke" if a.smoke else "")
    if out.exists():
        shutil.rmtree(out / "crashes", ignore_errors=True)
    out.mkdir(parents=True, exist_ok=True)
    bd = Path(a.build_dir)
    if any(t in CPP_TARGETS for t in targets):
        build(bd, py, a.jobs)
    results = []
    for t in targets:
        r = (run_cpp(t, bd / "fuzz" / t, out, runs, seconds) if t in CPP_TARGETS
             else run_py(t, py, out, runs, seconds))
        results.append(r)
        state = r.get("skipped") or ("FINDING " + ", ".join(r["findings"]) if r["findings"] or r["rc"] else "ok")
        print(f"fuzz: {t:20s} {r['execs']:>10d} runs in {r['wall']:6.1f} s ({r['rate']}/s), {r['cov']}: {state}",
              flush=True)
    lines = ["# Fuzz report", "",
             f"{'smoke, ' + str(a.smoke) + ' s each' if a.smoke else f'target {runs:.0e} runs, cap {seconds:.0f} s each'}; "
             f"clang libFuzzer + ASan + UBSan (C++), atheris (Python). Machine: {os.cpu_count()} cores, shared.", "",
             "| target | executions | exec/s | wall s | coverage | corpus | findings |", "|---|---|---|---|---|---|---|"]
    ok = True
    for r in results:
        bad = bool(r["findings"]) or (r["rc"] not in (0,) and not r.get("skipped"))
        short = a.smoke is None and not r.get("skipped") and r["execs"] < runs
        ok = ok and not bad and not short and not (r.get("skipped") and a.smoke is None)
        lines.append(f"| {r['target']} | {r['execs']} | {r['rate']} | {r['wall']:.0f} | {r['cov']} | {r['corpus']} | "
                     f"{r.get('skipped') or (', '.join(r['findings']) or ('rc ' + str(r['rc']) if r['rc'] else '0'))}"
                     f"{' (below the run target: time cap)' if short else ''} |")
    (out / "report.md").write_text("\n".join(lines) + "\n")
    print(f"fuzz: report {out / 'report.md'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
