"""Closed loop over the bus in lockstep: two processes, the paper's scenario (issue 4 and 5 tests).

One 10 s lockstep run of fig4_mdes_1 (covers the 5 s the issue asks for) and a second identical
run for the determinism check."""
from __future__ import annotations

import subprocess
from collections import defaultdict

import numpy as np
import pytest

from .conftest import PY, REPO
from mic_sffr.telemetry import telemetry_types

RUN = telemetry_types.node_states()["RUN"]  # DBC NodeState

DBC = REPO / "firmware" / "can" / "mic.dbc"
SCENARIO = "fig4_mdes_1"
DURATION_S = 10.0
PERIOD_S = 1e-3


@pytest.fixture(scope="module")
def runs(stack, tmp_path_factory):
    root = tmp_path_factory.mktemp("loop")
    return [stack(SCENARIO, "lockstep", DURATION_S, root / f"run{i}") for i in (1, 2)]


def _frames(bus_log):
    """(id, payload bytes) of every frame of a candump -l file, in order."""
    out = []
    for line in bus_log.read_text().splitlines():
        parts = line.split()
        if len(parts) < 3:
            continue
        ident, _, data = parts[2].partition("#")
        # CAN FD: "ID##<flags nibble><hex>"; classic: "ID#<hex>"
        if data.startswith("#"):
            data = data[2:]
        out.append((int(ident, 16), bytes.fromhex(data)))
    return out


def _status(run_dir):
    from mic_sffr.telemetry import lcmlog
    return lcmlog.read(run_dir / "telemetry.lcmlog", strict=True)


def test_object_follows_desired_trajectory_before_contact(runs):
    """Eq. 27 in free motion: after the saturated start (<= 2 s), the object's position error
    stays below 1 mm until contact (the desired path reaches the wall near t = 7.3 s)."""
    st = _status(runs[0])["MIC_CONTROLLER_STATUS"]
    t = st["cycle"] * PERIOD_S
    err = np.linalg.norm(st["object_error_m"], axis=1)
    window = (t >= 2.0) & (t <= 7.0)
    assert window.sum() > 4000
    assert err[window].max() < 1e-3, f"max object error {err[window].max():.3e} m in 2..7 s"
    at5 = err[np.argmin(np.abs(t - 5.0))]
    print(f"object error at t = 5 s: {at5:.3e} m; max over 2..7 s: {err[window].max():.3e} m")
    assert np.all(st["mode"][t >= 0.01] == RUN), "controller left mode run"


def test_every_logged_frame_decodes_with_cantools(runs):
    """DBC rule: every frame of bus.log decodes with `cantools decode` and mic.dbc; no unknown IDs."""
    log = runs[0] / "bus.log"
    n_lines = sum(1 for line in log.read_text().splitlines() if line.strip())
    r = subprocess.run([str(PY), "-m", "cantools", "decode", "--single-line", str(DBC)],
                       stdin=log.open(), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    lines = [ln for ln in r.stdout.splitlines() if ln.strip()]
    unknown = [ln for ln in lines if "Unknown frame id" in ln or "::" not in ln and "(" not in ln]
    assert n_lines > 4 * DURATION_S / PERIOD_S * 0.99
    assert len(lines) == n_lines
    assert not unknown, f"{len(unknown)} undecodable lines, e.g. {unknown[:3]}"


def test_alive_counters_and_cycles_advance_without_gaps(runs):
    """E2E rule (AUTOSAR profile 5 style, DBC comment): per message the alive counter (byte 2)
    advances by exactly 1 mod 256; the SYNC cycle advances by 1 and every sensor and command frame
    answers the latest SYNC. The log is one socket's receive order: when a vCPU stalls while the
    kernel hands the SYNC datagram to the sockets, the logger can get the plant's answer first
    (no counter gap). So an answer to the NEXT cycle is accepted when that SYNC follows within the
    next 4 frames (counted and printed: measured 2-21 % of the cycles on this VM on 2026-12-16, in
    batches the logger read within microseconds; an open question, see the closing note); an
    answer to any other cycle (from the past, or a skipped SYNC) fails."""
    frames = _frames(runs[0] / "bus.log")
    last = {}
    for ident, data in frames:
        if ident in last:
            assert data[2] == (last[ident] + 1) % 256, f"ID 0x{ident:03X}: counter {last[ident]} -> {data[2]}"
        last[ident] = data[2]
    cycle_of = lambda d: int.from_bytes(d[4:8], "little")
    sync_cycle = None
    n_sync = swapped = 0
    for i, (ident, data) in enumerate(frames):
        if ident == 0x080:
            c = cycle_of(data)
            assert sync_cycle is None or c == sync_cycle + 1
            sync_cycle, n_sync = c, n_sync + 1
        elif ident in (0x100, 0x180, 0x181):
            c = cycle_of(data)
            if c == sync_cycle:
                continue
            ahead = [cycle_of(d) for j, d in frames[i + 1:i + 5] if j == 0x080]
            assert sync_cycle is not None and c == sync_cycle + 1 and ahead[:1] == [c], (
                f"ID 0x{ident:03X} answers cycle {c}, SYNC was {sync_cycle}")
            swapped += 1
    print(f"bus.log: {swapped} answers logged ahead of their SYNC in {n_sync} cycles")
    assert n_sync >= DURATION_S / PERIOD_S


def test_telemetry_one_status_per_cycle(runs):
    """Issue 5: a 10 s lockstep run logs exactly one controller status per cycle, no gaps in the
    cycle counter, and telemetry timestamps that increase."""
    log = _status(runs[0])
    for ch in ("MIC_CONTROLLER_STATUS", "MIC_TASK_TIMING"):
        c = log[ch]
        cyc = c["cycle"]
        assert cyc[0] == 0 and np.all(np.diff(cyc) == 1), f"{ch}: cycle gaps or repeats"
        assert c.n >= DURATION_S / PERIOD_S
        assert np.all(np.diff(c["utime"]) > 0), f"{ch}: utime not increasing"
    truth = log["MIC_PLANT_TRUTH"]
    assert np.all(np.diff(truth["utime"]) > 0)


def test_lockstep_runs_are_deterministic(runs):
    """DESIGN section 2: lockstep is deterministic - two runs give identical payload sequences
    for every CAN ID. Each run has its own SecOC key, so SYNC and CMD_ACTUATORS differ in their
    MAC field: every MAC must be the right one under its run's key (RUN_DIR/secoc.key), and the
    payloads are compared with it zeroed (secoc.verify_and_strip)."""
    from mic_sffr.bus import load_database
    from mic_sffr.bus.secoc import SecOc, load_key_file
    db = load_database()
    per_id = []
    for r in runs:
        sec = SecOc(db, load_key_file(r / "secoc.key"))
        d = defaultdict(list)
        for ident, data in _frames(r / "bus.log"):
            stripped = sec.verify_and_strip(ident, bytes.fromhex(data) if isinstance(data, str) else bytes(data))
            assert stripped is not None, f"{r.name}: ID 0x{ident:03X} frame {len(d[ident])}: wrong SecOC MAC"
            d[ident].append(stripped)
        per_id.append(d)
    assert set(per_id[0]) == set(per_id[1])
    for ident in per_id[0]:
        a, b = per_id[0][ident], per_id[1][ident]
        n = min(len(a), len(b))
        assert n > 0
        first = next((i for i in range(n) if a[i] != b[i]), None)
        assert first is None, f"ID 0x{ident:03X}: payload {first} differs"
        assert len(a) == len(b), f"ID 0x{ident:03X}: {len(a)} vs {len(b)} frames"


# ---- paper claims (issue 5) that a 10 s run of fig4_mdes_1 can check -----------------------------
# The thresholds are those of mic_sffr/report/paper_report.py (TOL), so the test and the report agree.

def _analysis(run_dir):
    from mic_sffr.analysis import run_analysis as ra
    return ra, ra.extract(_status(run_dir))


def test_paper_contact_near_7p5_s_in_x_only(runs):
    """Sec. 4: 'the contact occurs at t ~ 7.5 s along x-direction, so that no contact force does
    affect the object motion in the y-direction' (plant ground truth of the wall force)."""
    from mic_sffr.report.paper_report import TOL
    ra, rd = _analysis(runs[0])
    ct = ra.contact_onset(rd.truth["t"], rd.truth["contact_force_N"])
    print(f"contact at {ct['time_s']:.3f} s, axis {ct['axis']}, other axis max {ct['other_axis_max_N']} N")
    assert ct["time_s"] is not None
    assert abs(ct["time_s"] - TOL["paper_contact_time_s"]) <= TOL["contact_time_s"]
    assert ct["axis"] == "x" and ct["other_axis_max_N"] <= ct["threshold_N"]


def test_paper_base_shows_designed_impedance(runs):
    """Eq. 27: the base error follows M_des e'' + Kd e' + Kp e = 0, i.e. omega_n = sqrt(Kp/M_des)
    and zeta = Kd / (2 sqrt(Kp M_des)), within 5 % (fit over the free-response window after the
    saturated start; mic_sffr/analysis/run_analysis.py fit_second_order)."""
    from mic_sffr.report.paper_report import TOL
    from mic_sffr.scenario.scenario import load
    ra, rd = _analysis(runs[0])
    c = load(SCENARIO).controller
    des = ra.designed_impedance(c.desired_mass_kg, c.stiffness_N_per_m, c.damping_Ns_per_m)
    f = ra.impedance_fits(rd)["x0"]
    assert f is not None, "no free-response window for the base x error"
    print(f"base x: omega_n {f['omega_n_rad_per_s']:.3f} (designed {des['omega_n_rad_per_s']:.3f}), "
          f"zeta {f['zeta']:.3f} (designed {des['zeta']:.3f})")
    assert max(f["rel_se_omega"], f["rel_se_zeta"]) <= TOL["impedance_rel_se"]
    assert abs(f["omega_n_rad_per_s"] / des["omega_n_rad_per_s"] - 1) <= TOL["impedance_rel"]
    assert abs(f["zeta"] / des["zeta"] - 1) <= TOL["impedance_rel"]


def test_paper_contact_force_estimate_tracks_true_force(runs):
    """Eq. 28 with Eq. 30a, through the scenario's low-pass (order n cascaded first-order sections
    at f_c, DC group delay n / (2 pi f_c)): in contact over the last second of the run the
    controller's estimate equals the plant's true wall force delayed by that group delay, within
    5 % of its magnitude (the force still ramps at 10 s, so the undelayed comparison would measure
    the filter's lag, not the estimator)."""
    from mic_sffr.scenario.scenario import load
    ra, rd = _analysis(runs[0])
    c = load(SCENARIO).controller
    delay = c.contact_filter_order / (2 * np.pi * c.contact_filter_cutoff_Hz)
    m = rd.t >= rd.t[-1] - 1.0
    true_fx = ra.truth_on(rd, "contact_force_N")[:, 0]
    assert np.all(true_fx[m] < -1.0), "not in contact over the last second"
    delayed = np.interp(rd.t[m] - delay, rd.t, true_fx)
    est_fx = rd.fc_est[m, 0]
    rel = np.abs(est_fx - delayed).max() / np.abs(delayed).mean()
    print(f"contact force: true {true_fx[m].mean():.2f} N (delayed {delayed.mean():.2f} N), "
          f"estimate {est_fx.mean():.2f} N, max rel. dev. {rel:.3f} (delay {delay * 1e3:.0f} ms)")
    assert rel <= 0.05


def test_each_childs_cpu_is_kept_and_bounded_by_what_it_measured_itself(runs):
    """run.json `cpu` (run_stack's wait4 rusage of each child, every thread): present for all
    four children; the plant's covers the CPU its own loop thread measured (a process's CPU is at
    least one thread's) and no child used more than the run's wall time on every CPU; per cycle
    is the CPU over the controller's cycles."""
    import json
    info = json.loads((runs[0] / "run.json").read_text())
    cpu = info["cpu"]
    assert set(cpu["per_child_s"]) == {"bus_logger", "lcm_logger", "plant", "controller"}
    plant = info["plant_summary"]
    total = {n: c["user_s"] + c["system_s"] for n, c in cpu["per_child_s"].items()}
    assert total["plant"] >= plant["process_cpu_s"] - 0.01, (total, plant["process_cpu_s"])
    assert all(v <= plant["wall_s"] * cpu["cpus"] + 1.0 for v in total.values()), total
    cycles = info["controller_summary"]["cycles"]
    assert cpu["cycles"] == cycles
    assert cpu["per_cycle_us"]["plant"] == pytest.approx(total["plant"] / cycles * 1e6, abs=0.1)
    assert cpu["total_per_cycle_us"] == pytest.approx(sum(total.values()) / cycles * 1e6, abs=0.5)


def test_compare_runs_finds_two_lockstep_runs_identical(runs, tmp_path):
    """make compare-runs on the two lockstep runs of one scenario: every controller status field
    of every cycle and every truth position equal (mic_sffr/analysis/compare_runs.py), report and overlay
    written."""
    from mic_sffr.analysis import compare_runs
    r = compare_runs.compare(runs[0], runs[1], tmp_path / "cmp")
    assert r["status"]["identical"] and r["truth"]["identical"], r
    assert r["truth"]["paired"] >= DURATION_S / PERIOD_S and r["truth"]["object_max_m"] == 0.0
    assert r["headline"].startswith("identical")
    assert (tmp_path / "cmp" / "report.md").is_file() and (tmp_path / "cmp" / "overlay.png").stat().st_size > 10000


def test_the_paper_robot_from_its_urdf_runs_the_same_maneuver(runs, stack, tmp_path):
    """The robot as an input (issue 21): urdf_fig4_mdes_1 takes the robot from robots/paper.urdf
    (mic_sffr/scenario/urdf.py), the controller gets the scenario resolved (RUN_DIR/scenario.toml) and the
    plant its MJCF from the same tables. The numbers equal base.toml's, so over the bus in lockstep
    every controller status field of every cycle and every truth position must equal
    fig4_mdes_1's run (mic_sffr/analysis/compare_runs.py)."""
    from mic_sffr.analysis import compare_runs
    u = stack("urdf_fig4_mdes_1", "lockstep", DURATION_S, tmp_path / "urdf")
    assert "key 'robot'" not in (u / "controller.log").read_text()
    assert (u / "scenario.toml").read_text().startswith("# urdf_fig4_mdes_1: resolved by")
    r = compare_runs.compare(runs[0], u, tmp_path / "cmp")
    assert r["status"]["identical"] and r["truth"]["identical"], r
    assert r["truth"]["paired"] >= DURATION_S / PERIOD_S


def test_the_mcap_carries_the_robot_posed_as_the_plant_logged_it(runs, tmp_path):
    """Issue 22, Foxglove's 3D panel: telemetry.mcap's /tf (foxglove.FrameTransforms, decoded
    with protobuf from the schema the file itself carries) has one message per MIC_PLANT_TRUTH
    record at its log time. Its base frame sits at the truth's (x0, y0) and turns by psi0, and the
    object frame carried through the object_cm site's offset lands on the object CM that the
    plant's sampler logged (an independent output of the plant, not of this kinematics), to 1e-9 m.
    Every /scene entity is drawn in a frame /tf defines or in world, and the wall is at [obstacle]
    x_m. (Log time is the logger's wall clock: a lockstep run's 10 s pass in about 2.5 s of it.)"""
    import json as _json

    import mujoco
    from google.protobuf import descriptor_pb2, message_factory
    from mcap.reader import make_reader

    from mic_sffr.report import foxglove_scene, telemetry_mcap

    from mic_sffr.telemetry import lcmlog
    run = runs[0]
    out = tmp_path / "t.mcap"
    r = telemetry_mcap.convert(run / "telemetry.lcmlog", out, foxglove_scene.Scene.for_run(run))
    truth = lcmlog.read(run / "telemetry.lcmlog")["MIC_PLANT_TRUTH"]
    assert r["messages"]["/tf"] == truth.n
    m = mujoco.MjModel.from_xml_path(str(run / "plant.xml"))
    site = m.site("object_cm")
    assert m.body(int(m.site_bodyid[site.id])).name == "object"
    cm_local = np.array(m.site_pos[site.id])
    classes = {}
    tfs, scenes = [], []
    with open(out, "rb") as f:
        for schema, channel, msg in make_reader(f).iter_messages(topics=["/tf", "/scene"]):
            if schema.name not in classes:
                fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
                classes[schema.name] = message_factory.GetMessages(fds.file)[schema.name]
            decoded = classes[schema.name].FromString(msg.data)
            (tfs if channel.topic == "/tf" else scenes).append((msg.log_time, decoded))
    assert [t for t, _ in tfs] == [int(u) * 1000 for u in truth.log_utime]

    def rot(qt):
        return np.array([[1 - 2 * (qt.y ** 2 + qt.z ** 2), 2 * (qt.x * qt.y - qt.z * qt.w), 2 * (qt.x * qt.z + qt.y * qt.w)],
                         [2 * (qt.x * qt.y + qt.z * qt.w), 1 - 2 * (qt.x ** 2 + qt.z ** 2), 2 * (qt.y * qt.z - qt.x * qt.w)],
                         [2 * (qt.x * qt.z - qt.y * qt.w), 2 * (qt.y * qt.z + qt.x * qt.w), 1 - 2 * (qt.x ** 2 + qt.y ** 2)]])
    frames = set()
    worst = 0.0
    for k, (_, tf) in enumerate(tfs):
        by = {t.child_frame_id: t for t in tf.transforms}
        frames |= set(by)
        b = by["base"]
        assert (b.translation.x, b.translation.y) == (truth["q"][k][0], truth["q"][k][1])
        assert np.arctan2(rot(b.rotation)[1, 0], rot(b.rotation)[0, 0]) == pytest.approx(
            np.arctan2(np.sin(truth["q"][k][2]), np.cos(truth["q"][k][2])), abs=1e-12)
        o = by["object"]
        cm = np.array([o.translation.x, o.translation.y, o.translation.z]) + rot(o.rotation) @ cm_local
        worst = max(worst, float(np.max(np.abs(cm[:2] - truth["object_position_m"][k]))))
    assert worst < 1e-9, worst
    # /scene: at the first truth message, then at the first one a second (of log time) later, ...
    st = np.array([t for t, _ in scenes], np.int64)
    tt_ns = np.array([t for t, _ in tfs], np.int64)
    assert st[0] == tt_ns[0] and np.all(np.diff(st) >= 10 ** 9)
    assert tt_ns[-1] - st[-1] < 10 ** 9 + int(np.max(np.diff(tt_ns)))
    wall_x = _json.loads((run / "scenario.json").read_text())["obstacle"]["x_m"]
    for _, su in scenes:
        ids = {e.id: e for e in su.entities}
        assert {e.frame_id for e in su.entities} <= frames | {"world"}
        w = ids["wall"].cubes[0]
        assert w.pose.position.x - w.size.x / 2 == pytest.approx(wall_x)
        assert ids["base"].cubes and ids["arm1_link1"].cylinders
