"""Speed benchmark of ``quadsym campaign`` (prints figures; not a test).

    python -m quadsym.campaign.bench [--flights 10000] [--duration 20] [--rate 1000] [--repeat 1]

A *flight* is one draw flown by one controller; a campaign of N draws flies 2N (FT and
PD, paired).  Measures, on the representative uncertainty campaign below (or
``--knob``): the compile time, the per-flight cost of each controller on one worker, the
1 -> 2 worker scaling on the same workload, and the wall time of ``--flights`` flights
on all cores (worker start-up included), against the issue's target of 10,000 flights of
20 s at 1 kHz in 60 s.
"""
import argparse
import os
import time

from . import backends, batches, kernel, runner, spec as specs, statistics
from ..params import CONTROLLERS, DISTURBANCE_MODES, ControllerConfig, Scenario

DEFAULT_KNOBS = "mass=0.1,inertia=0.2,b=0.05,kappa=0.05,attitude=60,position=1,velocity=0.5,target=1"


def _run(spec, workers, repeat=1):
    """Best wall time (s) of ``repeat`` runs of ``spec`` on ``workers``, and a result."""
    best, res = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = runner.run_campaign(spec, backends.LocalBackend(workers), progress=False)
        best = min(best, time.perf_counter() - t0)
    return best, res


def main(argv=None):
    """Run the campaign speed benchmark and print its figures (``python -m quadsym.campaign.bench``).

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default ``sys.argv[1:]``): ``--flights``, ``--duration``
        (s), ``--rate`` (Hz), ``--knob``, ``--disturbance``, ``--scaling-flights``,
        ``--workers``, ``--target`` (s), ``--kernel``, ``--repeat`` (best of so many runs).

    Returns
    -------
    int
        Exit code 0.
    """
    ap = argparse.ArgumentParser(prog="python -m quadsym.campaign.bench", description=__doc__.splitlines()[0])
    ap.add_argument("--flights", type=int, default=10000, help="flights in the full run (2 per draw)")
    ap.add_argument("--duration", type=float, default=specs.CampaignSpec.duration, help="flight time, s (default %(default)g)")
    ap.add_argument("--rate", type=float, default=ControllerConfig.rate_hz, help="controller rate, Hz")
    ap.add_argument("--knob", default=DEFAULT_KNOBS)
    ap.add_argument("--disturbance", default=Scenario.disturbance, choices=DISTURBANCE_MODES)
    ap.add_argument("--scaling-flights", type=int, default=2048, help="flights for the 1 vs 2 worker figure")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--target", type=float, default=60.0, help="s allowed for --flights")
    ap.add_argument("--kernel", default="auto", choices=kernel.KERNELS)
    ap.add_argument("--repeat", type=int, default=1,
                    help="runs of each timed figure, the best printed (a shared machine's noise)")
    a = ap.parse_args(argv)
    if a.repeat < 1:
        ap.error(f"--repeat = {a.repeat} must be >= 1")
    knobs = specs.parse_knobs([a.knob])
    base = specs.CampaignSpec(n=1, duration=a.duration, rate_hz=a.rate, knobs=knobs, disturbance=a.disturbance, kernel=a.kernel)
    steps = base.n_samples
    print(f"campaign benchmark: {a.duration:g} s at {a.rate:g} Hz = {steps} samples per flight; "
          f"knobs {a.knob}; disturbance {a.disturbance}; kernel {a.kernel} -> "
          f"{kernel.resolve_kernel(a.kernel)}; {os.cpu_count()} cores; best of {a.repeat}; "
          f"load average {os.getloadavg()[0]:.2f}")

    t0 = time.perf_counter()
    batches.prebuild(base)
    print(f"build (codegen + cc, or load from cache): {time.perf_counter() - t0:.2f} s")

    per = {}
    n1 = max(1, a.scaling_flights // 2)
    t0 = time.perf_counter()
    _run(specs.CampaignSpec(n=1, duration=a.duration, rate_hz=a.rate, knobs=knobs, disturbance=a.disturbance,
                        kernel=a.kernel, controllers=("pd",)), 2)
    print(f"2-worker pool start-up + 1 flight: {time.perf_counter() - t0:.2f} s")
    for c in CONTROLLERS:
        spec = specs.CampaignSpec(n=n1, duration=a.duration, rate_hz=a.rate, knobs=knobs,
                              disturbance=a.disturbance, controllers=(c,), kernel=a.kernel)
        wall, _ = _run(spec, 1, a.repeat)
        per[c] = wall / n1
        print(f"  {c.upper()}: {1e3 * per[c]:.2f} ms per flight on 1 worker ({1e6 * per[c] / steps:.3f} us per "
              f"sample, {n1} flights)")
    mean = 0.5 * (per["ft"] + per["pd"])
    print(f"  mean per flight (FT+PD)/2: {1e3 * mean:.2f} ms; single-core projection for {a.flights} flights: "
          f"{mean * a.flights:.1f} s")

    spec = specs.CampaignSpec(n=n1, duration=a.duration, rate_hz=a.rate, knobs=knobs, disturbance=a.disturbance, kernel=a.kernel)
    w1, r1 = _run(spec, 1, a.repeat)
    w2, r2 = _run(spec, 2, a.repeat)
    same = all((r1.table[c]["final_pos"] == r2.table[c]["final_pos"]).all() for c in r1.table)
    print(f"scaling on {2 * n1} flights: 1 worker {w1:.2f} s, 2 workers {w2:.2f} s (incl. process start-up): "
          f"speed-up {w1 / w2:.2f}x; identical results: {same}")

    n = max(1, a.flights // 2)
    spec = specs.CampaignSpec(n=n, duration=a.duration, rate_hz=a.rate, knobs=knobs, disturbance=a.disturbance, kernel=a.kernel)
    wall, res = _run(spec, a.workers, a.repeat)
    flights = 2 * n
    verdict = "meets" if wall <= a.target else "misses"
    print(f"full: {flights} flights ({n} draws x FT, PD) on {a.workers} workers in {wall:.1f} s "
          f"({1e3 * wall / flights:.2f} ms per flight wall, {1e6 * wall * a.workers / flights / steps:.3f} "
          f"core-us per sample); target {a.target:g} s: {verdict}")
    print(f"load average after: {os.getloadavg()[0]:.2f} (other processes on the machine slow every figure)")
    s = statistics.summarize(res)
    print("success: " + "; ".join(f"{c.upper()} {r['success_rate']:.3f}" for c, r in s["controllers"].items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
