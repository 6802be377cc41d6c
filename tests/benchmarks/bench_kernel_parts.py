"""Where a sample of the campaign's SIMD kernel spends its time (prints figures; not a test).

    python3 tests/benchmarks/bench_kernel_parts.py [--kernel avx2] [--calls 4] [--repeat 8]

Records the inputs of the first native call of the benchmark's representative campaign
(``quadsym.campaign.bench``'s knobs, one batch of draws), then calls the kernel's C alone
on them: no pool, no Python between segments.  Besides the kernel itself it builds variants
of the same C with one kind of operation replaced by the identity -- the **wrong numbers**,
lower bounds for any faster form of that operation -- and times all of them interleaved in
this process (best of ``--repeat``), so that the differences are what each kind costs:

- ``no exp/log``: every ``exp(.)`` and ``log(.)`` (the fractional powers |x|^a = exp(a log|x|));
- ``no sqrt``: every ``sqrt(.)`` (norms, the quarter powers, the desired attitude);
- ``no division``: every ``(a)/(b)`` as ``(a)*(b)``;

and one variant with the right numbers, the kernel's C built as it was before 63f229a:

- ``unsafe math``: ``-funsafe-math-optimizations`` added back (all of -ffast-math), under
  which GCC folds ``sqrt(sqrt(y))`` into ``pow(y, 0.25)``, a call of libmvec's vector pow.
"""
import argparse
import ctypes
import re
import time

import numpy as np

from quadsym import simd
from quadsym.campaign import batches, bench, kernel, spec as specs
from quadsym.params import CONTROLLERS

#: name -> (the C source from the kernel's, compiler flags added)
VARIANTS = {
    "no exp/log": (lambda s: s.replace("=exp(", "=(").replace("=log(", "=("), ()),
    "no sqrt": (lambda s: re.sub(r"=sqrt\(", "=(", s), ()),
    "no division": (lambda s: s.replace(")/(", ")*("), ()),
    "unsafe math": (lambda s: s, ("-funsafe-math-optimizations",)),
}


def recorded_inputs(controller, kernel_name):
    """The loop spec and the arguments of the first kernel call of one 16-draw batch."""
    spec = specs.CampaignSpec(n=specs.BATCH, knobs=specs.parse_knobs([bench.DEFAULT_KNOBS]),
                              kernel=kernel_name, controllers=(controller,))
    rec = {}
    call = kernel.SimdBatch.__call__

    def spy(self, acc, run, thc, crit, noise=None):
        rec.setdefault("args", (self.spec, np.array(acc), np.array(run), np.array(thc), np.array(crit)))
        return call(self, acc, run, thc, crit, noise)

    kernel.SimdBatch.__call__ = spy
    try:
        _, args = next(iter(batches.tasks(spec)))
        batches.fly_batch(*args)
    finally:
        kernel.SimdBatch.__call__ = call
    if rec["args"][0].with_noise:
        raise SystemExit("the benchmark's campaign has sensor noise: this script passes none")
    return rec["args"]


def load(source, kernel_name, stem, extra=()):
    flags = simd.kernel_flags(kernel_name) + tuple(extra)
    so = simd.build_library(source.encode(), kernel_name, stem, flags=flags)
    fn = ctypes.CDLL(str(so)).campaign_kernel
    fn.restype = ctypes.c_int
    fn.argtypes = [ctypes.c_void_p] * 6 + [ctypes.c_int, ctypes.c_int]
    return fn


def ns_per_sample(fn, args, calls):
    ls, acc, run, thc, crit = args
    a = np.ascontiguousarray(acc.T)
    tmp, r = np.empty_like(a), np.ascontiguousarray(run.T)
    t0 = time.perf_counter()
    for _ in range(calls):
        if fn(a.ctypes.data, tmp.ctypes.data, r.ctypes.data, thc.ctypes.data, crit.ctypes.data,
              None, ls.batch, ls.segment) != 0:
            raise RuntimeError("campaign_kernel refused the call")
    return (time.perf_counter() - t0) / (calls * ls.batch * ls.segment) * 1e9


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kernel", default=simd.widest_kernel(), choices=tuple(simd.KERNEL_MARCH))
    ap.add_argument("--calls", type=int, default=4,
                    help=f"kernel calls ({specs.SEGMENT} samples each) per timing")
    ap.add_argument("--repeat", type=int, default=8, help="timings of each build, the best printed")
    a = ap.parse_args(argv)
    if a.kernel is None:
        ap.error("this machine runs no SIMD kernel (x86-64 with AVX2 and a C compiler)")
    for name in ("calls", "repeat"):
        if getattr(a, name) < 1:
            ap.error(f"--{name} = {getattr(a, name)} must be an integer >= 1")
    print(f"kernel {a.kernel}; ns per sample of one run, best of {a.repeat} (the no-variants give wrong numbers)")
    for controller in CONTROLLERS:
        args = recorded_inputs(controller, a.kernel)
        src = kernel.kernel_source(args[0])
        builds = {"kernel": load(src, a.kernel, "bench_kernel")}
        builds.update({k: load(edit(src), a.kernel, "bench_kernel", extra)
                       for k, (edit, extra) in VARIANTS.items()})
        best = {k: float("inf") for k in builds}
        for _ in range(a.repeat):
            for k, fn in builds.items():
                best[k] = min(best[k], ns_per_sample(fn, args, a.calls))
        base = best.pop("kernel")
        print(f"  {controller.upper()}: kernel {base:.1f} ns")
        for k, v in best.items():
            print(f"      {k:16s} {v:6.1f} ns: the kernel {base - v:+6.1f} ns, {base / v:.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
