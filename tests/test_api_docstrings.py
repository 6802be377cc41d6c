"""Every public callable of every package documents every argument (numpydoc).

python-control's ``docstrings_test`` idea over the whole tree: each public function,
public class constructor and public method of ``quadsym``, ``quadsym.campaign``,
``quadsym_codegen`` (``codegen/``) and ``quadsym_analysis`` (``analysis/``) has a
numpydoc ``Parameters`` section naming each of its arguments (``name : type``, or
``a, b : type`` for several), and one that returns a value a ``Returns`` section (a
generator a ``Yields`` section).  Read from the source (``ast``), so nothing is imported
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


# -- Returns / Yields -------------------------------------------------------------------
# A public callable (the discovery of ``callables``: module-level functions, methods of
# public classes) whose own body returns a value (``return <expr>``, not a bare ``return``
# or ``return None``; returns of nested functions and lambdas are theirs) has a numpydoc
# ``Returns`` section, and one that yields a ``Yields`` section (header, then a dash
# underline at least as long).  Exempt, and only these: properties (``@property``,
# ``@cached_property``: the attribute's docstring says what it is) and ``__init__`` and
# other dunder or private methods (not public callables here).
_NESTED = (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef, ast.Lambda)
_PROPERTY = ("property", "cached_property")


def _own_nodes(fn):
    """Every node of ``fn``'s body outside its nested functions, classes and lambdas."""
    stack = [n for n in fn.body if not isinstance(n, _NESTED)]
    while stack:
        node = stack.pop()
        yield node
        stack += [c for c in ast.iter_child_nodes(node) if not isinstance(c, _NESTED)]


def needed_section(fn):
    """``"Yields"`` for a generator, ``"Returns"`` if ``fn`` returns a value, else None."""
    nodes = list(_own_nodes(fn))
    if any(isinstance(n, (ast.Yield, ast.YieldFrom)) for n in nodes):
        return "Yields"
    if any(isinstance(n, ast.Return) and n.value is not None
           and not (isinstance(n.value, ast.Constant) and n.value.value is None) for n in nodes):
        return "Returns"
    return None


def has_section(doc, title):
    """Whether numpydoc text ``doc`` has a section ``title`` (underlined with dashes)."""
    return re.search(rf"^[ \t]*{title}[ \t]*\n[ \t]*-{{{len(title)},}}[ \t]*$", doc, re.M) is not None


def _is_property(fn):
    return any((getattr(d, "id", None) or getattr(d, "attr", None)) in _PROPERTY
               for d in fn.decorator_list)


def public_functions(tree):
    """``(qualified name, node)`` of each public function and public method in ``tree``."""
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and not node.name.startswith("_"):
            yield node.name, node
        elif isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
            for m in node.body:
                if (isinstance(m, (ast.FunctionDef, ast.AsyncFunctionDef))
                        and not m.name.startswith("_") and not _is_property(m)):
                    yield f"{node.name}.{m.name}", m


def missing_value_sections(tree):
    """``{qualified name: "Returns" or "Yields"}`` of the public callables of ``tree`` that
    return or yield a value without that section."""
    out = {}
    for name, fn in public_functions(tree):
        title = needed_section(fn)
        if title and not has_section(ast.get_docstring(fn) or "", title):
            out[name] = title
    return out


def test_the_returns_check_can_fail():
    src = '''
def good():
    """Good.

    Returns
    -------
    float
        A length (m).
    """
    return 1.0

def bad():
    """No Returns."""
    return 1.0

def gen():
    """Returns
    -------
    int
        Not a Yields section.
    """
    yield 1

def nothing():
    """Returns nothing."""
    if True:
        return
    return None

def outer():
    """Only the nested function returns a value."""
    def inner():
        return 1
    inner()

def short():
    """Underline too short.

    Returns
    ---
    int
    """
    return 1

class C:
    @property
    def p(self):
        return 1

    def __len__(self):
        return 1

    def m(self):
        """No Returns."""
        return [1]
'''
    assert missing_value_sections(ast.parse(src)) == {
        "bad": "Returns", "gen": "Yields", "short": "Returns", "C.m": "Returns"}


def test_every_public_value_is_documented():
    trees = {path.relative_to(ROOT).as_posix(): ast.parse(path.read_text()) for path in modules()}
    checked = sum(1 for t in trees.values() for _, fn in public_functions(t) if needed_section(fn))
    assert checked > 300, checked   # the scan sees the value-returning callables
    missing = [f"{rel}:{name} ({title})" for rel, tree in trees.items()
               for name, title in missing_value_sections(tree).items()]
    assert not missing, (f"{len(missing)} public callables return or yield a value without a "
                         "numpydoc Returns/Yields section: " + "; ".join(missing))
