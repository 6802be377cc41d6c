"""Evaluate a scalar CasADi Function on many states per instruction (SIMD), for the benchmark.

CasADi's ``map`` is a loop of calls, one state at a time.  Here CasADi's own generated C
of one evaluation (straight-line code over scalars ``a00 ..``) is placed in the body of a
``#pragma omp simd`` loop over the states of a chunk, with inputs and outputs stored
state-minor (element i of state j at ``[i * B + j]``), and compiled with the SIMD flags of
``quadsym.toolchain.PROFILES["simd"]`` and ``-march=x86-64-v3`` (or v4): GCC then evaluates 4 (AVX2) or 8
(AVX-512) states per instruction, calling glibc's vector maths library (libmvec) for
exp, log and pow.  The machinery (C prelude, body
extraction, compile-and-link-apart) is ``quadsym.simd``, shared with the campaign kernel.

Only Functions with two dense vector inputs (X, P: P shared by all states) and one dense
vector output are supported; :func:`simd_function` raises :class:`CompileError` otherwise
or on constructs it does not translate.  Results differ from the scalar build by rounding.
"""
import ctypes

import numpy as np

from quadsym import simd as qsimd
from quadsym.toolchain import CompileError


def isa():
    """"avx512", "avx2" or None (see :func:`quadsym.simd.widest_kernel`).

    Returns
    -------
    str or None
        The widest SIMD kernel this machine runs (a key of
        :data:`quadsym.simd.KERNEL_MARCH`), or None.
    """
    return qsimd.widest_kernel()


def simd_function(f, kernel=None):
    """Return ``call(X (N, nx), P (np,)) -> (N, nout)`` evaluating ``f`` with SIMD.

    ``kernel`` is "avx2" or "avx512" (default: the widest this machine has).

    Parameters
    ----------
    f : casadi.Function
        Function with two dense column-vector inputs (X, P) and one dense column-vector
        output.
    kernel : str or None
        "avx2" or "avx512"; None picks the widest this machine supports.

    Returns
    -------
    callable
        ``call(X, P)``: X of shape (N, nx) and P of shape (np,) to an array (N, nout);
        its attribute ``kernel`` names the instruction set used.

    Raises
    ------
    CompileError
        If there is no AVX2/AVX-512, or ``f`` does not have the supported shape.
    """
    kernel = kernel or isa()
    if kernel not in ("avx2", "avx512"):
        raise CompileError("no AVX2/AVX-512 on this machine: use the scalar NativeFunction path")
    if f.n_in() != 2 or f.n_out() != 1 or f.size2_in(0) != 1 or f.size2_out(0) != 1:
        raise CompileError(f"{f.name()}: need inputs (X, P) and one output, all column vectors")
    nx, npar, nout = f.size1_in(0), f.size1_in(1), f.size1_out(0)
    code = (qsimd.C_PRELUDE + f"""
#define IN0(i) (x[(i) * B + j])
#define IN1(i) (p[(i)])
#define OUT0(i) out[(i) * B + j]
int simd_eval(const double *x, const double *p, double *out, long B) {{
#pragma omp simd
  for (long j = 0; j < B; ++j) {{
{qsimd.casadi_body(f)}
  }}
  return 0;
}}
""").encode()
    so = qsimd.build_library(code, kernel, "analysis_simd")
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
