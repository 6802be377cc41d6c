"""Throughput of the sampled Lyapunov check: ``python -m quadsym_analysis.bench [--states N] [--threads K]``.

Times the attitude check (V1, V2 with its quadrature, dV1/dt, dV2/dt and the residuals of
(37), (48), (51), (52) for every state) on states sampled as in ``quadsym lyapunov``
(e uniform on S^3, Omega_e uniform in [-5, 5]^3 rad/s), called from ``threads`` Python
threads on separate chunks (ctypes releases the GIL), in two builds of the same CasADi
Function (built with Omega_d = 0, on which the closed loop does not depend):

* ``simd``: CasADi's generated C of one state in an ``omp simd`` loop over the states
  (:func:`quadsym_analysis.simd_eval.simd_function`; 4 or 8 states per instruction), the default;
* ``scalar``: the Function ``map``-ed over a chunk and compiled
  (:class:`quadsym.native_function.NativeFunction`).

Paths: the chain-rule dV2/dt (:func:`quadsym_analysis.attitude_lyapunov.fast_check_function`,
``--nodes`` per quadrature piece) and the AD reference
(:func:`~quadsym_analysis.attitude_lyapunov.check_function`, 8 + 8 nodes).  Prints states per
second, and how the fast path's verdicts compare with the AD reference.  Not a test: a
figure to quote (docs/performance.md).
"""
import argparse
import os
import threading
import time

import casadi as ca
import numpy as np

from quadsym.defaults import SEED
from quadsym.toolchain import PROFILES
from quadsym.native_function import NativeFunction
from quadsym.params import Gains

from . import attitude_lyapunov as al
from .lyapunov_checks import sample_attitude
from .simd_eval import isa, simd_function

CHUNK = 16384
FLAGS = PROFILES["bench"]
#: Gauss-Legendre nodes per piece of the timed fast path (the AD reference uses
#: quadsym_analysis.attitude_lyapunov.GL_NODES = 8).
BENCH_NODES = 6


def _single_output(fn, name):
    X, P = ca.SX.sym("X", 7), ca.SX.sym("P", 8)
    return ca.Function(name, [X, P], [ca.vertcat(*fn(X, P))])


def scalar_caller(fn, chunk=CHUNK):
    """``call(X (chunk, 7), P) -> (chunk, 8)`` through a compiled ``map`` (one state per call).

    Parameters
    ----------
    fn : casadi.Function
        A checks Function ``(X[7], P[8]) -> 8 outputs``.
    chunk : int
        States per call.

    Returns
    -------
    callable
        ``call(Xc, P)`` -> (chunk, 8) array.
    """
    X = ca.MX.sym("X", 7, chunk)
    P = ca.MX.sym("P", 8)
    F = ca.Function(fn.name() + "_batch", [X, P], [ca.vertcat(*fn.map(chunk)(X, P))])
    nf = NativeFunction(F, flags=FLAGS)
    return lambda Xc, Pv: nf(Xc, Pv)[0]


def throughput(make_caller, states, P, threads=2, repeats=3, chunk=CHUNK):
    """Best-of-``repeats`` states per second; ``make_caller()`` gives one caller per thread.

    Parameters
    ----------
    make_caller : callable
        ``make_caller()`` returns a caller ``call(X chunk, P)``; called once per thread.
    states : numpy.ndarray
        States (N, 7); only whole chunks are timed.
    P : numpy.ndarray
        Parameter vector (8,).
    threads : int
        Python threads calling in parallel.
    repeats : int
        Timed repetitions; the best is kept.
    chunk : int
        States per call.

    Returns
    -------
    tuple
        (states per second (1/s), outputs of the last repetition (n, nout)).
    """
    callers = [make_caller() for _ in range(threads)]
    n = states.shape[0] - states.shape[0] % chunk
    chunks = [np.ascontiguousarray(states[i:i + chunk]) for i in range(0, n, chunk)]
    outs = [None] * len(chunks)

    def work(k):
        for i in range(k, len(chunks), threads):
            outs[i] = callers[k](chunks[i], P)

    best = np.inf
    for _ in range(repeats):
        ts = [threading.Thread(target=work, args=(k,)) for k in range(threads)]
        t0 = time.perf_counter()
        for t in ts:
            t.start()
        for t in ts:
            t.join()
        best = min(best, time.perf_counter() - t0)
    return n / best, np.vstack(outs)


def main(argv=None):
    """Command line: time the attitude check and print states per second.

    Parameters
    ----------
    argv : list of str or None
        Command-line arguments; None reads ``sys.argv``.

    Returns
    -------
    int
        Exit status 0.
    """
    ap = argparse.ArgumentParser(prog="python -m quadsym_analysis.bench", description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=2_000_000)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed", type=int, default=SEED)
    ap.add_argument("--nodes", type=int, default=BENCH_NODES,
                    help="Gauss-Legendre nodes per piece of the fast path (accuracy vs speed)")
    args = ap.parse_args(argv)
    load = os.getloadavg()[0]
    rng = np.random.default_rng(args.seed)
    X = sample_attitude(max(args.states, CHUNK), rng, 5.0)
    P = al.params_vector(6.0, 5.0)
    r = Gains().r
    fast = al.fast_check_function(r, None, args.nodes, omega_d_zero=True)
    ref = al.check_function(r)
    kern = isa()
    rows = []
    if kern:
        sf = simd_function(_single_output(fast, "att_fast_simd"), kern)
        sr = simd_function(_single_output(ref, "att_ref_simd"), kern)
        v_fast, out_f = throughput(lambda: sf, X, P, args.threads)
        v1, _ = throughput(lambda: sf, X[: 16 * CHUNK], P, 1)
        v_ref, out_r = throughput(lambda: sr, X, P, args.threads, repeats=1)
        rows += [(f"chain rule, {args.nodes}+{args.nodes} nodes, simd ({kern})", v_fast, v1),
                 (f"AD reference, {al.GL_NODES}+{al.GL_NODES} nodes, simd ({kern})", v_ref, None)]
    vs, out_s = throughput(lambda: scalar_caller(fast), X, P, args.threads, repeats=1)
    rows.append((f"chain rule, {args.nodes}+{args.nodes} nodes, scalar map", vs, None))
    if not kern:
        out_f = out_s
        vr, out_r = throughput(lambda: scalar_caller(ref), X, P, args.threads, repeats=1)
        rows.append((f"AD reference, {al.GL_NODES}+{al.GL_NODES} nodes, scalar map", vr, None))
    dV2 = al.OUTPUT_NAMES.index("dV2")
    diff = np.max(np.abs(out_f[:, dV2] - out_r[:, dV2]) / (1 + np.abs(out_r[:, dV2])))
    disagree = int(np.sum((out_f[:, 4:] <= 1e-6) != (out_r[:, 4:] <= 1e-6)))
    simd_vs_scalar = np.max(np.abs(out_f - out_s) / (1 + np.abs(out_s)))
    print(f"sampled attitude check (V1, V2, dV1, dV2, eq37, eq48, eq51, eq52), {out_f.shape[0]} "
          f"states, {args.threads} threads, load average before the run {load:.2f}:")
    for name, v, v1 in rows:
        extra = f"  ({v1:,.0f} states/s on one thread)" if v1 else ""
        print(f"  {name:<48} {v:>12,.0f} states/s{extra}")
    print(f"  fast vs AD reference: max |dV2 diff| / (1 + |dV2|) = {diff:.2e}; verdicts differ on "
          f"{disagree} of {out_f[:, 4:].size} (state, inequality) pairs")
    print(f"  simd vs scalar build of the fast path: max relative difference {simd_vs_scalar:.1e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
