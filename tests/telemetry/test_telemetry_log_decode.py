"""A real LCM log, written by the project's LCM logger (mic_lcm_logger, the
one `make run` uses; lcm-logger's file format; stopped by SIGINT to its PID) while the C++ Publisher (mic_telemetry_bench) and the Python
sample publisher (tests/telemetry/sample_pub.py) send every message type,
decodes completely with the generated Java classes (found by fingerprint as
lcm-spy finds them) and with the generated Python classes (mic_sffr/telemetry/lcmlog.py)."""
from __future__ import annotations

import subprocess

import numpy as np
import pytest

from .telemetry_helpers import PY, REPO, URL

BENCH_CYCLES = 100
SEED = 3


@pytest.fixture(scope="module")
def real_log(build, netns, tmp_path_factory):
    log = tmp_path_factory.mktemp("lcmlog") / "telemetry.lcmlog"
    script = f"""
      '{build}/telemetry/mic_lcm_logger' -f -l '{URL}' '{log}' &
      lp=$!
      # ready when the logger's socket is bound (nothing else binds in this namespace)
      for i in $(seq 200); do ss -Hlun | grep -q ':7667' && break; sleep 0.02; done
      ss -Hlun | grep -q ':7667' || {{ echo 'mic_lcm_logger did not bind' >&2; exit 3; }}
      '{PY}' -m tests.telemetry.sample_pub --url '{URL}' --sample --seed {SEED}
      '{build}/telemetry/mic_telemetry_bench' --url '{URL}' --cycles {BENCH_CYCLES} --rate-hz 2000
      sleep 0.3
      kill -INT $lp
      wait $lp; echo "logger exit $?"
    """
    r = netns(script)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "logger exit 0" in r.stdout, r.stdout + r.stderr
    assert log.stat().st_size > 0
    return log


BURST_CYCLES = 3000


def test_logger_records_every_message_of_a_burst(build, netns, tmp_path):
    """Protocol rule "nothing is silently lost": a burst of 3000 cycles published at 10 kHz
    (two messages per cycle, far faster than the logger's handler keeps up with at first) is
    in the log completely and in order, and the logger's exit summary counts it. (The wheel's
    lcm-logger keeps liblcm's default queue of 30 messages per subscription: in the same burst
    at 50 kHz it recorded 1271 of 5000 status messages on this machine.)"""
    from mic_sffr.telemetry import lcmlog
    from mic_sffr.telemetry import telemetry_types as tt

    log = tmp_path / "burst.lcmlog"
    url = tt.DEFAULT_URL      # make run's URL: its 4 MB socket receive buffer is part of the design
    r = netns(f"""
      '{build}/telemetry/mic_lcm_logger' -l '{url}' '{log}' 2> '{tmp_path}/logger.err' &
      lp=$!
      for i in $(seq 200); do grep -q listening '{tmp_path}/logger.err' && break; sleep 0.02; done
      '{build}/telemetry/mic_telemetry_bench' --url '{url}' --cycles {BURST_CYCLES} --rate-hz 10000
      sleep 0.5
      kill -INT $lp
      wait $lp; echo "logger exit $?"
      grep Udp: /proc/net/snmp    # RcvbufErrors: datagrams the kernel dropped before LCM read them
    """)
    err = (tmp_path / "logger.err").read_text()
    assert "logger exit 0" in r.stdout, r.stdout + r.stderr + err
    got = lcmlog.read(log, strict=True)
    for ch in ("MIC_CONTROLLER_STATUS", "MIC_TASK_TIMING"):
        np.testing.assert_array_equal(got[ch]["cycle"], np.arange(BURST_CYCLES), err_msg=ch + "\n" + r.stdout)
        assert f"{ch}" in err and f" {BURST_CYCLES}" in err.split(ch, 1)[1].splitlines()[0], err
    total = sum(c.n for c in got.channels.values())
    assert f"mic_lcm_logger: {total} events" in err, err


def test_logger_refuses_to_overwrite_and_names_the_file(build, tmp_path):
    """Bad input: an existing FILE without -f (exit 1) or an unknown option (exit 2) is an
    error naming it."""
    p = tmp_path / "exists.lcmlog"
    p.write_bytes(b"")
    r = subprocess.run([str(build / "telemetry" / "mic_lcm_logger"), str(p)], capture_output=True, text=True)
    assert r.returncode == 1 and str(p) in r.stderr and "-f" in r.stderr
    r = subprocess.run([str(build / "telemetry" / "mic_lcm_logger"), "-x"], capture_output=True, text=True)
    assert r.returncode == 2 and "-x" in r.stderr


def _expected_counts():
    from mic_sffr.telemetry import telemetry_types as tt

    counts = {ch: 1 for ch in tt.channels()}  # the Python sample: one per channel
    counts["MIC_CONTROLLER_STATUS"] += BENCH_CYCLES
    counts["MIC_TASK_TIMING"] += BENCH_CYCLES
    counts["MIC_HEALTH_CONTROLLER"] += 2  # the bench's first and last health
    return counts


def test_java_decodes_every_event(real_log, build, wheel, tmp_path):
    """No event is undecodable for lcm-spy's fingerprint lookup; each is of its
    channel's type and re-encodes to the logged bytes."""
    from mic_sffr.telemetry import telemetry_types as tt

    lcm_jar = wheel / "share" / "java" / "lcm.jar"
    types_jar = build / "lcm_types" / "mic_lcm_types.jar"
    src = REPO / "tests" / "telemetry" / "LogDecodeCheck.java"
    subprocess.run(["javac", "-nowarn", "-cp", str(lcm_jar), "-d", str(tmp_path), str(src)],
                   check=True, capture_output=True, text=True)
    pairs = [f"{ch}={cls.__name__}" for ch, cls in tt.channels().items()]
    r = subprocess.run(["java", "-Djava.awt.headless=true", "-cp", f"{lcm_jar}:{types_jar}:{tmp_path}",
                        "LogDecodeCheck", str(real_log), *pairs], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    got = {}
    for line in r.stdout.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[0].startswith("MIC_"):
            got[parts[0]] = int(parts[2])
    assert got == _expected_counts(), r.stdout
    assert "failures 0" in r.stdout


def test_python_decodes_every_event(real_log, build):
    """mic_sffr/telemetry/lcmlog.py (strict) decodes every event; the Python-published
    messages carry exactly the values sent, the C++ ones a gap-free cycle
    sequence with increasing utime."""
    from mic_sffr.telemetry import lcmlog
    from mic_sffr.telemetry import telemetry_types as tt

    log = lcmlog.read(real_log, strict=True)
    assert {ch: c.n for ch, c in log.channels.items()} == _expected_counts()
    assert not log.undecodable and not log.unlisted
    truth = log["MIC_PLANT_TRUTH"]
    want = tt.sample_message(tt.channels()["MIC_PLANT_TRUTH"], SEED)
    for f in truth.fields:
        np.testing.assert_array_equal(truth[f][0], np.asarray(getattr(want, f)), err_msg=f)
    assert truth["q"].shape == (1, 8) and truth["ee_force_true_N"].shape == (1, 2, 2)
    st = log["MIC_CONTROLLER_STATUS"]
    # the C++ records are the ones whose mode is RUN (the sample's mode differs)
    cpp = st["mode"] == tt.node_states()["RUN"]
    assert int(cpp.sum()) == BENCH_CYCLES
    np.testing.assert_array_equal(st["cycle"][cpp], np.arange(BENCH_CYCLES))
    assert np.all(np.diff(st["utime"][cpp]) > 0)
    tm = log["MIC_TASK_TIMING"]
    np.testing.assert_array_equal(np.sort(tm["cycle"][tm["period_ns"] == 500_000]), np.arange(BENCH_CYCLES))
    hc = log["MIC_HEALTH_CONTROLLER"]
    assert hc["telemetry_published"].max() >= 2 * BENCH_CYCLES


def test_lcmlog_cli_summary(real_log, build):
    r = subprocess.run([PY, "-m", "mic_sffr.telemetry.lcmlog", str(real_log), "--strict"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "MIC_CONTROLLER_STATUS" in r.stdout and "UNDECODABLE" not in r.stdout


def test_lcmlog_reports_undecodable(tmp_path, build):
    """An event whose payload is no mic_lcm type is counted (and is an error
    in strict mode), never silently skipped."""
    import lcm
    from mic_sffr.telemetry import lcmlog

    p = tmp_path / "bad.lcmlog"
    w = lcm.EventLog(str(p), "w", overwrite=True)
    w.write_event(0, "MIC_CONTROLLER_STATUS", b"\x00" * 16)
    w.write_event(1, "SOMETHING_ELSE", b"\x01" * 16)
    w.close()
    log = lcmlog.read(p)
    assert log.undecodable == {"MIC_CONTROLLER_STATUS": 1, "SOMETHING_ELSE": 1}
    with pytest.raises(ValueError, match="event 0"):
        lcmlog.read(p, strict=True)
