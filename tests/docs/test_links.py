"""Every reference in the tracked Markdown files resolves, so the front door and the folder
READMEs cannot point at files that moved or went:
- a Markdown link or image `[text](target)` to a path: the file or folder exists (relative to
  the Markdown file), and a `#fragment` into a Markdown file names one of its headings (GitHub's
  anchor rule: lower case, punctuation dropped, spaces as hyphens);
- a path in backticks that starts with one of the repository's top-level folders
  (`mic_sffr/stack/run_stack.py`, `firmware/can/mic.dbc`): it exists (from the root or from the Markdown
  file's folder), unless it is a pattern or placeholder (`*`, `<...>`, `NAME`, ...) or under a
  folder that runs create (`runs/`, `build/`);
- a bare file name in backticks (`telemetry_pub.py`): some tracked file has that name, or it is
  next to the Markdown file.
"""
from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
MD = [REPO / p for p in subprocess.run(["git", "ls-files", "*.md"], cwd=REPO, capture_output=True, text=True,
                                       check=True).stdout.split()]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
CODE = re.compile(r"`([^`\s]+)`")
TOP = sorted(p.name for p in REPO.iterdir() if p.is_dir() and not p.name.startswith(".")
             and p.name not in ("runs", "build"))
TRACKED_NAMES = {Path(p).name for p in subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True,
                                                     text=True, check=True).stdout.split()}
#: names a build or a run writes (generated code, reports, a run's files): not tracked
GENERATED = {"mic.h", "mic.c", "mic_can_db.hpp", "mic_lcm_channels.h", "report.md", "soak.md", "scenario.toml",
             "claims.md", "trace.md",
             "bus.dbc", "robot.dbc"}
PLACEHOLDER = re.compile(r"[*<>{}$]|\.\.\.|NAME|RUN_DIR|LAW|SCENARIO|rNNNN|\bX\b|OUT")


def slug(heading: str) -> str:
    s = re.sub(r"[`*_]", "", heading.strip().lower())
    s = re.sub(r"[^\w\- ]", "", s)
    return s.replace(" ", "-")


def anchors(md: Path) -> set[str]:
    text = re.sub(r"```.*?```", "", md.read_text(), flags=re.S)
    return {slug(m.group(1)) for m in re.finditer(r"^#+\s+(.*)$", text, re.M)}


def references(md: Path):
    text = re.sub(r"```.*?```", "", md.read_text(), flags=re.S)   # code blocks show commands, not links
    for m in LINK.finditer(text):
        yield "link", m.group(1)
    for m in CODE.finditer(text):
        tok = m.group(1).rstrip(".,:;)")
        if PLACEHOLDER.search(tok) or "=" in tok:
            continue
        if "/" in tok and tok.split("/", 1)[0] in TOP:
            yield "path", tok.split(":")[0]
        elif "/" not in tok and re.fullmatch(r"[\w.+-]+\.(py|cpp|hpp|h|c|sh|toml|lcm|dbc|md|cmake)", tok):
            yield "file", tok


def broken(md: Path) -> list[str]:
    bad = []
    for kind, target in references(md):
        if kind == "link":
            if re.match(r"[a-z]+:", target) or target.startswith("#") and not target[1:]:
                continue
            path, _, frag = target.partition("#")
            dest = (md.parent / path).resolve() if path else md
            if not dest.exists():
                bad.append(f"{target}: no such file")
            elif frag and dest.suffix == ".md" and frag not in anchors(dest):
                bad.append(f"{target}: no heading #{frag} in {dest.name}")
        elif kind == "path" and not ((REPO / target).exists() or (md.parent / target).exists()):
            bad.append(f"`{target}`: no such file")
        elif kind == "file" and target not in TRACKED_NAMES | GENERATED and not (md.parent / target).exists():
            bad.append(f"`{target}`: no file of that name in the repository")
    return bad


@pytest.mark.parametrize("md", MD, ids=[str(p.relative_to(REPO)) for p in MD])
def test_every_reference_resolves(md):
    assert not broken(md), f"{md.relative_to(REPO)}: " + "; ".join(broken(md))


def test_the_checker_finds_a_broken_link_and_path(tmp_path):
    md = tmp_path / "x.md"
    md.write_text("[a](missing.md) [b](x.md#nowhere) [h](x.md#here) `tools/no_such_tool.py` `tools/*.py` "
                  "[c](https://e.org) `gone_tool.py` `run_stack.py`\n# Here\n")
    got = broken(md)
    assert got == ["missing.md: no such file", "x.md#nowhere: no heading #nowhere in x.md",
                   "`tools/no_such_tool.py`: no such file", "`gone_tool.py`: no file of that name in the repository"], got
