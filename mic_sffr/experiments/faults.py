"""`make faults`: fig4_mdes_1 in lockstep under each bus fault, a controller restart and each attack
of a rogue node without the key, against the clean run.

    python -m mic_sffr.experiments.faults [--seconds S] [--scenario fig4_mdes_1] [--out runs/faults] [--only NAME,...]
                           [--bus udp|vcan0] [--lockstep-timeout-s S] [--realtime]

--realtime runs the clean case and the attack cases in real time (make faults-realtime): each
attack is judged by the sensor-deadline share against the clean run's (at most 0.1 point lower)
instead of bit-identity.

The cases are campaigns/faults.toml, one [[run]] each with its run options; they run on the
campaign runner (mic_sffr/experiments/campaign), one at a time, into OUT/runs/CASE/ (each with its standalone
scenario.toml and result.json). Each case is one `mic_sffr/stack/run_stack.py --mode lockstep --faults RULES` run (udp in the stack's
network namespace, or SocketCAN vcan0: `make faults BUS=vcan0` runs the whole campaign inside the
user-mode-Linux guest of tools/vcan/with-vcan.sh where the host kernel has no vcan; the faults are injected in both nodes' receive path by the FaultDriver,
firmware/bus/include/mic/bus/fault_driver.hpp, seeded, so every case is reproducible). Rules name
DBC messages (SENSOR_NAV, CMD_ACTUATORS, ...): their IDs come from firmware/can/mic.dbc.

Per case, in runs/faults/report.md and report.json:
- object error: RMS of |e| (the controller's object error) over the run, and its ratio to the
  clean run's; the largest distance of the object (plant truth) from the clean run's at the same plant
  time (a restart starts the cycles again; where SYNCs were lost, plant time lags the cycles);
- modes: entries into hold and safe, the final mode and its reason;
- counters: the faults injected (both nodes' `mic_bus_faults` lines), the controller's sensor
  timeouts, stale frames and E2E rejections, the plant's rejected frames by kind;
- crashed: any node not ending with exit 0 (or 130 on the stop signal);
- late frames: stale sensor frames in a case without a delay rule. In lockstep a frame is stale
  only when it arrived after the controller's lockstep timeout (the host's timing, not a fault,
  then made that cycle a hold), so such a case's verdicts are not the fault's alone: the report
  names them. The timeout (--lockstep-timeout-s) is 0.05 s on udp and 2 s on vcan: the UML guest on
  a loaded host delivered 2.7 % of the cycles' sensor frames later than 50 ms (max 0.9 s), which
  with 0.05 s gave the clean run 196 timeouts and a safe entry. Each frame that never comes costs
  one timeout of wall time.
Targets (issue 11): 1 % random sensor loss keeps the object within 2x the clean run's error with
no safe entry; a 100 ms sensor burst gives hold, then safe (the scenario's
safe_after_missed_cycles), and recovers as the cycle contract says: a controller that went safe
on sensor loss is reset when a complete fresh set returns (counted in `recoveries`); a safe of
the supervisor (loss_of_control, holds_too_frequent) stays latched.
"""
from __future__ import annotations

import argparse
import json
import math
import re
import sys
from pathlib import Path

import numpy as np

from mic_sffr.telemetry import lcmlog
from mic_sffr.telemetry import telemetry_types as tt

REPO = Path(__file__).resolve().parents[2]

#: the cases: campaigns/faults.toml, one [[run]] each (its run options: faults with DBC message
#: names, an attack of mic_sffr/stack/attack.py, or a controller restart; labels.kind: clean, fault,
#: restart, attack or decoy; labels.expected: what the cycle contract says should happen). Every
#: attack must leave the run bit-identical to the clean one (every field of MIC_CONTROLLER_STATUS
#: and MIC_PLANT_TRUTH, every cycle), with no hold or safe, and each node must count every frame the
#: rogue sent as a rejection (by kind in the table: nothing dropped silently). The decoy (real time
#: only) is the control experiment: the rogue's own load without a frame reaching a node.
CAMPAIGN = REPO / "campaigns" / "faults.toml"
#: the controller's wait for sensor frames that will never come (wall time), per bus: it must exceed
#: every SYNC-to-sensor latency of the host, or a late frame becomes a hold (counted: late frames)
LOCKSTEP_TIMEOUT_S = {"udp": 0.05, "vcan": 2.0}
#: the share of cycles that may wait out the timeout, for each run's own time limit
WAITING_SHARE = 0.1


def lockstep_timeout_s(bus: str) -> float:
    return LOCKSTEP_TIMEOUT_S["vcan" if bus.startswith("vcan") else "udp"]


def late_frames(r: dict) -> int:
    """Stale sensor frames of a case whose rules delay nothing: frames after the lockstep timeout
    (an attack case's stale frames are the rogue's replays; a duplicating case's, copies read in
    the next cycle)."""
    rules = r.get("rules") or ""
    return 0 if "delay" in rules or ":dup:" in rules or r.get("attack") else int(r.get("stale_frames") or 0)


def dbc_ids() -> dict[str, int]:
    import cantools
    db = cantools.database.load_file(str(REPO / "firmware" / "can" / "mic.dbc"))
    return {m.name: m.frame_id for m in db.messages}


def rules_with_ids(rules: str, ids: dict[str, int], seed: int) -> str:
    """'SENSOR_NAV:drop:0.01' -> '0x180:drop:0.01' (names from the DBC), plus the seed."""
    out = []
    for r in filter(None, rules.split(",")):
        name, rest = r.split(":", 1)
        if name not in ids:
            raise SystemExit(f"faults: {r!r}: no message {name!r} in firmware/can/mic.dbc")
        out.append(f"0x{ids[name]:x}:{rest}")
    return ",".join(out + [f"seed={seed}"]) if out else ""


def fault_lines(run_dir: Path) -> dict[str, dict]:
    """The `mic_bus_faults: {...}` line each node printed at exit."""
    out = {}
    for node, log in (("controller", "controller.log"), ("plant", "plant.log")):
        p = run_dir / log
        if p.exists():
            for line in p.read_text(errors="replace").splitlines():
                m = re.match(r"mic_bus_faults: (\{.*\})", line)
                if m:
                    out[node] = json.loads(m.group(1))
    return out


def trajectory(run_dir: Path) -> dict:
    """Every field of the controller's status and the plant's truth, every cycle (lockstep: a
    deterministic function of the scenario; bit-identity is the attack cases' target)."""
    log = lcmlog.read(run_dir / "telemetry.lcmlog")
    return {ch: log[ch].fields for ch in ("MIC_CONTROLLER_STATUS", "MIC_PLANT_TRUTH")}


def differences(a: dict, b: dict) -> list[str]:
    """Fields (channel.field) of two trajectories that are not bit-identical."""
    out = []
    for ch in sorted(set(a) | set(b)):
        fa, fb = a.get(ch, {}), b.get(ch, {})
        for f in sorted(set(fa) | set(fb)):
            x, y = np.asarray(fa.get(f, [])), np.asarray(fb.get(f, []))
            same = x.shape == y.shape and (np.array_equal(x, y, equal_nan=True) if x.dtype.kind == "f"
                                           else np.array_equal(x, y))
            if not same:
                out.append(f"{ch}.{f}")
    return out


def controller_rejected(cs: dict) -> int:
    """Every frame the controller rejected: its receiver's checks by kind and what its driver dropped."""
    e, g = cs.get("e2e") or {}, cs.get("garbage") or {}
    return int(sum(e.get(k, 0) for k in ("bad_crc", "repeated", "stale", "wrong_length", "unknown_id", "not_receiver"))
               + sum(g.get(k, 0) for k in ("bad_envelope", "unsupported", "auth_failed")))


def series(run_dir: Path) -> dict:
    log = lcmlog.read(run_dir / "telemetry.lcmlog")
    st, tr = log["MIC_CONTROLLER_STATUS"], log["MIC_PLANT_TRUTH"]
    return dict(mode=st["mode"], reason=st["mode_reason"], err=st["object_error_m"], cycle=st["cycle"],
                truth_cycle=tr["utime"], truth_pos=tr["object_position_m"])   # plant time (us): a restart keeps it


def analyse(case: str, info: dict, s: dict, clean: dict | None, modes: dict[str, int]) -> dict:
    cs, ps = info.get("controller_summary") or {}, info.get("plant_summary") or {}
    m = np.asarray(s["mode"], dtype=int)
    entries = {k: int(np.sum((m[1:] == modes[k]) & (m[:-1] != modes[k]))) for k in ("HOLD", "SAFE")}
    rms = float(np.sqrt(np.mean(np.sum(np.asarray(s["err"]) ** 2, axis=1)))) if len(m) else math.nan
    res = dict(case=case, cycles=int(len(m)), rms_object_error_m=rms, hold_entries=entries["HOLD"],
               safe_entries=entries["SAFE"], final_mode=cs.get("final_mode"), final_reason=cs.get("final_reason"),
               recoveries=cs.get("recoveries"), sensor_timeouts=cs.get("sensor_timeouts"), stale_frames=cs.get("stale_frames"),
               e2e={k: v for k, v in (cs.get("e2e") or {}).items() if k not in ("ok", "counter_gap")},
               garbage={k: v for k, v in (cs.get("garbage") or {}).items() if k not in ("wrong_length", "unknown_id")},
               counter_gap=(cs.get("e2e") or {}).get("counter_gap"), plant_counter_gap=ps.get("counter_gap"),
               plant_rejected=ps.get("rejected_by_kind"), plant_commands_applied=ps.get("commands_applied"),
               controller_rejected_total=controller_rejected(cs), plant_rejected_total=ps.get("rejected"),
               plant_watchdog_tripped=ps.get("watchdog_tripped"),
               injected=fault_lines(Path(info["run_dir"])), wall_s=cs.get("wall_s"),
               exit_codes=info.get("exit_codes"),
               crashed=any(rc not in (0, 130) for rc in (info.get("exit_codes") or {}).values()))
    if clean is not None:
        res["error_ratio"] = rms / clean["rms"] if clean["rms"] > 0 else math.nan
        ic = {int(c): i for i, c in enumerate(clean["truth_cycle"])}
        d = [1e3 * float(np.hypot(*(np.asarray(p) - np.asarray(clean["truth_pos"][ic[int(c)]]))))
             for c, p in zip(s["truth_cycle"], s["truth_pos"]) if int(c) in ic]
        res["max_distance_from_clean_mm"] = max(d) if d else None
    return res


#: real time: an attack may cost at most this share of met sensor deadlines (issue 24: 0.1 point)
REALTIME_SHARE_MARGIN = 0.001


def attack_result(info: dict, traj: dict, clean_traj: dict | None, r: dict, clean: dict | None,
                  realtime: bool = False) -> dict:
    """An attack case against the clean run: bit-identity (lockstep) or the deadline share within
    REALTIME_SHARE_MARGIN of the clean run's (real time), and every rogue frame counted by both nodes."""
    at = info.get("attack") or {}
    sent = int(sum((at.get("sent") or {}).values()))
    share = (info.get("controller_summary") or {}).get("deadline_share_met")
    clean_share = clean.get("share") if clean else None
    if realtime:
        diffs = [] if share is not None and clean_share is not None and \
            share >= clean_share - REALTIME_SHARE_MARGIN else ["deadline share"]
    else:
        diffs = differences(traj, clean_traj) if clean_traj is not None else ["no clean run"]
    base = clean.get("rejected", (0, 0)) if clean else (0, 0)
    beyond = {"controller": r["controller_rejected_total"] - base[0],
              "plant": (r["plant_rejected_total"] or 0) - base[1]}
    calm = r["safe_entries"] == 0 and (realtime or r["hold_entries"] == 0)
    # lockstep: exactly the rogue's frames beyond the clean run's; real time: each node's total at
    # least them (a genuine frame that came late is rejected as stale too, and how many did varies
    # from run to run, so the clean run's count is no baseline there)
    if realtime:
        counted = r["controller_rejected_total"] >= sent and (r["plant_rejected_total"] or 0) >= sent
    else:
        counted = all(n == sent for n in beyond.values())
    ok = not diffs and calm and not r["crashed"] and sent > 0 and counted
    verdict = "control" if str(r.get("attack") or "").startswith("decoy") else "PASS" if ok else "MISS"
    return dict(attack_sent=sent, attack_captured=at.get("captured"), identical_to_clean=not diffs,
                deadline_share_met=share, clean_deadline_share_met=clean_share,
                differing_fields=diffs[:6], rejected_beyond_clean=beyond, attack_verdict=verdict)


def markdown(rows: list[dict], seconds: float, scenario: str, bus: str = "udp",
             timeout_s: float | None = None, realtime: bool = False, seed: int | None = None) -> str:
    where = "udp multicast in the stack's network namespace" if bus == "udp" else f"SocketCAN {bus}"
    timeout_s = lockstep_timeout_s(bus) if timeout_s is None else timeout_s
    mode = "real time" if realtime else "lockstep"
    seed = load_campaign().seed if seed is None else seed
    L = [f"# Bus faults: {scenario}, {seconds:g} s {mode} per case (seed {seed}), on {where}", "",
         ("The controller's sensor deadline: 0.6 of the period after its release." if realtime else
          f"Lockstep timeout (the controller's wait for a cycle's sensor frames): {timeout_s:g} s."), "",
         "Faults are injected on reception in both nodes (FaultDriver); the bus log holds the wire. "
         "error ratio = RMS |object error| / the clean run's. Targets: 1 % sensor loss -> ratio <= 2, "
         "no safe; 100 ms sensor burst -> hold, then safe, then recovery (reset, run).", "",
         "| case | injected | error ratio | max dist. from clean (mm) | holds | safe | recoveries | final mode (reason) "
         "| sensor timeouts | stale | E2E rejected | plant rejected | crashed | expected |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        inj = "; ".join(f"{n}: " + ", ".join(f"{k} {v}" for k, v in d.items() if k != "seen" and v)
                        for n, d in (r.get("injected") or {}).items() if any(v for k, v in d.items() if k != "seen"))
        e2e = ", ".join(f"{k} {v}" for k, v in (r.get("e2e") or {}).items() if v) or "0"
        pr = ", ".join(f"{k} {v}" for k, v in (r.get("plant_rejected") or {}).items() if v) or "0"
        ratio = r.get("error_ratio")
        dist = r.get("max_distance_from_clean_mm")
        L.append(f"| {r['case']} | {inj or '-'} | {'-' if ratio is None else f'{ratio:.2f}'} | "
                 f"{'-' if dist is None else f'{dist:.1f}'} | {r['hold_entries']} | {r['safe_entries']} | {r.get('recoveries')} | "
                 f"{r['final_mode']} ({r['final_reason']}) | {r['sensor_timeouts']} | {r['stale_frames']} | {e2e} | "
                 f"{pr} | {'YES' if r['crashed'] else 'no'} | {r.get('expected', '')} |")
    att = [r for r in rows if r.get("attack")]
    judged = [r for r in att if r.get("attack_verdict") != "control"]
    if att:
        L += ["", "## Attacks: a rogue node without the key (mic_sffr/stack/attack.py)", "",
              "The rogue listens from the start, captures the first 0.5 s of frames, then attacks until 0.3 s "
              "before the end. Target (issue 24): "
              + ("the sensor deadline met in a share of the cycles at most 0.1 point below the clean run's, "
                 "no safe" if realtime else
                 "every field of MIC_CONTROLLER_STATUS and MIC_PLANT_TRUTH bit-identical to the clean run's in "
                 "every cycle, no hold or safe")
              + (", and each node counts at least every rogue frame as a rejection (late genuine frames are "
                 "rejected too, a number that varies run to run)." if realtime else
                 ", and each node counts every rogue frame as a rejection (rejected beyond the clean run = "
                 "frames sent)."), "",
              f"| case | attack | frames sent | {'deadline met % (clean)' if realtime else 'bit-identical'} | holds "
              "| safe | controller rejected beyond clean "
              "| plant rejected beyond clean | controller rejections by kind | plant rejected by kind | verdict |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in att:
            if r.get("crashed"):
                L.append(f"| {r['case']} | `{r['attack']}` | - | - | - | - | - | - | - | - | **MISS** (crashed: "
                         f"{r.get('final_reason')}) |")
                continue
            b = r.get("rejected_beyond_clean") or {}
            e2e = ", ".join(f"{k} {v}" for k, v in {**(r.get("e2e") or {}), **(r.get("garbage") or {})}.items()
                            if v) or "0"
            pr = ", ".join(f"{k} {v}" for k, v in (r.get("plant_rejected") or {}).items() if v) or "0"
            if realtime:
                sh, cl = r.get("deadline_share_met"), r.get("clean_deadline_share_met")
                ident = f"{100 * sh:.2f} ({100 * cl:.2f})" if sh is not None and cl is not None else "-"
            else:
                ident = "yes" if r.get("identical_to_clean") else "no: " + ", ".join(r.get("differing_fields") or [])
            L.append(f"| {r['case']} | `{r['attack']}` | {r.get('attack_sent')} | {ident} | {r['hold_entries']} | "
                     f"{r['safe_entries']} | {b.get('controller')} | {b.get('plant')} | {e2e} | {pr} | "
                     f"**{r.get('attack_verdict')}** |")
    tgt = {r["case"]: r for r in rows}
    L += ["", "## Targets", ""]
    if "sensor_loss_1pct" in tgt:
        r = tgt["sensor_loss_1pct"]
        ok = r.get("error_ratio") is not None and r["error_ratio"] <= 2.0 and r["safe_entries"] == 0
        L.append(f"- 1 % random sensor loss: error ratio {r.get('error_ratio', float('nan')):.2f} (<= 2), "
                 f"safe entries {r['safe_entries']} (0): **{'PASS' if ok else 'MISS'}**")
        dropped = int(sum(d.get("dropped", 0) for d in (r.get("injected") or {}).values()))
        if dropped:
            ratio = (r.get("sensor_timeouts") or 0) / dropped
            L.append(f"- one lost frame costs at most one cycle (issue 24): {r.get('sensor_timeouts')} sensor timeouts "
                     f"for {dropped} frames dropped, {ratio:.2f} per frame (<= 1): **{'PASS' if ratio <= 1.0 else 'MISS'}**")
    if "sensor_burst_100ms" in tgt:
        r = tgt["sensor_burst_100ms"]
        ok = r["hold_entries"] >= 1 and r["safe_entries"] >= 1 and r["final_mode"] == "run" and (r.get("recoveries") or 0) >= 1
        L.append(f"- 100 ms sensor burst: hold entries {r['hold_entries']}, safe entries {r['safe_entries']}, "
                 f"recoveries {r.get('recoveries')}, final mode {r['final_mode']} ({r['final_reason']}): "
                 f"**{'PASS' if ok else 'MISS'}**")
    if judged:
        ok = [r for r in judged if r.get("attack_verdict") == "PASS"]
        L.append(f"- attacks: {len(ok)} of {len(judged)} "
                 f"{'within 0.1 point of the clean deadline share' if realtime else 'bit-identical to the clean run'}"
                 f" with every rogue frame "
                 f"counted by both nodes: **{'PASS' if len(ok) == len(judged) else 'MISS'}**"
                 + ("" if len(ok) == len(judged) else f" ({', '.join(r['case'] for r in judged if r not in ok)})"))
        ctl = [r for r in att if r.get("attack_verdict") == "control"]
        for r in ctl:
            L.append(f"- control ({r['case']}: {r.get('expected')}): deadline met "
                     f"{100 * (r.get('deadline_share_met') or 0):.2f} % against the clean run's "
                     f"{100 * (r.get('clean_deadline_share_met') or 0):.2f} %")
    L.append(f"- crashed: {', '.join(r['case'] for r in rows if r['crashed']) or 'none'}")
    for r in rows:
        if r.get("restart_at_s") is not None and not r.get("crashed"):
            d = r.get("max_distance_from_clean_mm")
            ok = r["safe_entries"] == 0 and r.get("joined_running_plant") and d is not None and d < 5.0
            L.append(f"- controller restart at {r['restart_at_s']:g} s (issue 24): joined the plant under way "
                     f"{r.get('joined_running_plant')}, safe entries {r['safe_entries']} (0), object at most "
                     f"{'-' if d is None else f'{d:.2f}'} mm from the clean run (< 5): **{'PASS' if ok else 'MISS'}**")
    late = [f"{r['case']} ({late_frames(r)})" for r in rows if late_frames(r)]
    L += ["", "## Timing", ""]
    if realtime:
        L.append("- stale sensor frames of the clean run (after the controller's drain deadline: this machine's "
                 f"timing): {', '.join(late) or 'none'}")
    else:
        L.append("- late frames (stale without a delay rule: arrived after the lockstep timeout, so the host's timing "
                 "made those cycles holds; the verdicts of these cases are not the faults' alone): "
                 f"{', '.join(late) or 'none'}")
    walls = [f"{r['case']} {r['wall_s']:.0f}" for r in rows if r.get("wall_s") is not None]
    if walls:
        L.append(f"- controller wall time per case (s): {', '.join(walls)}")
    return "\n".join(L) + "\n"


def load_campaign(path: Path = CAMPAIGN):
    from mic_sffr.experiments.campaign import spec
    return spec.load(path)


def cases(c, realtime: bool, only: list[str] | None) -> list:
    """The campaign's runs this invocation makes (spec.Entry): in lockstep every one but the decoy;
    in real time the clean run, the attacks and the decoy; --only: those and the clean run."""
    kinds = ("clean", "attack", "decoy") if realtime else ("clean", "fault", "restart", "attack")
    every = [e for e in c.entries if e.labels.get("kind") in kinds]
    if only:
        unknown = sorted(set(only) - {e.name for e in every})
        if unknown:
            raise SystemExit(f"faults: --only: no case {unknown[0]!r} (cases: {', '.join(e.name for e in every)})")
        every = [e for e in every if e.labels.get("kind") == "clean" or e.name in only]
    return every


def main(argv=None) -> int:
    import dataclasses

    from mic_sffr.stack import stack
    from mic_sffr.experiments.campaign import runner

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=None, help="run length (default: the campaign's)")
    ap.add_argument("--scenario", default=None, help="the scenario of every case (default: the campaign's)")
    ap.add_argument("--out", type=Path, default=REPO / "runs" / "faults")
    ap.add_argument("--only", default=None, help="comma-separated case names (clean is always run)")
    ap.add_argument("--bus", default="udp", help="udp (default) or a SocketCAN vcan interface (vcan0)")
    ap.add_argument("--realtime", action="store_true",
                    help="the attack cases in real time (judged by the deadline share against the clean run's)")
    ap.add_argument("--lockstep-timeout-s", type=float, default=None,
                    help="the controller's wait for sensor frames (default: 0.05 on udp, 2 on vcan)")
    ap.add_argument("--campaign", type=Path, default=CAMPAIGN, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    timeout = lockstep_timeout_s(a.bus) if a.lockstep_timeout_s is None else a.lockstep_timeout_s
    if not timeout > 0:
        raise SystemExit(f"faults: --lockstep-timeout-s {a.lockstep_timeout_s}: must be > 0")
    c = load_campaign(a.campaign)
    ids, modes = dbc_ids(), tt.node_states()
    entries = []
    for e in cases(c, a.realtime, a.only.split(",") if a.only else None):
        opts = dict(e.options)
        if opts.get("faults"):
            opts["faults"] = rules_with_ids(opts["faults"], ids, c.seed)
        if not a.realtime:
            opts["lockstep_timeout_s"] = timeout
        entries.append(dataclasses.replace(e, scenario=a.scenario or e.scenario, options=opts))
    seconds = a.seconds or c.duration_s
    # one campaign run per case, in the output folder's runs/ (the campaign runner: the one loop
    # for many runs); a real-time campaign runs one case at a time
    c = dataclasses.replace(c, name=a.out.name, entries=entries, duration_s=seconds,
                            mode="realtime" if a.realtime else "lockstep")
    scenario = entries[0].scenario
    runner.interruptible()
    # one at a time: in lockstep a case's frames must come within the lockstep timeout, and a
    # second run beside it (with its rogue) would make late frames more likely
    res = runner.run_campaign(c, a.out.parent, stack.build_dir(), workers=1, bus=a.bus, reuse=False,
                              timeout_s=300 + 60 * seconds + WAITING_SHARE * seconds * 1000 * timeout,  # 1 kHz cycles
                              measure=False)
    if res["interrupted"]:
        print("faults: interrupted", file=sys.stderr)
        return 130
    by_name = {r["run_id"]: r for r in res["results"]}
    order = sorted(entries, key=lambda e: e.labels.get("kind") != "clean")    # the clean run first: the reference
    rows, clean, clean_traj = [], None, None
    for e in order:
        name, rules, attack = e.name, e.options.get("faults", ""), e.options.get("attack")
        restart_at, expected = e.options.get("restart_controller_at_s"), e.labels.get("expected", "")
        res_ = by_name[name]
        run_dir = runner.here(res_["run_dir"])
        info = _run_info(run_dir)
        if res_["status"] != "ok" or info is None:
            rows.append(dict(case=name, expected=expected, crashed=True, hold_entries=0, safe_entries=0,
                             final_mode=None, final_reason=str(res_.get("error"))[:200], sensor_timeouts=None,
                             stale_frames=None, attack=attack))
            print(f"{name}: FAILED: {res_.get('error')}", flush=True)
            continue
        s = series(run_dir)
        if name == "clean":
            clean = dict(rms=None, truth_cycle=s["truth_cycle"], truth_pos=s["truth_pos"])
            clean_traj = trajectory(run_dir)
        r = analyse(name, info, s, clean if name != "clean" else None, modes)
        if name == "clean":
            clean["rms"] = r["rms_object_error_m"]
            clean["rejected"] = (r["controller_rejected_total"], r["plant_rejected_total"])
            clean["share"] = (info.get("controller_summary") or {}).get("deadline_share_met")
        r["expected"], r["rules"], r["attack"] = expected, rules, attack
        if restart_at is not None:
            first = info.get("controller_summary_before_restart") or {}
            r.update(restart_at_s=restart_at, joined_running_plant=(info.get("controller_summary") or {}).get(
                "joined_running_plant"), final_mode_before_restart=first.get("final_mode"))
        if attack:
            r.update(attack_result(info, trajectory(run_dir), clean_traj, r, clean, a.realtime))
        rows.append(r)
        print(f"{name}: holds {r['hold_entries']}, safe {r['safe_entries']}, final {r['final_mode']} "
              f"({r['final_reason']}), ratio {r.get('error_ratio', 1.0):.2f}"
              + (f", LATE FRAMES {late_frames(r)}" if late_frames(r) else "")
              + (f", sent {r['attack_sent']}, identical {r['identical_to_clean']}, verdict {r['attack_verdict']}"
                 if attack else ""), flush=True)
    rows.sort(key=lambda r: [e.name for e in entries].index(r["case"]))
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "report.json").write_text(json.dumps(rows, indent=1, default=float) + "\n")
    (a.out / "report.md").write_text(markdown(rows, seconds, scenario, a.bus, timeout, a.realtime, c.seed))
    print(f"faults: {a.out / 'report.md'}")
    if any(late_frames(r) for r in rows) and not a.realtime:
        print(f"faults: WARNING: sensor frames later than the lockstep timeout ({timeout:g} s) in "
              f"{', '.join(r['case'] for r in rows if late_frames(r))}: the host's timing entered those verdicts "
              "(--lockstep-timeout-s)", flush=True)
    return 1 if any(r.get("crashed") or r.get("attack_verdict") == "MISS" for r in rows) else 0


def _run_info(run_dir: Path) -> dict | None:
    """A case's run.json (what analyse reads), None when the run left none."""
    p = run_dir / "run.json"
    return json.loads(p.read_text()) if p.exists() else None


if __name__ == "__main__":
    sys.exit(main())
