"""Every test can fail: a scan of the whole suite for assertions that cannot.

Flagged, in every ``tests/**/*.py``: ``assert`` of a constant (``assert True``, a string),
an ``or`` with a constant true operand (``assert x or True``), a comparison of an
expression with itself (``a == a``, ``a <= a``, ``a is a``), and an ``assert`` inside a
``try`` whose handler catches ``AssertionError`` (bare ``except``, ``Exception``,
``BaseException``) and does not re-raise.  Each pattern is shown able to fail on an
example.
"""
import ast
from pathlib import Path

TESTS = Path(__file__).resolve().parent
BROAD = {"Exception", "BaseException", "AssertionError"}
SELF_COMPARE = (ast.Eq, ast.LtE, ast.GtE, ast.Is)


def _true_const(node):
    return isinstance(node, ast.Constant) and bool(node.value)


def _catches_assertions(handler):
    t = handler.type
    names = [] if t is None else [e for e in (t.elts if isinstance(t, ast.Tuple) else [t])]
    broad = t is None or any(getattr(n, "id", getattr(n, "attr", None)) in BROAD for n in names)
    reraises = any(isinstance(n, ast.Raise) for n in ast.walk(handler))
    return broad and not reraises


def findings(source, name="<source>"):
    """``[(line, what)]`` of the assertions in ``source`` that cannot fail."""
    tree, out = ast.parse(source), []
    for node in ast.walk(tree):
        if isinstance(node, ast.Assert):
            t = node.test
            if isinstance(t, ast.Constant):
                out.append((node.lineno, "assert of a constant"))
            elif isinstance(t, ast.BoolOp) and isinstance(t.op, ast.Or) and any(map(_true_const, t.values)):
                out.append((node.lineno, "'or' with a constant true operand"))
        if isinstance(node, ast.Compare) and len(node.ops) == 1 and isinstance(node.ops[0], SELF_COMPARE) \
                and ast.dump(node.left) == ast.dump(node.comparators[0]) \
                and not isinstance(node.left, ast.Constant):
            out.append((node.lineno, "an expression compared with itself"))
        if isinstance(node, ast.Try):
            asserts = [n for stmt in node.body for n in ast.walk(stmt) if isinstance(n, ast.Assert)]
            if asserts and any(_catches_assertions(h) for h in node.handlers):
                out.append((asserts[0].lineno, "assert inside a try that swallows AssertionError"))
    return sorted((ln, f"{name}:{ln}: {what}") for ln, what in out)


def test_no_test_has_an_assertion_that_cannot_fail():
    bad = [msg for path in sorted(TESTS.rglob("*.py")) if path.name != Path(__file__).name
           for _, msg in findings(path.read_text(), path.relative_to(TESTS.parent).as_posix())]
    assert bad == [], "\n".join(bad)


def test_the_scan_finds_each_pattern():
    src = ("def t(x, y):\n"
           "    assert True\n"
           "    assert x or True\n"
           "    assert x == x\n"
           "    try:\n"
           "        assert y\n"
           "    except Exception:\n"
           "        pass\n"
           "    try:\n"
           "        assert y\n"
           "    except Exception:\n"
           "        raise\n"
           "    assert x == y and x or y\n")
    assert [ln for ln, _ in findings(src)] == [2, 3, 4, 6]
