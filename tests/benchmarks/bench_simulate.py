"""Benchmark: one 40 s closed-loop run at 1 kHz (the section 4 scenario, FT controller).

Prints, measured side by side in this process:
  - quadsym.simulate(), compiled horizon (after its one-time build), best and median of R runs;
  - the bare horizon call inside it (the one CasADi-generated function);
  - the same Function on CasADi's virtual machine (compiled=False);
  - the plain numpy per-step loop of tests/numpy_reference.py doing the same work;
and the ratio numpy / compiled.  Targets (issue 2): <= 20 ms and >= 300x.

    python tests/benchmarks/bench_simulate.py [--repeat R]
"""
import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from numpy_reference import Reference  # noqa: E402
from quadsym import Params, layout  # noqa: E402
from quadsym.theta import controller_theta, plant_theta  # noqa: E402
from quadsym.horizon import horizon_function  # noqa: E402
from quadsym.simulation import simulate  # noqa: E402


def timeit(fn, repeat):
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return min(ts), statistics.median(ts)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()
    n, h = 40000, 1e-3
    t0 = time.perf_counter()
    simulate()
    build = time.perf_counter() - t0
    best, med = timeit(simulate, args.repeat)

    p = Params()
    F = horizon_function(n, p.gains.exponents(), p.config.omega_d, p.config.exact_floor,
                         "rk4", 1, None, True, False)
    t = np.arange(n) * h
    ref = p.scenario.reference_at(t)
    thc, thp = controller_theta(p.vehicle, p.gains, p.config), plant_theta(p.vehicle, p.scenario)
    x0, m0 = p.scenario.initial_state(), np.zeros(layout.NMEM)
    X = np.empty((n, layout.NX))
    call_best, call_med = timeit(lambda: F(x0, m0, t, ref, thc, thp, X), args.repeat)

    simulate(compiled=False)
    vm_best, _ = timeit(lambda: simulate(compiled=False), 3)

    sc = p.scenario
    t0 = time.perf_counter()
    Reference(omega_d=p.config.omega_d, wn=p.config.filter_wn).simulate(
        sc.initial_state(), lambda tt: sc.reference_at(tt)[0], n)
    np_time = time.perf_counter() - t0

    print("40 s closed loop at 1 kHz (40,000 samples), FT controller, omega_d=filter")
    print("| what | time |")
    print("|---|---|")
    print(f"| one-time build (generate C + gcc, or load from cache) | {build * 1e3:.0f} ms |")
    print(f"| quadsym.simulate(), compiled, best / median of {args.repeat} | {best * 1e3:.1f} / {med * 1e3:.1f} ms |")
    print(f"| bare horizon call (the C loop of quadsym.horizon), best / median | {call_best * 1e3:.1f} / {call_med * 1e3:.1f} ms |")
    print(f"| per sample (bare call) | {call_best / n * 1e9:.0f} ns |")
    print(f"| same Function on the CasADi VM (compiled=False), best of 3 | {vm_best * 1e3:.0f} ms |")
    print(f"| plain numpy per-step loop | {np_time * 1e3:.0f} ms |")
    print(f"| numpy / simulate() | {np_time / best:.0f}x |")
    ok = best <= 0.020 and np_time / best >= 300
    print(f"targets (<= 20 ms, >= 300x): {'met' if ok else 'NOT met'}")


if __name__ == "__main__":
    main()
