"""The lexical rewrites of CasADi's C (codegen/postprocess.py), on hand-written inputs and, for
the truth tests, compiled and run against the unrewritten C."""
import subprocess

import pytest

from quadsym_codegen.postprocess import double_math_calls, mark_parameters_used, to_single_precision


def test_single_precision_renames_calls_and_suffixes_literals():
    src = ("/* CasADi 3.8.2: pow(x, 0.5) in a comment stays */\n"
           "  a1=pow(a0,8.5714285714285710e-01);\n"
           "  a2=sqrt(a1)+casadi_fmax(a1,1.);\n"
           "  a3=atan2(a2, 2e+00) + fabs(a3) * 3;\n"
           "  x=arg[3]? arg[3][13] : 0;\n")
    out = to_single_precision(src)
    assert out == ("/* CasADi 3.8.2: pow(x, 0.5) in a comment stays */\n"
                   "  a1=powf(a0,8.5714285714285710e-01f);\n"
                   "  a2=sqrtf(a1)+casadi_fmax(a1,1.f);\n"
                   "  a3=atan2f(a2, 2e+00f) + fabsf(a3) * 3;\n"
                   "  x=arg[3]? arg[3][13] : 0;\n")
    assert double_math_calls(src) == ["atan2", "fabs", "pow", "sqrt"]
    assert double_math_calls(out) == []


def test_unused_parameters_are_marked_used():
    src = ("static int casadi_f0(const casadi_real** arg, casadi_real** res, casadi_int* iw, "
           "casadi_real* w, int mem) {\n  return 0;\n}\n"
           "void f_release(int mem) {\n}\n"
           "int f_checkout(void) {\n  return 0;\n}\n"
           "casadi_real casadi_sq(casadi_real x) { return x*x;}\n"
           "  if (a) {\n")
    out = mark_parameters_used(src)
    assert "int mem) {\n  (void)arg; (void)res; (void)iw; (void)w; (void)mem;\n  return 0;" in out
    assert "void f_release(int mem) {\n  (void)mem;\n}" in out
    assert "int f_checkout(void) {\n  return 0;" in out
    assert "{ return x*x;}" in out and "  if (a) {\n" in out


def test_nonnull_io_drops_the_element_null_tests_only():
    from quadsym_codegen.postprocess import assume_nonnull_io
    src = ("  a00=arg[3]? arg[3][9] : 0;\n"
           "  a01=arg[12]? arg[12][0] : 0;\n"
           "  if (res[1]!=0) res[1][0]=a45;\n"
           "  /* arg[3]? arg[3][9] : 0 in a comment stays */\n"
           "  w=arg[0]? arg[1][2] : 0;\n"          # not the pattern (different pointers)
           "  if (res[0]!=0) casadi_copy(w0, 3, res[0]);\n")
    out, n = assume_nonnull_io(src)
    assert n == 3
    assert out == ("  a00=arg[3][9];\n"
                   "  a01=arg[12][0];\n"
                   "  res[1][0]=a45;\n"
                   "  /* arg[3]? arg[3][9] : 0 in a comment stays */\n"
                   "  w=arg[0]? arg[1][2] : 0;\n"
                   "  if (res[0]!=0) casadi_copy(w0, 3, res[0]);\n")


def test_explicit_truth_tests_rewrites_the_four_casadi_forms_only():
    from quadsym_codegen.postprocess import explicit_truth_tests
    src = ("  a24=(a23?a24:0);\n"
           "  a25=(!a23);\n"
           "  a3=(a1&&a0);\n"
           "  a3=(a1||a0);\n"
           "  /* (a1?a2:0) in a comment stays */\n"
           "  return x>y ? x : y;\n"                  # CasADi's runtime: not a bare operand
           "  a2=(a0<a1);\n"
           "  a5=(!(a1));\n")
    out, n = explicit_truth_tests(src)
    assert n == 4
    assert out == ("  a24=(a23!=0?a24:0);\n"
                   "  a25=(a23==0);\n"
                   "  a3=(a1!=0&&a0!=0);\n"
                   "  a3=(a1!=0||a0!=0);\n"
                   "  /* (a1?a2:0) in a comment stays */\n"
                   "  return x>y ? x : y;\n"
                   "  a2=(a0<a1);\n"
                   "  a5=(!(a1));\n")
    assert explicit_truth_tests(out) == (out, 0)          # idempotent


@pytest.mark.parametrize("real", ["double", "float"])
def test_explicit_truth_tests_compute_the_same_bits(tmp_path, real):
    """Oracle: the C compiler itself.  A CasADi function with if_else, not, and, or
    (generated C, before and after the rewrite) on +-0, +-1, +-Inf, NaN, tiny values:
    every output bit-identical."""
    import casadi as ca
    from quadsym_codegen.build import compiler
    from quadsym_codegen.postprocess import explicit_truth_tests, to_single_precision
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    f = ca.Function("f", [x, y], [ca.if_else(x, y, 2 * y, True), ca.logic_not(x),
                                  ca.logic_and(x, y), ca.logic_or(x, y),
                                  ca.if_else(x > y, x, y), ca.if_else(x, y, 0)])
    cg = ca.CodeGenerator("f.c", {"with_header": False, "casadi_real": real,
                                  "verbose": False})
    cg.add(f)
    raw = cg.dump()
    if real == "float":
        raw = to_single_precision(raw)
    rewritten, n = explicit_truth_tests(raw)
    assert n >= 6
    main = (f"#include <stdio.h>\n#include <math.h>\nint main(void) {{\n"
            f"  {real} v[] = {{0.0, -0.0, 1.0, -1.0, 1e-30, INFINITY, -INFINITY, NAN}};\n"
            f"  {real} o[6]; const {real} *arg[2]; {real} *res[6]; int i, j, k;\n"
            "  for (i = 0; i < 8; ++i) for (j = 0; j < 8; ++j) {\n"
            "    arg[0] = &v[i]; arg[1] = &v[j];\n"
            "    for (k = 0; k < 6; ++k) res[k] = &o[k];\n"
            "    f(arg, res, 0, 0, 0);\n"
            "    for (k = 0; k < 6; ++k) printf(\"%a \", (double)o[k]);\n"
            "    printf(\"\\n\");\n  }\n  return 0;\n}\n")
    outs = []
    for name, text in (("raw", raw), ("rewritten", rewritten)):
        c = tmp_path / f"{name}.c"
        c.write_text(text + main)
        exe = tmp_path / name
        subprocess.run([compiler(), "-std=c99", "-O0", str(c), "-o", str(exe), "-lm"],
                       check=True, capture_output=True)
        outs.append(subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout)
    assert outs[0] == outs[1]
    assert len(outs[0].splitlines()) == 64 and "nan" in outs[0]
