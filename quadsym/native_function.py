"""Calling compiled CasADi Functions from Python: :class:`NativeFunction` (ctypes and numpy
buffers, no copies), :func:`compile_function` (a ``casadi.external`` equivalent), and
:class:`PerThread`, the one home of per-thread work buffers.  Objects come from the cache
of :mod:`quadsym.native`.
"""
import ctypes
import hashlib
import threading
from types import SimpleNamespace

import numpy as np

from .native import build
from .toolchain import DEFAULT_FLAGS, CompileError, casadi_source


def signature(f):
    """What :class:`NativeFunction` needs of a CasADi Function to call its compiled code.

    Parameters
    ----------
    f : casadi.Function
        A function with dense inputs.

    Returns
    -------
    dict
        ``name``, the work-vector sizes (``sz_arg``, ``sz_res``, ``sz_iw``, ``sz_w``), the
        input and output names, and their shapes as ``[cols, rows]``.

    Raises
    ------
    CompileError
        If an input is not dense.
    """
    for i in range(f.n_in()):
        if not f.sparsity_in(i).is_dense():
            raise CompileError(f"input {f.name_in(i)} of {f.name()} is not dense")
    return dict(name=f.name(), sz_arg=f.sz_arg(), sz_res=f.sz_res(), sz_iw=f.sz_iw(),
                sz_w=f.sz_w(), names_in=f.name_in(), names_out=f.name_out(),
                shapes_in=[[f.size2_in(i), f.size1_in(i)] for i in range(f.n_in())],
                shapes_out=[[f.size2_out(i), f.size1_out(i)] for i in range(f.n_out())])


def compile_function(f, flags=DEFAULT_FLAGS):
    """A ``casadi.external`` Function equivalent to ``f``, compiled with ``flags`` (cached).

    Parameters
    ----------
    f : casadi.Function
        The function to compile (keyed on its generated C).
    flags : sequence of str
        Compiler flags.

    Returns
    -------
    casadi.Function
        The compiled equivalent, loaded with ``casadi.external``.
    """
    code = casadi_source(f)
    b = build(f.name(), {"source_sha256": hashlib.sha256(code.encode()).hexdigest()}, code, flags)
    import casadi as ca
    return ca.external(f.name(), str(b.path))


class PerThread:
    """Values made once per calling thread and key: the one home of per-thread work buffers.

    A compiled function's work vectors (``iw``, ``w``, the argument pointers) must not be
    shared by threads that call it at the same time; ``PerThread(make).get(*key)`` returns
    this thread's value for ``key``, calling ``make(*key)`` the first time (so objects that
    own such buffers may themselves be shared, or made once per thread).

    Parameters
    ----------
    make : callable
        ``make(*key)`` -> the value of one thread for ``key``.
    """

    def __init__(self, make):
        self._make = make
        self._local = threading.local()

    def get(self, *key):
        """This thread's value for ``key`` (made on first use).

        Parameters
        ----------
        *key : hashable
            What the value depends on besides the thread (none for one value per thread).

        Returns
        -------
        object
            ``make(*key)``, made once in this thread.
        """
        values = getattr(self._local, "values", None)
        if values is None:
            values = self._local.values = {}
        if key not in values:
            values[key] = self._make(*key)
        return values[key]


class NativeFunction:
    """Call a compiled CasADi Function through ctypes with numpy buffers (no copies).

    ``NativeFunction(f, flags)`` keys the cache on ``f``'s generated C.  The standard CasADi
    C API (``name(arg, res, iw, w, mem)``) is called with
    preallocated work vectors, one set per calling thread (so threads may share the
    object).  Inputs and outputs are dense; a (rows x cols) CasADi matrix is column-major,
    i.e. a numpy array of shape (cols, rows) in C order, which :meth:`__call__` takes and
    returns.

    Parameters
    ----------
    f : casadi.Function
        The function to compile and call (dense inputs).
    flags : sequence of str
        Compiler flags (default :data:`DEFAULT_FLAGS`).
    """

    def __init__(self, f, flags=DEFAULT_FLAGS):
        code = casadi_source(f)
        _build = build(f.name(), {"source_sha256": hashlib.sha256(code.encode()).hexdigest()},
                       code, flags, meta={"signature": signature(f)})
        sig = _build.meta["signature"]
        self.name = sig["name"]
        self.path = str(_build.path)
        self._sig = sig
        self._lib = _build.load()
        self._fn = getattr(self._lib, self.name)
        self._fn.restype = ctypes.c_int
        self._fn.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_int]
        self._buffers = PerThread(self._new_buffers)
        self._in_shapes = [tuple(s) for s in sig["shapes_in"]]
        self._out_shapes = [tuple(s) for s in sig["shapes_out"]]

    def _new_buffers(self):
        s = self._sig
        return SimpleNamespace(iw=np.zeros(max(1, s["sz_iw"]), dtype=np.int64),
                               w=np.zeros(max(1, s["sz_w"]), dtype=np.float64),
                               arg=(ctypes.c_void_p * max(1, s["sz_arg"]))(),
                               res=(ctypes.c_void_p * max(1, s["sz_res"]))())

    def __call__(self, *args, out=None):
        """Evaluate; ``out`` may give, per output, a preallocated C-contiguous float64 array
        of the output's shape to write into (None: allocate).

        Parameters
        ----------
        *args : array_like
            One value per input, of the input's size (shape (cols, rows) in C order).
        out : sequence of numpy.ndarray or None, optional
            Per output, a preallocated C-contiguous float64 array of its shape, or None.

        Returns
        -------
        list of numpy.ndarray
            The outputs, shape (cols, rows) each.
        """
        if len(args) != len(self._in_shapes):
            raise ValueError(f"{self.name} takes {len(self._in_shapes)} inputs, got {len(args)}")
        buf = self._buffers.get()
        keep = []
        for i, (a, shp) in enumerate(zip(args, self._in_shapes)):
            a = np.ascontiguousarray(a, dtype=np.float64)
            if a.size != shp[0] * shp[1]:
                raise ValueError(f"input {self._sig['names_in'][i]} has {a.size} values, "
                                 f"expected {shp[1]}x{shp[0]}")
            keep.append(a)
            buf.arg[i] = a.ctypes.data
        outs = [np.empty(shp) for shp in self._out_shapes] if out is None else list(out)
        for i, (o, shp) in enumerate(zip(outs, self._out_shapes)):
            if o is None:
                outs[i] = np.empty(shp)
            elif o.shape != shp or o.dtype != np.float64 or not o.flags.c_contiguous:
                raise ValueError(f"out[{i}] must be a C-contiguous float64 array of shape {shp}")
        for i, o in enumerate(outs):
            buf.res[i] = o.ctypes.data
        flag = self._fn(ctypes.addressof(buf.arg), ctypes.addressof(buf.res),
                        buf.iw.ctypes.data, buf.w.ctypes.data, 0)
        if flag != 0:
            raise RuntimeError(f"{self.name} returned {flag}")
        return outs
