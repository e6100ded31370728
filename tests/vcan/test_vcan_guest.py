"""Real SocketCAN vcan in a guest kernel, for hosts whose kernel has no CAN. The guest is
user-mode Linux (tools/vcan/run-in-uml.sh, Debian's user-mode-linux; the default) or, with
VCAN_HARNESS=qemu (`make test-vcan-qemu`), a virtme-ng guest of Debian's stock kernel under QEMU
(tools/vcan/run-in-guest.sh). One guest boot (module fixture) runs tests/vcan/guest_smoke.sh and
then tests/vcan/guest_loop.sh, which record; the checks are made here on the host. Skips, with
the harness's reason, when the harness cannot run here (exit 77), or when VCAN_SKIP=1.

Functional checks only: UML shares one virtual CPU between all processes, and QEMU runs under
software emulation, 15-50x slower than the host, so latencies are bounded generously and
reported, never compared with a speed target (speed is `make bench`'s vcan section).
"""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
TOP = HERE.parents[1]
HARNESS = os.environ.get("VCAN_HARNESS", "uml")
if HARNESS not in ("uml", "qemu"):
    raise ValueError(f"VCAN_HARNESS={HARNESS!r}: expected 'uml' or 'qemu'")
RUN = TOP / "tools" / "vcan" / ("run-in-uml.sh" if HARNESS == "uml" else "run-in-guest.sh")
SKIP_PREFIX = "vcan-uml: skip: " if HARNESS == "uml" else "vcan-guest: skip: "
SLOW = "" if HARNESS == "uml" else "EMULATED "   # QEMU: software emulation (TCG)
from . import timed_exchange as tx
from . import loop_check as lc

TIMED_COUNT = 300
# UML: every system call (clock reads included: no vDSO) is a trip through the UML kernel, so a
# Python sender/receiver pair keeps up with 5 ms, not always with 2 ms, on a loaded host
TIMED_PERIOD_MS = 5 if HARNESS == "uml" else 2
LATENCY_BOUND_NS = 1_000_000_000  # 1 s: finite and generous (one shared CPU, or emulation)
CANFD_BRS, CANFD_ESI, CANFD_FDF = 0x01, 0x02, 0x04  # linux/can.h canfd_frame.flags
WARMUP_ID = 0x7EF
DBC = TOP / "firmware" / "can" / "mic.dbc"
PY = TOP / ".venv" / "bin" / "python"
CONTROLLER = Path(os.environ.get("MIC_BUILD_DIR", TOP / "build" / "firmware")) / "app" / "mic_controller"
# plant seconds of the lockstep loop: QEMU runs ~1 cycle/s, UML 18-100 cycles/s (load-dependent)
LOOP_DURATION_S = float(os.environ.get("VCAN_LOOP_DURATION_S", "1" if HARNESS == "uml" else "0.03"))


def summary(config, line: str) -> None:
    """Lines printed at the end of the pytest run by tests/vcan/conftest.py."""
    if not hasattr(config, "_vcan_summary"):
        config._vcan_summary = []
    config._vcan_summary.append(line)


# --- frame text: cansend syntax and candump -L lines (can-utils lib.c formats) ----------------
_FRAME = re.compile(r"^(?P<id>[0-9A-Fa-f]{3}|[0-9A-Fa-f]{8})#(?:(?P<fd>#)(?P<flags>[0-9A-Fa-f]))?"
                    r"(?P<data>(?:[0-9A-Fa-f]{2})*)$")


def parse_frame(text: str) -> tuple[int, bool, bool, int, bytes]:
    """(can_id, extended, fd, flags, data) of 'ID#DATA' or 'ID##<flags>DATA'; ValueError else."""
    m = _FRAME.match(text.strip())
    if not m:
        raise ValueError(f"not a CAN frame in cansend/candump syntax: {text!r}")
    return (int(m["id"], 16), len(m["id"]) == 8, m["fd"] is not None,
            int(m["flags"], 16) if m["flags"] else 0, bytes.fromhex(m["data"]))


def parse_candump_l(line: str) -> tuple[float, str, tuple]:
    """'(sec.usec) iface frame' of candump -L -> (timestamp, iface, parse_frame(frame))."""
    m = re.match(r"^\((\d+\.\d{6})\) (\S+) (\S+)$", line.strip())
    if not m:
        raise ValueError(f"not a candump -L line: {line!r}")
    return float(m[1]), m[2], parse_frame(m[3])


# --- host-only tests: the parsers and the analysis can fail on bad input -----------------------
def test_parse_frame_syntax():
    assert parse_frame("123##1" + "AB" * 64) == (0x123, False, True, CANFD_BRS, b"\xab" * 64)
    assert parse_frame("1F334455##4" + "0102") == (0x1F334455, True, True, CANFD_FDF, b"\x01\x02")
    assert parse_frame("7FF#0011") == (0x7FF, False, False, 0, b"\x00\x11")
    ts, iface, fr = parse_candump_l("(1700000000.123456) vcan0 456##7DEAD")
    assert (ts, iface, fr) == (1700000000.123456, "vcan0", (0x456, False, True, 7, b"\xde\xad"))
    for bad in ("12#00", "123##G00", "123#0", "(1.0) vcan0 123#00"):
        with pytest.raises(ValueError):
            parse_candump_l(bad) if bad.startswith("(") else parse_frame(bad)


def _synthetic(n=50, lat_ns=200_000):
    recs = []
    for s in range(n):
        mono, real = 1_000_000_000 + s * 2_000_000, 1_700_000_000_000_000_000 + s * 2_000_000
        seq, m, r, ok = tx.unpack(tx.payload(s, mono, real))
        recs.append({"seq": seq, "send_mono_ns": m, "send_real_ns": r, "recv_mono_ns": m + lat_ns,
                     "kernel_ts_ns": r + lat_ns // 2, "is_fd": True, "brs": True, "len": 64,
                     "extended": False, "payload_ok": ok})
    return recs


def test_analysis_flags_loss_reorder_causality_and_corruption():
    """analyse() passes a consistent exchange and names each broken property."""
    good = _synthetic()
    assert tx.analyse(good, 50, LATENCY_BOUND_NS).violations == []

    def broken(edit):
        recs = [dict(r) for r in good]
        edit(recs)
        return " | ".join(tx.analyse(recs, 50, LATENCY_BOUND_NS).violations)

    assert "missing [7]" in broken(lambda r: r.pop(7))                          # loss
    assert "first out-of-place at index 3" in broken(lambda r: r.insert(3, r.pop(4)))  # reorder
    assert "before it was sent" in broken(lambda r: r[5].update(recv_mono_ns=r[5]["send_mono_ns"] - 1))
    assert "over bound" in broken(lambda r: r[9].update(recv_mono_ns=r[9]["send_mono_ns"] + 2 * 10**9))
    assert "not a 64-byte CAN FD BRS" in broken(lambda r: r[2].update(brs=False))
    corrupt = bytearray(tx.payload(3, 5, 6))
    corrupt[40] ^= 1
    assert tx.unpack(bytes(corrupt))[3] is False


def test_harness_skips_with_reason_when_it_cannot_run():
    """Exit 77 plus a 'vcan-uml: skip:' ('vcan-guest: skip:') reason, without booting, when the
    kernel is absent."""
    missing = {"VCAN_UML": "/nonexistent/linux.uml"} if HARNESS == "uml" else \
              {"VCAN_KERNEL": "/nonexistent/vmlinuz"}
    p = subprocess.run([str(RUN), "true"], env={**os.environ, **missing},
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 77, p.stderr
    assert p.stderr.startswith(SKIP_PREFIX), p.stderr


def test_harness_timeout_is_enforced():
    """VCAN_TIMEOUT bounds the run: a guest command that outlasts it (sleep 60 against a 3 s
    limit) is killed, with exit 124, well before it would have ended. The command must outlast the
    limit whatever the boot time: `true` raced the limit when UML booted in under 3 s."""
    if os.environ.get("VCAN_SKIP") == "1":
        pytest.skip("VCAN_SKIP=1")
    t0 = time.monotonic()
    p = subprocess.run([str(RUN), "sleep", "60"], env={**os.environ, "VCAN_TIMEOUT": "3"},
                       capture_output=True, text=True, timeout=90)
    assert p.returncode in (124, 77), p.stderr
    if p.returncode == 77:
        pytest.skip(p.stderr.strip())
    elapsed = time.monotonic() - t0
    assert elapsed < 20, "timeout not enforced within 20 s"
    assert elapsed >= 2.9, f"the 3 s limit fired early, after {elapsed:.2f} s"
    assert "timeout after 3 s" in p.stderr


def test_uml_returns_exit_code_and_both_streams_and_has_no_network_device():
    """run-in-uml.sh: CMD's exit code, stdout and stderr come back separately; inside, the only
    network interfaces are lo and vcan0 (no eth: nothing can leave the host), vcan0 is the only
    CAN link, and the host's files are the root (a file written inside is on the host)."""
    if HARNESS != "uml" or os.environ.get("VCAN_SKIP") == "1":
        pytest.skip("UML only" if HARNESS != "uml" else "VCAN_SKIP=1")
    mark = TOP / "build" / f"uml-hostfs-probe-{os.getpid()}"
    mark.parent.mkdir(exist_ok=True)
    try:
        p = subprocess.run([str(RUN), "sh", "-c", f"echo out-$VCAN_UML; ls /sys/class/net; echo err >&2; "
                                                  f"echo written > {mark}; exit 7"],
                           capture_output=True, text=True, timeout=300, cwd=TOP)
        if p.returncode == 77:
            pytest.skip(p.stderr.strip().splitlines()[0])
        assert p.returncode == 7, p.stderr
        lines = p.stdout.split()
        assert lines[0] == "out-1" and sorted(lines[1:]) == ["lo", "vcan0"], p.stdout
        assert "err" in p.stderr.splitlines() and "err" not in p.stdout
        assert mark.read_text() == "written\n"
    finally:
        mark.unlink(missing_ok=True)


def test_with_vcan_rejects_a_bad_where_and_runs_natively_when_asked():
    """with-vcan.sh: VCAN_WHERE=host runs CMD here as it is (its exit code), a wrong value is
    refused with exit 2 and a line naming it."""
    w = TOP / "tools" / "vcan" / "with-vcan.sh"
    p = subprocess.run([str(w), "sh", "-c", "exit 5"], env={**os.environ, "VCAN_WHERE": "host"},
                       capture_output=True, text=True, timeout=30)
    assert p.returncode == 5
    p = subprocess.run([str(w), "true"], env={**os.environ, "VCAN_WHERE": "moon"},
                       capture_output=True, text=True, timeout=30)
    assert p.returncode == 2 and "VCAN_WHERE=moon" in p.stderr


# --- the guest run ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def guest(tmp_path_factory, request):
    if os.environ.get("VCAN_SKIP") == "1":
        summary(request.config, "vcan guest: skipped (VCAN_SKIP=1)")
        pytest.skip("VCAN_SKIP=1")
    out = tmp_path_factory.mktemp(f"vcan-{HARNESS}")
    env = {**os.environ, "VCAN_OUT": str(out), "VCAN_TIMEOUT": os.environ.get("VCAN_TIMEOUT", "900"),
           "TIMED_COUNT": str(TIMED_COUNT), "TIMED_PERIOD_MS": str(TIMED_PERIOD_MS),
           "LOOP_DURATION_S": str(LOOP_DURATION_S)}
    # one boot: the smoke script, then the closed loop (guest_loop.sh) when the controller is built
    script = 'echo "$(cat /proc/uptime) $EPOCHREALTIME" > "$VCAN_OUT/cmd_start.txt"; ' \
             "bash tests/vcan/guest_smoke.sh"
    if CONTROLLER.exists():
        script += " && bash tests/vcan/guest_loop.sh"
    else:
        summary(request.config, f"vcan guest: closed loop not run ({CONTROLLER} missing: make build)")
    t0, t_launch = time.monotonic(), time.time()
    p = subprocess.run([str(RUN), "bash", "-c", script], cwd=TOP, env=env,
                       capture_output=True, text=True, timeout=1000)
    wall = time.monotonic() - t0
    if p.returncode == 77:
        reason = p.stderr.strip().splitlines()[0]
        summary(request.config, f"vcan guest: SKIPPED: {reason}")
        pytest.skip(reason)
    assert p.returncode == 0, (f"run-in-guest.sh exit {p.returncode}\n--- stdout\n{p.stdout}"
                               f"\n--- stderr\n{p.stderr}")
    steps = dict(line.split(" ", 1) for line in (out / "steps.txt").read_text().splitlines())
    # guest start: its uptime (kernel boot to CMD) and CLOCK_REALTIME (the RTC is the host's)
    up = (out / "cmd_start.txt").read_text().split() if (out / "cmd_start.txt").exists() else []
    boot = (f"guest boot: kernel to CMD {float(up[0]):.1f} s, launch to CMD "
            f"{float(up[2]) - t_launch:.1f} s; " if len(up) == 3 else "")
    summary(request.config, f"vcan guest ({HARNESS}): {(out / 'guest.txt').read_text().splitlines()[0]}, "
                            f"{boot}run-in-guest wall {wall:.1f} s (boot + smoke script"
                            f"{' + closed loop' if CONTROLLER.exists() else ''}), output {out}")
    return {"out": out, "steps": steps, "stdout": p.stdout}


def test_vcan0_exists_with_canfd_mtu(guest):
    """vcan0 is a vcan-kind CAN link, up, MTU 72 (CANFD_MTU, sizeof(struct canfd_frame))."""
    assert guest["steps"]["link"] == "0"
    (link,) = json.loads((guest["out"] / "link.json").read_text())
    assert link["ifname"] == "vcan0"
    assert link["link_type"] == "can"
    assert link["linkinfo"]["info_kind"] == "vcan"
    assert link["mtu"] == 72
    assert "UP" in link["flags"]


def test_cansend_frames_come_back_identical_in_candump(guest):
    """Each frame given to cansend appears once, in order, in candump -L on vcan0 with the same
    ID, ID width, FD-ness, flags and bytes. The kernel may add CANFD_FDF (0x04) to an FD frame's
    flags (it marks the frame as FD since Linux 6.0); BRS and ESI must be as sent."""
    assert guest["steps"]["cansend"] == "0" and guest["steps"]["candump"] == "0", guest["stdout"]
    sent = [parse_frame(t) for t in (guest["out"] / "cansend.txt").read_text().split()]
    dumped = [parse_candump_l(l) for l in (guest["out"] / "candump.log").read_text().splitlines()]
    assert all(iface == "vcan0" for _, iface, _ in dumped)
    got = [f for _, _, f in dumped if f[0] != WARMUP_ID]
    assert len(got) == len(sent), f"sent {len(sent)} frames, candump logged {got}"
    for s, g in zip(sent, got):
        sid, sext, sfd, sflags, sdata = s
        gid, gext, gfd, gflags, gdata = g
        assert (gid, gext, gfd, gdata) == (sid, sext, sfd, sdata), f"sent {s}, logged {g}"
        if sfd:
            assert gflags & ~CANFD_FDF == sflags, f"flags sent {sflags:#x}, logged {gflags:#x}"
    assert any(f[2] and len(f[4]) == 64 for f in got), "no 64-byte CAN FD frame round-tripped"
    ts = [t for t, _, _ in dumped]
    assert ts == sorted(ts), "candump timestamps not monotonic"


def test_python_can_timed_canfd_exchange(guest, request):
    """python-can socketcan, two processes: every frame arrives once, in order, intact; send and
    receive stamps increase; receive >= send per clock; latency < 1 s (generous: not a speed test)."""
    assert guest["steps"].get("timed_send") == "0", guest["stdout"]
    assert guest["steps"].get("timed_recv") == "0", guest["stdout"]
    recs = [json.loads(l) for l in (guest["out"] / "timed_rx.jsonl").read_text().splitlines()]
    a = tx.analyse(recs, TIMED_COUNT, LATENCY_BOUND_NS)
    assert a.violations == [], "\n".join(a.violations)
    sent = json.loads((guest["out"] / "timed_tx.json").read_text())
    fmt = lambda xs: (f"median {tx.percentile(xs, 50) / 1e3:.0f} us, p99 {tx.percentile(xs, 99) / 1e3:.0f} us, "
                      f"max {max(xs) / 1e3:.0f} us")
    summary(request.config, f"vcan guest python-can: {a.received}/{TIMED_COUNT} CAN FD frames at "
                            f"{TIMED_PERIOD_MS} ms ({sent['late_sends']} sent late), {SLOW}latency "
                            f"send->recv() {fmt(a.latency_user_ns)}; send->kernel stamp "
                            f"{fmt(a.latency_kernel_ns)}")


# --- the closed loop over real SocketCAN (tests/vcan/guest_loop.sh, same boot) -------------------
def _db():
    import cantools
    return cantools.database.load_file(str(DBC))


def _canfd(ident, data, counter_step=1):
    """A valid CAN FD frame of the DBC (E2E CRC right) for the synthetic captures below."""
    data = bytearray(data)
    m = next(m for m in _db().messages if m.frame_id == ident)
    data[0:2] = lc.e2e_crc(bytes(data), m.dbc.attributes["E2EDataID"].value).to_bytes(2, "little")
    return bytes(data)


def _synthetic_loop(n=5, period_ns=1_000_000):
    db = _db()
    enc = lambda name, **sig: bytearray(db.get_message_by_name(name).encode(
        {s.name: 0 for s in db.get_message_by_name(name).signals} | sig, scaling=False, strict=False))
    frames, t = [], 100.0
    for c in range(n):
        for ident, name, extra in ((0x080, "SYNC", {"Lockstep": 1, "Period_s": period_ns}),
                                   (0x180, "SENSOR_NAV", {"SampleTime_s": c * period_ns // 1000}),
                                   (0x181, "SENSOR_ARMS", {}),
                                   (0x100, "CMD_ACTUATORS", {})):
            d = enc(name, Cycle=c, E2eCounter=c % 256, **extra)
            t += 0.001
            frames.append((t, ident, False, True, CANFD_BRS | CANFD_FDF, _canfd(ident, d)))
    return frames


def test_crc16_ccitt_false_check_value():
    """CRC-16/CCITT-FALSE check value over ASCII '123456789' is 0x29B1 (the DBC comment's)."""
    assert lc.crc16_ccitt_false(b"123456789") == 0x29B1


def test_loop_check_passes_a_valid_capture_and_names_each_broken_rule():
    """check_capture() finds nothing in a synthetic valid lockstep capture, and reports each
    injected fault: unknown ID, classic frame, no BRS, bad CRC, counter gap, SYNC cycle gap,
    a sensor frame answering an old SYNC, a wrong lockstep sample time, decreasing timestamps."""
    db = _db()
    good = _synthetic_loop()
    r = lc.check_capture(good, db)
    assert r.violations == [] and r.cycles == 5 and r.complete_cycles == 5

    def broken(i, **edit):
        fr = list(good)
        ts, ident, ext, fd, flags, data = fr[i]
        loc = {"ts": ts, "ident": ident, "ext": ext, "fd": fd, "flags": flags, "data": data, **edit}
        fr[i] = (loc["ts"], loc["ident"], loc["ext"], loc["fd"], loc["flags"], loc["data"])
        return " | ".join(lc.check_capture(fr, db).violations)

    d = bytearray(good[5][5])
    assert "unknown ID" in broken(5, ident=0x7F0)
    assert "not CAN FD with BRS" in broken(5, fd=False)
    assert "not CAN FD with BRS" in broken(5, flags=CANFD_FDF)
    d_crc = bytearray(d); d_crc[10] ^= 1
    assert "E2E CRC" in broken(5, data=bytes(d_crc))
    d_cnt = bytearray(d); d_cnt[2] = 7
    assert "alive counter 0 -> 7" in broken(5, data=_canfd(0x180, d_cnt))
    s = db.get_message_by_name("SYNC")
    sync3 = s.decode(good[12][5], decode_choices=False, scaling=False) | {"Cycle": 4, "E2eCounter": 3}
    assert "SYNC Cycle 4 after 2" in broken(12, data=_canfd(0x080, s.encode(sync3, scaling=False)))
    nav = db.get_message_by_name("SENSOR_NAV")
    n2 = nav.decode(good[9][5], decode_choices=False, scaling=False)
    assert "answers cycle 1, the latest SYNC was 2" in broken(
        9, data=_canfd(0x180, nav.encode(n2 | {"Cycle": 1}, scaling=False)))
    assert "SampleTime 5 us" in broken(9, data=_canfd(0x180, nav.encode(n2 | {"SampleTime_s": 5}, scaling=False)))
    assert "before the previous" in broken(7, ts=good[6][0] - 0.5)
    assert "incomplete" in " | ".join(lc.check_capture(good[:-1], db).violations)


@pytest.fixture(scope="module")
def loop(guest):
    out = guest["out"]
    if not (out / "loop_times.txt").exists():
        pytest.skip(f"closed loop not run in the guest ({CONTROLLER} missing: make build)")
    times = dict(l.split() for l in (out / "loop_times.txt").read_text().splitlines())
    dumped = [parse_candump_l(l) for l in (out / "loop_candump.log").read_text().splitlines()]
    lead = 0
    while lead < len(dumped) and dumped[lead][2][0] == WARMUP_ID:
        lead += 1                                      # candump's warm-up frames, before the run
    frames = [(ts,) + f for ts, _, f in dumped[lead:]]
    run = out / "loop"
    info = json.loads((run / "run.json").read_text()) if (run / "run.json").exists() else {}
    return {"out": out, "run": run, "times": {k: float(v) for k, v in times.items()},
            "frames": frames, "ifaces": {i for _, i, _ in dumped}, "info": info,
            "steps": guest["steps"], "stdout": guest["stdout"]}


def _summary_json(log: Path) -> dict:
    for line in log.read_text(errors="replace").splitlines():
        if line.startswith("summary "):
            return json.loads(line[8:])
    raise AssertionError(f"no 'summary' line in {log}")


def test_loop_both_processes_exit_0_and_controller_runs(loop, request):
    """run_stack exit 0 and every child (controller, plant, bus logger, lcm-logger) exit 0; the
    controller ran every cycle of the duration and ended in mode run with no sensor timeout and
    no E2E rejection (controller.log summary); the plant rejected nothing and applied one command
    per SYNC (plant.log summary); the LCM status log has mode RUN from cycle 1 on."""
    assert loop["steps"].get("loop") == "0", (loop["stdout"][-3000:] + "\n--- run_stack\n" +
                                             (loop["out"] / "loop_stack.txt").read_text()[-3000:])
    assert loop["info"]["exit_codes"] == {"bus_logger": 0, "lcm_logger": 0, "plant": 0, "controller": 0}
    assert loop["info"]["bus"] == "vcan0" and loop["info"]["mode"] == "lockstep"
    n = round(LOOP_DURATION_S / 1e-3)
    c = _summary_json(loop["run"] / "controller.log")
    assert c["bus"] == "socketcan:vcan0+secoc" and c["cycles"] == n, c
    assert c["final_mode"] == "run" and c["sensor_timeouts"] == 0 and c["stale_frames"] == 0, c
    assert all(v == 0 for k, v in c["e2e"].items() if k != "ok"), c["e2e"]
    assert c["tx_errors"] == 0 and c["rx_errors"] == 0 and c["rejoins"] == 0, c
    pl = _summary_json(loop["run"] / "plant.log")
    assert pl["bus"] == "vcan0" and pl["finished"] and pl["syncs"] == n, pl
    assert pl["rejected"] == 0 and pl["tx_errors"] == 0 and pl["command_cycle_mismatch"] == 0, pl
    assert pl["commands_applied"] == n, pl
    try:
        from mic_sffr.telemetry import lcmlog
        st = lcmlog.read(loop["run"] / "telemetry.lcmlog", strict=True)["MIC_CONTROLLER_STATUS"]
    except ImportError as e:   # generated LCM types missing (no make build): the summary suffices
        st = None
        summary(request.config, f"vcan guest closed loop: LCM log not checked ({e})")
    if st is not None:
        assert list(st["cycle"]) == list(range(n)), "MIC_CONTROLLER_STATUS cycles"
        assert all(m == 1 for m in st["mode"][1:]), f"modes {list(st['mode'])}"
    t = loop["times"]
    first, last = loop["frames"][0][0], loop["frames"][-1][0]
    summary(request.config,
            f"vcan guest closed loop: run_stack lockstep {LOOP_DURATION_S:g} s = {n} cycles over "
            f"real vcan0 in {t['t_end'] - t['t_launch']:.0f} s: start-up (launch to first SYNC, "
            f"Python imports + model build in the guest) {first - t['t_launch']:.0f} s, cycles "
            f"{n / (last - first):.2f}/s {SLOW}(plant SYNC to sensors p50 "
            f"{(pl['sync_to_sensors_us'] or {}).get('p50', float('nan')) * 1e-3:.2f} ms), end {t['t_end'] - last:.0f} s; "
            f"final object error {c['final_error_norm_m'] * 1e3:.1f} mm")


def test_loop_every_captured_frame_decodes_with_cantools(loop):
    """DBC rule: every frame candump captured on vcan0 decodes with `cantools decode` and
    mic.dbc; no unknown IDs; one decoded line per captured frame."""
    assert loop["steps"].get("loop_candump") == "0" and loop["ifaces"] == {"vcan0"}
    lines = (loop["out"] / "loop_candump.log").read_text().splitlines()
    lines = [l for l in lines if f" {WARMUP_ID:03X}#" not in l]
    assert len(lines) == len(loop["frames"]) > 0
    r = subprocess.run([str(PY), "-m", "cantools", "decode", "--single-line", str(DBC)],
                       input="\n".join(lines) + "\n", capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    dec = [l for l in r.stdout.splitlines() if l.strip()]
    assert len(dec) == len(lines)
    bad = [l for l in dec if " :: " not in l or "Unknown frame id" in l]
    assert not bad, f"{len(bad)} frames did not decode, e.g. {bad[:3]}"


def test_loop_capture_obeys_e2e_cycle_and_canfd_rules(loop, request):
    """The captured traffic obeys the DBC's rules (tests/vcan/loop_check.py): CAN FD + BRS, DBC
    lengths, E2E CRC, per-ID alive counter +1, SYNC cycles +1 from 0, every sensor/command frame
    answers the latest SYNC, one complete set per cycle, lockstep sample times, monotonic stamps."""
    from mic_sffr.bus import load_database
    from mic_sffr.bus.secoc import SecOc, load_key_file
    key = loop["run"] / "secoc.key"          # run_stack's per-run SecOC key
    assert key.exists(), "the run was not authenticated (run_stack gives every run a SecOC key)"
    r = lc.check_capture(loop["frames"], _db(), SecOc(load_database(), load_key_file(key)))
    assert r.violations == [], "\n".join(r.violations)
    n = round(LOOP_DURATION_S / 1e-3)
    assert r.cycles == n and r.complete_cycles == n, (r.cycles, r.complete_cycles)
    assert {0x080, 0x100, 0x180, 0x181, 0x701, 0x702} <= set(r.per_id), r.per_id
    fdf = sum(1 for f in loop["frames"] if f[4] & CANFD_FDF)
    summary(request.config,
            f"vcan guest closed loop: {r.frames} frames checked (candump -L, all CAN FD + BRS, "
            f"{fdf} with FDF set by the kernel): " +
            ", ".join(f"0x{i:03X} x{k}" for i, k in sorted(r.per_id.items())) +
            f"; {r.complete_cycles} complete cycles, no E2E/counter/cycle violation")


#: the kernel's largest clock frequency slew (adjtimex MAXFREQ, 500 ppm) and how long before the
#: first frame the bus logger may have started (run_stack starts it first; the guest's start-up
#: to the first SYNC took 11 s)
MAX_SLEW, LOGGER_LEAD_S = 500e-6, 30.0


def test_loop_bus_logger_agrees_with_candump(loop):
    """Two independent captures of one bus: the project's bus logger (mic_bus_logger -> bus.log)
    holds exactly candump's frames, same order, same bytes. Timestamps: candump's is the kernel's
    CLOCK_REALTIME at reception (SO_TIMESTAMP); the logger's is CLOCK_REALTIME at its start plus
    CLOCK_MONOTONIC since (firmware/bus/tools/mic_bus_logger.cpp: a stepped realtime clock must not
    reorder a capture), taken when its receive returns. So a logger stamp is after candump's, less
    the drift of the two clocks since the logger started, which the kernel bounds by its largest
    frequency slew (500 ppm, adjtimex MAXFREQ): in the UML guest it reached 8 and 31 us by the last
    frames of 20 s runs. Upper bound 30 s (one virtual CPU shared by both nodes, the loggers and
    candump: scheduling stalls of 100 ms and 1.2 s were seen on a loaded host, and one of 5.1 s
    with the host about 4x slower than usual, when a 1 s lockstep loop took 83 s in the guest; the
    bound only ties a stamp to its frame, latency is the bench's)."""
    logged = lc.parse_bus_log((loop["run"] / "bus.log").read_text())
    dumped = [(ts, ident, data) for ts, ident, _, _, _, data in loop["frames"]]
    assert len(logged) == len(dumped), f"bus.log {len(logged)} frames, candump {len(dumped)}"
    since_start = lambda ts: ts - dumped[0][0] + LOGGER_LEAD_S   # noqa: E731
    for i, (a, b) in enumerate(zip(logged, dumped)):
        drift = MAX_SLEW * since_start(b[0])
        assert a[1:] == b[1:] and -(2e-6 + drift) < a[0] - b[0] < 30.0, f"frame {i}: bus.log {a}, candump {b}"


def test_run_stack_sees_only_its_own_namespaces_interfaces(guest):
    """mic_sffr/stack/run_stack.py's interface test is per network namespace: vcan0 exists in the guest's
    root namespace and not in a fresh one (sysfs would still list it there), so `--bus vcan0`
    in its private namespace creates its own."""
    if "netns" not in guest["steps"]:
        pytest.skip("closed loop not run in the guest")
    got = dict(l.split(" ", 1) for l in (guest["out"] / "netns.txt").read_text().splitlines())
    assert got == {"root": "True", "netns": "False"}, got
