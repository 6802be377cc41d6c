"""Speed of the rigorous interval check: ``python -m quadsym_analysis.bench_interval [--quick]``.

Runs, in one process on the same tables, the numpy engine (the reference implementation,
:func:`quadsym_analysis.attitude_interval.sup_g` and the numpy split rule) and the compiled
engine (:mod:`quadsym_analysis.attitude_interval_c`, threads on every core) on the proof of
dV2/dt < 0 at the paper's beta_1 = 6, r = -2/7 and beta_2 = 10 (``--quick``: 12), prints
both times and their ratio, and then the compiled engine alone on the cases the numpy
engine does not decide in its old 450 s budget: (48) at beta_2 = 10 and dV2/dt at 8.5
(``--hard``; ``--hard-budget`` seconds each, with ``--hard-bits`` table bits).  Not a test:
figures to quote (docs/performance.md); writes ``--json`` if given.
"""
import argparse
import json
import os
import time

from .attitude_interval import interval_check, m_tables

BETA_1, R = 6.0, -2.0 / 7.0


def _run(beta_2, check, engine, budget_s, bits=12):
    t = time.perf_counter()
    res = interval_check(BETA_1, beta_2, R, check, budget_s=budget_s, engine=engine, table_bits=bits)
    out = dict(beta_2=beta_2, check=check, engine=engine, table_bits=bits,
               proved=res["proved"], refuted=res["counterexample"] is not None,
               coverage=res["coverage"], boxes=res["boxes_evaluated"],
               seconds=time.perf_counter() - t)
    verdict = "proved" if out["proved"] else "refuted" if out["refuted"] else "undecided"
    print(f"  {check:>4} at beta_2 = {beta_2:<5g} {engine:>5} ({bits} bits): {verdict:<9} "
          f"coverage {out['coverage']:.6f}, {out['boxes']:>10,} boxes, {out['seconds']:7.1f} s", flush=True)
    return out


def main(argv=None):
    """Run the benchmark (see the module docstring).

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        0.
    """
    p = argparse.ArgumentParser(prog="python -m quadsym_analysis.bench_interval",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="beta_2 = 12 instead of 10 for the ratio")
    p.add_argument("--hard", action="store_true", help="also the compiled engine on (48) at 10 and dV2 at 8.5")
    p.add_argument("--hard-budget", type=float, default=600.0, help="seconds per hard case (default %(default)s)")
    p.add_argument("--hard-bits", type=int, default=16, help="table bits of the hard cases (default %(default)s)")
    p.add_argument("--json", help="write the figures to this file")
    a = p.parse_args(argv)
    beta_2 = 12.0 if a.quick else 10.0
    print(f"interval check of dV2/dt < 0, beta_1 = {BETA_1:g}, r = -2/7, beta_2 = {beta_2:g}, "
          f"{os.cpu_count()} cores", flush=True)
    m_tables(R, 12)                       # the tables once, outside both timings
    ref = _run(beta_2, "dV2", "numpy", 1800.0)
    new = _run(beta_2, "dV2", "c", 1800.0)
    ratio = ref["seconds"] / new["seconds"]
    print(f"ratio numpy / compiled: {ratio:.1f}x", flush=True)
    out = dict(cores=os.cpu_count(), ratio=ratio, runs=[ref, new])
    if a.hard:
        print(f"cases the 450 s numpy budget left undecided ({a.hard_bits}-bit tables):", flush=True)
        t = time.perf_counter()
        m_tables(R, a.hard_bits)
        print(f"  tables of M at {a.hard_bits} bits: {time.perf_counter() - t:.1f} s (kept in the cache)")
        out["hard"] = [_run(10.0, "eq48", "c", a.hard_budget, a.hard_bits),
                       _run(8.5, "dV2", "c", a.hard_budget, a.hard_bits)]
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
