"""Throughput of the sampled Lyapunov check: ``python -m analysis.bench [--states N] [--threads K]``.

Times the attitude check (V1, V2, dV1/dt, dV2/dt and the residuals of (37), (48), (51),
(52) for every state) on states sampled as in ``quadsym lyapunov``: the CasADi Function
(built with Omega_d = 0, on which the closed loop does not depend) is ``map``-ed over
a chunk of states, compiled to native code
(:class:`quadsym.compile.NativeFunction`) and called from ``threads`` Python threads on
separate chunks (ctypes releases the GIL).  Prints states per second for the chain-rule
path (:func:`analysis.attitude_lyapunov.fast_check_function`, the one the figure in
NOTES.md refers to) and for the AD reference (:func:`~analysis.attitude_lyapunov.check_function`),
and the largest difference between the two.  Not a test: a figure to quote.
"""
import argparse
import threading
import time

import casadi as ca
import numpy as np

from quadsym.compile import NativeFunction

from . import attitude_lyapunov as al
from .lyapunov_checks import sample_attitude

CHUNK = 16384
FLAGS = ("-O3", "-march=native", "-ffast-math")
#: Gauss-Legendre nodes per piece of the timed fast path (the AD reference uses
#: analysis.attitude_lyapunov.GL_NODES = 8); the verdict agreement is printed.
BENCH_NODES = 6


def batch_function(fn, chunk=CHUNK, name=None):
    """``name(X[7 x chunk], P[8]) -> out[8 x chunk]``: ``fn`` mapped over the columns of X."""
    X = ca.MX.sym("X", 7, chunk)
    P = ca.MX.sym("P", 8)
    return ca.Function(name or fn.name() + "_batch", [X, P], [ca.vertcat(*fn.map(chunk)(X, P))])


def throughput(fn, states, P, threads=2, repeats=3, chunk=CHUNK):
    """States per second of ``fn`` over ``states`` (N, 7), best of ``repeats``; and the outputs."""
    natives = [NativeFunction(batch_function(fn, chunk), flags=FLAGS) for _ in range(threads)]
    n = states.shape[0] - states.shape[0] % chunk
    chunks = [np.ascontiguousarray(states[i:i + chunk]) for i in range(0, n, chunk)]
    outs = [None] * len(chunks)

    def work(k):
        for i in range(k, len(chunks), threads):
            outs[i] = natives[k](chunks[i], P)[0]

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
    ap = argparse.ArgumentParser(prog="python -m analysis.bench", description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=2_000_000)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--nodes", type=int, default=BENCH_NODES,
                    help="Gauss-Legendre nodes per piece of the fast path (accuracy vs speed)")
    args = ap.parse_args(argv)
    import os
    load = os.getloadavg()[0]
    rng = np.random.default_rng(args.seed)
    X = sample_attitude(max(args.states, CHUNK), rng, 5.0)
    P = al.params_vector(6.0, 5.0)
    r = -2 / 7
    fn = al.fast_check_function(r, None, args.nodes, omega_d_zero=True)
    fast, out_f = throughput(fn, X, P, args.threads)
    single, _ = throughput(fn, X[: 8 * CHUNK], P, 1)
    ref, out_r = throughput(al.check_function(r), X, P, args.threads, repeats=1)
    dV2 = al.OUTPUT_NAMES.index("dV2")
    diff = np.max(np.abs(out_f[:, dV2] - out_r[:, dV2]) / (1 + np.abs(out_r[:, dV2])))
    disagree = int(np.sum((out_f[:, 4:] <= 1e-6) != (out_r[:, 4:] <= 1e-6)))
    agree = 1.0 - disagree / out_f[:, 4:].size
    print(f"sampled attitude check, {out_f.shape[0]} states, {args.threads} threads, "
          f"load average before the run {load:.2f}:")
    print(f"  chain-rule dV2/dt (fast path, {args.nodes} nodes per piece): {fast:,.0f} states/s "
          f"({single:,.0f} states/s on one thread)")
    print(f"  AD dV2/dt (reference):         {ref:,.0f} states/s")
    print(f"  max |dV2 fast - AD| / (1 + |dV2|) = {diff:.2e}; holds/violates verdicts agree on "
          f"{100 * agree:.5f} % of (state, inequality) pairs ({disagree} disagree)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
