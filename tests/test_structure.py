"""Structure: layers point one way, the state order is pinned, public arguments are documented."""
import ast
import inspect
import subprocess
import sys
from pathlib import Path

import pytest

import quadsym
from quadsym import layout

ROOT = Path(__file__).resolve().parents[1]


def _imported_packages(path):
    """Top-level package names imported by one module (absolute imports only)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            names.add((node.module or "").split(".")[0])
    return names


# the layers, lowest first: each may import only the ones before it
LAYERS = (("quadsym", ("quadsym_codegen", "quadsym_analysis", "codegen", "analysis")),
          ("codegen", ("quadsym_analysis", "analysis")),
          ("analysis", ()))


@pytest.mark.parametrize("package, forbidden", LAYERS, ids=[p for p, _ in LAYERS])
def test_layers_point_one_way(package, forbidden):
    paths = sorted((ROOT / package).rglob("*.py"))
    assert paths, f"no modules found under {package}/"
    for path in paths:
        bad = _imported_packages(path) & set(forbidden)
        assert not bad, f"{path.relative_to(ROOT)} imports {sorted(bad)} (a higher layer)"


def test_the_layer_scan_sees_a_higher_import(tmp_path):
    mod = tmp_path / "m.py"
    mod.write_text("def f():\n    from quadsym_analysis import lyapunov\n")
    assert "quadsym_analysis" in _imported_packages(mod)


def test_quadsym_imports_neither_codegen_nor_analysis():
    code = ("import sys, quadsym, quadsym.simulation, quadsym.reproduce, quadsym.cli; "
            "print([m for m in sys.modules if m.split('.')[0] in ('quadsym_codegen', 'quadsym_analysis', 'codegen', 'analysis')])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"   # only the parser's entry points load them, on demand


def test_state_order_is_pinned():
    assert layout.STATE_NAMES == ("x", "y", "z", "vx", "vy", "vz", "q0", "q1", "q2", "q3", "wx", "wy", "wz")
    assert (layout.P, layout.V, layout.Q, layout.OMEGA) == (slice(0, 3), slice(3, 6), slice(6, 10), slice(10, 13))
    assert layout.ROTOR_NAMES == ("w1", "w2", "w3", "w4") and layout.REF_NAMES == ("xd", "yd", "zd")
    assert layout.MEM_NAMES == ("init", "mq0", "mq1", "mq2", "mq3", "mw1", "mw2", "mw3",
                                "zq0", "zq1", "zq2", "zq3")   # zq: the hybrid attitude law
    assert layout.NMEM == 12 and layout.aux_index("n_clipped") == layout.NAUX - 1


@pytest.mark.parametrize("fn", [quadsym.simulate])
def test_every_public_argument_is_documented(fn):
    doc = inspect.getdoc(fn)
    for name in inspect.signature(fn).parameters:
        assert f"\n{name} :" in doc, f"{fn.__name__} does not document {name!r}"


def test_codegen_and_analysis_are_installed_under_names_that_cannot_collide(tmp_path):
    """Outside the repository, the packages are quadsym_codegen / quadsym_analysis; no
    top-level ``codegen`` or ``analysis`` is installed by quadsym."""
    import subprocess
    import sys
    code = ("import importlib.util as u, quadsym_codegen, quadsym_analysis\n"
            "import pathlib\n"
            "print(pathlib.Path(quadsym_codegen.__file__).parent.name, "
            "pathlib.Path(quadsym_analysis.__file__).parent.name)\n"
            "for n in ('codegen', 'analysis'):\n"
            "    s = u.find_spec(n)\n"
            "    assert s is None or 'quadsym' not in str(s.origin), (n, s.origin)\n")
    res = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                         env={k: v for k, v in __import__("os").environ.items() if k != "PYTHONPATH"})
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["codegen", "analysis"]      # the folders, under the new names


def docstring_lines(tree):
    """Line numbers taken by the docstrings of a module, its classes and functions."""
    lines = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                    and isinstance(body[0].value.value, str):
                lines.update(range(body[0].lineno, body[0].end_lineno + 1))
    return lines


def code_lines(path):
    """Lines of a module that are not docstrings (numpydoc sections do not make a module long)."""
    text = path.read_text()
    return len(text.splitlines()) - len(docstring_lines(ast.parse(text)))


def test_code_lines_leave_out_docstrings_only(tmp_path):
    mod = tmp_path / "m.py"
    mod.write_text('"""Module.\n\nMore.\n"""\nX = 1\n\n\ndef f(a):\n    """One.\n\n    Two.\n    """\n'
                   '    s = """not a docstring\n    """\n    return a\n')
    assert code_lines(mod) == 15 - 4 - 4


#: Modules over about 400 lines, each one concept (the issue's rule); any other is a failure.
LONG_MODULES = {
    "quadsym/params.py": "the parameter dataclasses, each with its validation",
}


def test_no_module_is_over_about_400_lines_unless_it_is_one_concept():
    packages = [ROOT / "quadsym", ROOT / "quadsym" / "campaign", ROOT / "codegen", ROOT / "analysis"]
    long = {p.relative_to(ROOT).as_posix(): code_lines(p)
            for d in packages for p in d.glob("*.py")}
    over = {k: n for k, n in long.items() if n > 420}
    assert set(over) <= set(LONG_MODULES), over
    assert all(n <= 500 for n in over.values()), over


def test_every_error_quadsym_raises_on_purpose_is_a_quadsym_error():
    """One hierarchy (quadsym.errors): each class keeps its built-in base (ValueError for
    bad input, RuntimeError for a run that failed), and one except catches them all."""
    import quadsym
    from quadsym.campaign.backends import ClusterError
    from quadsym.campaign.spec import CampaignError
    from quadsym import UsageError
    from quadsym.toolchain import CompileError
    from quadsym.outputs import DiskFullError, OutputError
    from quadsym_codegen.build import BuildError
    from quadsym_codegen.options import ExportError
    usage = (quadsym.ParameterError, CampaignError, ExportError, OutputError)
    failed = (quadsym.SimulationError, CompileError, BuildError, DiskFullError, ClusterError)
    for cls in usage + failed + (UsageError,):
        assert issubclass(cls, quadsym.QuadsymError), cls
    assert all(issubclass(c, ValueError) for c in usage)
    assert all(issubclass(c, RuntimeError) for c in failed)
    import quadsym.errors as E
    for cls in usage + failed + (UsageError,):
        assert f".{cls.__name__}``" in E.__doc__, cls        # documented in the one list


def _module_level_imports(path, package):
    """The modules of ``package`` that ``path`` imports at module level (not inside functions)."""
    tree = ast.parse(path.read_text())
    out = set()
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and node.level:
            base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
            mod = f"{base}.{node.module}" if node.module else base
            out |= {mod} if node.module else {f"{base}.{a.name}" for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
    return out


def test_the_campaign_modules_import_each_other_without_a_circle_and_the_definition_only_parameters():
    """The definition (spec) imports parameters only, never the loop, kernel or simulator;
    the worker's side (batches, backends) never imports the runner: no import circle."""
    import quadsym
    root = Path(quadsym.__file__).parent / "campaign"
    graph = {f"quadsym.campaign.{p.stem}": {m for m in _module_level_imports(p, "quadsym.campaign")
                                            if m.startswith("quadsym.campaign.")}
             for p in root.glob("*.py") if p.stem != "__init__"}
    spec = _module_level_imports(root / "spec.py", "quadsym.campaign")
    heavy = {"numpy", "casadi", "quadsym.simulation", "quadsym.theta", "quadsym.horizon"}
    assert not spec & heavy and not {m for m in spec if m.startswith("quadsym.campaign.")}, spec
    state = {}

    def visit(m, path):
        assert state.get(m) != "open", " -> ".join(path + [m])
        if state.get(m) == "done":
            return
        state[m] = "open"
        for n in graph.get(m, ()):
            visit(n, path + [m])
        state[m] = "done"
    for m in graph:
        visit(m, [])
    assert "quadsym.campaign.runner" not in graph["quadsym.campaign.backends"]


def test_one_interrupt_path_only_the_host_catches_keyboardinterrupt():
    """Every command ends after Ctrl-C, SIGTERM or SIGHUP through quadsym.cli.main: no other
    module catches KeyboardInterrupt (a command that cleans up itself does it in
    quadsym.interrupts.on_interrupt, which re-raises; clean-ups under ``except BaseException``
    re-raise too)."""
    root = Path(quadsym.__file__).parents[1]
    found = []
    for pkg in ("quadsym", "codegen", "analysis"):
        for path in (root / pkg).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                if not isinstance(node, ast.ExceptHandler) or node.type is None:
                    continue
                names = {n.id for n in ast.walk(node.type) if isinstance(n, ast.Name)}
                if "KeyboardInterrupt" in names:
                    found.append(f"{path.relative_to(root)}:{node.lineno}")
                elif "BaseException" in names and not any(isinstance(n, ast.Raise) for n in ast.walk(node)):
                    found.append(f"{path.relative_to(root)}:{node.lineno} (BaseException, not re-raised)")
    # the host; and a forked child (quadsym.background) that sends every error to its parent
    # and exits with os._exit
    allowed = ("quadsym/cli.py:", "quadsym/background.py:")
    assert [f for f in found if not f.startswith(allowed)] == [], found
