"""A SIMD kernel for the campaign loop: many runs per instruction.

CasADi's generated code evaluates one run at a time (``map`` is a loop of calls), so a
batch costs B times one run.  This module takes CasADi's own generated C of one step
(:func:`quadsym.campaign.loop.campaign_step`, straight-line code over scalars ``a000 ..``) and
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
from functools import lru_cache

import numpy as np

from .. import simd, toolchain
from ..structure import BUILDER_MODULES
from ..native_function import PerThread
from . import vectors
from .spec import KERNELS


def resolve_kernel(name):
    """``auto`` -> the widest SIMD kernel this machine runs (else ``scalar``).

    Parameters
    ----------
    name : "auto", "avx512", "avx2" or "scalar"
        A kernel of :data:`~quadsym.campaign.spec.KERNELS`.

    Returns
    -------
    str
        ``name`` itself unless it is ``auto``; then ``"avx512"``, ``"avx2"`` or
        ``"scalar"``.

    Raises
    ------
    ValueError
        ``name`` is not one of :data:`~quadsym.campaign.spec.KERNELS`.
    """
    if name not in KERNELS:
        raise ValueError(f"kernel = {name!r} must be one of {KERNELS}")
    if name != "auto":
        return name
    return simd.widest_kernel() or "scalar"


def kernel_source(spec):
    """The C source of the SIMD kernel ``campaign_kernel`` for the loop ``spec``.

    Parameters
    ----------
    spec : quadsym.campaign.loop_spec.LoopSpec
        The loop structure (its :func:`quadsym.campaign.loop.campaign_step` is the body).

    Returns
    -------
    str
        C: the prelude, the input/output macros (run-minor layout) and
        ``campaign_kernel(acc, tmp, run, thc, crit, noise, B, L)``, which advances B runs
        by L samples (B is ``spec.batch``, built in; another B returns 2).
    """
    from . import loop                   # CasADi and the builders: only to build the kernel
    f = loop.campaign_step(spec)
    body = simd.casadi_body(f)
    noise = "IN4(i) (nz[(i) * B + j])" if spec.with_noise else "IN4(i) 0"
    return simd.C_PRELUDE + f"""
#define IN0(i) (in0[(i) * B + j])
#define IN1(i) (run[(i) * B + j])
#define IN2(i) (thc[(i)])
#define IN3(i) (crit[(i)])
#define {noise}
#define OUT0(i) out0[(i) * B + j]
/* advance B runs by L samples; acc and tmp are NACC x B (run-minor); noise L x 12 x B.
   B is built in (constant strides: immediate offsets, no remainder loop); another B_ is
   refused (returns 2) */
int campaign_kernel(double *acc, double *tmp, const double *run, const double *thc,
                    const double *crit, const double *noise, int B_, int L) {{
  const long B = {spec.batch};
  if (B_ != B) return 2;
  for (int k = 0; k < L; ++k) {{
    const double *in0 = (k % 2 == 0) ? acc : tmp;
    double *out0 = (k % 2 == 0) ? tmp : acc;
    const double *nz = noise ? noise + (long)k * {vectors.NNOISE} * B : 0;
    (void)nz;
#pragma omp simd
    for (long j = 0; j < B; ++j) {{
{body}
    }}
  }}
  if (L % 2 == 1) memcpy(acc, tmp, sizeof(double) * {vectors.NACC} * (long)B);
  return 0;
}}
"""


#: The modules whose source decides a campaign kernel's C: quadsym's expression builders,
#: the campaign loop and this module's template (with the toolchain and CasADi's version,
#: which :func:`quadsym.native.build` adds, the key of a cached kernel).
KERNEL_MODULES = BUILDER_MODULES + ("quadsym.simd", "quadsym.campaign.spec", "quadsym.campaign.loop",
                                    "quadsym.campaign.loop_spec",
                                    "quadsym.campaign.vectors", "quadsym.campaign.kernel")


@lru_cache(maxsize=None)
def _builders_version():
    return toolchain.source_version(*KERNEL_MODULES)


def kernel_key(spec):
    """The cache key of ``spec``'s kernel: the loop structure and the builders' source, so
    that a cached kernel is loaded without building its expression or its C.

    Parameters
    ----------
    spec : quadsym.campaign.loop_spec.LoopSpec
        The loop structure (resolved kernel).

    Returns
    -------
    dict
        JSON-serialisable: ``kind``, ``loop`` (the spec's repr) and ``builders`` (the
        SHA-256 of :data:`KERNEL_MODULES`' source).
    """
    return dict(kind="campaign_kernel", loop=repr(spec), builders=_builders_version())


def library_path(spec):
    """The shared object of ``spec``'s SIMD kernel, built or found in the cache (not loaded).

    Parameters
    ----------
    spec : quadsym.campaign.loop_spec.LoopSpec
        The loop structure; ``spec.kernel`` is ``"avx2"`` or ``"avx512"`` (built here whatever
        this CPU runs).

    Returns
    -------
    pathlib.Path
        The cached object (:func:`quadsym.simd.build_library`).
    """
    return simd.build_library(lambda: kernel_source(spec).encode(), spec.kernel, "campaign_kernel",
                              key=kernel_key(spec))


@lru_cache(maxsize=None)
def _library(spec):
    fn = ctypes.CDLL(str(library_path(spec))).campaign_kernel
    fn.restype = ctypes.c_int
    fn.argtypes = [ctypes.c_void_p] * 6 + [ctypes.c_int, ctypes.c_int]
    return fn


def batch_callable(spec):
    """The per-thread batch function of ``spec.kernel`` (see :func:`quadsym.campaign.loop.batch_function`).

    Parameters
    ----------
    spec : quadsym.campaign.loop_spec.LoopSpec
        The loop structure, with a resolved kernel (``"scalar"``, ``"avx2"`` or
        ``"avx512"``; :func:`resolve_kernel`).

    Returns
    -------
    callable
        ``(acc0 (B, NACC), run (B, NRUN), theta_c, crit[, noise (B, L, 12)]) -> [acc (B, NACC)]``:
        a :class:`quadsym.native_function.NativeFunction` for ``scalar``, else a
        :class:`SimdBatch` (one per thread).

    Raises
    ------
    ValueError
        ``spec.kernel`` is ``auto`` or unknown.
    """
    if spec.kernel == "scalar":
        from . import loop
        return loop.batch_function(spec)
    if spec.kernel not in simd.KERNEL_MARCH:
        raise ValueError(f"kernel = {spec.kernel!r} must be resolved to one of "
                         f"{tuple(simd.KERNEL_MARCH) + ('scalar',)}")
    return _simd_batches.get(spec)


class SimdBatch:
    """Same call as :func:`quadsym.campaign.loop.batch_function`'s result:
    ``(acc0 (B, NACC), run (B, NRUN), theta_c, crit[, noise (B, L, 12)]) -> [acc (B, NACC)]``.

    Parameters
    ----------
    spec : quadsym.campaign.loop_spec.LoopSpec
        The loop structure; ``spec.kernel`` is ``"avx2"`` or ``"avx512"`` (the kernel is
        built, or loaded from the cache, on construction).
    """

    def __init__(self, spec):
        self.spec = spec
        self._fn = _library(spec)

    def __call__(self, acc, run, thc, crit, noise=None):
        B, L = self.spec.batch, self.spec.segment
        a = np.ascontiguousarray(np.asarray(acc, dtype=float).T)
        if a.shape != (vectors.NACC, B):
            raise ValueError(f"acc has shape {np.shape(acc)}, expected ({B}, {vectors.NACC})")
        r = np.ascontiguousarray(np.asarray(run, dtype=float).T)
        if r.shape != (vectors.NRUN, B):
            raise ValueError(f"run has shape {np.shape(run)}, expected ({B}, {vectors.NRUN})")
        th = np.ascontiguousarray(thc, dtype=float)
        cr = np.ascontiguousarray(crit, dtype=float)
        tmp = np.empty_like(a)
        nz = None
        if self.spec.with_noise:
            nz = np.ascontiguousarray(np.asarray(noise, dtype=float).transpose(1, 2, 0))  # L, 12, B
            if nz.shape != (L, vectors.NNOISE, B):
                raise ValueError(f"noise has shape {np.shape(noise)}, expected ({B}, {L}, {vectors.NNOISE})")
        rc = self._fn(a.ctypes.data, tmp.ctypes.data, r.ctypes.data, th.ctypes.data, cr.ctypes.data,
                      None if nz is None else nz.ctypes.data, B, L)
        if rc != 0:
            raise RuntimeError(f"campaign_kernel returned {rc}: the library loaded for batch "
                               f"{self.spec.batch} was called with B = {B} (a stale or wrong "
                               f"cached build)")
        return [a.T.copy()]


#: One SimdBatch per thread and spec (:func:`batch_callable`).
_simd_batches = PerThread(SimdBatch)
