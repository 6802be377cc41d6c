"""Evaluate a scalar CasADi Function on many states per instruction (SIMD), for the benchmark.

CasADi's ``map`` is a loop of calls, one state at a time.  Here CasADi's own generated C
of one evaluation (straight-line code over scalars ``a00 ..``) is placed in the body of a
``#pragma omp simd`` loop over the states of a chunk, with inputs and outputs stored
state-minor (element i of state j at ``[i * B + j]``), and compiled with
``-O3 -ffast-math -fopenmp-simd -march=x86-64-v3`` (or v4): GCC then evaluates 4 (AVX2) or 8
(AVX-512) states per instruction, calling glibc's vector maths library (libmvec) for
exp, log and pow.  The same technique as ``quadsym.campaign_kernel`` (written
independently here so that analysis does not depend on that module's internals).

Only Functions with two dense vector inputs (X, P: P shared by all states) and one dense
vector output are supported; :func:`simd_function` raises :class:`CompileError` otherwise
or on constructs it does not translate.  Results differ from the scalar build by rounding.
"""
import ctypes
import hashlib
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from quadsym.compile import CompileError, cache_dir

FLAGS = ("-O3", "-ffast-math", "-fno-finite-math-only", "-fopenmp-simd")

_HELPERS = r"""
#include <math.h>
typedef double casadi_real;
#define QS_SIMD __attribute__((__simd__("notinbranch")))
QS_SIMD double exp(double);
QS_SIMD double log(double);
QS_SIMD double pow(double, double);
QS_SIMD double sqrt(double);
#define QS_B(e) ((e) ? 1.0 : 0.0)
static inline double casadi_sq(double x) { return x * x; }
static inline double casadi_sign(double x) { return QS_B(x > 0) - QS_B(x < 0); }
static inline double casadi_fmax(double x, double y) { return x > y ? x : y; }
static inline double casadi_fmin(double x, double y) { return x < y ? x : y; }
#define casadi_fabs fabs
"""


def isa():
    """"avx512", "avx2" or None, from /proc/cpuinfo."""
    try:
        flags = set(next(l for l in open("/proc/cpuinfo") if l.startswith("flags")).split(":", 1)[1].split())
    except (OSError, StopIteration):
        return None
    if {"avx512f", "avx512dq", "avx512vl", "avx512bw", "avx512cd"} <= flags:
        return "avx512"
    if {"avx2", "fma", "bmi2"} <= flags:
        return "avx2"
    return None


def _body(f):
    with tempfile.TemporaryDirectory() as tmp:
        cwd = os.getcwd()
        try:
            os.chdir(tmp)
            f.generate("f.c", {"with_header": False})
        finally:
            os.chdir(cwd)
        src = Path(tmp, "f.c").read_text()
    start = src.index("static int casadi_f0(")
    body = src[src.index("{", start) + 1: src.index("  return 0;\n}", start)]
    body = re.sub(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0", r"IN\1(\2)", body)
    body = re.sub(r"if \(res\[0\]!=0\) res\[0\]\[(\d+)\]=([^;]+);", r"OUT(\1) = \2;", body)
    a = r"(a\d+)"
    body = re.sub(rf"\({a}(<|<=|==|!=){a}\)", r"QS_B(\1\2\3)", body)
    body = re.sub(rf"\(!{a}\)", r"QS_B(\1==0)", body)
    body = re.sub(rf"\({a}\?{a}:0\)", r"((\1!=0)?\2:0.0)", body)
    if re.search(r"&&|\|\||arg\[|res\[|\bw\[|iw\[", body):
        raise CompileError(f"unexpected construct in the generated code of {f.name()}")
    return body


def simd_function(f, kernel=None):
    """Return ``call(X (N, nx), P (np,)) -> (N, nout)`` evaluating ``f`` with SIMD.

    ``kernel`` is "avx2" or "avx512" (default: the widest this machine has).
    """
    kernel = kernel or isa()
    if kernel not in ("avx2", "avx512"):
        raise CompileError("no AVX2/AVX-512 on this machine: use the scalar NativeFunction path")
    if f.n_in() != 2 or f.n_out() != 1 or f.size2_in(0) != 1 or f.size2_out(0) != 1:
        raise CompileError(f"{f.name()}: need inputs (X, P) and one output, all column vectors")
    nx, npar, nout = f.size1_in(0), f.size1_in(1), f.size1_out(0)
    code = (_HELPERS + f"""
#define IN0(i) (x[(i) * B + j])
#define IN1(i) (p[(i)])
#define OUT(i) out[(i) * B + j]
int simd_eval(const double *x, const double *p, double *out, long B) {{
#pragma omp simd
  for (long j = 0; j < B; ++j) {{
{_body(f)}
  }}
  return 0;
}}
""").encode()
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        raise CompileError(f"C compiler CC = {cc!r} not found")
    flags = FLAGS + ("-march=" + {"avx2": "x86-64-v3", "avx512": "x86-64-v4"}[kernel],)
    key = hashlib.sha256(code + " ".join(flags).encode()).hexdigest()[:20]
    so = cache_dir() / f"analysis_simd_{key}.so"
    if not so.exists():
        with tempfile.TemporaryDirectory() as tmp:
            c = Path(tmp, "k.c")
            c.write_bytes(code)
            out = Path(tmp, so.name)
            obj = Path(tmp, "k.o")
            # compile and link apart: linking a shared object with -ffast-math adds
            # crtfastmath.o, which switches the whole process to flush-to-zero on load
            for cmd in ([cc, *flags, "-fPIC", "-c", str(c), "-o", str(obj)],
                        [cc, "-shared", str(obj), "-o", str(out), "-lmvec", "-lm"]):
                res = subprocess.run(cmd, capture_output=True, text=True)
                if res.returncode != 0:
                    raise CompileError(f"{' '.join(cmd)} failed:\n{res.stderr[-2000:]}")
            shutil.move(str(out), so)
    fn = ctypes.CDLL(str(so)).simd_eval
    fn.restype = ctypes.c_int
    fn.argtypes = [ctypes.c_void_p] * 3 + [ctypes.c_long]

    def call(X, P):
        X = np.asarray(X, float)
        if X.ndim != 2 or X.shape[1] != nx:
            raise ValueError(f"X has shape {X.shape}, expected (N, {nx})")
        xt = np.ascontiguousarray(X.T)
        p = np.ascontiguousarray(P, dtype=float)
        if p.size != npar:
            raise ValueError(f"P has {p.size} values, expected {npar}")
        out = np.empty((nout, X.shape[0]))
        fn(xt.ctypes.data, p.ctypes.data, out.ctypes.data, X.shape[0])
        return out.T

    call.kernel = kernel
    return call
