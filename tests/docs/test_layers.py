"""The Python half's layers (mic_sffr/README.md): each module of a layer imports only the
layers listed before it in mic_sffr's table, so the data flow reads top to bottom and a lower
layer never needs a higher one. The one listed exception is named with its reason."""
from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PKG = REPO / "mic_sffr"
ORDER = ("scenario", "bus", "plant", "telemetry", "analysis", "report", "stack", "experiments", "bench", "live", "fuzz")
#: (module, layer it may import although above it): why
EXCEPTIONS = {("stack/run_stack.py", "experiments"): "SCENARIO=CAMPAIGN.toml:RUN reads one run of a campaign file"}


def imported_layers(path: Path) -> set[str]:
    """The mic_sffr layers a module imports (every import statement, also inside functions)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
            [node.module or ""] if isinstance(node, ast.ImportFrom) and node.level == 0 else []
        for n in names:
            parts = n.split(".")
            if parts[0] == "mic_sffr" and len(parts) > 1 and parts[1] in ORDER:
                out.add(parts[1])
    return out


def test_the_layers_are_the_folders_of_the_package():
    assert sorted(ORDER) == sorted(p.name for p in PKG.iterdir() if (p / "__init__.py").is_file())


def test_each_layer_imports_only_the_layers_before_it():
    bad = []
    for f in sorted(PKG.rglob("*.py")):
        rel = f.relative_to(PKG)
        if len(rel.parts) < 2:
            continue
        layer = rel.parts[0]
        for t in imported_layers(f):
            if ORDER.index(t) > ORDER.index(layer) and (rel.as_posix(), t) not in EXCEPTIONS:
                bad.append(f"{rel} ({layer}) imports {t}")
    assert not bad, "; ".join(bad)


def test_the_check_sees_an_upward_import(tmp_path):
    """The rule's own control: a module of the scenario layer importing the stack is caught."""
    f = tmp_path / "m.py"
    f.write_text("def f():\n    from mic_sffr.stack import stack\n")
    assert imported_layers(f) == {"stack"}
