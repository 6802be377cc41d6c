"""A SIMD kernel for the campaign loop: many runs per instruction.

CasADi's generated code evaluates one run at a time (``map`` is a loop of calls), so a
batch costs B times one run.  This module takes CasADi's own generated C of one step
(:func:`quadsym.faults.campaign_step`, straight-line code over scalars ``a000 ..``) and
places that body inside ``#pragma omp simd`` loop over the runs of a batch, with every
vector stored run-minor ("structure of arrays": element i of run j at ``[i * B + j]``).
GCC then evaluates 4 (AVX2) or 8 (AVX-512) runs per instruction, calling glibc's vector
maths library (libmvec) for exp, log, sin, cos, atan2, asin.

The arithmetic is the same expression graph, but compiled with ``-ffast-math`` (needed
for libmvec; ``-fno-finite-math-only`` keeps the NaN/Inf checks of the loop): results
differ from the scalar build by rounding, which the finite-time controller's sig^a can
amplify transiently (see tests/test_campaign.py).  Every worker on a machine runs the
same kernel, so a campaign is still reproducible run by run for any batch, worker count
or backend; machines with another instruction set may differ in the last bits.
"""
import ctypes
import hashlib
import os
import re
import shutil
import subprocess
import tempfile
import threading
from functools import lru_cache
from pathlib import Path

import numpy as np

from . import faults
from .compile import CompileError, cache_dir

#: Kernels: ``scalar`` is CasADi's generated C (a ``map`` of a ``mapaccum``, compiled as
#: the simulator is); ``avx2`` / ``avx512`` are this module's SIMD kernel for x86-64-v3
#: (4 runs per instruction) / x86-64-v4 (8); ``auto`` picks the widest this machine has.
KERNELS = ("auto", "avx512", "avx2", "scalar")
_MARCH = {"avx2": "x86-64-v3", "avx512": "x86-64-v4"}
_CPU_FLAGS = {"avx2": {"avx2", "fma", "bmi2"}, "avx512": {"avx512f", "avx512bw", "avx512dq", "avx512vl", "avx512cd"}}
#: Flags of the SIMD kernel (``-march`` from the kernel name, never ``native``, so that
#: workers of one instruction-set level run the same code).  ``-fdisable-tree-sincos``
#: keeps sin/cos pairs apart (GCC would merge them into a complex-valued call that does
#: not vectorise).
SIMD_FLAGS = ("-O3", "-ffast-math", "-fno-finite-math-only", "-fopenmp-simd", "-fdisable-tree-sincos")


def _cpu_flags():
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("flags"):
                    return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


def resolve_kernel(name):
    """``auto`` -> the widest SIMD kernel this machine runs (else ``scalar``)."""
    if name not in KERNELS:
        raise ValueError(f"kernel = {name!r} must be one of {KERNELS}")
    if name != "auto":
        return name
    import platform
    if platform.machine() not in ("x86_64", "AMD64") or shutil.which(os.environ.get("CC", "cc")) is None:
        return "scalar"
    flags = _cpu_flags()
    for k in ("avx512", "avx2"):
        if _CPU_FLAGS[k] <= flags:
            return k
    return "scalar"

_HELPERS = r"""
#include <math.h>
#include <string.h>
typedef double casadi_real;
/* glibc declares its vector variants only under __FAST_MATH__, which
   -fno-finite-math-only turns off: declare them here (libmvec, "notinbranch") */
#define QS_SIMD __attribute__((__simd__("notinbranch")))
QS_SIMD double exp(double);
QS_SIMD double log(double);
QS_SIMD double sin(double);
QS_SIMD double cos(double);
QS_SIMD double atan2(double, double);
QS_SIMD double asin(double);
QS_SIMD double acos(double);
QS_SIMD double atan(double);
QS_SIMD double pow(double, double);
/* all logic in the double domain (0.0 / 1.0), so that GCC if-converts and vectorises */
#define QS_B(e) ((e) ? 1.0 : 0.0)
static inline double casadi_sq(double x) { return x * x; }
static inline double casadi_sign(double x) { return (x != x) ? x : QS_B(x > 0) - QS_B(x < 0); }
/* fmax/fmin as selects so that they vectorise.  As C99 for a NaN first operand; a NaN
   second operand propagates (the loop's finiteness check freezes such a run anyway) */
static inline double casadi_fmax(double x, double y) { return x > y ? x : y; }
static inline double casadi_fmin(double x, double y) { return x < y ? x : y; }
#define casadi_fabs fabs
"""


def _step_body(f):
    """The statements of casadi_f0 of ``f``'s generated C, inputs/outputs as macros."""
    with tempfile.TemporaryDirectory() as tmp:
        cwd = os.getcwd()
        try:
            os.chdir(tmp)
            f.generate("step.c", {"with_header": False})
        finally:
            os.chdir(cwd)
        src = Path(tmp, "step.c").read_text()
    start = src.index("static int casadi_f0(")
    body = src[src.index("{", start) + 1: src.index("  return 0;\n}", start)]
    body = re.sub(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0", r"IN\1(\2)", body)
    body = re.sub(r"if \(res\[0\]!=0\) res\[0\]\[(\d+)\]=([^;]+);", r"OUT0(\1) = \2;", body)
    body = re.sub(r"if \(res\[[1-9]\]!=0\) res\[[1-9]\]\[(\d+)\]=([^;]+);", "", body)
    a = r"(a\d+)"
    body = re.sub(rf"\({a}(<|<=|==|!=){a}\)", r"QS_B(\1\2\3)", body)
    body = re.sub(rf"\({a}&&{a}\)", r"(QS_B(\1!=0)*QS_B(\2!=0))", body)
    body = re.sub(rf"\({a}\|\|{a}\)", r"QS_B(QS_B(\1!=0)+QS_B(\2!=0)!=0)", body)
    body = re.sub(rf"\(!{a}\)", r"QS_B(\1==0)", body)
    body = re.sub(rf"\({a}\?{a}:0\)", r"((\1!=0)?\2:0.0)", body)
    if re.search(r"&&|\|\||\(!|\?[^:]*:0\)", body.replace("?1.0 : 0.0", "")):
        raise CompileError(f"unexpected logic in the generated step of {f.name()}")
    if "arg[" in body or "res[" in body or "w[" in body or "iw[" in body:
        raise CompileError(f"unexpected construct in the generated step of {f.name()}")
    return body


def kernel_source(spec):
    f = faults.campaign_step(spec)
    body = _step_body(f)
    noise = "IN4(i) (nz[(i) * B + j])" if spec.with_noise else "IN4(i) 0"
    return _HELPERS + f"""
#define IN0(i) (in0[(i) * B + j])
#define IN1(i) (run[(i) * B + j])
#define IN2(i) (thc[(i)])
#define IN3(i) (crit[(i)])
#define {noise}
#define OUT0(i) out0[(i) * B + j]
/* advance B runs by L samples; acc and tmp are NACC x B (run-minor); noise L x 12 x B */
int campaign_kernel(double *acc, double *tmp, const double *run, const double *thc,
                    const double *crit, const double *noise, int B_, int L) {{
  const long B = B_;
  for (int k = 0; k < L; ++k) {{
    const double *in0 = (k % 2 == 0) ? acc : tmp;
    double *out0 = (k % 2 == 0) ? tmp : acc;
    const double *nz = noise ? noise + (long)k * {faults.NNOISE} * B : 0;
    (void)nz;
#pragma omp simd
    for (long j = 0; j < B; ++j) {{
{body}
    }}
  }}
  if (L % 2 == 1) memcpy(acc, tmp, sizeof(double) * {faults.NACC} * (long)B);
  return 0;
}}
"""


_lock = threading.Lock()


@lru_cache(maxsize=None)
def _library(spec, flags=None):
    flags = SIMD_FLAGS + (f"-march={_MARCH[spec.kernel]}",) if flags is None else flags
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        raise CompileError(f"C compiler CC = {cc!r} not found")
    code = kernel_source(spec).encode()
    key = hashlib.sha256(code + " ".join(flags).encode() + cc.encode() + b"link-apart").hexdigest()[:20]
    so = cache_dir() / f"campaign_kernel_{key}.so"
    with _lock:
        if not so.exists():
            with tempfile.TemporaryDirectory() as tmp:
                c = Path(tmp, "kernel.c")
                c.write_bytes(code)
                obj = Path(tmp, "kernel.o")
                out = Path(tmp, so.name)
                # compile and link apart: linking with -ffast-math would add crtfastmath.o,
                # which sets flush-to-zero/denormals-are-zero for the whole process on load
                for cmd in ([cc, *flags, "-fPIC", "-c", str(c), "-o", str(obj)],
                            [cc, "-shared", str(obj), "-o", str(out), "-lmvec", "-lm"]):
                    res = subprocess.run(cmd, capture_output=True, text=True)
                    if res.returncode != 0:
                        raise CompileError(f"{' '.join(cmd)} failed:\n{res.stderr[-2000:]}")
                shutil.move(str(out), so)
    lib = ctypes.CDLL(str(so))
    fn = lib.campaign_kernel
    fn.restype = ctypes.c_int
    fn.argtypes = [ctypes.c_void_p] * 6 + [ctypes.c_int, ctypes.c_int]
    return fn


_local = threading.local()


def batch_callable(spec):
    """The per-thread batch function of ``spec.kernel`` (see :func:`faults.batch_function`)."""
    if spec.kernel == "scalar":
        return faults.batch_function(spec)
    if spec.kernel not in _MARCH:
        raise ValueError(f"kernel = {spec.kernel!r} must be resolved to one of {tuple(_MARCH) + ('scalar',)}")
    cache = getattr(_local, "cache", None)
    if cache is None:
        cache = _local.cache = {}
    if spec not in cache:
        cache[spec] = SimdBatch(spec)
    return cache[spec]


class SimdBatch:
    """Same call as :func:`quadsym.faults.batch_function`'s result:
    ``(acc0 (B, NACC), run (B, NRUN), theta_c, crit[, noise (B, L, 12)]) -> [acc (B, NACC)]``."""

    def __init__(self, spec):
        self.spec = spec
        self._fn = _library(spec)

    def __call__(self, acc, run, thc, crit, noise=None):
        B, L = self.spec.batch, self.spec.segment
        a = np.ascontiguousarray(np.asarray(acc, dtype=float).T)
        if a.shape != (faults.NACC, B):
            raise ValueError(f"acc has shape {np.shape(acc)}, expected ({B}, {faults.NACC})")
        r = np.ascontiguousarray(np.asarray(run, dtype=float).T)
        if r.shape != (faults.NRUN, B):
            raise ValueError(f"run has shape {np.shape(run)}, expected ({B}, {faults.NRUN})")
        th = np.ascontiguousarray(thc, dtype=float)
        cr = np.ascontiguousarray(crit, dtype=float)
        tmp = np.empty_like(a)
        nz = None
        if self.spec.with_noise:
            nz = np.ascontiguousarray(np.asarray(noise, dtype=float).transpose(1, 2, 0))  # L, 12, B
            if nz.shape != (L, faults.NNOISE, B):
                raise ValueError(f"noise has shape {np.shape(noise)}, expected ({B}, {L}, {faults.NNOISE})")
        self._fn(a.ctypes.data, tmp.ctypes.data, r.ctypes.data, th.ctypes.data, cr.ctypes.data,
                 None if nz is None else nz.ctypes.data, B, L)
        return [a.T.copy()]
