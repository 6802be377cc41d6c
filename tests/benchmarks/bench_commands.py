"""Cold and warm wall times of the commands a user runs first, as ratios to a numpy workload.

    python3 tests/benchmarks/bench_commands.py [--repeat 1] [--json out.json] [--only reproduce,simulate]

Each command runs as the user runs it (``python -m quadsym.cli ...`` in a subprocess):
*cold* on an empty compiled-code cache (``QUADSYM_CACHE`` pointed at a fresh directory),
then *warm* on the cache the cold run left.  Python keeps its bytecode cache as it does by
default: ``PYTHONDONTWRITEBYTECODE``, which this VM's environment sets, is removed for the
commands (with it, a tree without ``__pycache__``, such as a fresh clone, compiles every
module it imports at every run: about 0.05 s more for a one-draw campaign here).  A fixed
numpy workload (element-wise maths on 2e6 doubles, single-threaded by construction) is
timed in this process before and after; every time is also printed as a multiple of it, because this shared VM's
absolute speed drifts by tens of per cent from one hour to the next.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]

COMMANDS = {
    "reproduce": ["reproduce", "--out-dir", "{out}/reproduce"],
    "simulate": ["simulate", "--duration", "40", "--out", "{out}/run.csv"],
    "lyapunov": ["lyapunov", "--out-dir", "{out}/lyapunov"],
    "linearize": ["linearize", "--out-dir", "{out}/linearize"],
    # the start-up of the command line itself: help and version (no numerical stack loaded)
    "version": ["--version"],
    "help": ["--help"],
    "lyapunov-help": ["lyapunov", "--help"],
    "campaign-help": ["campaign", "--help"],
    "export-c-help": ["export-c", "--help"],
    "sil-help": ["sil", "--help"],
    # the campaign's fixed cost: one draw of 3 s flights, 2 workers, without and with figures
    "campaign-1": ["campaign", "-n", "1", "--knob", "mass=0.1", "--duration", "3", "--workers", "2",
                   "--no-plots", "--quiet", "--out-dir", "{out}/campaign1"],
    "campaign-1-plots": ["campaign", "-n", "1", "--knob", "mass=0.1", "--duration", "3",
                         "--workers", "2", "--quiet", "--out-dir", "{out}/campaign1p"],
    # the knobs (an attitude draw: the rotation's angle root, once scipy's brentq)
    "campaign-1-attitude": ["campaign", "-n", "1", "--knob", "mass=0.1,attitude=30", "--duration", "3",
                            "--workers", "2", "--no-plots", "--quiet", "--out-dir", "{out}/campaign1a"],
}


#: Exit codes that are the command's answer, not a failure: lyapunov exits 1 when an
#: inequality is refuted, as it is for the paper's gains (docs/analysis.md).
EXPECTED_RC = {"lyapunov": (0, 1)}


def numpy_workload():
    """Seconds of a fixed numpy workload (the yardstick of every ratio)."""
    rng = np.random.default_rng(0)
    a, b = rng.standard_normal(2_000_000), rng.standard_normal(2_000_000)
    t0 = time.perf_counter()
    acc = 0.0
    for _ in range(20):
        acc += float(np.sum(np.sin(a) * np.exp(-b * b) + np.sqrt(np.abs(a * b))))
    dt = time.perf_counter() - t0
    assert np.isfinite(acc)
    return dt


def selected(ap, only, choices):
    """The names of the comma-separated ``--only`` value (an argparse error if one is unknown)."""
    names = [n for n in only.split(",") if n]
    for n in names:
        if n not in choices:
            ap.error(f"--only: unknown name {n!r}; choose from {', '.join(choices)}")
    return names


def run(name, out, cache):
    cmd = [sys.executable, "-m", "quadsym.cli"] + [c.format(out=out) for c in COMMANDS[name]]
    env = dict(os.environ, QUADSYM_CACHE=str(cache), PYTHONPATH=str(ROOT))
    env.pop("PYTHONDONTWRITEBYTECODE", None)      # a user's Python caches its bytecode
    t0 = time.perf_counter()
    # cwd: python -m puts it first on sys.path, so the quadsym measured is this tree's
    res = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=ROOT)
    dt = time.perf_counter() - t0
    if res.returncode not in EXPECTED_RC.get(name, (0,)):
        raise SystemExit(f"{' '.join(cmd)} failed (rc {res.returncode}):\n{res.stderr[-2000:]}")
    return dt


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1, help="warm runs per command (best is kept)")
    ap.add_argument("--only", default=",".join(COMMANDS), help="comma-separated command names")
    ap.add_argument("--json", help="write the figures to this JSON file")
    args = ap.parse_args(argv)
    names = selected(ap, args.only, COMMANDS)
    base = [numpy_workload()]
    rows = []
    with tempfile.TemporaryDirectory(prefix="qs-bench-") as tmp:
        for n in names:
            cache = Path(tmp, f"cache-{n}")
            cold = run(n, tmp, cache)
            warm = min(run(n, tmp, cache) for _ in range(max(1, args.repeat)))
            rows.append(dict(command=n, cold_s=cold, warm_s=warm))
            print(f"  {n}: cold {cold:.2f} s, warm {warm:.2f} s", file=sys.stderr, flush=True)
    base.append(numpy_workload())
    unit = min(base)
    print(f"numpy workload: {unit:.3f} s (before {base[0]:.3f}, after {base[1]:.3f})")
    print("| command | cold (s) | warm (s) | cold / numpy | warm / numpy |")
    print("|---|---|---|---|---|")
    for r in rows:
        r["cold_ratio"], r["warm_ratio"] = r["cold_s"] / unit, r["warm_s"] / unit
        print(f"| {r['command']} | {r['cold_s']:.2f} | {r['warm_s']:.2f} | {r['cold_ratio']:.1f} | "
              f"{r['warm_ratio']:.1f} |")
    if args.json:
        Path(args.json).write_text(json.dumps(dict(numpy_workload_s=unit, numpy_runs=base,
                                                   commands=rows, cpus=os.cpu_count()), indent=1))


if __name__ == "__main__":
    main()
