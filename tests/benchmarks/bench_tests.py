"""Wall time of the test suite, as a user runs it, and as a ratio to a numpy workload.

    python3 tests/benchmarks/bench_tests.py [--only quick,full] [--json out.json]

Runs ``python3 -m pytest -q -m "not slow"`` (the quick local loop) and ``python3 -m pytest
-q`` (every test: the README's command, what ``.ci/run`` runs) in subprocesses from the
project's root, on the compiled-code cache they find (a first run fills it), and prints
each one's tests and wall time beside the fixed numpy workload of
``bench_commands.py`` timed in this process before and after (this VM's speed drifts).
"""
import argparse
import json
import os
import re
import shlex
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_commands import ROOT, numpy_workload, selected  # noqa: E402

SUITES = {
    "quick": ["-m", "not slow"],
    "full": [],
}


def run(name):
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *SUITES[name]]
    t0 = time.perf_counter()
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    last = res.stdout.strip().splitlines()[-1] if res.stdout.strip() else ""
    m = re.search(r"(\d+) passed", last)
    if res.returncode != 0 or m is None:
        raise SystemExit(f"{' '.join(cmd)} failed (rc {res.returncode}): {last}\n"
                         f"{res.stdout[-3000:]}{res.stderr[-2000:]}")
    deselected = re.search(r"(\d+) deselected", last)
    return dict(suite=name, command=shlex.join(["python3", "-m", "pytest", "-q", *SUITES[name]]),
                passed=int(m.group(1)), deselected=int(deselected.group(1)) if deselected else 0,
                wall_s=dt)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default=",".join(SUITES), help="comma-separated: quick, full")
    ap.add_argument("--json", help="write the figures to this JSON file")
    args = ap.parse_args(argv)
    names = selected(ap, args.only, SUITES)
    base = [numpy_workload()]
    rows = []
    for n in names:
        print(f"  running the {n} suite ...", file=sys.stderr, flush=True)
        rows.append(run(n))
        print(f"  {n}: {rows[-1]['passed']} passed in {rows[-1]['wall_s']:.1f} s", file=sys.stderr,
              flush=True)
    base.append(numpy_workload())
    unit = min(base)
    print(f"numpy workload: {unit:.3f} s (before {base[0]:.3f}, after {base[1]:.3f}); "
          f"{os.cpu_count()} CPUs")
    print("| suite | command | tests | wall (s) | wall / numpy |")
    print("|---|---|---|---|---|")
    for r in rows:
        r["ratio"] = r["wall_s"] / unit
        print(f"| {r['suite']} | `{r['command']}` | {r['passed']} | {r['wall_s']:.1f} | "
              f"{r['ratio']:.0f} |")
    if args.json:
        Path(args.json).write_text(json.dumps(dict(numpy_workload_s=unit, numpy_runs=base,
                                                   suites=rows, cpus=os.cpu_count()), indent=1))


if __name__ == "__main__":
    main()
