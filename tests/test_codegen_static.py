"""Static properties of the export: no recursion, bounded stack, no VLAs, warning-free C99.

Oracle: gcc's own call graph (``-fcallgraph-info=su``: one node per function with its
stack use marked "static" when bounded at compile time, one edge per call), built at
-O0 so that no call is hidden by inlining.
"""
import re
import subprocess

import pytest

from quadsym_codegen.build import FLOAT_FLAGS, STRICT_FLAGS, compiler
from quadsym_codegen.export import export_c


def call_graph(export, tmp_path):
    nodes, edges = {}, []
    for src in export.sources:
        obj = tmp_path / (src.stem + ".o")
        subprocess.run([compiler(), *STRICT_FLAGS, *FLOAT_FLAGS, "-Wvla", "-O0",
                        "-fcallgraph-info=su", "-I", str(export.out_dir), "-c", str(src),
                        "-o", str(obj)], check=True, cwd=tmp_path, capture_output=True)
        text = (tmp_path / (src.stem + ".ci")).read_text()
        for title, label in re.findall(r'node: \{ title: "(\w+)" label: "([^"]*)"', text):
            if "bytes" in label or title not in nodes:
                nodes[title] = label
        edges += re.findall(r'edge: \{ sourcename: "(\w+)" targetname: "(\w+)"', text)
    return nodes, edges


@pytest.mark.parametrize("precision,omega_d", [("double", "filter"), ("float", "exact")])
def test_no_recursion_and_bounded_stack(tmp_path, precision, omega_d):
    exp = export_c(tmp_path / "e", precision=precision, omega_d=omega_d, vectors=False)
    nodes, edges = call_graph(exp, tmp_path)
    prefix = exp.prefix
    ours = {n for n in nodes if n.startswith(prefix)}
    assert {exp.symbol("step"), f"{prefix}_ctrl_casadi", exp.symbol("init")} <= ours
    for n in ours:
        m = re.search(r"(\d+) bytes \((\w+)\)", nodes[n])
        assert m, f"{n} has no stack information"
        assert m.group(2) == "static", f"{n}: stack is {m.group(2)} (VLA/alloca?)"
    succ = {}
    for a, b in edges:
        succ.setdefault(a, set()).add(b)
    # depth-first search for a cycle through any function of the export
    state = {}

    def visit(n, path):
        state[n] = 1
        for m in succ.get(n, ()):
            assert state.get(m) != 1, f"recursion: {' -> '.join(path + [m])}"
            if m not in state:
                visit(m, path + [m])
        state[n] = 2
    for n in ours:
        if n not in state:
            visit(n, [n])
    # the step's calls are the generated function and (possibly) libm / the export's helpers
    callees = set()
    stack = [exp.symbol("step")]
    while stack:
        for m in succ.get(stack.pop(), ()):
            if m not in callees:
                callees.add(m)
                stack.append(m)
    assert f"{prefix}_ctrl_casadi" in callees
    assert not callees & {"malloc", "calloc", "realloc", "free", "alloca"}


@pytest.mark.parametrize("flags", [["-ffast-math"], ["-ffinite-math-only"],
                                   ["-funsafe-math-optimizations"],
                                   ["-fassociative-math", "-fno-signed-zeros", "-fno-trapping-math"]])
def test_api_refuses_flags_that_would_defeat_its_checks(tmp_path, flags):
    """-ffinite-math-only lets gcc delete isfinite tests and the NaN comparisons of the
    range checks; -fassociative-math lets it reorder the comparisons' arithmetic.  The API
    source stops with #error instead of compiling into a controller that accepts NaN."""
    exp = export_c(tmp_path / "e", vectors=False)
    res = subprocess.run([compiler(), "-std=c99", *flags, "-I", str(exp.out_dir), "-c",
                          str(exp.path("_ctrl.c")), "-o", str(tmp_path / "x.o")],
                         capture_output=True, text=True)
    assert res.returncode != 0 and "must not be compiled with" in res.stderr, res.stderr[-500:]
