"""Both scenario loaders reject the same bad files: the plant's validator
(mic_sffr/scenario/scenario.py) and the controller's loader (firmware/core/src/scenario.cpp,
through ``mic_controller --scenario``), each naming the file and the key.

One parametrised set, tests/scenario/bad/*.toml, of the defects that are not a value rule
(unknown keys and units, types, lengths, choices, merge cycles, cross-key rules; every value
rule of the schema, on both sides of its bound, is generated in test_schema_rules.py): each
file's first line
``# key: DOTTED.KEY`` names the key its defect is in (files starting with '_' are
helpers, not cases). The controller must exit 2 at start-up (before any bus is
opened) with one line naming the file and the key; Python must raise ScenarioError
with both in its message. Also: every scenario of scenarios/ is accepted by both
(the positive control: a loader rejecting everything would pass the bad set); one that names
a URDF robot reaches the controller resolved (python -m mic_sffr.plant resolve), and one whose robot
has its own bus a controller built for it (mic_sffr/stack/robot_build.py), as in make run.
"""
from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from mic_sffr.scenario import scenario as sc

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
BAD = sorted(p for p in (HERE / "bad").glob("*.toml") if not p.name.startswith("_"))
GOOD = sorted(p for p in (REPO / "scenarios").glob("*.toml"))


def expected_key(path: Path) -> str:
    first = path.read_text().splitlines()[0]
    assert first.startswith("# key: "), f"{path}: first line must be '# key: DOTTED.KEY'"
    return first[len("# key: "):].strip()


def run_controller(exe: Path, path: Path) -> subprocess.CompletedProcess:
    # --duration keeps a wrongly accepted file from running long; the bus spec is one that
    # cannot open outside a namespace, so an accepted file fails later with another message.
    return subprocess.run([str(exe), "--scenario", str(path), "--duration", "0.01", "--bus", "socketcan:mic_none0"],
                          capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize("path", BAD, ids=[p.stem for p in BAD])
def test_python_validator_rejects(path):
    key = expected_key(path)
    with pytest.raises(sc.ScenarioError) as e:
        sc.load(path)
    msg = str(e.value)
    assert path.name in msg, msg
    assert key in msg, msg


@pytest.mark.parametrize("path", BAD, ids=[p.stem for p in BAD])
def test_controller_loader_rejects(controller_exe, path):
    key = expected_key(path)
    r = run_controller(controller_exe, path)
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert path.name in r.stderr, r.stderr
    assert f"'{key}" in r.stderr, r.stderr


@pytest.mark.parametrize("path", GOOD, ids=[p.stem for p in GOOD])
def test_both_accept_the_shipped_scenarios(controller_exe, path, tmp_path):
    scn = sc.load(path)
    if any(f.endswith(".urdf") for f in scn.files):
        # the controller reads no URDF: it takes the scenario resolved (tests/scenario/test_urdf.py
        # checks that it refuses the file itself by name)
        path = tmp_path / path.name
        path.write_text(sc.resolved_toml(scn))
    # a robot with another bus than mic.dbc's is read by a controller built for its bus (as in make run)
    from mic_sffr.stack.robot_build import for_scenario
    exe = for_scenario(scn, controller_exe.parents[1]) / "app" / "mic_controller"
    r = run_controller(exe, path)
    # accepted by the loader: the failure, if any, is the (deliberately missing) bus
    assert "scenario" not in r.stderr and path.name not in r.stderr, r.stderr
    assert "bus" in r.stderr, r.stderr


@pytest.mark.parametrize("path", GOOD, ids=[p.stem for p in GOOD])
def test_a_shipped_scenarios_name_is_its_file_stem(path):
    """[scenario] name is what SCENARIO= takes and what the reports print: it must be the file's
    stem, or a report names a case the command line does not know."""
    assert sc.load(path).scenario.name == path.stem


def _paper_runs() -> list[tuple[str, dict]]:
    """Every run of make paper's campaigns (campaigns/paper/), as its resolved scenario."""
    from mic_sffr.experiments import paper_run
    from mic_sffr.experiments.campaign import spec

    out = []
    for s in paper_run.SETS:
        c = spec.load(REPO / "campaigns" / "paper" / f"{s}.toml")
        out += [(f"{s}/{r.run_id}", spec.resolved_scenario(r, c)) for r in spec.expand(c)]
    return out


PAPER_RUNS = _paper_runs()


@pytest.mark.parametrize("data", [d for _, d in PAPER_RUNS], ids=[n for n, _ in PAPER_RUNS])
def test_both_accept_every_run_of_the_paper_campaigns(controller_exe, data, tmp_path):
    """The runs of make paper are scenario files too (written by the campaign runner from a base
    scenario and the keys a run sets): both loaders accept each, as the shipped files above."""
    import tomli_w

    path = tmp_path / "scenario.toml"
    path.write_text(tomli_w.dumps(data))
    sc.load(path)
    r = run_controller(controller_exe, path)
    assert "scenario" not in r.stderr and path.name not in r.stderr, r.stderr
    assert "bus" in r.stderr, r.stderr
