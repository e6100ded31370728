"""mic_sffr/live/monitor.py, live, without a display: inside a private namespace it
receives the C++ Publisher's stream at the rate it is sent and shows mode,
errors, forces, timing and bus health."""
from __future__ import annotations

import re

from .telemetry_helpers import PY, URL


def test_monitor_shows_live_stream(build, netns):
    script = f"""
      '{PY}' -m mic_sffr.live.monitor --url '{URL}' --period 0.5 --duration 2.6 > "$OUT" &
      mp=$!
      sleep 0.8
      '{PY}' -m tests.telemetry.sample_pub --url '{URL}' --sample >/dev/null
      '{build}/telemetry/mic_telemetry_bench' --url '{URL}' --cycles 1500 --rate-hz 1000 >/dev/null
      wait $mp
      cat "$OUT"
    """
    import tempfile

    with tempfile.NamedTemporaryFile(suffix=".txt") as out:
        r = netns(script, env={"OUT": out.name})
    assert r.returncode == 0, r.stdout + r.stderr
    text = r.stdout
    for needle in ("mode RUN", "object      err", "forces", "timing", "counters", "bus controller",
                   "bus plant", "plant "):
        assert needle in text, f"monitor output lacks {needle!r}:\n{text}"
    # Blocks taken while the bench ran at 1 kHz show ~1000 status messages/s.
    rates = [float(m) for m in re.findall(r"MIC_CONTROLLER_STATUS (\d+)/s", text)]
    assert max(rates) > 900 and max(rates) < 1100, rates
    total = re.search(r"MIC_CONTROLLER_STATUS (\d+),", text.splitlines()[-1])
    assert total and int(total.group(1)) == 1500 + 1, text.splitlines()[-1]


def test_monitor_names_only_the_task_coordinates_the_robot_has(build, tmp_path):
    """MIC_CONTROLLER_STATUS carries the robot's task coordinates (n_task, robot-sized arrays):
    the monitor names them by run_analysis's names (the one list): the paper's robot's without a
    run folder (two_arm_fig4: 7, no phi3), the robot of the running stack's scenario with one
    (cepheus_wheel: the wheel's rw2, one end-effector)."""
    import json

    from mic_sffr.live import monitor
    from mic_sffr.analysis.run_analysis import TASK_NAMES
    from mic_sffr.scenario import scenario as sc

    def task_line(m, n_task, n_ee):
        cls = m.chan["MIC_CONTROLLER_STATUS"]
        msg = cls()
        msg.n_task, msg.task_error, msg.task_error_rate = n_task, [0.001 * (i + 1) for i in range(n_task)], [0.0] * n_task
        msg.n_ee, msg.ee_force_measured_N, msg.ee_force_required_N = n_ee, [[1.0, 2.0]] * n_ee, [[3.0, 4.0]] * n_ee
        m.on_message("MIC_CONTROLLER_STATUS", msg.encode())
        lines = m.render().splitlines()
        return (next(ln for ln in lines if ln.startswith("task e~")), next(ln for ln in lines if ln.startswith("forces")))

    line, forces = task_line(monitor.Monitor(run_dir=""), 7, 2)
    assert [w for w in line.split()[2::2]] == list(TASK_NAMES[:7]), line
    assert "phi3" not in line and "EE2 meas" in forces

    run = tmp_path / "run"
    run.mkdir()
    (run / "scenario.json").write_text(json.dumps(sc.load("cepheus_wheel").to_dict()))
    line, forces = task_line(monitor.Monitor(run_dir=str(run)), 6, 1)
    assert [w for w in line.split()[2::2]] == ["x0", "y0", "psi0", "xE1", "yE1", "rw2"], line
    assert "EE1 meas" in forces and "EE2" not in forces
