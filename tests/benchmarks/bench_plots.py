"""Benchmark: the 10 figures of ``quadsym reproduce`` (issue 14, "plotting at the cost of drawing").

Flies the six section 4 runs once (FT and PD, three disturbance cases), then draws and
saves reproduce's figures (fig3/4/5 x 3 cases + convergence_log) R times and prints the
best and median CPU time of this process (``time.process_time``: on a shared VM wall time
drifts with the other users' load, CPU time much less), beside a fixed numpy workload
timed the same way in the same process, and the ratio.

    OPENBLAS_NUM_THREADS=1 python tests/benchmarks/bench_plots.py [--repeat R]

Run it against another tree (e.g. main before a change) with PYTHONPATH=/that/tree: it
uses only ``quadsym.section4_figures.plot_case`` and ``plot_convergence_log``.
"""
import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

import quadsym
from quadsym import reproduce as rp
from quadsym import section4_figures as sf
from quadsym.simulation import simulate
from quadsym.params import CONTROLLERS


def numpy_workload():
    """A fixed numpy job (~0.1 s here): 40 products of 400 x 400 matrices."""
    a = np.random.default_rng(0).standard_normal((400, 400))
    t0 = time.process_time()
    for _ in range(40):
        a = np.tanh(a @ a.T / 400.0)
    return time.process_time() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    runs = {case: {c: simulate(controller=c, disturbance=case) for c in CONTROLLERS}
            for case in rp.CASES}
    times, ref = [], []
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        for _ in range(args.repeat):
            ref.append(numpy_workload())
            t0 = time.process_time()
            for case in rp.CASES:
                sf.plot_case(out, runs[case], case)
            sf.plot_convergence_log(out, runs["none"])
            times.append(time.process_time() - t0)
            n = len(list(out.glob("*.png")))
    best, med, nref = min(times), statistics.median(times), min(ref)
    print(f"quadsym from {Path(quadsym.__file__).parent}")
    print(f"{n} figures: CPU best {best:.2f} s, median {med:.2f} s ({1000 * best / n:.0f} ms a figure)")
    print(f"numpy workload: CPU best {nref:.3f} s; figures / numpy = {best / nref:.1f}")


if __name__ == "__main__":
    main()
