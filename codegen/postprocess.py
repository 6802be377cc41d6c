"""Documented, tested rewrites of CasADi's generated C (CasADi 3.8 has no option for them).

CasADi's ``casadi_real`` option only changes the ``#define casadi_real``; the code still
calls the double-precision ``pow``/``sqrt``/``sin``... and writes double literals
(``8.5714285714285710e-01``), so a float build would silently promote to double.  And its
fixed calling convention ``f(arg, res, iw, w, mem)`` leaves parameters unused, which
``-Wextra -Werror`` rejects.  The rewrites here are purely lexical and are proven
by the tests (``nm`` on the object, compilation with gcc ``-Wdouble-promotion
-Wfloat-conversion -Werror`` and clang ``-Wconversion -Wdouble-promotion -Werror``, and the
numerical comparison with the Python reference):

* :func:`mark_parameters_used` adds ``(void)name;`` for every parameter at the top of
  every multi-line function definition (a no-op statement);
* :func:`to_single_precision` renames the C99 <math.h> functions to their ``f``
  variants and gives every floating literal the ``f`` suffix;
* :func:`assume_nonnull_io` drops CasADi's per-element NULL tests on the inputs and
  outputs (``arg[3]? arg[3][9] : 0`` -> ``arg[3][9]``, ``if (res[1]!=0) res[1][0]=``
  -> ``res[1][0]=``): the only caller, the step of ``<prefix>_ctrl.c``, passes every
  input and output (measured ~4 % of the step; the generated functions' contract is
  stated in the header);
* :func:`explicit_truth_tests` writes CasADi's truth tests of a real value as the
  comparison with zero that C defines them to be (C99 6.5.15, 6.5.3.3, 6.5.13, 6.5.14:
  the operand "compares unequal to 0"): ``(a23?a24:0)`` -> ``(a23!=0?a24:0)``,
  ``(!a23)`` -> ``(a23==0)``, ``(a1&&a0)`` -> ``(a1!=0&&a0!=0)``, ``(a1||a0)`` ->
  ``(a1!=0||a0!=0)``.  The same operations, so the same results for every value
  (NaN != 0 is true, -0 == 0 is true, exactly as the implicit test); what changes is
  that no real is converted to _Bool, which clang's ``-Wconversion``
  (``-Wfloat-conversion``) reports ("implicit conversion turns floating-point number
  into integer: 'double' to '_Bool'", 18-24 per export before this rewrite).
"""
import re

#: C99 <math.h> functions that have a float variant with suffix ``f``.
MATH_FUNCTIONS = ("pow", "sqrt", "sin", "cos", "tan", "asin", "acos", "atan", "atan2",
                  "sinh", "cosh", "tanh", "asinh", "acosh", "atanh", "exp", "expm1", "log",
                  "log1p", "log10", "fabs", "fmin", "fmax", "floor", "ceil", "fmod", "erf",
                  "erfc", "hypot", "cbrt", "round", "trunc", "copysign")

_CALL = re.compile(r"(?<![\w.])(" + "|".join(MATH_FUNCTIONS) + r")\s*\(")
# 1.5, 1., 2.5e-01, 3e+00 (not part of an identifier, a version string or a hex number)
_LITERAL = re.compile(r"(?<![\w.])(\d+\.\d*(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+)(?![\w.])")
_DEFINITION = re.compile(r"^(?!\s*(?:#|return\b|else\b|if\b))[^\n;{}()=]*?\b\w+\(([^()]*)\)\s*\{[ \t]*$",
                         re.M)


def _split_outside_comments(src):
    """Yield (is_code, text) chunks; /* */ comments are not code."""
    pos = 0
    for m in re.finditer(r"/\*.*?\*/", src, re.S):
        yield True, src[pos:m.start()]
        yield False, m.group(0)
        pos = m.end()
    yield True, src[pos:]


def _on_code(src, fn):
    return "".join(fn(text) if code else text for code, text in _split_outside_comments(src))


def mark_parameters_used(src):
    """Insert ``(void)p;`` for each parameter after every multi-line function header.

    Parameters
    ----------
    src : str
        C source as CasADi generated it.

    Returns
    -------
    str
        ``src`` with every parameter of every function definition marked as used, so
        ``-Wunused-parameter`` is silent.
    """
    def repl(m):
        params = m.group(1).strip()
        if params in ("", "void"):
            return m.group(0)
        names = [re.findall(r"\w+", p)[-1] for p in params.split(",")]
        return m.group(0) + "\n  " + " ".join(f"(void){n};" for n in names)
    return _on_code(src, lambda s: _DEFINITION.sub(repl, s))


def to_single_precision(src):
    """``pow(`` -> ``powf(`` ..., ``0.75`` -> ``0.75f``, outside comments.

    Parameters
    ----------
    src : str
        C source whose reals are ``casadi_real`` = float.

    Returns
    -------
    str
        ``src`` with double-precision math calls and literals made single precision.
    """
    def code(s):
        s = _CALL.sub(lambda m: m.group(1) + "f(", s)
        return _LITERAL.sub(lambda m: m.group(1) + "f", s)
    return _on_code(src, code)


_ARG_OR_ZERO = re.compile(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0")
_RES_IF_SET = re.compile(r"if \(res\[(\d+)\]!=0\) (res\[\1\]\[\d+\]=)")


def assume_nonnull_io(src):
    """Remove the NULL tests of every input/output element; returns ``(src, n_rewrites)``.

    Parameters
    ----------
    src : str
        C source as CasADi generated it (``arg[i] ? arg[i][j] : 0``, ``if (res[i]!=0)``).

    Returns
    -------
    src : str
        The source with the tests removed (the caller passes every buffer).
    n_rewrites : int
        Number of tests removed.
    """
    n = 0

    def code(s):
        nonlocal n
        s, a = _ARG_OR_ZERO.subn(r"arg[\1][\2]", s)
        s, b = _RES_IF_SET.subn(r"\2", s)
        n += a + b
        return s
    return _on_code(src, code), n


def double_math_calls(src):
    """Names of double-precision math functions still called in ``src`` (code only).

    Parameters
    ----------
    src : str
        C source; text inside ``/* */`` comments is ignored.

    Returns
    -------
    list of str
        Sorted names (e.g. ``["pow", "sqrt"]``); empty when the source is single precision.
    """
    found = set()
    _on_code(src, lambda s: found.update(_CALL.findall(s)) or s)
    return sorted(found)


# a CasADi operand: a work variable (a23, w[4]) -- never an expression
_OPERAND = r"[A-Za-z_]\w*(?:\[\d+\])*"
_IF_ELSE_ZERO = re.compile(r"\((" + _OPERAND + r")\?")
_NOT = re.compile(r"\(!(" + _OPERAND + r")\)")
_AND_OR = re.compile(r"\((" + _OPERAND + r")(&&|\|\|)(" + _OPERAND + r")\)")


def explicit_truth_tests(src):
    """Truth tests of reals as explicit comparisons with 0; returns ``(src, n_rewrites)``.

    Parameters
    ----------
    src : str
        C source as CasADi generated it (``(a?``, ``(!a)``, ``(a&&b)`` on reals).

    Returns
    -------
    src : str
        The source with every such test written ``a!=0`` / ``a==0`` (MISRA-style).
    n_rewrites : int
        Number of tests rewritten.
    """
    n = 0

    def code(s):
        nonlocal n
        s, a = _IF_ELSE_ZERO.subn(r"(\1!=0?", s)
        s, b = _NOT.subn(r"(\1==0)", s)
        s, c = _AND_OR.subn(r"(\1!=0\2\3!=0)", s)
        n += a + b + c
        return s
    return _on_code(src, code), n
