"""mic_sffr/bench/cyclictest.py: parsing of cyclictest's histogram/summary into jitter.py's
statistics, and the SCHED_FIFO -> SCHED_OTHER fallback."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from mic_sffr.bench import cyclictest as ct
from mic_sffr.bench import jitter

SAMPLE = """# /dev/cpu_dma_latency set to 0us
# Histogram
000000 000000
000001 000000
000002 000005
000003 000090
000004 000004
000005 000000
# Total: 000000100
# Min Latencies: 00002
# Avg Latencies: 00003
# Max Latencies: 00004
# Histogram Overflows: 00001
# Histogram Overflow at cycle number:
# Thread 0: 00042
"""


def test_parse_output_reads_bins_and_summary():
    p = ct.parse_output(SAMPLE)
    assert p["bins"] == {2: 5, 3: 90, 4: 4}
    assert (p["total"], p["min_us"], p["max_us"], p["overflows"]) == (100, 2, 4, 1)


def test_parse_output_without_histogram_is_an_error():
    with pytest.raises(ct.CyclictestError):
        ct.parse_output("T: 0 ( 1) P:80 I:1000 C: 10 Min: 2 Act: 3 Avg: 3 Max: 4\n")


def test_hist_summary_matches_jitter_summary_on_integer_samples():
    """Same definition as jitter.summary ('higher' percentiles): on integer-us samples the
    histogram statistics equal the raw-sample statistics (median of an odd count)."""
    rng = np.random.default_rng(3)
    us = rng.integers(2, 60, 10001)
    bins = {int(k): int(c) for k, c in zip(*np.unique(us, return_counts=True))}
    h = ct.hist_summary(bins)
    r = jitter.summary(us * 1000)
    for k in ("median", "p99", "p999", "max", "min", "count"):
        assert h[k] == pytest.approx(r[k]), k


def test_hist_summary_overflow_beyond_range():
    """1 overflow of 100: p99.9 needs the 100th sample, which is beyond the histogram."""
    h = ct.hist_summary({2: 5, 3: 90, 4: 4}, overflows=1, max_us=12000)
    assert h["count"] == 100 and h["median"] == 3.0 and h["p99"] == 4.0
    assert h["p999"] is None and h["p999_beyond_hist"] and h["max"] == 12000.0


FAKE = r"""#!/bin/sh
# fake cyclictest: refuses any -p > 0 like a process without CAP_SYS_NICE
prio=0
while [ $# -gt 0 ]; do [ "$1" = "-p" ] && prio=$2; shift; done
if [ "$prio" -gt 0 ]; then echo "Unable to change scheduling policy!" >&2; exit 1; fi
cat <<'X'
""" + SAMPLE + "X\n"


def test_fallback_to_sched_other_is_reported(tmp_path):
    exe = tmp_path / "cyclictest"
    exe.write_text(FAKE)
    exe.chmod(0o755)
    r = ct.run(priority=80, period_us=1000, duration_s=0.1, hist_us=100, exe=str(exe))
    assert r["policy"] == "SCHED_OTHER" and r["priority"] == 0 and r["requested_priority"] == 80
    assert "Unable to change scheduling policy" in r["fallback_reason"]
    assert " -p 0 " in r["command"] and r["tool"] == "cyclictest"
    assert r["lateness"]["median"] == 3.0


@pytest.mark.skipif(shutil.which("cyclictest") is None, reason="rt-tests not installed")
def test_real_cyclictest_short_run():
    """0.2 s at 1 kHz: 200 samples, lateness >= 0, the requested period in the command."""
    r = ct.run(priority=80, period_us=1000, duration_s=0.2, hist_us=2000)
    assert r["lateness"]["count"] == 200
    assert r["lateness"]["min"] >= 0
    assert "-i 1000" in r["command"] and r["policy"] in ("SCHED_FIFO", "SCHED_OTHER")
    assert (r["policy"] == "SCHED_FIFO") == (r["fallback_reason"] is None)


@pytest.mark.skipif(os.geteuid() != 0 or shutil.which("setpriv") is None or shutil.which("cyclictest") is None,
                    reason="needs root and setpriv to drop CAP_SYS_NICE for the real cyclictest")
def test_real_refusal_without_cap_sys_nice(tmp_path):
    """Without CAP_SYS_NICE and with RLIMIT_RTPRIO 0 the kernel refuses SCHED_FIFO; the tool
    falls back to SCHED_OTHER and says so (result and stderr). rt-tests 2.40 refuses even
    -p 0 (its main thread asks for SCHED_FIFO 1), so the measurement is python-abs-sleep's."""
    code = ("import json; from mic_sffr.bench import cyclictest as ct; "
            "print(json.dumps(ct.run(80, 1000, 0.1, 500)))")
    p = subprocess.run(["setpriv", "--bounding-set=-sys_nice", "--inh-caps=-sys_nice",
                        "bash", "-c", 'ulimit -r 0; exec "$1" -c "$2"', "_", sys.executable, code],
                       capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    import json
    r = json.loads(p.stdout.strip().splitlines()[-1])
    assert r["policy"] == "SCHED_OTHER" and r["fallback_reason"]
    assert "falling back" in p.stderr
    assert r["tool"] in ("cyclictest", "python-abs-sleep")
    assert r["lateness"]["count"] == 100 and r["lateness"]["min"] >= 0


def test_python_abs_sleep_measures_on_the_absolute_grid():
    """The fallback loop: n samples, non-negative lateness, and no accumulation (the mean of
    the last quarter is not far above the first quarter's on an idle machine: bounded by one
    period, whereas a relative sleep would add every sample's lateness to the next)."""
    late = ct.python_abs_sleep(1000, 400)
    assert late.size == 400 and late.min() >= 0
    assert late[-100:].mean() < late[:100].mean() + 1_000_000
