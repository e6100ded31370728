"""Bench section 10 (mic_sffr/bench/campaign_rate.py): the report's verdicts follow the targets
(local / serial >= 1.7x; Dask LocalCluster overhead against local <= 10 %), and a missing
measurement says so. The measurement itself (real runs) is in `make bench`, not here."""
from __future__ import annotations

import json

from mic_sffr.bench import campaign_rate, report


def fake(serial, local, dask, identical=True):
    ex = {k: dict(executor=e, wall_s=w, ok=8, runs_per_min=60 * 8 / w, run_wall_s_median=5.0)
          for k, e, w in (("serial", "serial", serial), ("local", "local", local), ("dask_local_cluster", "local:2", dask))}
    return dict(runs=8, duration_s=4.0, workers=2, scenario="fig4_mdes_1_unsat", executors=ex,
                speedup_local_vs_serial=round(serial / local, 3), dask_overhead_vs_local=round(dask / local - 1, 3),
                tables_identical=identical, all_ok=True)


def test_verdicts_follow_the_targets(tmp_path):
    (tmp_path / "campaign_rate.json").write_text(json.dumps(fake(60.0, 33.0, 35.0)))
    text = "\n".join(report.section10(tmp_path, None))
    assert "speed-up: **1.82x** (target >= 1.7): **PASS**" in text
    assert "overhead against local: **+6.1 %** (target <= 10 %): **PASS**" in text
    text = "\n".join(campaign_rate.markdown(fake(60.0, 40.0, 48.0, identical=False)))
    assert "**1.50x** (target >= 1.7): **MISS**" in text and "**+20.0 %** (target <= 10 %): **MISS**" in text
    assert "identical (the same runs, whatever the executor): **False**" in text


def test_missing_measurement_is_reported(tmp_path):
    assert "not measured: " in "\n".join(report.section10(tmp_path, None))
