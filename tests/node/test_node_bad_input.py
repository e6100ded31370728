"""mic_plant's start-up rule for bad input (issue 9, "Bad input"): a missing or corrupt MJCF, a
plugin library that does not load or does not register mic.forces, a MuJoCo library whose
version differs from the headers, a bus that does not exist and bad flags each end the node
with exit 2 and ONE stderr line that names the file (or flag, or bus) and what is wrong; never a
crash, a MuJoCo abort (exit 1) or a hang. A scenario that the MJCF writer rejects does the same
in `python -m mic_sffr.plant mjcf`.

Every node runs inside `unshare -n` with no interface up, so even a node that wrongly started
could not send a packet anywhere."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from mic_sffr.plant.launch import write_run_model
from mic_sffr.paths import build_dir

REPO = Path(__file__).resolve().parents[2]
BUILD = build_dir()
NODE = BUILD / "plant" / "mic_plant"


@pytest.fixture(scope="module")
def model(tmp_path_factory) -> Path:
    if not NODE.exists():
        pytest.fail(f"{NODE} missing (run `make build` or set MIC_BUILD_DIR)")
    if os.geteuid() != 0 or shutil.which("unshare") is None:
        pytest.skip("the node is started in a network namespace without interfaces: unshare -n needs root")
    return write_run_model("fig4_mdes_1", tmp_path_factory.mktemp("bad_input"))


def run_node(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(["unshare", "-n", str(NODE), *args], capture_output=True, text=True,
                          timeout=60, env=dict(os.environ, **(env or {})))


def one_line_exit_2(r: subprocess.CompletedProcess, *fragments: str) -> str:
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("mic_plant: error: "), lines[0]
    for f in fragments:
        assert f in lines[0], (f, lines[0])
    assert "listening" not in r.stdout + r.stderr
    return lines[0]


def test_missing_mjcf_names_the_file(model, tmp_path):
    missing = tmp_path / "nosuch.xml"
    one_line_exit_2(run_node("--model", str(missing)), str(missing), "No such file")


def test_truncated_mjcf_names_the_file_and_the_parse_error(model, tmp_path):
    bad = tmp_path / "truncated.xml"
    bad.write_text(model.read_text()[:3000])
    one_line_exit_2(run_node("--model", str(bad)), str(bad), "XML")


def test_mjcf_naming_an_unknown_plugin_is_refused(model, tmp_path):
    bad = tmp_path / "otherplugin.xml"
    text = model.read_text()
    assert 'plugin="mic.forces"' in text
    bad.write_text(text.replace('plugin="mic.forces"', 'plugin="mic.nosuch"'))
    one_line_exit_2(run_node("--model", str(bad)), str(bad), "mic.nosuch")


def test_mjcf_without_the_run_numerics_is_refused(model, tmp_path):
    bad = tmp_path / "noduration.xml"
    bad.write_text("\n".join(ln for ln in model.read_text().splitlines() if "mic_duration_s" not in ln))
    one_line_exit_2(run_node("--model", str(bad)), str(bad), "mic_duration_s")


def test_plugin_file_missing(model, tmp_path):
    lib = tmp_path / "nosuch.so"
    one_line_exit_2(run_node("--model", str(model), "--plugin", str(lib)), str(lib), "No such file")


def test_plugin_that_is_not_a_shared_library_is_refused_not_aborted(model, tmp_path):
    """MuJoCo's own loader would report this through mju_error (exit 1, two lines)."""
    lib = tmp_path / "text.so"
    lib.write_text("not an ELF file\n")
    one_line_exit_2(run_node("--model", str(model), "--plugin", str(lib)), str(lib), "does not load")


def test_library_that_registers_no_mic_forces_plugin(model):
    lib = BUILD / "plant" / "libmic_sampler.so"    # a real shared library, but not the plugin
    assert lib.exists(), lib
    one_line_exit_2(run_node("--model", str(model), "--plugin", str(lib)), str(lib), "mic.forces")


def test_mujoco_library_version_differs_from_headers(model, tmp_path):
    """mj_version() interposed (LD_PRELOAD) to answer another version than the headers'."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler to build the interposer")
    src = tmp_path / "ver.c"
    src.write_text("int mj_version(void) { return 1; }\n")
    so = tmp_path / "libver.so"
    subprocess.run([cc, "-shared", "-fPIC", "-o", str(so), str(src)], check=True)
    line = one_line_exit_2(run_node("--model", str(model), env={"LD_PRELOAD": str(so)}), "MuJoCo library 1",
                           "does not match the headers")
    assert "rebuild" in line


def test_bus_that_does_not_exist_is_named(model):
    one_line_exit_2(run_node("--model", str(model), "--bus", "mic_nosuch0"), "mic_nosuch0")


@pytest.mark.parametrize("args, fragment", [
    ((), "--model"),
    (("--mode", "fast"), "--mode"),
    (("--frobnicate",), "--frobnicate"),
    (("--duration", "-1"), "--duration"),
])
def test_bad_flags(model, args, fragment):
    extra = () if not args else ("--model", str(model))
    one_line_exit_2(run_node(*extra, *args), fragment)


def test_mjcf_writer_rejects_a_bad_scenario_with_one_line(tmp_path):
    scn = tmp_path / "bad.toml"
    scn.write_text(f'extends = "{REPO / "scenarios" / "base.toml"}"\n[base]\nmass_kg = -1.0\n')
    out = tmp_path / "plant.xml"
    r = subprocess.run([sys.executable, "-m", "mic_sffr.plant", "mjcf", "--scenario", str(scn), "-o", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "bad.toml" in lines[0] and "base.mass_kg: must be > 0" in lines[0], r.stderr
    assert not out.exists()
