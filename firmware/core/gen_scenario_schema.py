"""Generate mic_scenario_schema.hpp from the scenario schema of plant_sim/scenario.py
(SCHEMA, the one list of scenario keys, kinds, lengths, rules and choices), so that
the controller's loader (firmware/core/src/scenario.cpp) rejects exactly the keys,
types, lengths and values the Python validator rejects.

    .venv/bin/python gen_scenario_schema.py OUT.hpp   (the project's venv: plant_sim is installed)

Run at build time (firmware/core/CMakeLists.txt); the output is not committed.
"""
from __future__ import annotations

import sys

from plant_sim import scenario as sc


def cstr(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def walk(schema: dict, path: str, tables: list, keys: list) -> None:
    for k, spec in schema.items():
        p = f"{path}.{k}" if path else k
        if isinstance(spec, dict):
            tables.append((p, False))
            walk(spec, p, tables, keys)
        elif isinstance(spec, list):
            tables.append((p, True))
            walk(spec[0], p, tables, keys)
        else:
            if spec.length is None:
                length = -1
            elif isinstance(spec.length, int):
                length = spec.length
            else:
                length = {"links": -2, "joints": -3}[spec.length]
            choices = "|".join(str(c) for c in spec.choices) if spec.choices else ""
            keys.append((path, k, spec.kind, length, spec.rule or "", choices, spec.max))


def main(out: str) -> None:
    tables: list = []
    keys: list = []
    walk(sc.SCHEMA, "", tables, keys)
    units = list(sc.UNITS)
    lines = [
        "// Generated at build time by firmware/core/gen_scenario_schema.py from",
        "// plant_sim/scenario.py SCHEMA. Do not edit; do not commit.",
        "#pragma once",
        "#include <cstddef>",
        "",
        "namespace mic::scenario_schema {",
        "",
        "/// A table of the schema: its dotted path; array = an array of tables ([[appendage]]).",
        "struct Table { const char* path; bool array; };",
        "/// A leaf key. kind: 'f' float (integer allowed), 'i' int, 's' str, 'b' bool.",
        "/// length: -1 scalar, n >= 0 fixed, -2 = the number of links (length of link_r_m),",
        "/// -3 = the number of joints of all appendages. rule: \">0\", \">=0\", \">=1\", \"finite\" or \"\".",
        "/// choices: '|'-separated allowed values, \"\" for any. has_max: a number key's value must be <= max.",
        "struct Key {",
        "  const char* table; const char* key; char kind; int length; const char* rule; const char* choices;",
        "  bool has_max; double max;",
        "};",
        "",
        f"inline constexpr std::size_t kTableCount = {len(tables)};",
        "inline constexpr Table kTables[kTableCount] = {",
    ]
    lines += [f"    {{{cstr(p)}, {'true' if a else 'false'}}}," for p, a in tables]
    lines += ["};", "", f"inline constexpr std::size_t kKeyCount = {len(keys)};",
              "inline constexpr Key kKeys[kKeyCount] = {"]
    lines += [f"    {{{cstr(t)}, {cstr(k)}, '{kind[0]}', {n}, {cstr(r)}, {cstr(c)}, "
              f"{'false, 0.0' if mx is None else 'true, ' + repr(float(mx))}}},"
              for t, k, kind, n, r, c, mx in keys]
    lines += ["};", "", "/// Unit suffixes (the part after the last '_' group), longest first.",
              f"inline constexpr std::size_t kUnitCount = {len(units)};",
              "inline constexpr const char* kUnits[kUnitCount] = {" + ", ".join(cstr(u) for u in units) + "};",
              "", "}  // namespace mic::scenario_schema", ""]
    with open(out, "w") as f:
        f.write("\n".join(lines))


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
