"""Generate mic_scenario_schema.hpp from the scenario schema, scenarios/schema/keys.toml (the one list
of scenario keys, kinds, lengths, rules, bounds, choices and unit suffixes), so that the
controller's loader (firmware/core/src/scenario.cpp) rejects exactly the keys, types, lengths
and values the Python validator (mic_sffr/scenario/scenario.py, built from the same file) rejects.
Standard library only: the controller's build needs no part of mic_sffr.

    python3 gen_scenario_schema.py SCHEMA.toml OUT.hpp

Run at build time (firmware/core/CMakeLists.txt); the output is not committed.
"""
from __future__ import annotations

import sys
import tomllib


def cstr(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def walk(schema: dict, path: str, tables: list, keys: list) -> None:
    """[keys] of keys.toml: a table with a string kind is a leaf, a table named "NAME[]" an
    array of tables, any other table a table."""
    for k, spec in schema.items():
        if "kind" in spec and isinstance(spec["kind"], str):
            n = spec.get("length")
            length = -1 if n is None else n if isinstance(n, int) else {"links": -2, "joints": -3, "end_effectors": -4}[n]
            choices = "|".join(str(c) for c in spec["choices"]) if spec.get("choices") else ""
            keys.append((path, k, spec["kind"], length, spec.get("rule") or "", choices, spec.get("max")))
            continue
        array = k.endswith("[]")
        name = k[:-2] if array else k
        p = f"{path}.{name}" if path else name
        tables.append((p, array))
        walk(spec, p, tables, keys)


def main(schema_path: str, out: str) -> None:
    with open(schema_path, "rb") as f:
        schema = tomllib.load(f)
    tables: list = []
    keys: list = []
    walk(schema["keys"], "", tables, keys)
    units = list(schema["units"])
    lines = [
        "// Generated at build time by firmware/core/gen_scenario_schema.py from",
        "// scenarios/schema/keys.toml. Do not edit; do not commit.",
        "#pragma once",
        "#include <cstddef>",
        "",
        "namespace mic::scenario_schema {",
        "",
        "/// A table of the schema: its dotted path; array = an array of tables ([[appendage]]).",
        "struct Table { const char* path; bool array; };",
        "/// A leaf key. kind: 'f' float (integer allowed), 'i' int, 's' str, 'b' bool.",
        "/// length: -1 scalar, n >= 0 fixed, -2 = the number of links (length of link_r_m),",
        "/// -3 = the number of joints of all appendages, -4 = the number of end-effectors (appendages with a grasp). rule: \">0\", \">=0\", \">=1\", \"finite\" or \"\".",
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
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
