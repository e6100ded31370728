"""Generate firmware/can's C++ database header from the DBC (build time, see CMakeLists.txt).

The cantools C codec has the IDs, lengths and pack/unpack functions; this adds
what it leaves out and the firmware needs: the E2E data ID and cycle time of
every message, the sending node, and each signal's saturating range. It also
checks the layout every frame must have (DBC comment): E2eCrc at bit 0, 16 bits,
little endian; E2eCounter at bit 16, 8 bits; one 32-bit freshness value (Cycle or
Freshness), byte-aligned; SecOcMac, 64 bits, in the frame's last 8 bytes (the MAC
covers every byte before it). A DBC that breaks a rule stops the build with a
message naming the frame.

The signal attribute MicField ("GROUP INDEX") names the controller quantity a data
signal carries (joint_angle 3 = the 4th joint angle in q order, ee_force 4 = EE2's fy,
fault_bit 2 = bit 2 of the heartbeat's fault word). From it come, per message, the
X-macro MIC_CAN_FIELDS_<MSG>(X) with X(message, c_field, DbcName, GROUP, INDEX), the
list of its groups MIC_CAN_FIELD_GROUPS_<MSG>(X), each signal's kIndex<DbcName>, and
field_count::GROUP, the size of each group: the controller's frame code
(firmware/app/include/mic/app/frames.hpp) is written against these, not against the
signal names. Rules: every INDEX of a group appears once, 0..n-1 with no gap; in a
frame with any MicField every signal but the protocol and status ones has one.

usage: python gen_db_header.py mic.dbc out/mic_can_db.hpp
"""
import sys

import cantools
from cantools.database.can.c_source import camel_to_snake_case


def fail(msg: str) -> None:
    sys.exit(f"gen_db_header.py: {msg}")


def cpp_double(x: float) -> str:
    return repr(float(x))


#: Signals that carry the protocol or a node's status, not a controller quantity.
PROTOCOL = ("E2eCrc", "E2eCounter", "SecOcMac", "Freshness", "Cycle", "SampleTime_s", "Saturated", "State",
            "E2eRejects")


def mic_fields(m, where: str, groups: dict) -> list:
    """(signal, group, index) of the frame's MicField signals; collects every group's indices."""
    out = []
    for s in m.signals:
        a = s.dbc.attributes.get("MicField") if s.dbc is not None else None
        v = a.value if a is not None else ""
        if not v:
            continue
        parts = v.split()
        if len(parts) != 2 or not parts[0].isidentifier() or not parts[1].isdigit():
            fail(f"{where}: signal {s.name}: MicField {v!r} must be 'GROUP INDEX' (an identifier and an integer >= 0)")
        g, i = parts[0], int(parts[1])
        if i in groups.setdefault(g, {}):
            fail(f"{where}: signal {s.name}: MicField {v!r} is also signal {groups[g][i]}'s")
        groups[g][i] = f"{m.name}.{s.name}"
        out.append((s, g, i))
    if out:
        have = {s.name for s, _, _ in out}
        missing = [s.name for s in m.signals if s.name not in PROTOCOL and s.name not in have]
        if missing:
            fail(f"{where}: signal(s) {', '.join(missing)}: no MicField (every data signal of a frame with "
                 "MicField signals needs one, or the controller would not read it)")
    return out


def main(dbc_path: str, out_path: str) -> None:
    db = cantools.database.load_file(dbc_path, strict=True)
    data_ids = set()
    lines = [
        "// Generated at build time by firmware/can/gen_db_header.py from " + dbc_path.split("/")[-1] + ".",
        "// Do not edit; do not commit.",
        "#pragma once",
        "#include <cstddef>",
        "#include <cstdint>",
        "",
        "namespace mic::can::db {",
        "",
        "enum class Node : std::uint8_t { kController = 0, kPlant = 1 };",
        "",
        "struct MessageInfo {",
        "  std::uint32_t id;          // 11-bit CAN ID",
        "  std::uint8_t length;       // CAN FD payload bytes (exact, E2E-checked)",
        "  std::uint16_t data_id;     // E2E profile 5 data ID",
        "  std::uint16_t cycle_time_ms;",
        "  Node sender;",
        "  const char* name;",
        "  std::uint8_t mac_offset;   // byte offset of the SecOcMac field (the last 8 bytes)",
        "  std::uint8_t fresh_offset; // byte offset of the 32-bit freshness value (Cycle or Freshness, LE)",
        "  bool fresh_counter;        // Freshness: +1 per transmission, written by E2EProtector (Cycle: by the node)",
        "};",
        "",
        "struct SignalRange { double min; double max; };",
        "",
    ]
    table = []
    groups: dict[str, dict[int, str]] = {}
    for m in sorted(db.messages, key=lambda m: m.frame_id):
        where = f"{dbc_path}: frame {m.name} (0x{m.frame_id:03X})"
        if m.is_extended_frame or not m.is_fd:
            fail(f"{where}: must be a standard-ID CAN FD frame")
        sigs = {s.name: s for s in m.signals}
        crc, ctr = sigs.get("E2eCrc"), sigs.get("E2eCounter")
        if crc is None or crc.start != 0 or crc.length != 16 or crc.byte_order != "little_endian" or crc.is_signed:
            fail(f"{where}: E2eCrc must be unsigned 0|16@1+")
        if ctr is None or ctr.start != 16 or ctr.length != 8 or ctr.byte_order != "little_endian" or ctr.is_signed:
            fail(f"{where}: E2eCounter must be unsigned 16|8@1+")
        attrs = m.dbc.attributes
        if "E2EDataID" not in attrs:
            fail(f"{where}: no E2EDataID attribute")
        data_id = int(attrs["E2EDataID"].value)
        if data_id in data_ids:
            fail(f"{where}: E2EDataID 0x{data_id:04X} used twice")
        data_ids.add(data_id)
        if len(m.senders) != 1 or m.senders[0] not in ("CONTROLLER", "PLANT"):
            fail(f"{where}: exactly one sender, CONTROLLER or PLANT")
        if m.cycle_time is None or m.cycle_time <= 0:
            fail(f"{where}: GenMsgCycleTime missing")
        sender = "kController" if m.senders[0] == "CONTROLLER" else "kPlant"
        mac = sigs.get("SecOcMac")
        if mac is None or mac.length != 64 or mac.start % 8 or mac.byte_order != "little_endian" or mac.is_signed \
                or mac.start // 8 + 8 != m.length:
            fail(f"{where}: SecOcMac must be an unsigned 64-bit little-endian signal in the frame's last 8 bytes")
        mac_offset = mac.start // 8
        fresh = [sigs[n] for n in ("Cycle", "Freshness") if n in sigs]
        if len(fresh) != 1 or fresh[0].length != 32 or fresh[0].start % 8 or fresh[0].is_signed \
                or fresh[0].byte_order != "little_endian":
            fail(f"{where}: exactly one freshness value, Cycle or Freshness, unsigned 32 bits, byte-aligned, little endian")
        fresh_offset = fresh[0].start // 8
        ns = m.name.lower()
        if camel_to_snake_case(m.name) != ns:
            fail(f"{where}: message name must be upper snake case (cantools C name {camel_to_snake_case(m.name)})")
        lines.append(f"namespace {ns} {{  // {m.name}, sent by {m.senders[0]}")
        lines.append(f"inline constexpr std::uint32_t kId = 0x{m.frame_id:03X}u;")
        lines.append(f"inline constexpr std::uint8_t kLength = {m.length}u;")
        lines.append(f"inline constexpr std::uint16_t kDataId = 0x{data_id:04X}u;")
        lines.append(f"inline constexpr std::uint16_t kCycleTime_ms = {m.cycle_time}u;")
        for s in m.signals:
            if s.minimum is None or s.maximum is None:
                fail(f"{where}: signal {s.name} has no [min|max] range")
            lines.append(
                f"inline constexpr SignalRange k{s.name}{{{cpp_double(s.minimum)}, {cpp_double(s.maximum)}}};")
        lines.append(f"}}  // namespace {ns}")
        # X-macro of the data signals (E2E and SecOC fields, Freshness, left out): X(message, c_field, DbcName)
        # c_field is the member of cantools' struct mic_<message>_t, with
        # mic_<message>_<c_field>_encode()/_decode() for the scaling.
        xs = " ".join(f"X({ns}, {camel_to_snake_case(s.name)}, {s.name})"
                      for s in m.signals if s.name not in ("E2eCrc", "E2eCounter", "SecOcMac", "Freshness"))
        lines.append(f"#define MIC_CAN_SIGNALS_{m.name}(X) {xs}")
        fields = mic_fields(m, where, groups)
        if fields:
            lines.append(f"namespace {ns} {{")
            lines += [f"inline constexpr int kIndex{s.name} = {i};  // MicField {g} {i}" for s, g, i in fields]
            lines.append(f"}}  // namespace {ns}")
            xf = " ".join(f"X({ns}, {camel_to_snake_case(s.name)}, {s.name}, {g}, {i})" for s, g, i in fields)
            lines.append(f"#define MIC_CAN_FIELDS_{m.name}(X) {xf}")
            gs = list(dict.fromkeys(g for _, g, _ in fields))
            lines.append(f"#define MIC_CAN_FIELD_GROUPS_{m.name}(X) {' '.join(f'X({g})' for g in gs)}")
        lines.append("")
        table.append(f"    {{0x{m.frame_id:03X}u, {m.length}u, 0x{data_id:04X}u, {m.cycle_time}u, Node::{sender}, "
                     f"\"{m.name}\", {mac_offset}u, {fresh_offset}u, {'true' if fresh[0].name == 'Freshness' else 'false'}}},")
    lines.append("/// Size of each MicField group (the DBC's signals of it, indices 0..n-1).")
    lines.append("namespace field_count {")
    for g, idx in sorted(groups.items()):
        gap = sorted(set(range(max(idx) + 1)) - set(idx))
        if gap:
            fail(f"{dbc_path}: MicField group {g}: no signal has index {gap[0]} "
                 f"(it has {', '.join(str(i) for i in sorted(idx))})")
        lines.append(f"inline constexpr int {g} = {len(idx)};")
    lines.append("}  // namespace field_count")
    lines.append("")
    lines.append(f"inline constexpr std::size_t kMessageCount = {len(table)};")
    lines.append("inline constexpr MessageInfo kMessages[kMessageCount] = {")
    lines += table
    lines.append("};")
    lines.append("")
    lines.append("/// Index of `id` in kMessages, or -1 when the DBC has no such frame.")
    lines.append("constexpr int message_index(std::uint32_t id) {")
    lines.append("  for (std::size_t i = 0; i < kMessageCount; ++i) {")
    lines.append("    if (kMessages[i].id == id) return static_cast<int>(i);")
    lines.append("  }")
    lines.append("  return -1;")
    lines.append("}")
    lines.append("")
    lines.append("/// How many messages of the DBC `sender` sends.")
    lines.append("constexpr int messages_sent_by(Node sender) {")
    lines.append("  int n = 0;")
    lines.append("  for (std::size_t i = 0; i < kMessageCount; ++i) n += kMessages[i].sender == sender ? 1 : 0;")
    lines.append("  return n;")
    lines.append("}")
    lines.append("")
    lines.append("}  // namespace mic::can::db")
    with open(out_path, "w") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
