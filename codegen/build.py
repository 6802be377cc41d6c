"""Build an export with the strict flags, inspect its symbols, load it from Python.

:data:`STRICT_FLAGS` (and :data:`FLOAT_FLAGS` for every build: they are harmless for
double; ``-Wconversion`` included, which :mod:`quadsym_codegen.lint` also checks under
clang) are the warning flags every export must compile cleanly under; :func:`build_library` compiles the export's
two sources (plus, optionally, ``codegen/c/harness.c``) into a shared library, keeping
the objects so :func:`undefined_symbols` can run ``nm`` on them.  :class:`CController`
is the ctypes binding of the C API; its ``ctypes.Structure`` mirrors the header built
from the same field list, and the harness reports ``sizeof``/``offsetof`` so the
mirror is checked at load time.
"""
import ctypes
import tempfile
from pathlib import Path

import numpy as np

from quadsym import layout, toolchain
from quadsym.toolchain import CompileError
from quadsym.theta import CONTROLLER_THETA_NAMES

from .export import Export, load_export

#: The profiles of quadsym.toolchain.PROFILES an export is built with: warnings, library flags.
STRICT_FLAGS = toolchain.PROFILES["strict"]
FLOAT_FLAGS = toolchain.PROFILES["float_warnings"]
OPT_FLAGS = toolchain.PROFILES["export"]
HARNESS = Path(__file__).with_name("c") / "harness.c"


class BuildError(CompileError):
    """The export's build failed (a :class:`quadsym.toolchain.CompileError`)."""


def compiler():
    """The C compiler of :mod:`quadsym.toolchain` (``$CC``, default ``cc``).

    Returns
    -------
    str
        The compiler command (``$CC`` or ``"cc"``); :class:`BuildError` if it is not found.
    """
    try:
        return toolchain.compiler()
    except CompileError as exc:
        raise BuildError(str(exc)) from None


def compile_flags(export, opt=OPT_FLAGS):
    """The gcc flags an export is built with: the strict and float warnings plus ``opt``.

    Parameters
    ----------
    export : Export
        The export to build (the flags do not depend on it at present).
    opt : sequence of str
        Optimisation flags appended last (default :data:`OPT_FLAGS`).

    Returns
    -------
    list of str
        :data:`STRICT_FLAGS`, :data:`FLOAT_FLAGS` and ``opt``, in that order.
    """
    return [*STRICT_FLAGS, *FLOAT_FLAGS, *opt]


def _run(cmd):
    """One compiler, linker or nm command through :func:`quadsym.toolchain.run_compiler`."""
    try:
        return toolchain.run_compiler(cmd)
    except CompileError as exc:
        raise BuildError(str(exc)) from None


def harness_defines(prefix):
    """The ``-D`` flags that tell the hand-written C (harness, test, M4 programs) the prefix.

    Parameters
    ----------
    prefix : str
        The export's C identifier prefix (:attr:`ExportOptions.prefix`).

    Returns
    -------
    list of str
        ``-DQS_PREFIX``, ``-DQS_PREFIX_UPPER``, ``-DQS_HEADER`` and ``-DQS_CASADI_HEADER``.
    """
    return [f"-DQS_PREFIX={prefix}", f"-DQS_PREFIX_UPPER={prefix.upper()}",
            f'-DQS_HEADER="{prefix}_ctrl.h"', f'-DQS_CASADI_HEADER="{prefix}_ctrl_casadi.h"']


def build_library(export, build_dir=None, harness=True, opt=OPT_FLAGS):
    """Compile ``export`` (an :class:`Export` or its directory) into a shared library.

    Returns ``(library_path, objects)``; objects are the export's own objects only
    (not the harness), for :func:`undefined_symbols`.

    Parameters
    ----------
    export : Export or path
        The export, or the directory :func:`quadsym_codegen.export.export_c` wrote.
    build_dir : path, optional
        Where the objects and the library go (a new temporary directory if omitted;
        never the export directory).
    harness : bool
        Also compile and link ``codegen/c/harness.c`` (needed by :class:`CController`).
    opt : sequence of str
        Optimisation flags (default :data:`OPT_FLAGS`).

    Returns
    -------
    library_path : pathlib.Path
        The shared library ``lib<prefix>_ctrl.so``.
    objects : list of pathlib.Path
        The export's own object files (harness excluded).

    Raises
    ------
    BuildError
        A compiler or linker command failed.
    """
    if not isinstance(export, Export):
        export = load_export(export)
    cc = compiler()
    # never inside the export directory (generated/ stays source only)
    build_dir = Path(build_dir) if build_dir is not None else Path(
        tempfile.mkdtemp(prefix=f"{export.prefix}_build_"))
    build_dir.mkdir(parents=True, exist_ok=True)
    flags = compile_flags(export, opt)
    objs = []
    for src in export.sources:
        obj = build_dir / (src.stem + ".o")
        _run([cc, *flags, "-fPIC", "-I", export.out_dir, "-c", src, "-o", obj])
        objs.append(obj)
    extra = []
    if harness:
        obj = build_dir / "harness.o"
        _run([cc, *flags, *harness_defines(export.prefix), "-fPIC", "-I", export.out_dir,
              "-c", HARNESS, "-o", obj])
        extra.append(obj)
    lib = build_dir / f"lib{export.prefix}_ctrl.so"
    _run([cc, "-shared", *objs, *extra, "-o", lib, "-lm"])
    return lib, objs


def undefined_symbols(objects):
    """Sorted names the objects reference but do not define (``nm -u``).

    Parameters
    ----------
    objects : sequence of path
        Object files (e.g. the second result of :func:`build_library`).

    Returns
    -------
    list of str
        The undefined symbol names, sorted, without duplicates.
    """
    out = _run(["nm", "-u", *objects]).stdout
    return sorted({line.split()[-1] for line in out.splitlines()
                   if line.strip() and not line.endswith(":")})


def defined_symbols(objects):
    """Sorted external (global) symbols the objects define (``nm -g --defined-only``).

    Parameters
    ----------
    objects : sequence of path
        Object files (e.g. the second result of :func:`build_library`).

    Returns
    -------
    list of str
        The defined global symbol names, sorted, without duplicates.
    """
    out = _run(["nm", "-g", "--defined-only", *objects]).stdout
    return sorted({line.split()[-1] for line in out.splitlines()
                   if line.strip() and not line.endswith(":") and len(line.split()) == 3})


def _struct_class(prefix, real, n_derived):
    params = type(f"{prefix}_ctrl_params", (ctypes.Structure,),
                  {"_fields_": [(n, real) for n in CONTROLLER_THETA_NAMES]})
    ctrl = type(f"{prefix}_ctrl", (ctypes.Structure,), {"_fields_": [
        ("params", params), ("mem", real * layout.NMEM), ("aux", real * layout.NAUX),
        ("n_steps", ctypes.c_uint32), ("n_rejected", ctypes.c_uint32),
        ("n_mem_resets", ctypes.c_uint32), ("last_status", ctypes.c_int),
        ("params_accepted", params),
        ("derived", real * n_derived), ("derived_valid", ctypes.c_int),
        ("omega_stop", real)]})
    return ctrl


#: Return codes, as in the header.
OK, ERR_NULL, ERR_STATE_NONFINITE, ERR_REF_NONFINITE, ERR_QUATERNION, \
    ERR_PARAMS, ERR_NONFINITE_RESULT, ERR_INTERNAL = range(8)


class CController:
    """The compiled C controller, called through its public API with ctypes.

    ``CController(export)`` builds (strict flags) and loads; ``step(state, ref)``
    returns ``(rc, rotor_speed)``; ``run(states, refs)`` steps through (N, 13) / (N, 3)
    arrays in C (memory carried) and returns ``(w, mem, aux, rc)``; ``params`` is the
    live struct (``c.params.K_px = 4.0`` takes effect at the next step).

    Parameters
    ----------
    export : Export or path
        The export to build and load, or the directory
        :func:`quadsym_codegen.export.export_c` wrote.
    build_dir : path, optional
        Where to build (a new temporary directory if omitted).
    opt : sequence of str
        Optimisation flags (default :data:`OPT_FLAGS`).

    Raises
    ------
    BuildError
        The build failed, or the ctypes mirror of ``<prefix>_ctrl_t`` does not match the
        C layout the harness reports.
    """

    def __init__(self, export, build_dir=None, opt=OPT_FLAGS):
        if not isinstance(export, Export):
            export = load_export(export)
        self.export = export
        self.library, self.objects = build_library(export, build_dir, harness=True, opt=opt)
        self.lib = ctypes.CDLL(str(self.library))
        self.real = ctypes.c_float if export.options.precision == "float" else ctypes.c_double
        self.dtype = np.float32 if export.options.precision == "float" else np.float64
        Ctrl = _struct_class(export.prefix, self.real,
                             export.manifest["params_function"]["n_derived"])
        self._check_layout(Ctrl)
        self.ctrl = Ctrl()
        P = ctypes.POINTER
        self._init = getattr(self.lib, export.symbol("init"))
        self._reset = getattr(self.lib, export.symbol("reset"))
        self._step = getattr(self.lib, export.symbol("step"))
        for fn in (self._init, self._reset):
            fn.argtypes, fn.restype = [P(Ctrl)], None
        self._step.argtypes = [P(Ctrl), ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        self._step.restype = ctypes.c_int
        self._run = self.lib.qs_harness_run
        self._run.argtypes = [P(Ctrl)] + [ctypes.c_void_p] * 2 + [ctypes.c_long] + \
            [ctypes.c_void_p] * 4
        self._run.restype = None
        self._bench = self.lib.qs_harness_bench
        self._bench.argtypes = [P(Ctrl), ctypes.c_void_p, ctypes.c_void_p, ctypes.c_long,
                                ctypes.c_long, ctypes.c_void_p]
        self._bench.restype = ctypes.c_double
        self._bench_raw = self.lib.qs_harness_bench_raw
        self._bench_raw.argtypes = [ctypes.c_void_p] * 3 + [ctypes.c_long, ctypes.c_long,
                                                             ctypes.c_void_p]
        self._bench_raw.restype = ctypes.c_double
        self.init()

    def _check_layout(self, Ctrl):
        for fn in ("qs_harness_sizeof_ctrl", "qs_harness_offsetof_mem",
                   "qs_harness_offsetof_aux", "qs_harness_offsetof_status",
                   "qs_harness_offsetof_derived", "qs_harness_offsetof_omega_stop"):
            getattr(self.lib, fn).restype = ctypes.c_size_t
        got = (self.lib.qs_harness_sizeof_ctrl(), self.lib.qs_harness_offsetof_mem(),
               self.lib.qs_harness_offsetof_aux(), self.lib.qs_harness_offsetof_status(),
               self.lib.qs_harness_offsetof_derived(), self.lib.qs_harness_offsetof_omega_stop())
        want = (ctypes.sizeof(Ctrl), Ctrl.mem.offset, Ctrl.aux.offset, Ctrl.last_status.offset,
                Ctrl.derived.offset, Ctrl.omega_stop.offset)
        if got != want:
            raise BuildError(f"ctypes mirror of {self.export.prefix}_ctrl_t does not match the "
                             f"C layout: C (sizeof, mem, aux, status, derived, omega_stop) = {got}, "
                             f"ctypes = {want}")

    @property
    def params(self):
        return self.ctrl.params

    @property
    def theta(self):
        """The struct's parameters as a vector in CONTROLLER_THETA_NAMES order."""
        return np.array([getattr(self.ctrl.params, n) for n in CONTROLLER_THETA_NAMES])

    def set_theta(self, theta):
        """Set every run-time parameter of the struct (takes effect at the next step).

        Parameters
        ----------
        theta : array_like, shape (25,)
            Controller parameters in CONTROLLER_THETA_NAMES order, each in its own SI
            unit (kg, m/s^2, kg m^2, rad/s, s, ...; ``quadsym_codegen.export.PARAM_DOC``).
        """
        for n, v in zip(CONTROLLER_THETA_NAMES, np.asarray(theta, dtype=float)):
            setattr(self.ctrl.params, n, float(v))

    @property
    def mem(self):
        return np.array(self.ctrl.mem[:], dtype=float)

    @property
    def aux(self):
        return np.array(self.ctrl.aux[:], dtype=float)

    def init(self):
        self._init(ctypes.byref(self.ctrl))

    def reset(self):
        self._reset(ctypes.byref(self.ctrl))

    def step(self, state, ref):
        """One ``<prefix>_ctrl_step`` through the public C API (memory carried in the struct).

        Parameters
        ----------
        state : array_like, shape (13,)
            Position (m), velocity (m/s), attitude quaternion (scalar first) and body
            rate (rad/s), in :data:`quadsym.layout.STATE_NAMES` order.
        ref : array_like, shape (3,)
            Position set-point p_d (m).

        Returns
        -------
        rc : int
            The C return code (0 = OK; see ``OK`` .. ``ERR_INTERNAL``).
        rotor_speed : numpy.ndarray, shape (4,)
            Rotor speeds (rad/s); the safe output when ``rc`` rejects the step.
        """
        x = np.ascontiguousarray(state, dtype=self.dtype).reshape(layout.NX)
        r = np.ascontiguousarray(ref, dtype=self.dtype).reshape(layout.NREF)
        w = np.zeros(layout.NU, dtype=self.dtype)
        rc = self._step(ctypes.byref(self.ctrl), x.ctypes.data, r.ctypes.data, w.ctypes.data)
        return rc, w.astype(float)

    def raw_step(self, state_ptr, ref_ptr, w_ptr):
        """The C function with raw pointers (None for NULL), for the NULL-argument tests.

        Parameters
        ----------
        state_ptr : int or None
            Address of 13 reals (state: m, m/s, quaternion, rad/s), or None for NULL.
        ref_ptr : int or None
            Address of 3 reals (set-point, m), or None for NULL.
        w_ptr : int or None
            Address of 4 writable reals (rotor speeds out, rad/s), or None for NULL.

        Returns
        -------
        int
            The C return code.
        """
        return self._step(ctypes.byref(self.ctrl), state_ptr, ref_ptr, w_ptr)

    def run(self, states, refs):
        """Step through a sequence of inputs in C (``qs_harness_run``), memory carried.

        Parameters
        ----------
        states : array_like, shape (N, 13)
            States: position (m), velocity (m/s), quaternion, body rate (rad/s).
        refs : array_like, shape (N, 3)
            Position set-points (m), one per state.

        Returns
        -------
        w : numpy.ndarray, shape (N, 4)
            Rotor speeds (rad/s).
        mem : numpy.ndarray, shape (N, 12)
            Controller memory after each step (:data:`quadsym.layout.MEM_NAMES`).
        aux : numpy.ndarray, shape (N, NAUX)
            Diagnostics of each step (:data:`quadsym.layout.AUX_NAMES`, SI units).
        rc : numpy.ndarray of int, shape (N,)
            Return code of each step.
        """
        X = np.ascontiguousarray(states, dtype=self.dtype).reshape(-1, layout.NX)
        R = np.ascontiguousarray(refs, dtype=self.dtype).reshape(-1, layout.NREF)
        if X.shape[0] != R.shape[0]:
            raise ValueError(f"{X.shape[0]} states but {R.shape[0]} references")
        n = X.shape[0]
        w = np.empty((n, layout.NU), dtype=self.dtype)
        mem = np.empty((n, layout.NMEM), dtype=self.dtype)
        aux = np.empty((n, layout.NAUX), dtype=self.dtype)
        rc = np.empty(n, dtype=np.intc)
        self._run(ctypes.byref(self.ctrl), X.ctypes.data, R.ctypes.data, n, w.ctypes.data,
                  mem.ctypes.data, aux.ctypes.data, rc.ctypes.data)
        return w.astype(float), mem.astype(float), aux.astype(float), rc

    def bench(self, states, refs, n_steps):
        """Nanoseconds per ``_ctrl_step`` measured inside C over ``n_steps`` calls.

        Parameters
        ----------
        states : array_like, shape (N, 13)
            States cycled through (m, m/s, quaternion, rad/s).
        refs : array_like, shape (N, 3)
            Position set-points (m), one per state.
        n_steps : int
            Number of timed calls (the N inputs are cycled).

        Returns
        -------
        float
            Time per call (ns), from CLOCK_MONOTONIC in the harness.
        """
        X = np.ascontiguousarray(states, dtype=self.dtype).reshape(-1, layout.NX)
        R = np.ascontiguousarray(refs, dtype=self.dtype).reshape(-1, layout.NREF)
        w = np.zeros(layout.NU, dtype=self.dtype)
        return self._bench(ctypes.byref(self.ctrl), X.ctypes.data, R.ctypes.data, X.shape[0],
                           int(n_steps), w.ctypes.data)

    def bench_raw(self, states, refs, n_steps):
        """Nanoseconds per call of the generated CasADi function alone (no API wrapper).

        Parameters
        ----------
        states : array_like, shape (N, 13)
            States cycled through (m, m/s, quaternion, rad/s).
        refs : array_like, shape (N, 3)
            Position set-points (m), one per state.
        n_steps : int
            Number of timed calls (the N inputs are cycled).

        Returns
        -------
        float
            Time per call (ns), from CLOCK_MONOTONIC in the harness.
        """
        X = np.ascontiguousarray(states, dtype=self.dtype).reshape(-1, layout.NX)
        R = np.ascontiguousarray(refs, dtype=self.dtype).reshape(-1, layout.NREF)
        th = np.ascontiguousarray(self.theta, dtype=self.dtype)
        w = np.zeros(layout.NU, dtype=self.dtype)
        return self._bench_raw(th.ctypes.data, X.ctypes.data, R.ctypes.data, X.shape[0],
                               int(n_steps), w.ctypes.data)
