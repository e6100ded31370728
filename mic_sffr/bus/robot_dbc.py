"""The bus of a robot: firmware/can/mic.dbc laid out for the robot's joints and end-effectors.

mic.dbc is the paper's robot's bus and the template of every other: SYNC, SENSOR_NAV and the
heartbeats carry nothing robot-specific and are kept as they are; SENSOR_ARMS and
CMD_ACTUATORS are laid out again for the robot of a scenario by the rule mic.dbc follows
(docs/robots.md, "The bus of a robot"):

- after the protocol header (E2eCrc, E2eCounter, Saturated, Cycle: bits 0-63), 24-bit signals
  back to back: SENSOR_ARMS the joint angles Th<a><k>_rad in q order, then the rates
  DTh<a><k>_rad_per_s, then per end-effector (the appendages with a grasp, in appendage
  order) Ee<e>Fx_N, Ee<e>Fy_N, Ee<e>Nz_Nm; CMD_ACTUATORS BaseFx_N, BaseFy_N, BaseTau_Nm, then
  TauTh<a><k>_Nm (a = the appendage's place, k = the joint's, both from 1: the names
  mic_sffr/plant/model.py gives the plant's sensors and motors);
- each signal's scale, range and unit are its template's in mic.dbc (Th11_rad, DTh11_rad_per_s,
  Ee1Fx_N, Ee1Fy_N, Ee1Nz_Nm, TauTh11_Nm), and its MicField attribute says what it is; a
  reaction wheel's angle and rate take a coarser scale (WHEEL_ANGLE_SCALE, WHEEL_RATE_SCALE);
- SecOcMac in the last 8 bytes of the smallest CAN FD length that holds the signals.

For the paper's robot the result is mic.dbc itself, signal for signal
(tests/bus/test_robot_dbc.py). A robot whose frames would need more than 64 bytes is refused,
naming the frame and the counts.

    python -m mic_sffr.plant dbc --scenario NAME -o robot.dbc
"""
from __future__ import annotations

import copy
import functools
import hashlib
from pathlib import Path

import cantools
from cantools.database.can import Message

from mic_sffr.scenario.scenario import joint_tags
from .database import DBC_PATH, Database, DatabaseError, load_database

#: CAN FD data lengths (bytes).
FD_LENGTHS = (8, 12, 16, 20, 24, 32, 48, 64)
_HEADER_BITS = 64     # E2eCrc, E2eCounter, Saturated, Cycle
_WIDTH = 24           # every data signal of the two frames


def grasping(scn) -> list[str]:
    """The appendages with an end-effector force sensor, in appendage order (EE1, EE2, ...)."""
    return [ap.name for ap in scn.appendages if ap.end_effector != "none"]


def _signal(template, name: str, start: int, field: str, comment: str | None):
    s = copy.deepcopy(template)
    s.name = name
    s.start = start
    s.comment = comment
    s.dbc.attributes["MicField"].value = field
    return s


def _message(template: Message, data: list, where: str) -> Message:
    """The template frame with `data` (templates of its data signals, names, fields, comments)."""
    proto = [s for s in template.signals if s.start < _HEADER_BITS]
    bits = _HEADER_BITS + _WIDTH * len(data)
    need = (bits + 7) // 8 + 8
    length = next((n for n in FD_LENGTHS if n >= need), None)
    if length is None:
        raise DatabaseError(f"{where}: {template.name} would need {need} bytes ({len(data)} signals of "
                            f"{_WIDTH} bits, the header and the MAC); a CAN FD frame carries 64. A robot this "
                            "size needs its data split over more frames, which the generator does not do yet")
    sigs = [copy.deepcopy(s) for s in proto]
    sigs += [_signal(t, n, _HEADER_BITS + _WIDTH * i, f, c) for i, (t, n, f, c) in enumerate(data)]
    mac = copy.deepcopy(template.get_signal_by_name("SecOcMac"))
    mac.start = 8 * (length - 8)
    mac.comment = (f"SecOC MAC under the {template.senders[0]} direction key, over payload bytes "
                   f"0..{length - 9}.")
    sigs.append(mac)
    return Message(template.frame_id, template.name, length, sigs, comment=template.comment,
                   senders=list(template.senders), cycle_time=template.cycle_time,
                   dbc_specifics=copy.deepcopy(template.dbc), is_fd=True, strict=True)


#: A reaction wheel's angle and rate signals: its template's 24 bits at a coarser scale, since a
#: wheel turns many times and spins fast (10 mrad over +-83 886 rad, 1 mrad/s over +-8388 rad/s,
#: 80 000 rpm). The law uses neither: a wheel on its axis is decoupled from the tree (law.hpp).
WHEEL_ANGLE_SCALE, WHEEL_RATE_SCALE = 1e-2, 1e-3


def _wheel_templates(angle, rate):
    out = []
    for tmpl, scale in ((angle, WHEEL_ANGLE_SCALE), (rate, WHEEL_RATE_SCALE)):
        s = copy.deepcopy(tmpl)
        k = scale / tmpl.scale
        s.scale = scale
        s.minimum, s.maximum = tmpl.minimum * k, tmpl.maximum * k
        out.append(s)
    return out


def robot_database(scn, template: Path | str = DBC_PATH) -> cantools.database.Database:
    """The bus database of scenario `scn`'s robot (a cantools Database)."""
    db = cantools.database.load_file(str(template), strict=True)
    where = f"scenario {scn.scenario.name}"
    arms, cmd = db.get_message_by_name("SENSOR_ARMS"), db.get_message_by_name("CMD_ACTUATORS")
    t = {n: arms.get_signal_by_name(n) for n in ("Th11_rad", "DTh11_rad_per_s", "Ee1Fx_N", "Ee1Fy_N", "Ee1Nz_Nm")}
    joints = joint_tags(scn)
    ees = grasping(scn)
    wheels = {ap.name for ap in scn.appendages if ap.role == "wheel"}
    t["wheel angle"], t["wheel rate"] = _wheel_templates(t["Th11_rad"], t["DTh11_rad_per_s"])
    ang = lambda name: t["wheel angle" if name in wheels else "Th11_rad"]            # noqa: E731
    rate = lambda name: t["wheel rate" if name in wheels else "DTh11_rad_per_s"]     # noqa: E731
    data = [(ang(name), f"Th{tag}_rad", f"joint_angle {j}", None) for j, (tag, name, _) in enumerate(joints)]
    data += [(rate(name), f"DTh{tag}_rad_per_s", f"joint_rate {j}", None)
             for j, (tag, name, _) in enumerate(joints)]
    for e in range(len(ees)):
        for c, (tn, sfx) in enumerate((("Ee1Fx_N", "Fx_N"), ("Ee1Fy_N", "Fy_N"), ("Ee1Nz_Nm", "Nz_Nm"))):
            data.append((t[tn], f"Ee{e + 1}{sfx}", f"ee_force {3 * e + c}", None))
    new_arms = _message(arms, data, where)
    base = [(cmd.get_signal_by_name(n), n, f, cmd.get_signal_by_name(n).comment)
            for n, f in (("BaseFx_N", "base_force_body 0"), ("BaseFy_N", "base_force_body 1"),
                         ("BaseTau_Nm", "base_torque 0"))]
    tau = cmd.get_signal_by_name("TauTh11_Nm")
    base += [(tau, f"TauTh{tag}_Nm", f"joint_torque {j}", f"Joint torque, {name} joint {k} (q[{3 + j}]).")
             for j, (tag, name, k) in enumerate(joints)]
    new_cmd = _message(cmd, base, where)
    db.messages[:] = [new_arms if m.name == "SENSOR_ARMS" else new_cmd if m.name == "CMD_ACTUATORS" else m
                      for m in db.messages]
    db.refresh()
    return db


def layout_key(db: cantools.database.Database) -> list[tuple]:
    """What a node's generated code depends on: every message's ID, name, length, senders, cycle
    time and attributes, and every signal's name, place, width, scaling, range, unit, receivers
    and MicField (comments excluded)."""
    out = []
    for m in sorted(db.messages, key=lambda m: m.frame_id):
        attrs = tuple(sorted((k, v.value) for k, v in m.dbc.attributes.items())) if m.dbc else ()
        out.append((m.name, m.frame_id, m.length, tuple(m.senders), m.cycle_time, m.is_fd, attrs))
        for s in m.signals:
            a = s.dbc.attributes.get("MicField") if s.dbc else None
            out.append((s.name, s.start, s.length, s.byte_order, s.is_signed, s.scale, s.offset, s.minimum,
                        s.maximum, s.unit, a.value if a else None, tuple(s.receivers)))
    return out


@functools.lru_cache(maxsize=None)
def _template_key(template: str) -> list[tuple]:
    return layout_key(cantools.database.load_file(template, strict=True))


def is_template_layout(db: cantools.database.Database, template: Path | str = DBC_PATH) -> bool:
    """True when `db` lays out the bus exactly as the template (mic.dbc) does."""
    return layout_key(db) == _template_key(str(template))


def layout_id(db: cantools.database.Database) -> str:
    """The name of a bus layout: "mic" for mic.dbc's, else the first 12 hex digits of the SHA-256
    of its DBC text (the robot builds' folder and the bench's rows are named by it)."""
    if is_template_layout(db):
        return "mic"
    return hashlib.sha256(db.as_dbc_string().encode()).hexdigest()[:12]


def robot_dbc(scn, template: Path | str = DBC_PATH) -> str:
    """robot_database as DBC text (cantools' writer)."""
    return robot_database(scn, template).as_dbc_string()


def robot_bus(scn) -> Database:
    """The bus database scenario `scn`'s nodes speak: mic.dbc's for the paper's layout, else the
    robot's own (what the Python plant samples and the tools decode by)."""
    db = robot_database(scn)
    if is_template_layout(db):
        return load_database()
    return Database(f"{scn.scenario.name}.dbc (python -m mic_sffr.plant dbc)", db=db)
