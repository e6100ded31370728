"""The worst stack depth by call graph (firmware/arm/report.py worst_stack_path), on a synthetic
GCC -fcallgraph-info=su graph: the depth is the largest sum of frame sizes over the call paths
from the entry (not the largest frame, not the sum of all frames); a function declared in one
file and defined in another counts its definition's frame; library callees (no frame) are listed,
not guessed; recursion is reported, not summed forever."""
from __future__ import annotations

from firmware.arm import report as r

A = '''graph: { title: "a.cpp"
node: { title: "main" label: "int main()\\na.cpp:1:5\\n100 bytes (static)" }
node: { title: "a.cpp:_ZL4leafv" label: "void leaf()\\na.cpp:2:6\\n30 bytes (static)" }
node: { title: "deep" label: "void deep()\\nb.cpp:1:6" shape : ellipse }
node: { title: "memset" label: "void* memset(void*, int, size_t)\\nstring.h:1:1" shape : ellipse }
node: { title: "rec" label: "void rec()\\na.cpp:9:6\\n8 bytes (static)" }
edge: { sourcename: "main" targetname: "a.cpp:_ZL4leafv" }
edge: { sourcename: "main" targetname: "deep" }
edge: { sourcename: "main" targetname: "rec" }
edge: { sourcename: "a.cpp:_ZL4leafv" targetname: "memset" }
edge: { sourcename: "rec" targetname: "rec" }
}
'''
B = '''graph: { title: "b.cpp"
node: { title: "deep" label: "void deep()\\nb.cpp:1:6\\n250 bytes (static)" }
node: { title: "b.cpp:_ZL3midv" label: "void mid()\\nb.cpp:5:6\\n40 bytes (static)" }
edge: { sourcename: "deep" targetname: "b.cpp:_ZL3midv" }
}
'''


def graph(tmp_path, order=("b", "a")):
    files = []
    for name in order:
        p = tmp_path / f"{name}.cpp.ci"
        p.write_text({"a": A, "b": B}[name])
        files.append(p)
    return r.parse_callgraph(files)


def test_deepest_path_is_summed(tmp_path):
    w = r.worst_stack_path(*graph(tmp_path), "main")
    assert w["bytes"] == 100 + 250 + 40            # main -> deep -> mid, not main -> leaf (130)
    assert [b for _, b in w["path"]] == [100, 250, 40]


def test_declaration_does_not_hide_definition(tmp_path):
    """a.cpp declares deep() (no size); b.cpp defines it: read in either order, it is 250 bytes."""
    for order in (("a", "b"), ("b", "a")):
        assert r.worst_stack_path(*graph(tmp_path, order), "main")["bytes"] == 390


def test_library_callees_listed_and_recursion_reported(tmp_path):
    w = r.worst_stack_path(*graph(tmp_path), "main")
    assert "void* memset(void*, int, size_t)" in w["external_callees"]
    assert w["recursion"] == ["void rec()"]


def test_unknown_entry_is_an_error(tmp_path):
    import pytest
    with pytest.raises(ValueError, match="no function 'nope'"):
        r.worst_stack_path(*graph(tmp_path), "nope")
