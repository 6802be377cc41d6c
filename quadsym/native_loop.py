"""The C loop around one CasADi step, compiled and called: the native side of a horizon.

:func:`loop_job` is the :func:`quadsym.native.build` job of :data:`DRIVER`, a C loop over
the samples around a CasADi step ``cl_step(x, mem, t, seq_k, phi) -> (x_next, mem_next,
y_k)`` (the closed loop of :func:`quadsym.horizon.closed_loop_step`, or the flip test's
step of ``quadsym_analysis.attitude_law_flips``); :class:`CompiledHorizon` loads such a
build and calls it through ctypes on numpy buffers, beside
:class:`quadsym.native_function.NativeFunction`, which calls one CasADi function the same way.
Built with the ``"loop"`` profile of :data:`quadsym.toolchain.PROFILES`.  Its source is part
of the loop's cache key (:data:`quadsym.structure.BUILDER_MODULES`).
"""
import ctypes

import numpy as np

from . import layout
from . import native_function, toolchain

#: The C loop around CasADi's ``cl_step(arg, res, iw, w, mem)``: x and the controller
#: memory are carried from sample to sample; the memory history is not kept (two slots
#: at the end of the work vector ``w``, after the step's own ``CL_SZ_W`` entries).
DRIVER = r"""
/* ---- quadsym horizon driver (quadsym/native_loop.py) ---- */
CASADI_SYMBOL_EXPORT int quadsym_horizon(long long n, const casadi_real* x0,
    const casadi_real* m0, const casadi_real* t, const casadi_real* ref,
    const casadi_real* phi, casadi_real* X, casadi_real* Y, casadi_int* iw, casadi_real* w) {
  const casadi_real* arg[CL_SZ_ARG];
  casadi_real* res[CL_SZ_RES];
  casadi_real* slots = w + CL_SZ_W;
  const casadi_real* x = x0;
  const casadi_real* m = m0;
  long long k;
  for (k = 0; k < n; ++k) {
    casadi_real* m_next = slots + (k & 1) * CL_NMEM;
    arg[0] = x; arg[1] = m; arg[2] = t + k; arg[3] = ref + CL_NREF * k; arg[4] = phi;
    res[0] = X + CL_NX * k; res[1] = m_next; res[2] = Y + CL_NY * k;
    if (cl_step(arg, res, iw, w, 0)) return 1;
    x = res[0];
    m = m_next;
  }
  return 0;
}
"""


def loop_job(stem, key, step):
    """The :func:`quadsym.native.build` job of :data:`DRIVER` around ``step()``, a CasADi
    Function ``cl_step(x, mem, t, seq_k, phi) -> (x_next, mem_next, y_k)`` (made only on a
    miss); the widths of ``seq_k`` (per-sample input) and ``y_k`` are the step's own.

    Parameters
    ----------
    stem : str
        File-name stem of the shared object in the build cache.
    key : dict
        Cache key of the build (e.g. :func:`quadsym.horizon.horizon_key`).
    step : callable
        ``step()`` -> the CasADi step Function wrapped by the C loop (called only on a miss).

    Returns
    -------
    dict
        Keyword arguments of :func:`quadsym.native.build`: ``stem``, ``key``, ``source``,
        ``flags`` and ``meta``.
    """
    def source():
        f = step()
        sizes = dict(CL_SZ_ARG=f.sz_arg(), CL_SZ_RES=f.sz_res(), CL_SZ_W=f.sz_w(),
                     CL_NX=f.size1_in(0), CL_NMEM=layout.NMEM, CL_NREF=f.size1_in(3),
                     CL_NY=f.size1_out(2))
        defs = "".join(f"#define {k} {v}\n" for k, v in sizes.items())
        return toolchain.casadi_source(f) + "\n" + defs + DRIVER

    def meta():
        f = step()
        return {"sizes": dict(sz_w=f.sz_w(), sz_iw=f.sz_iw(), n_phi=f.size1_in(4), n_x=f.size1_in(0),
                              n_seq=f.size1_in(3), n_y=f.size1_out(2))}
    return dict(stem=stem, key=key, source=source, flags=toolchain.PROFILES["loop"], meta=meta)


class CompiledHorizon:
    """The compiled loop of a :func:`loop_job` build, called through ctypes on numpy
    buffers (work vectors preallocated once per calling thread, so threads may share it).

    Parameters
    ----------
    build : quadsym.native.Build
        A build of :func:`loop_job` (e.g. :func:`quadsym.horizon.horizon_job`; its path, its
        ``meta["sizes"]``).
    """

    def __init__(self, build):
        self.path = str(build.path)
        sizes = build.meta["sizes"]
        self._sz_w, self._sz_iw, self.n_phi = sizes["sz_w"], sizes["sz_iw"], sizes["n_phi"]
        self.n_seq, self.n_y = sizes["n_seq"], sizes["n_y"]
        self.n_x = sizes.get("n_x", layout.NX)
        self._lib = build.load()
        self._fn = self._lib.quadsym_horizon
        self._fn.restype = ctypes.c_int
        self._fn.argtypes = [ctypes.c_longlong] + [ctypes.c_void_p] * 9
        self._work = native_function.PerThread(self._new_work)

    def _new_work(self):
        return (np.zeros(max(1, self._sz_iw), dtype=np.int64),
                np.zeros(self._sz_w + 2 * layout.NMEM))

    def __call__(self, x0, mem0, t, ref, phi, X, Y):
        """Run ``n = len(t)`` samples from (x0, mem0): X (n, NX) <- x_1 .. x_n,
        Y (n, n_y) <- y_0 .. y_(n-1), with ``ref`` (n, n_seq) the per-sample input (the
        reference, for :func:`quadsym.horizon.closed_loop_step`); every array float64 and
        C-contiguous."""
        n = t.shape[0]
        arrays = dict(x0=(x0, (self.n_x,)), mem0=(mem0, (layout.NMEM,)), t=(t, (n,)),
                      ref=(ref, (n, self.n_seq)), phi=(phi, (self.n_phi,)),
                      X=(X, (n, self.n_x)), Y=(Y, (n, self.n_y)))
        for name, (a, shape) in arrays.items():
            if not (isinstance(a, np.ndarray) and a.dtype == np.float64 and a.shape == shape
                    and a.flags.c_contiguous):
                raise ValueError(f"{name} must be a C-contiguous float64 array of shape {shape}")
        iw, w = self._work.get()
        flag = self._fn(n, x0.ctypes.data, mem0.ctypes.data, t.ctypes.data, ref.ctypes.data,
                        phi.ctypes.data, X.ctypes.data, Y.ctypes.data, iw.ctypes.data,
                        w.ctypes.data)
        if flag != 0:
            raise RuntimeError(f"quadsym_horizon returned {flag}")
