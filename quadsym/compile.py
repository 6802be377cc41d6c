"""Compile a CasADi Function to native code and load it back (cached on disk).

The generated C is hashed; the shared object lives in ``$QUADSYM_CACHE`` (default
``~/.cache/quadsym``) under that hash, so a second build of the same function is a
load.  Needs a C compiler (``$CC``, default ``cc``); without one, :func:`compile_function`
raises :class:`CompileError` naming it (it never falls back silently).
"""
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca


class CompileError(RuntimeError):
    pass


def cache_dir():
    d = Path(os.environ.get("QUADSYM_CACHE", Path.home() / ".cache" / "quadsym"))
    d.mkdir(parents=True, exist_ok=True)
    return d


def build_shared_object(f, flags=("-O2",)):
    """Generate ``f``'s C, compile it with ``flags`` (cached by hash); returns the .so path."""
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        raise CompileError(f"C compiler CC = {cc!r} not found; install gcc or pass compiled=False")
    with tempfile.TemporaryDirectory() as tmp:
        cwd = os.getcwd()
        try:
            os.chdir(tmp)
            src = f.generate(f"{f.name()}.c", {"with_header": False})
        finally:
            os.chdir(cwd)
        code = Path(tmp, src).read_bytes()
        key = hashlib.sha256(code + " ".join(flags).encode() + cc.encode() + b"link-apart").hexdigest()[:20]
        so = cache_dir() / f"{f.name()}_{key}.so"
        if not so.exists():
            tmp_so, obj = Path(tmp, so.name), Path(tmp, "f.o")
            # Compile with the flags, link without them: a shared object linked with
            # -ffast-math/-Ofast carries crtfastmath.o, which switches the whole process
            # to flush-to-zero when loaded (tests/test_fp_state.py).
            for cmd in ([cc, *flags, "-fPIC", "-c", str(Path(tmp, src)), "-o", str(obj)],
                        [cc, "-shared", str(obj), "-o", str(tmp_so), "-lm"]):
                res = subprocess.run(cmd, capture_output=True, text=True)
                if res.returncode != 0:
                    raise CompileError(f"{' '.join(cmd)} failed:\n{res.stderr[-2000:]}")
            shutil.move(str(tmp_so), so)
    return so


def compile_function(f, flags=("-O2",)):
    """Return a ``casadi.external`` Function equivalent to ``f``, compiled with ``flags``."""
    return ca.external(f.name(), str(build_shared_object(f, flags)))


class NativeFunction:
    """Call a compiled CasADi Function through ctypes with numpy buffers (no copies).

    Same generated code as :func:`compile_function`, called through the standard CasADi
    C API (``name(arg, res, iw, w, mem)``) with preallocated work vectors, one set per
    calling thread (so that threads may share the object).  Inputs and outputs are
    dense; a (rows x cols) CasADi matrix is column-major, i.e. a numpy array of shape
    (cols, rows) in C order, which is what :meth:`__call__` takes and returns.
    """

    def __init__(self, f, flags=("-O2",)):
        import ctypes
        import threading
        for i in range(f.n_in()):
            if not f.sparsity_in(i).is_dense():
                raise CompileError(f"input {f.name_in(i)} of {f.name()} is not dense")
        self.f = f
        self._path = str(build_shared_object(f, flags))
        self._lib = ctypes.CDLL(self._path)
        self._fn = getattr(self._lib, f.name())
        self._fn.restype = ctypes.c_int
        self._fn.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_int]
        self._local = threading.local()
        self._in_shapes = [(f.size2_in(i), f.size1_in(i)) for i in range(f.n_in())]
        self._out_shapes = [(f.size2_out(i), f.size1_out(i)) for i in range(f.n_out())]

    def _buffers(self):
        import ctypes
        import numpy as np
        loc = self._local
        if not hasattr(loc, "w"):
            f = self.f
            loc.iw = np.zeros(max(1, f.sz_iw()), dtype=np.int64)
            loc.w = np.zeros(max(1, f.sz_w()), dtype=np.float64)
            loc.arg = (ctypes.c_void_p * max(1, f.sz_arg()))()
            loc.res = (ctypes.c_void_p * max(1, f.sz_res()))()
        return loc

    def __call__(self, *args, out=None):
        """Evaluate; ``out`` may give, per output, a preallocated C-contiguous float64 array
        of the output's shape to write into (None: allocate)."""
        import ctypes
        import numpy as np
        if len(args) != len(self._in_shapes):
            raise ValueError(f"{self.f.name()} takes {len(self._in_shapes)} inputs, got {len(args)}")
        buf = self._buffers()
        keep = []
        for i, (a, shp) in enumerate(zip(args, self._in_shapes)):
            a = np.ascontiguousarray(a, dtype=np.float64)
            if a.size != shp[0] * shp[1]:
                raise ValueError(f"input {self.f.name_in(i)} has {a.size} values, expected "
                                 f"{shp[1]}x{shp[0]}")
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
            raise RuntimeError(f"{self.f.name()} returned {flag}")
        return outs
