"""SIMD evaluation of CasADi-generated C: the machinery shared by the campaign kernel and analysis.

CasADi's generated code evaluates one point at a time (``map`` is a loop of calls).  The
straight-line body of a generated function (scalars ``a000 ..``) can instead be placed in a
``#pragma omp simd`` loop over points stored point-minor (element i of point j at
``[i * B + j]``); GCC then evaluates 4 (AVX2) or 8 (AVX-512) points per instruction, calling
glibc's vector maths library (libmvec).  That needs ``-ffast-math`` (``-fno-finite-math-only``
keeps NaN/Inf semantics): results differ from the scalar build by rounding.  Objects are
compiled and linked apart, so that crtfastmath.o never switches the process to
flush-to-zero (tests/test_fp_state.py).
"""
import hashlib
import os
import re
import shutil

from . import native, toolchain
from .toolchain import CompileError

#: ``-march`` of each SIMD kernel (never ``native``: workers of one instruction-set level
#: run the same code).
KERNEL_MARCH = {"avx2": "x86-64-v3", "avx512": "x86-64-v4"}
CPU_FLAGS = {"avx2": {"avx2", "fma", "bmi2"},
             "avx512": {"avx512f", "avx512bw", "avx512dq", "avx512vl", "avx512cd"}}
#: The SIMD kernels' flags (``quadsym.toolchain.PROFILES["simd"]``), before the ``-march``.
SIMD_FLAGS = toolchain.PROFILES["simd"]


def cpu_flags():
    """The CPU's feature flags from /proc/cpuinfo (empty if unreadable).

    Returns
    -------
    set of str
        The flags of the first ``flags`` line (e.g. ``"avx2"``, ``"fma"``).
    """
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("flags"):
                    return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


def widest_kernel():
    """"avx512", "avx2" or None: the widest SIMD kernel this machine runs (x86-64, a C compiler).

    Returns
    -------
    str or None
        A key of :data:`KERNEL_MARCH` whose :data:`CPU_FLAGS` the CPU has, or None.
    """
    import platform
    if platform.machine() not in ("x86_64", "AMD64") or shutil.which(os.environ.get("CC", "cc")) is None:
        return None
    flags = cpu_flags()
    for k in ("avx512", "avx2"):
        if CPU_FLAGS[k] <= flags:
            return k
    return None


C_PRELUDE = r"""
#include <math.h>
#include <string.h>
typedef double casadi_real;
/* glibc declares its vector variants only under __FAST_MATH__, which
   -fno-finite-math-only turns off: declare them here (libmvec, "notinbranch") */
#define QS_SIMD __attribute__((__simd__("notinbranch")))
QS_SIMD double exp(double);
QS_SIMD double log(double);
QS_SIMD double sin(double);
QS_SIMD double cos(double);
QS_SIMD double atan2(double, double);
QS_SIMD double asin(double);
QS_SIMD double acos(double);
QS_SIMD double atan(double);
QS_SIMD double pow(double, double);
/* all logic in the double domain (0.0 / 1.0), so that GCC if-converts and vectorises */
#define QS_B(e) ((e) ? 1.0 : 0.0)
static inline double casadi_sq(double x) { return x * x; }
static inline double casadi_sign(double x) { return (x != x) ? x : QS_B(x > 0) - QS_B(x < 0); }
/* fmax/fmin as selects so that they vectorise.  As C99 for a NaN first operand; a NaN
   second operand propagates (the loop's finiteness check freezes such a run anyway) */
static inline double casadi_fmax(double x, double y) { return x > y ? x : y; }
static inline double casadi_fmin(double x, double y) { return x < y ? x : y; }
#define casadi_fabs fabs
"""


def casadi_body(f):
    """The statements of casadi_f0 of ``f``'s generated C, inputs/outputs as macros.

    Parameters
    ----------
    f : casadi.Function
        A function whose generated body is straight-line code (SX, no calls or work
        vectors); its first output is kept, the others are dropped.

    Returns
    -------
    str
        The C statements, with ``IN<i>(<k>)`` for input i element k, ``OUT0(<k>) = ...;``
        for the first output, and all logic in the double domain (``QS_B``).

    Raises
    ------
    quadsym.toolchain.CompileError
        If the generated code has logic or constructs that cannot be placed in a SIMD loop.
    """
    src = toolchain.casadi_source(f)
    start = src.index("static int casadi_f0(")
    body = src[src.index("{", start) + 1: src.index("  return 0;\n}", start)]
    body = re.sub(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0", r"IN\1(\2)", body)
    body = re.sub(r"if \(res\[0\]!=0\) res\[0\]\[(\d+)\]=([^;]+);", r"OUT0(\1) = \2;", body)
    body = re.sub(r"if \(res\[[1-9]\]!=0\) res\[[1-9]\]\[(\d+)\]=([^;]+);", "", body)
    a = r"(a\d+)"
    body = re.sub(rf"\({a}(<|<=|==|!=){a}\)", r"QS_B(\1\2\3)", body)
    body = re.sub(rf"\({a}&&{a}\)", r"(QS_B(\1!=0)*QS_B(\2!=0))", body)
    body = re.sub(rf"\({a}\|\|{a}\)", r"QS_B(QS_B(\1!=0)+QS_B(\2!=0)!=0)", body)
    body = re.sub(rf"\(!{a}\)", r"QS_B(\1==0)", body)
    body = re.sub(rf"\({a}\?{a}:0\)", r"((\1!=0)?\2:0.0)", body)
    if re.search(r"&&|\|\||\(!|\?[^:]*:0\)", body.replace("?1.0 : 0.0", "")):
        raise CompileError(f"unexpected logic in the generated step of {f.name()}")
    if "arg[" in body or "res[" in body or "w[" in body or "iw[" in body:
        raise CompileError(f"unexpected construct in the generated step of {f.name()}")
    return body




def kernel_flags(kernel):
    """The compiler flags of a SIMD kernel: :data:`SIMD_FLAGS` and its ``-march``.

    Parameters
    ----------
    kernel : str
        ``"avx2"`` or ``"avx512"`` (a key of :data:`KERNEL_MARCH`).

    Returns
    -------
    tuple of str
        The flags.
    """
    return SIMD_FLAGS + (f"-march={KERNEL_MARCH[kernel]}",)


def build_library(code, kernel, stem, flags=None, key=None):
    """Compile C ``code`` (bytes) for ``kernel`` into a cached shared object; returns its path.

    Parameters
    ----------
    code : bytes or callable
        The complete C source (its SHA-256 is the cache key), or, with ``key``, a callable
        returning it (called only when the cache does not hold ``key``'s object).
    kernel : str
        ``"avx2"`` or ``"avx512"`` (the ``-march`` of :data:`KERNEL_MARCH`).
    stem : str
        File name stem of the cached object.
    flags : sequence of str, optional
        Compiler flags instead of :func:`kernel_flags`.
    key : dict, optional
        The cache key instead of the source's SHA-256: everything that decides the source
        (e.g. :func:`quadsym.campaign.kernel.kernel_key`).

    Returns
    -------
    pathlib.Path
        The shared object, linked with libmvec and libm.
    """
    flags = kernel_flags(kernel) if flags is None else tuple(flags)
    if key is None:
        if callable(code):
            raise ValueError("build_library: code is a callable, so key must be given")
        key = {"source_sha256": hashlib.sha256(code).hexdigest()}
    return native.build(stem, key, code, flags, libs=("-lmvec", "-lm")).path
