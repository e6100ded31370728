"""mic_sffr/bench/soak.py's verdicts on synthetic run records: a message is lost when the LCM logger's
count is below what the controller and the plant published (or any of them reports a drop);
memory grows when a process's RSS at the end exceeds its post-warm-up value by more than the
tolerance; an fd leaks when the open-descriptor count changes. Samples before the warm-up do
not count (start-up allocates). Real time held when the controller ends in run and misses no
more of the sensor deadlines than cyclictest's late share after the run + 0.2 point."""
from __future__ import annotations

import json

from mic_sffr.bench import soak

LOG = "mic_lcm_logger: {n} events on 5 channels -> x\n  MIC_CONTROLLER_STATUS 1\n"


def run_dir(tmp_path, logged=300, ctl=200, plant=100, rss_end=1000, fds_end=8, extra_log="", met=1.0,
            final="run", cyc_late=0, cyclictest=True):
    info = {"duration_s": 60, "exit_codes": {n: 0 for n in soak.PROCS},
            "controller_summary": {"telemetry": {"published": ctl, "overflows": 0}, "final_mode": final,
                                   "deadline_share_met": met, "cycles": 60000, "period_s": 0.001},
            "plant_summary": {"telemetry_published": plant, "telemetry_dropped": 0}}
    samples = []
    for t in (0, 10, 30, 40, 50):
        for n in soak.PROCS:
            end = t == 50
            samples.append(dict(t_s=t, child=n, rss_kB=(rss_end if end and n == "plant" else 1000) + (500 if t == 0 else 0),
                                fds=fds_end if end and n == "controller" else 8))
    (tmp_path / "run.json").write_text(json.dumps(info))
    if cyclictest:   # 1000 wake-ups, cyc_late of them beyond the 600 us budget
        hist = {"10": 1000 - cyc_late, **({"700": cyc_late} if cyc_late else {})}
        (tmp_path / "cyclictest.json").write_text(json.dumps({"histogram_us": hist, "lateness": {"p99": 20}}))
    (tmp_path / "proc.json").write_text(json.dumps(samples))
    (tmp_path / "lcm-logger.log").write_text(LOG.format(n=logged) + extra_log)
    return tmp_path


def test_clean_soak_passes(tmp_path):
    r = soak.evaluate(run_dir(tmp_path), warmup_s=30, rss_tol_kB=256)
    assert r["ok"] and r["messages"]["lost"] == 0
    assert r["processes"]["plant"]["rss_growth_kB"] == 0      # the t=0 sample (start-up) is before the warm-up


def test_lost_messages_fail(tmp_path):
    r = soak.evaluate(run_dir(tmp_path, logged=297), warmup_s=30)
    assert not r["ok"] and r["messages"]["lost"] == 3


def test_logger_drop_fails_even_when_counts_match(tmp_path):
    r = soak.evaluate(run_dir(tmp_path, extra_log="mic_lcm_logger: 4 events NOT logged: more than 512 MB\n"), warmup_s=30)
    assert not r["messages"]["ok"] and r["messages"]["logger_dropped"] == 4


def test_memory_growth_beyond_tolerance_fails(tmp_path):
    assert soak.evaluate(run_dir(tmp_path, rss_end=1200), warmup_s=30, rss_tol_kB=256)["ok"]
    r = soak.evaluate(run_dir(tmp_path, rss_end=1300), warmup_s=30, rss_tol_kB=256)
    assert not r["ok"] and r["processes"]["plant"]["rss_growth_kB"] == 300


def test_fd_leak_fails(tmp_path):
    r = soak.evaluate(run_dir(tmp_path, fds_end=9), warmup_s=30)
    assert not r["ok"] and r["processes"]["controller"]["fd_growth"] == 1


def test_too_few_samples_after_warmup_fail(tmp_path):
    r = soak.evaluate(run_dir(tmp_path), warmup_s=45)
    assert not r["ok"] and "fewer than 2 samples" in r["processes"]["controller"]["why"]


def test_misses_within_cyclictests_late_share_plus_two_tenths_of_a_point_pass(tmp_path):
    assert soak.evaluate(run_dir(tmp_path, met=1 - 0.0029, cyc_late=1), warmup_s=30)["ok"]   # 0.29 <= 0.1 + 0.2 %


def test_misses_beyond_the_allowance_fail(tmp_path):
    r = soak.evaluate(run_dir(tmp_path, met=1 - 0.0031, cyc_late=1), warmup_s=30)
    assert not r["ok"] and not r["timing"]["ok"] and abs(r["timing"]["miss_share"] - 0.0031) < 1e-12


def test_a_soak_that_ends_in_safe_fails_whatever_its_misses(tmp_path):
    r = soak.evaluate(run_dir(tmp_path, final="safe"), warmup_s=30)
    assert not r["ok"] and "final mode safe" in soak.markdown(r)


def test_no_baseline_is_no_pass(tmp_path):
    r = soak.evaluate(run_dir(tmp_path, cyclictest=False), warmup_s=30)
    assert not r["ok"] and "no baseline" in soak.markdown(r)
