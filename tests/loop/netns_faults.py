"""Fault scenario of issue 4, run inside a private network namespace (tools/netns-run) by
test_loop_faults.py. Real-time mode, real controller and plant node:

  t0        lcm-logger, plant node (ready), controller start
  +3 s      kill -9 the plant           -> the controller must report the loss and be safe
  +1 s      restart the plant           -> the loop must resume (mode run)
  ready+3 s kill -9 the controller      -> the plant must zero its actuators within its timeout
  +1 s      restart the controller      -> the loop must resume
  +3 s      stop everything (SIGINT by PID)
(ready: the plant node printed its start line, i.e. its model is built and it listens.)

Prints one JSON line with the wall times of the events (wall clock, s: the time base of the LCM log) and the exit codes;
the test analyses the LCM log and the bus log it leaves in OUT_DIR."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
from mic_sffr.stack.run_stack import LCM_URL, lcm_logger_binary

PY = str(REPO / ".venv" / "bin" / "python")
SCENARIO = Path(__file__).with_name("faults.toml")  # fig4_mdes_1, supervisor off (see the file)
# 200 Hz: the fault protocol (hold, safe after N missed cycles, watchdog, recovery) does not depend
# on the rate. At 250 Hz a CI machine with steal time held a quarter of the cycles before the kill;
# at 100 Hz plant.command_timeout_s (20 ms) is only two periods, so one late command tripped the
# plant's watchdog while the controller was alive (4 periods here)
RATE_HZ = 200


def main(out: Path, controller: str) -> int:
    logs = {}

    def start(name, cmd):
        f = open(out / f"{name}.log", "w")
        logs[name] = f
        return subprocess.Popen(cmd, cwd=REPO, stdout=f, stderr=subprocess.STDOUT)

    from mic_sffr.plant.launch import READY, plant_command
    plant_cmd = plant_command(str(SCENARIO), out, bus="udp", mode="realtime", duration=30, lcm_url=LCM_URL)
    # RATE_HZ (above): at 5 ms per cycle the Python plant keeps up in real time even on a loaded
    # 2-core machine (at 1 kHz it often cannot: see mic_sffr/plant/README.md, performance)
    ctl_cmd = [controller, "--scenario", str(SCENARIO), "--bus", "udp",
               "--mode", "realtime", "--duration", "30", "--rate-hz", str(RATE_HZ), "--lcm-url", LCM_URL]
    ev = {}
    lcm_log = start("lcm_logger", [str(lcm_logger_binary()), "-f", "-l", LCM_URL, str(out / "telemetry.lcmlog")])
    bus_log = start("bus_logger", [str(Path(controller).parents[1] / "bus" / "mic_bus_logger"), "--bus", "udp",
                                   "-o", str(out / "bus.log")])
    time.sleep(0.5)

    def ready(name, timeout=60.0):
        t_end = time.time() + timeout
        while time.time() < t_end:
            if READY in (out / f"{name}.log").read_text():
                return
            time.sleep(0.05)
        raise SystemExit(f"{name} did not start within {timeout} s")

    plant = start("plant1", plant_cmd)
    ready("plant1")
    ctl = start("controller1", ctl_cmd)
    ev["controller1_start"] = time.time()
    time.sleep(3.0)
    plant.kill()
    ev["plant_kill"] = time.time()
    plant.wait()
    time.sleep(1.0)
    plant = start("plant2", plant_cmd)
    ev["plant_restart"] = time.time()
    ready("plant2")
    ev["plant_ready"] = time.time()
    time.sleep(3.0)
    ctl.kill()
    ev["controller_kill"] = time.time()
    ctl.wait()
    time.sleep(1.0)
    ctl = start("controller2", ctl_cmd)
    ev["controller_restart"] = time.time()
    time.sleep(3.0)
    ev["stop"] = time.time()             # then SIGINT: the controller first, so the plant's
    rc = {}                              # watchdog may trip before the plant itself stops
    for name, p in (("controller2", ctl), ("plant2", plant), ("bus_logger", bus_log), ("lcm_logger", lcm_log)):
        p.send_signal(signal.SIGINT)
        try:
            rc[name] = p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            rc[name] = "killed"
    for f in logs.values():
        f.close()
    print(json.dumps({"events": ev, "exit_codes": rc}))
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1]), sys.argv[2]))
