"""Benchmark: nanoseconds per controller step, C (double, float) vs CasADi from Python.

``python -m quadsym_codegen.bench [--steps N]`` exports and builds the default controller (ft,
filter) in both precisions with the library flags (``-O2``, strict warnings), then, in
one process and on the same inputs (the states of the section 4 closed loop, memory
carried):

* ``C double`` / ``C float``: ``quadsym_ctrl_step`` timed inside C (CLOCK_MONOTONIC
  around N calls of the public API, input checks included; codegen/c/harness.c), and
  the generated CasADi function alone (no checks, no packing) for the breakdown;
* ``CasADi Function from Python``: ``controller_function(...)(x, ref, mem, theta)``,
  the same CasADi function evaluated by CasADi's virtual machine, called from Python;
* ``quadsym.Controller.step``: the Python reference (input checks + that call);
* ``C via ctypes``: one ctypes call of the C step per sample (what a Python caller of
  the library pays).

With ``--breakdown``, two more builds say where the double step's time goes:

* ``PD baseline``: the export of the PD controller of Remark 3 -- the same step with
  every exponent 1, i.e. without the fractional powers;
* ``FT, powers made free``: the FT export with its ``exp``/``log`` calls replaced by
  the identity.  Its numbers are WRONG (it is never used for anything but this
  timing); it is a lower bound on what any faster implementation of the 9
  ``|x|^a = exp(a log|x|)`` could give.

Each figure is the best of ``--repeat`` runs (the machine is shared).  Not a test.
"""
import argparse
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import quadsym
from quadsym.simulation import simulate

from .build import CController, OPT_FLAGS
from .export import export_c


def _best(fn, repeat):
    return min(fn() for _ in range(repeat))


def _per_call(fn, n):
    t0 = time.perf_counter()
    for k in range(n):
        fn(k)
    return (time.perf_counter() - t0) / n * 1e9


def _breakdown_builds(tmp):
    """(name, CController) for the PD export and the FT export with free powers."""
    pd = export_c(tmp / "pd", controller="pd", vectors=False)
    yield "C double, PD baseline (no fractional powers)", CController(pd)
    free = export_c(tmp / "free", vectors=False)
    src = free.path("_ctrl_casadi.c")
    text, n = re.subn(r"(?<![\w.])(exp|log)\((\w+)\)", r"(\2)", src.read_text())
    src.write_text(text)
    assert n > 0, "no exp/log calls found to replace"
    yield "C double, FT with exp/log made free (WRONG numbers)", CController(free)


def main(argv=None):
    """Run the benchmark and print ns per controller step (``python -m quadsym_codegen.bench``).

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default ``sys.argv[1:]``): ``--steps``, ``--python-steps``, ``--repeat``, ``--breakdown``.

    Returns
    -------
    int
        Exit code: 0.
    """
    ap = argparse.ArgumentParser(prog="python -m quadsym_codegen.bench", description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2_000_000, help="C steps per run")
    ap.add_argument("--python-steps", type=int, default=20_000, help="Python calls per run")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--breakdown", action="store_true",
                    help="also time the PD step and the FT step with its powers made free")
    args = ap.parse_args(argv)

    tr = simulate()     # the section 4 run: 40 s (Scenario.duration) at 1 kHz
    X = np.column_stack([tr.p, tr.v, tr.q, tr.omega])
    R = tr.ref
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        ctrls = {}
        for prec in ("double", "float"):
            exp = export_c(Path(tmp, prec), precision=prec, vectors=False)
            ctrls[prec] = CController(exp)
        for prec, c in ctrls.items():
            def run_c(c=c):
                c.init()
                return c.bench(X, R, args.steps)
            rows.append((f"C {prec} (quadsym_ctrl_step, timed in C)", _best(run_c, args.repeat)))
        for prec, c in ctrls.items():
            rows.append((f"  of which CasADi function alone ({prec})",
                         _best(lambda c=c: c.bench_raw(X, R, args.steps), args.repeat)))
        if args.breakdown:
            for name, c in _breakdown_builds(Path(tmp)):
                c.init()
                rows.append((name, _best(lambda c=c: (c.init(), c.bench(X, R, args.steps))[1],
                                         args.repeat)))
        py = quadsym.Controller()
        f, theta = py.function, py.theta
        n = args.python_steps

        def run_casadi():
            mem = np.zeros(8)

            def one(k):
                nonlocal mem
                out = f(X[k], R[k], mem, theta)
                mem = np.asarray(out[1]).reshape(-1)
            return _per_call(one, n)
        rows.append(("CasADi Function from Python (same function, VM)", _best(run_casadi, args.repeat)))

        def run_ref():
            py.reset()
            return _per_call(lambda k: py.step(X[k], R[k]), n)
        rows.append(("quadsym.Controller.step (Python reference)", _best(run_ref, args.repeat)))
        c = ctrls["double"]

        def run_ctypes():
            c.init()
            return _per_call(lambda k: c.step(X[k], R[k]), n)
        rows.append(("C double via ctypes, one call per step", _best(run_ctypes, args.repeat)))

    print(f"ns per controller step (ft, omega_d filter; {X.shape[0]} closed-loop states cycled, "
          f"memory carried; best of {args.repeat}; C flags {' '.join(OPT_FLAGS)})")
    base = next(ns for name, ns in rows if name.startswith("CasADi Function"))
    for name, ns in rows:
        print(f"  {name:52s} {ns:10.1f} ns   ({base / ns:7.1f}x vs CasADi from Python)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
