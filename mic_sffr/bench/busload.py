"""Worst-case bus load and frame response times on a physical CAN FD bus, from the DBC.

Usage (repo root)::

    .venv/bin/python -m mic_sffr.bench.busload [--dbc firmware/can/mic.dbc]
        [--nominal-bps 1e6] [--data-bps 5e6] [--rate-hz R] [--jitter-us NAME=US ...]
        [--json out.json] [--md out.md]

1. Frame length, worst-case bit stuffing
----------------------------------------
Classic CAN (Davis, Burns, Bril, Lukkien 2007, Real-Time Systems 35:239-272, Eq. 1;
Tindell, Burns, Wellings 1994)::

    C = (g + 8 s + 13 + floor((g + 8 s - 1) / 4)) * tau_bit,   g = 34 (11-bit ID), 54 (29-bit)

g + 8 s bits (SOF .. CRC) are subject to stuffing, 13 are not (CRC delimiter, ACK slot
and delimiter, 7 EOF bits, 3 IFS bits); the worst case is one stuff bit after the first 5
bits and then one after every 4 (the stuff bit itself starts the next run). 8 bytes, 11-bit
ID: 135 bits.

CAN FD (ISO 11898-1:2015 frame layout; the field list is the standard's, the worst-case
counting below is this tool's and is deliberately conservative)::

    arbitration phase, nominal rate:  A = SOF 1 + ID 11 + RRS 1 + IDE 1 + FDF 1 + res 1 + BRS 1 = 17
                                      (29-bit ID: SOF 1 + ID 11 + SRR 1 + IDE 1 + ID-ext 18
                                       + RRS 1 + FDF 1 + res 1 + BRS 1 = 36)
                                      + s_a = floor((A - 1) / 4) dynamic stuff bits
    data phase, data rate:            ESI 1 + DLC 4 + 8 n data bits
                                      + (S - s_a) dynamic stuff bits,
                                        S = floor((A + 5 + 8 n - 1) / 4)  (whole SOF..data region)
                                      + stuff count 4 + CRC 17 (n <= 16) or 21 (n > 16)
                                      + fixed stuff bits F = 1 + floor((4 + crc - 1) / 4)
                                        (one before the stuff count, one after every 4th bit
                                         of the CRC field: 6 for CRC-17, 7 for CRC-21)
    back at nominal rate:             CRC delimiter 1 + ACK slot 1 + ACK delimiter 1
                                      + EOF 7 + IFS 3 = 13

    C = (A + s_a + 13) / f_nominal + (10 + 8 n + S - s_a + 4 + crc + F) / f_data

Conservative choices where the bit-level detail is uncertain or controller-dependent:
- the stuff bit that can follow BRS is charged at the nominal rate (s_a counts it), and the
  dynamic stuff bits of the whole region are bounded together (the same worst-case pattern
  reaches both bounds, so the maximum of the time is at s_a and S together);
- a dynamic stuff bit at the end of the data field is counted in addition to the first
  fixed stuff bit (ISO replaces it; counting both can only overestimate);
- the CRC delimiter, in which the bit rate switches back, is charged wholly at the nominal
  rate; the switch inside BRS is charged wholly nominal too (BRS is in A);
- n is the payload rounded up to the next CAN FD length (0-8, 12, 16, 20, 24, 32, 48, 64).
A frame without bit-rate switch (BRS = 0) is counted with f_data = f_nominal.

Hand-derived CAN FD counts (11-bit ID, BRS), used by the tests:
  n = 8:  A 17 + s_a 4 + tail 13 = 34 nominal; data 1+4+64 + (21-4) + 4+17+6 = 113  -> 56.6 us
  n = 64: 34 nominal; data 1+4+512 + (133-4) + 4+21+7 = 678                         -> 169.6 us
  (at 1 Mbit/s / 5 Mbit/s)

2. Bus load
-----------
U = sum_m C_m / T_m, T_m = GenMsgCycleTime of the DBC (ms). ``--rate-hz R`` treats the
control-cycle frames (GenMsgCycleTime missing/0, or equal to the DBC's smallest cycle time)
as sent at R; the others keep their DBC cycle time.

3. Worst-case response time (Davis et al. 2007, Sec. 4, the revised analysis)
-----------------------------------------------------------------------------
Non-preemptive fixed priority by arbitration ID (lower ID wins; an 11-bit ID beats a 29-bit
ID with the same 11 base bits). For frame m with queuing jitter J_m, period T_m, deadline
D_m (= T_m unless given), tau_bit the nominal bit time:

    B_m   = max_{k in lp(m)} C_k                       (0 for the lowest priority)
    t_m   = B_m + sum_{k in hp(m) + m} ceil((t_m + J_k) / T_k) C_k       (level-m busy period)
    Q_m   = ceil((t_m + J_m) / T_m)                    (instances in the busy period)
    w_m(q)= B_m + q C_m + sum_{k in hp(m)} ceil((w_m(q) + J_k + tau_bit) / T_k) C_k
    R_m(q)= J_m + w_m(q) - q T_m + C_m,   R_m = max_{q = 0 .. Q_m - 1} R_m(q)

Tindell et al. 1994 (``wcrt_tindell``, q = 0 only) is kept for comparison: it is optimistic
when the busy period holds more than one instance of m (Davis et al. 2007, Sec. 3).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
DEFAULT_DBC = REPO / "firmware" / "can" / "mic.dbc"

FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)


class BusLoadError(ValueError):
    """Bad input (message names the frame / argument)."""


# --------------------------------------------------------------------------------------------
# Frame length
# --------------------------------------------------------------------------------------------

def classic_bits(n: int, extended: bool = False) -> int:
    """Worst-case bits of a classic CAN data frame with n bytes, IFS included (Davis Eq. 1)."""
    if not 0 <= n <= 8:
        raise BusLoadError(f"classic CAN payload must be 0..8 bytes, got {n}")
    g = 54 if extended else 34
    return g + 8 * n + 13 + (g + 8 * n - 1) // 4


def fd_length(n: int) -> int:
    """Payload rounded up to the next valid CAN FD data length."""
    for L in FD_LENGTHS:
        if L >= n:
            return L
    raise BusLoadError(f"CAN FD payload must be <= 64 bytes, got {n}")


@dataclass(frozen=True)
class FdBits:
    """Worst-case bit counts of one CAN FD frame, split by the rate they are sent at."""
    payload: int                # bytes on the wire (rounded up to a CAN FD length)
    arbitration: int            # SOF..BRS fields
    arbitration_stuff: int      # dynamic stuff bits charged at the nominal rate
    data_fields: int            # ESI + DLC + data
    data_stuff: int             # dynamic stuff bits charged at the data rate
    crc_field: int              # stuff count + CRC + fixed stuff bits
    tail: int                   # CRC delimiter, ACK, EOF, IFS
    crc_len: int

    @property
    def nominal_bits(self) -> int:
        return self.arbitration + self.arbitration_stuff + self.tail

    @property
    def data_bits(self) -> int:
        return self.data_fields + self.data_stuff + self.crc_field

    @property
    def total_bits(self) -> int:
        return self.nominal_bits + self.data_bits


def fd_bits(n: int, extended: bool = False) -> FdBits:
    n = fd_length(n)
    A = 36 if extended else 17
    s_a = (A - 1) // 4
    L = A + 1 + 4 + 8 * n                       # dynamically stuffed region SOF .. last data bit
    S = (L - 1) // 4
    crc = 17 if n <= 16 else 21
    F = 1 + (4 + crc - 1) // 4
    return FdBits(payload=n, arbitration=A, arbitration_stuff=s_a, data_fields=1 + 4 + 8 * n,
                  data_stuff=S - s_a, crc_field=4 + crc + F, tail=13, crc_len=crc)


def fd_time_s(n: int, nominal_bps: float, data_bps: float, extended: bool = False,
              brs: bool = True) -> float:
    b = fd_bits(n, extended)
    fd = data_bps if brs else nominal_bps
    return b.nominal_bits / nominal_bps + b.data_bits / fd


# --------------------------------------------------------------------------------------------
# Response-time analysis
# --------------------------------------------------------------------------------------------

@dataclass
class Msg:
    name: str
    id: int
    C: float                    # worst-case transmission time, s
    T: float                    # period (minimum inter-arrival), s
    J: float = 0.0              # queuing jitter, s
    D: float | None = None      # deadline, s (None: T)
    extended: bool = False

    @property
    def deadline(self) -> float:
        return self.T if self.D is None else self.D

    def prio_key(self) -> tuple:
        base = (self.id >> 18) if self.extended else self.id
        return (base, 1 if self.extended else 0, self.id)


@dataclass
class Wcrt:
    name: str
    R: float                    # worst-case response time, s (inf: unbounded)
    B: float
    busy_period: float
    Q: int
    worst_q: int
    schedulable: bool
    R_q: list[float] = field(default_factory=list)


_EPS = 1e-12


def _ceil(x: float) -> int:
    # ceil robust to float noise: 2.0000000000001 -> 2
    return math.ceil(x - _EPS)


def _sorted(msgs: list[Msg]) -> list[Msg]:
    ids = [m.prio_key() for m in msgs]
    if len(set(ids)) != len(ids):
        raise BusLoadError("two frames share an arbitration ID")
    return sorted(msgs, key=Msg.prio_key)


def _fixpoint(f, x0: float, limit: float) -> float:
    x = x0
    for _ in range(100000):
        nx = f(x)
        if nx > limit:
            return math.inf
        if abs(nx - x) <= 1e-15 + 1e-12 * abs(x):
            return nx
        x = nx
    return math.inf


def wcrt_davis(msgs: list[Msg], tau_bit: float, horizon: float | None = None) -> list[Wcrt]:
    """Revised CAN response-time analysis (Davis et al. 2007, Sec. 4). Results in the
    input order. ``horizon`` bounds busy periods (default: 1000 x the longest period)."""
    order = _sorted(msgs)
    U = sum(m.C / m.T for m in msgs)
    limit = horizon if horizon is not None else 1000.0 * max(m.T for m in msgs)
    out: dict[str, Wcrt] = {}
    for i, m in enumerate(order):
        hp, lp = order[:i], order[i + 1:]
        B = max((k.C for k in lp), default=0.0)
        hep = hp + [m]
        t = _fixpoint(lambda t: B + sum(_ceil((t + k.J) / k.T) * k.C for k in hep), m.C, limit)
        if math.isinf(t) or U > 1.0 + 1e-12:
            out[m.name] = Wcrt(m.name, math.inf, B, math.inf, 0, -1, False)
            continue
        Q = _ceil((t + m.J) / m.T)
        Rq = []
        for q in range(Q):
            w = _fixpoint(lambda w: B + q * m.C + sum(_ceil((w + k.J + tau_bit) / k.T) * k.C
                                                      for k in hp), B + q * m.C, limit)
            Rq.append(m.J + w - q * m.T + m.C)
        R = max(Rq)
        out[m.name] = Wcrt(m.name, R, B, t, Q, Rq.index(R), R <= m.deadline + 1e-12, Rq)
    return [out[m.name] for m in msgs]


def wcrt_tindell(msgs: list[Msg], tau_bit: float) -> list[Wcrt]:
    """The original analysis (Tindell et al. 1994): the first instance only. Optimistic when
    the level-m busy period exceeds T_m; kept to show the difference, never for a verdict."""
    order = _sorted(msgs)
    out = {}
    limit = 1000.0 * max(m.T for m in msgs)
    for i, m in enumerate(order):
        hp, lp = order[:i], order[i + 1:]
        B = max((k.C for k in lp), default=0.0)
        w = _fixpoint(lambda w: B + sum(_ceil((w + k.J + tau_bit) / k.T) * k.C for k in hp), B, limit)
        R = m.J + w + m.C
        out[m.name] = Wcrt(m.name, R, B, math.nan, 1, 0, R <= m.deadline, [R])
    return [out[m.name] for m in msgs]


def simulate(msgs: list[Msg], offsets: dict[str, float] | None = None, until: float | None = None
             ) -> dict[str, float]:
    """Event-driven simulation of the non-preemptive fixed-priority bus (periodic releases at
    offset + k T, no jitter): the largest observed response time per frame. A frame released
    while the bus is busy contends at the end of the current transmission. Used by the tests
    as an independent lower bound of the analysis."""
    offsets = offsets or {}
    order = _sorted(msgs)
    until = until if until is not None else 50.0 * max(m.T for m in msgs)
    nxt = {m.name: offsets.get(m.name, 0.0) for m in order}
    pending: dict[str, list[float]] = {m.name: [] for m in order}
    worst = {m.name: 0.0 for m in order}
    now = 0.0

    def release_upto(t: float) -> None:
        for m in order:
            while nxt[m.name] <= t + 1e-15:
                pending[m.name].append(nxt[m.name])
                nxt[m.name] += m.T

    while now < until:
        release_upto(now)
        ready = [m for m in order if pending[m.name]]
        if not ready:
            now = min(nxt.values())
            continue
        m = ready[0]                      # highest priority pending
        rel = pending[m.name].pop(0)
        now += m.C
        worst[m.name] = max(worst[m.name], now - rel)
    return worst


# --------------------------------------------------------------------------------------------
# DBC
# --------------------------------------------------------------------------------------------

def _attr(msg, name, default=None):
    try:
        a = msg.dbc.attributes.get(name)
    except AttributeError:
        a = None
    return a.value if a is not None else default


def rate_summary(dbc: Path, nominal_bps: float, data_bps: float, rate_hz: float) -> dict:
    """analyse_dbc with the control frames at rate_hz, cut to what the report's rate table shows:
    bus load, the control cycle's bus time, whether every frame meets D = T, the WCRT per frame."""
    r = analyse_dbc(dbc, nominal_bps, data_bps, rate_hz=rate_hz)
    return dict(bus_load_pct=r["bus_load_pct"], all_schedulable=r["all_schedulable"],
                control_cycle_bus_time_us=r["control_cycle_bus_time_us"],
                wcrt_us={f["name"]: f.get("R_us") for f in r["frames"]})


def robots_summary(out_dir: Path, nominal_bps: float = 1e6, data_bps: float = 5e6) -> list[dict]:
    """rate_summary for every robot the scenarios describe (scenarios/*.toml): one row per bus
    layout and control rate, the layout's DBC from mic_sffr (python -m mic_sffr.plant dbc) written
    to out_dir, the scenarios that share it named. The paper's robot (mic.dbc) is the first row."""
    from mic_sffr.scenario import scenario as sc
    from mic_sffr.bus.robot_dbc import layout_id, robot_database
    from mic_sffr.plant.model import joint_tags
    rows: dict[tuple, dict] = {}
    for path in sorted((REPO / "scenarios").glob("*.toml")):
        if path.name == "base.toml":
            continue
        scn = sc.load(path)
        db = robot_database(scn)
        key = (layout_id(db), scn.controller.rate_Hz)
        if key not in rows:
            paper = key[0] == "mic"
            dbc = DEFAULT_DBC if paper else out_dir / f"robot_{key[0]}.dbc"
            if not paper:
                dbc.write_text(db.as_dbc_string())
            lengths = {m.name: m.length for m in db.messages}
            rows[key] = dict(layout=key[0], dbc=str(dbc), rate_hz=scn.controller.rate_Hz, scenarios=[],
                             joints=len(joint_tags(scn)),
                             end_effectors=sum(a.end_effector != "none" for a in scn.appendages),
                             sensor_arms_bytes=lengths["SENSOR_ARMS"], cmd_bytes=lengths["CMD_ACTUATORS"],
                             **rate_summary(dbc, nominal_bps, data_bps, scn.controller.rate_Hz))
        rows[key]["scenarios"].append(scn.scenario.name)
    return sorted(rows.values(), key=lambda r: (r["layout"] != "mic", r["layout"], r["rate_hz"]))


def analyse_dbc(dbc: Path, nominal_bps: float = 1e6, data_bps: float = 5e6,
                rate_hz: float | None = None, jitter_s: dict[str, float] | None = None) -> dict:
    import cantools

    jitter_s = dict(jitter_s or {})
    try:
        db = cantools.database.load_file(str(dbc))
    except Exception as e:  # noqa: BLE001 - any parse error: name the file
        raise BusLoadError(f"{dbc}: cannot load DBC: {e}") from e
    if not db.messages:
        raise BusLoadError(f"{dbc}: no frames")
    cycles = [m.cycle_time for m in db.messages if m.cycle_time]
    min_cycle = min(cycles) if cycles else None
    frames, msgs = [], []
    for m in db.messages:
        brs = bool(int(_attr(m, "CANFD_BRS", 1))) if m.is_fd else False
        if m.is_fd:
            b = fd_bits(m.length, m.is_extended_frame)
            C = fd_time_s(m.length, nominal_bps, data_bps, m.is_extended_frame, brs)
            bits = dict(nominal=b.nominal_bits, data=b.data_bits if brs else 0,
                        total=b.total_bits, payload=b.payload, crc=b.crc_len)
        else:
            nb = classic_bits(m.length, m.is_extended_frame)
            C = nb / nominal_bps
            bits = dict(nominal=nb, data=0, total=nb, payload=m.length, crc=15)
        control = not m.cycle_time or m.cycle_time == min_cycle
        if rate_hz is not None and control:
            T = 1.0 / rate_hz
        elif m.cycle_time:
            T = m.cycle_time / 1000.0
        else:
            raise BusLoadError(f"{dbc}: frame {m.name} (0x{m.frame_id:X}) has no GenMsgCycleTime; "
                               f"give --rate-hz")
        J = jitter_s.pop(m.name, 0.0)
        frames.append(dict(name=m.name, id=m.frame_id, id_hex=f"0x{m.frame_id:03X}",
                           extended=m.is_extended_frame, fd=m.is_fd, brs=brs,
                           sender=",".join(m.senders), dlc_bytes=m.length, bits=bits,
                           C_us=C * 1e6, T_ms=T * 1e3, J_us=J * 1e6, load_pct=100.0 * C / T))
        msgs.append(Msg(m.name, m.frame_id, C, T, J, None, m.is_extended_frame))
    if jitter_s:
        raise BusLoadError(f"--jitter-us: no frame named {', '.join(sorted(jitter_s))} in {dbc}")
    tau = 1.0 / nominal_bps
    rd = {w.name: w for w in wcrt_davis(msgs, tau)}
    rt = {w.name: w for w in wcrt_tindell(msgs, tau)}
    for f in frames:
        w = rd[f["name"]]
        f.update(R_us=w.R * 1e6, B_us=w.B * 1e6, busy_period_us=w.busy_period * 1e6, Q=w.Q,
                 worst_q=w.worst_q, D_ms=f["T_ms"], schedulable=w.schedulable,
                 R_tindell_us=rt[f["name"]].R * 1e6)
    frames.sort(key=lambda f: (f["id"] >> 18 if f["extended"] else f["id"], f["extended"]))
    per_cycle = [f for f in frames if rate_hz is None and f["T_ms"] == (min_cycle or 0)
                 or rate_hz is not None and abs(f["T_ms"] - 1e3 / rate_hz) < 1e-9]
    ctl_period_ms = (1e3 / rate_hz) if rate_hz else (min_cycle or float("nan"))
    busy_cycle_us = sum(f["C_us"] for f in per_cycle)
    return dict(
        tool="mic_sffr/bench/busload.py", dbc=str(dbc), nominal_bps=nominal_bps, data_bps=data_bps,
        dbc_bitrates=dict(Baudrate=_db_attr(db, "Baudrate"), BaudrateCANFD=_db_attr(db, "BaudrateCANFD")),
        control_period_ms=ctl_period_ms, rate_source="--rate-hz" if rate_hz else "GenMsgCycleTime",
        bus_load_pct=sum(f["load_pct"] for f in frames),
        control_cycle_frames=[f["name"] for f in per_cycle],
        control_cycle_bus_time_us=busy_cycle_us,
        all_schedulable=all(f["schedulable"] for f in frames),
        method=("worst-case bit stuffing per mic_sffr/bench/busload.py docstring (ISO 11898-1:2015 "
                "frame layout, conservative); WCRT: Davis, Burns, Bril, Lukkien 2007, revised analysis"),
        frames=frames)


def _db_attr(db, name):
    try:
        a = db.dbc.attributes.get(name)
        return a.value if a is not None else None
    except AttributeError:
        return None


def markdown(res: dict) -> str:
    L = [f"Bus: CAN FD, {res['nominal_bps'] / 1e6:g} Mbit/s arbitration, "
         f"{res['data_bps'] / 1e6:g} Mbit/s data, worst-case bit stuffing; DBC `{Path(res['dbc']).name}`; "
         f"periods from {res['rate_source']}.",
         "",
         "| frame | ID | bytes | bits nom+data | C (us) | T (ms) | load (%) | B (us) | busy (us) | Q | "
         "WCRT Davis 2007 (us) | Tindell 1994 (us) | D (ms) | ok |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for f in res["frames"]:
        b = f["bits"]
        L.append(f"| {f['name']} | {f['id_hex']} | {b['payload']} | {b['nominal']}+{b['data']} | "
                 f"{f['C_us']:.1f} | {f['T_ms']:g} | {f['load_pct']:.2f} | {f['B_us']:.1f} | "
                 f"{f['busy_period_us']:.1f} | {f['Q']} | {f['R_us']:.1f} | {f['R_tindell_us']:.1f} | "
                 f"{f['D_ms']:g} | {'yes' if f['schedulable'] else '**NO**'} |")
    L += ["", f"Worst-case bus load: **{res['bus_load_pct']:.2f} %**; one control cycle "
              f"({res['control_period_ms']:g} ms: {', '.join(res['control_cycle_frames'])}) occupies "
              f"{res['control_cycle_bus_time_us']:.1f} us of the bus. All frames meet D = T: "
              f"{'yes' if res['all_schedulable'] else 'NO'}."]
    return "\n".join(L) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dbc", type=Path, default=DEFAULT_DBC)
    ap.add_argument("--nominal-bps", type=float, default=1e6, help="arbitration bit rate")
    ap.add_argument("--data-bps", type=float, default=5e6, help="data-phase bit rate")
    ap.add_argument("--rate-hz", type=float, default=None,
                    help="control rate for the control-cycle frames (default: the DBC's GenMsgCycleTime)")
    ap.add_argument("--jitter-us", action="append", default=[], metavar="FRAME=US",
                    help="queuing jitter of a frame (repeatable)")
    ap.add_argument("--json", type=Path, help="write the result as JSON")
    ap.add_argument("--md", type=Path, help="write the markdown table")
    a = ap.parse_args(argv)
    try:
        jit = {}
        for s in a.jitter_us:
            k, _, v = s.partition("=")
            if not v:
                raise BusLoadError(f"--jitter-us {s!r}: expected FRAME=US")
            jit[k] = float(v) * 1e-6
        if a.nominal_bps <= 0 or a.data_bps <= 0 or (a.rate_hz is not None and a.rate_hz <= 0):
            raise BusLoadError("bit rates and --rate-hz must be > 0")
        res = analyse_dbc(a.dbc, a.nominal_bps, a.data_bps, a.rate_hz, jit)
    except BusLoadError as e:
        print(f"busload: {e}", file=sys.stderr)
        return 2
    md = markdown(res)
    print(md, end="")
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(_finite(res), indent=2) + "\n")
    if a.md:
        a.md.parent.mkdir(parents=True, exist_ok=True)
        a.md.write_text(md)
    return 0 if res["all_schedulable"] else 1


def _finite(o):
    """JSON has no infinity: an unbounded response time is written as null."""
    if isinstance(o, float) and not math.isfinite(o):
        return None
    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, list):
        return [_finite(v) for v in o]
    return o


if __name__ == "__main__":
    sys.exit(main())
