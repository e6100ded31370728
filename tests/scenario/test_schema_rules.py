"""Every value rule of the scenario schema holds in both loaders, on both sides of its bound.

The cases are generated from the schema, scenarios/schema/keys.toml (the one home of the rules:
mic_sffr/scenario/scenario.py builds SCHEMA from it, and the controller's loader, firmware/core/src/
scenario.cpp, checks against the table generated from it), not picked by hand: for every number key with a rule (> 0, >= 0, >= 1) or a max, one
file with the value just outside the bound and one with it on or just inside it (and for
every float key one with inf, outside "finite"), each
fig4_mdes_1 resolved with that one value changed (in an array, element 0). The plant's
validator and the controller's loader (``mic_controller --scenario``) must both reject the
first naming the key, and both accept the second. A rule that only one side has fails one
of the two halves: the property a hand-picked bad set (tests/scenario/bad/) cannot give.
"""
from __future__ import annotations

import copy
import tomllib

import pytest
import tomli_w

from mic_sffr.scenario import scenario as sc

from .test_scenario_loaders import run_controller

BASE = "fig4_mdes_1"
TINY = 1e-9      # "just inside / outside" a bound of a float key


def leaves(schema, path=()):
    for k, spec in schema.items():
        if isinstance(spec, dict):
            yield from leaves(spec, path + (k,))
        elif isinstance(spec, list):
            yield from leaves(spec[0], path + (k, 0))
        else:
            yield path + (k,), spec


def bounds(spec: sc.Key):
    """(label, outside value, inside value) for each bound of a number key."""
    f = spec.kind == "float"
    lo = {">0": (0.0 if f else 0, TINY if f else 1), ">=0": (-TINY if f else -1, 0.0 if f else 0),
          ">=1": (1.0 - TINY if f else 0, 1.0 if f else 1)}
    out = [("finite", float("inf"), None)] if f else []   # every float, whatever its rule
    if spec.rule in lo:
        out.append((spec.rule,) + lo[spec.rule])
    if spec.max is not None:
        m = float(spec.max) if f else int(spec.max)
        out.append((f"<={spec.max:g}", m * (1 + TINY) if f else m + 1, m))
    return out


def dotted(path, array: bool) -> str:
    s = ""
    for p in path:
        s += f"[{p}]" if isinstance(p, int) else (("." if s else "") + p)
    return s + ("[0]" if array else "")


# Keys whose bound interacts with a cross-key rule: the other key set with it, so that the
# inside file breaks nothing else (safe_after_missed_cycles >= hold_after_missed_cycles).
COMPANION = {("controller", "safe_after_missed_cycles"): {("controller", "hold_after_missed_cycles"): "same"},
             ("controller", "hold_after_missed_cycles"): {("controller", "safe_after_missed_cycles"): "same"}}

CASES = [(path, spec, label, out, inside) for path, spec in leaves(sc.SCHEMA)
         if spec.kind in ("float", "int") for label, out, inside in bounds(spec)]


def write(tmp_path, raw, path, spec, value, tag, companions=True):
    d = copy.deepcopy(raw)
    t = d
    for p in path[:-1]:
        t = t[p]
    key = path[-1]
    if spec.length is None:
        t[key] = value
    else:
        t[key] = [value] + list(t[key][1:])
    for other, how in (COMPANION.get(path, {}) if companions else {}).items():
        o = d
        for p in other[:-1]:
            o = o[p]
        o[other[-1]] = value
    d["scenario"]["name"] = tag
    f = tmp_path / f"{tag}.toml"
    f.write_text(tomli_w.dumps(d))
    return f


@pytest.fixture(scope="module")
def raw():
    return tomllib.loads(sc.resolved_toml(sc.load(BASE)))


def test_every_bound_of_the_schema_is_a_case():
    """The generated set covers the rules the review found on one side only (they now live in
    the schema as max): a case that is missing here is a rule nobody tests."""
    labels = {(dotted(p, False), label) for p, _, label, _, _ in CASES}
    for k in ("controller.contact_force_base_gain", "controller.governor_torque_share",
              "controller.safe_after_missed_cycles", "supervisor.violation_cycles", "supervisor.max_holds"):
        assert any(d == k and lab.startswith("<=") for d, lab in labels), k
    # every number key's rule is one the generator knows (an unknown rule string would be
    # skipped here and by both checkers alike)
    for p, spec in leaves(sc.SCHEMA):
        if spec.kind in ("float", "int") and spec.choices is None:
            assert spec.rule in (">0", ">=0", ">=1", "finite"), (dotted(p, False), spec.rule)


@pytest.mark.parametrize("path, spec, label, out, inside", CASES,
                         ids=[f"{dotted(c[0], False)}{c[2]}" for c in CASES])
def test_both_loaders_hold_the_bound(controller_exe, tmp_path, raw, path, spec, label, out, inside):
    key = dotted(path, spec.length is not None)
    bad = write(tmp_path, raw, path, spec, out, "outside", companions=False)
    with pytest.raises(sc.ScenarioError) as e:
        sc.load(bad)
    assert key in str(e.value), str(e.value)
    r = run_controller(controller_exe, bad)
    assert r.returncode == 2 and f"'{key}'" in r.stderr, (r.returncode, r.stderr)

    if inside is None:
        return
    good = write(tmp_path, raw, path, spec, inside, "inside")
    sc.load(good)   # raises (the test fails) if Python refuses the value on the bound
    r = run_controller(controller_exe, good)
    assert "scenario" not in r.stderr and good.name not in r.stderr, r.stderr
    assert "bus" in r.stderr, r.stderr
