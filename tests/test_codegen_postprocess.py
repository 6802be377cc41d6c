"""The lexical rewrites of CasADi's C (codegen/postprocess.py), on hand-written inputs."""
from codegen.postprocess import double_math_calls, mark_parameters_used, to_single_precision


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
    from codegen.postprocess import assume_nonnull_io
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
