"""Every public callable of every package documents every argument (numpydoc).

python-control's ``docstrings_test`` idea over the whole tree: each public function,
public class constructor and public method of ``quadsym``, ``quadsym.campaign``,
``quadsym_codegen`` (``codegen/``) and ``quadsym_analysis`` (``analysis/``) has a
numpydoc ``Parameters`` section naming each of its arguments (``name : type``, or
``a, b : type`` for several).  Read from the source (``ast``), so nothing is imported
or built.  A dataclass's fields are documented by their ``metadata["doc"]``
(``quadsym.params``) or in its ``Parameters``/``Attributes`` section.
"""
import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("quadsym", "quadsym/campaign", "codegen", "analysis")


def modules():
    return [p for d in PACKAGES for p in sorted((ROOT / d).glob("*.py"))
            if not p.name.startswith("_") or p.name == "__init__.py"]


def _arguments(fn):
    a = fn.args
    names = [x.arg for x in (*a.posonlyargs, *a.args, *a.kwonlyargs)]
    names += [x.arg for x in (a.vararg, a.kwarg) if x is not None]
    return [n for n in names if n not in ("self", "cls")]


def documented(doc, name):
    """Whether numpydoc text ``doc`` has a parameter line for ``name``."""
    for line in doc.splitlines():
        m = re.match(r"^\s*([\w\s,*]+?)\s*:(\s|$)", line)
        if m and name in [n.strip().lstrip("*") for n in m.group(1).split(",")]:
            return True
    return False


def _is_dataclass(cls):
    return any((isinstance(d, ast.Name) and d.id == "dataclass")
               or (isinstance(d, ast.Call) and getattr(d.func, "id", "") == "dataclass")
               for d in cls.decorator_list)


def _field_docs(cls):
    """Fields of a dataclass body that carry a doc in their metadata (``_field(...)``)."""
    out = set()
    for node in cls.body:
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            v = node.value
            if isinstance(v, ast.Call) and getattr(v.func, "id", "") in ("_field", "field"):
                out.add(node.target.id)
    return out


def callables(path):
    """``(qualified name, arguments, docstring)`` of each public callable in ``path``."""
    tree = ast.parse(path.read_text())
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and not node.name.startswith("_"):
            yield node.name, _arguments(node), ast.get_docstring(node) or ""
        elif isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
            cdoc = ast.get_docstring(node) or ""
            if _is_dataclass(node):
                fields = [n.target.id for n in node.body
                          if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name)]
                meta = _field_docs(node)
                yield node.name, [f for f in fields if f not in meta], cdoc
            for m in node.body:
                if not isinstance(m, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    continue
                if m.name == "__init__":
                    # numpydoc: the constructor's arguments in the class docstring (or its own)
                    yield f"{node.name}.__init__", _arguments(m), cdoc + "\n" + (ast.get_docstring(m) or "")
                elif not m.name.startswith("_"):
                    if any(getattr(d, "id", "") == "property" for d in m.decorator_list):
                        continue       # a property has no arguments
                    yield f"{node.name}.{m.name}", _arguments(m), ast.get_docstring(m) or ""


def undocumented():
    out = {}
    for path in modules():
        rel = path.relative_to(ROOT).as_posix()
        for name, args, doc in callables(path):
            missing = [a for a in args if not documented(doc, a)]
            if missing:
                out[f"{rel}:{name}"] = missing
    return out


def test_the_scan_sees_every_package_and_many_callables():
    seen = {p.relative_to(ROOT).parts[0] for p in modules()}
    assert seen == {"quadsym", "codegen", "analysis"}
    assert any(p.parent.name == "campaign" for p in modules())
    count = sum(1 for p in modules() for _ in callables(p))
    assert count > 400, count


def test_the_check_can_fail():
    assert documented("x : float\n    metres", "x")
    assert documented("a, b : float\n    metres", "b")
    assert not documented("Returns\n-------\nfloat\n    x is used here", "x")
    assert not documented("", "x")


def test_every_public_argument_is_documented():
    missing = undocumented()
    assert not missing, f"{len(missing)} public callables with undocumented arguments: " + \
        "; ".join(f"{k} {v}" for k, v in sorted(missing.items())[:40])
