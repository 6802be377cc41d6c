"""The export and the hand-written C compile cleanly under clang's conversion warnings.

``clang -std=c99 -pedantic -Wall -Wextra -Wconversion -Wdouble-promotion -Werror`` on
every unit of :func:`quadsym_codegen.lint.clang_units`: the export's two files (host and
Cortex-M4F) and the harness, the C test program and the two M4F programs; for double
and float exports.  The check is shown able to fail on each kind of warning that was
fixed: CasADi's implicit truth tests of reals (without
:func:`quadsym_codegen.postprocess.explicit_truth_tests`) and ``NAN`` (a float) stored in a
double without a cast.
"""
import re

import pytest

from quadsym_codegen import lint, postprocess
from quadsym_codegen.export import export_c

pytestmark = pytest.mark.needs("clang")


@pytest.mark.needs("arm-none-eabi")      # the M4F units include newlib's headers
@pytest.mark.parametrize("controller,precision,omega_d", [
    ("ft", "double", "filter"), ("ft", "float", "filter"), ("pd", "float", "backward"),
    ("ft", "double", "exact")])
def test_every_unit_is_clean_under_clang_conversion_warnings(tmp_path, controller, precision,
                                                             omega_d):
    exp = export_c(tmp_path / "e", controller=controller, precision=precision, omega_d=omega_d,
                   vectors=False)
    diags = lint.clang_warnings(exp, tmp_path / "b")
    names = {"quadsym_ctrl.c (host)", "quadsym_ctrl.c (m4f)", "quadsym_ctrl_casadi.c (host)",
             "quadsym_ctrl_casadi.c (m4f)", "harness.c (host)", "ctrl_test.c (host)",
             "m4_main.c (m4f)", "m4_run.c (m4f)"}
    assert set(diags) == names
    assert {n: d for n, d in diags.items() if d} == {}


def _errors(text):
    return re.findall(r"error: .*\[-Werror,(-W[\w-]+)\]", text)


def test_casadi_truth_tests_warn_without_the_rewrite(tmp_path):
    """The generated step without explicit_truth_tests: clang reports every real used as
    a condition (-Wfloat-conversion, 'double' to '_Bool'); with it, none."""
    exp = export_c(tmp_path / "e", vectors=False)
    src = exp.path("_ctrl_casadi.c")
    text = src.read_text()
    undone = re.sub(r"\((\w+)!=0\?", r"(\1?", text)
    undone = re.sub(r"\((\w+)==0\)", r"(!\1)", undone)
    assert undone != text
    bad = tmp_path / "undone" / src.name
    bad.parent.mkdir()
    bad.write_text(undone)
    (bad.parent / exp.path("_ctrl_casadi.h").name).write_text(exp.path("_ctrl_casadi.h").read_text())
    unit = lint.Unit(bad, "host", ("-I", str(bad.parent)))
    errs = _errors(lint.compile_unit(unit, tmp_path))
    assert errs and set(errs) == {"-Wfloat-conversion"}
    assert len(errs) == postprocess.explicit_truth_tests(undone)[1]      # one per rewrite
    assert lint.compile_unit(lint.Unit(src, "host", ("-I", str(exp.out_dir))), tmp_path) == ""


def test_an_uncast_nan_in_the_double_api_warns(tmp_path):
    """The check sees the template's kind of warning: NAN is a float constant."""
    exp = export_c(tmp_path / "e", vectors=False)
    src = exp.path("_ctrl.c")
    text = src.read_text()
    assert "(quadsym_real)NAN" in text
    src.write_text(text.replace("(quadsym_real)NAN", "NAN"))
    unit = lint.Unit(src, "host", ("-I", str(exp.out_dir)))
    assert _errors(lint.compile_unit(unit, tmp_path)) == ["-Wdouble-promotion"]
