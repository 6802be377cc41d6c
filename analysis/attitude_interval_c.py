"""The enclosure of :mod:`quadsym_analysis.attitude_interval` compiled: ``c/attitude_interval.c``.

:func:`compiled_enclosure` returns an object with ``enclose(lo, hi) -> Iv`` and
``split(lo, hi) -> sides`` for :func:`quadsym_analysis.interval.branch_and_bound`: the same
enclosure as :func:`~quadsym_analysis.attitude_interval.sup_g` (with its separable
refinement) and the same "best" split rule as :func:`quadsym_analysis.interval._split_axis`,
evaluated one box at a time in C (outward rounding by at least two ulps after every
operation, libm powers widened as in :mod:`quadsym_analysis.interval`), a batch shared by
threads (ctypes releases the GIL).  Built and cached by :func:`quadsym.native.build`.
"""
import ctypes
import hashlib
import os
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from quadsym import native, toolchain

from .interval import Iv

SOURCE = Path(__file__).with_name("c") / "attitude_interval.c"
#: No -ffast-math (it would break the rounding argument); no contraction into FMAs.
FLAGS = toolchain.PROFILES["interval"]
#: Boxes below which a batch is not shared between threads.
MIN_PER_THREAD = 256


class _Params(ctypes.Structure):
    _fields_ = [(n, ctypes.c_double) for n in ("inv_c_lo", "inv_c_hi", "half_pc_lo", "half_pc_hi",
                                               "b2k_lo", "b2k_hi", "k", "r2", "margin")] + [
        ("refine", ctypes.c_int), ("n", ctypes.c_int)] + [
        (n, ctypes.POINTER(ctypes.c_double)) for n in ("x", "m1l", "m1h", "m2l", "m2h")] + [
        ("eq52", ctypes.c_int), ("kappa", ctypes.c_double), ("rhok_hi", ctypes.c_double),
        ("nw", ctypes.c_int)] + [
        (n, ctypes.POINTER(ctypes.c_double)) for n in ("xw", "w1l", "w1h", "w2l", "w2h")]


def _library():
    text = SOURCE.read_bytes()
    key = {"source": hashlib.sha256(text).hexdigest()}
    lib = native.build("attitude_interval", key, text.decode(), FLAGS).load()
    dp, ip = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int)
    lib.qs_att_enclose.argtypes = [ctypes.c_int, dp, dp, ctypes.POINTER(_Params), dp, dp]
    lib.qs_att_enclose.restype = None
    lib.qs_att_split.argtypes = [ctypes.c_int, dp, dp, ctypes.POINTER(_Params), ip]
    lib.qs_att_split.restype = None
    return lib


_LIB = []


def library():
    """The loaded shared object (built on first use; :class:`quadsym.toolchain.CompileError` if it cannot be).

    Returns
    -------
    ctypes.CDLL
        The library with ``qs_att_enclose`` and ``qs_att_split``.
    """
    if not _LIB:
        _LIB.append(_library())
    return _LIB[0]


def _ptr(a, ctype=ctypes.c_double):
    return a.ctypes.data_as(ctypes.POINTER(ctype))


class CompiledEnclosure:
    """``enclose`` and ``split`` of one check and one set of gains, in C.

    Parameters
    ----------
    constants : dict
        :func:`quadsym_analysis.attitude_interval.constants` of the check.
    r : float
        Exponent r of Theorem 2, in (-1/2, 0).
    tables : tuple of numpy.ndarray
        :func:`quadsym_analysis.attitude_interval.m_tables` for the same r.
    refine : int
        Sub-boxes per side in the separable bound (1..8; 1: off).
    margin : float
        Added to the enclosure (>= 0).
    threads : int or None
        Threads sharing a batch; None: the machine's cores.
    """

    def __init__(self, constants, r, tables, refine=3, margin=0.0, threads=None):
        self._lib = library()
        self._tables = [np.ascontiguousarray(t, dtype=float) for t in tables]
        k = constants
        if k.get("eq52"):
            from .attitude_region import w_tables
            self._wt = [np.ascontiguousarray(t, dtype=float) for t in w_tables(float(r))]
        else:
            self._wt = [np.zeros(2) for _ in range(5)]
        self._p = _Params(float(k["inv_c"].lo), float(k["inv_c"].hi), float(k["half_pc"].lo),
                          float(k["half_pc"].hi), float(k["beta_2_k"].lo), float(k["beta_2_k"].hi),
                          float(k["k"]), 1.0 + float(r), float(margin), int(refine),
                          int(self._tables[0].size - 1), *(_ptr(t) for t in self._tables),
                          int(bool(k.get("eq52"))), float(k.get("kappa", 0.0)), float(k.get("rhok_hi", 0.0)),
                          int(self._wt[0].size - 1), *(_ptr(t) for t in self._wt))
        self.threads = max(1, int(threads or os.cpu_count() or 1))
        self._pool = ThreadPoolExecutor(self.threads) if self.threads > 1 else None

    def _chunks(self, n):
        parts = min(self.threads, max(1, n // MIN_PER_THREAD))
        edges = np.linspace(0, n, parts + 1).astype(int)
        return list(zip(edges[:-1], edges[1:]))

    def _run(self, fn, n):
        chunks = self._chunks(n)
        if len(chunks) == 1 or self._pool is None:
            fn(*chunks[0])
        else:
            list(self._pool.map(lambda c: fn(*c), chunks))

    def enclose(self, lo, hi):
        """Enclosures of sup_theta G (+ margin) on the boxes [lo, hi] ((N, 6) arrays).

        Parameters
        ----------
        lo, hi : numpy.ndarray
            Corners of the boxes, (N, 6), float.

        Returns
        -------
        Iv
            Shape (N,).
        """
        lo, hi = np.ascontiguousarray(lo, float), np.ascontiguousarray(hi, float)
        n = len(lo)
        glo, ghi = np.empty(n), np.empty(n)
        p = ctypes.byref(self._p)

        def part(i, j):
            self._lib.qs_att_enclose(j - i, _ptr(lo[i:j]), _ptr(hi[i:j]), p, _ptr(glo[i:j]), _ptr(ghi[i:j]))
        if n:
            self._run(part, n)
        return Iv(glo, ghi)

    __call__ = enclose

    def split(self, lo, hi):
        """The side to bisect of each box (the "best" rule of :func:`quadsym_analysis.interval._split_axis`).

        Parameters
        ----------
        lo, hi : numpy.ndarray
            Corners of the boxes, (N, 6), float.

        Returns
        -------
        numpy.ndarray
            Side indices (N,), int.
        """
        lo, hi = np.ascontiguousarray(lo, float), np.ascontiguousarray(hi, float)
        n = len(lo)
        out = np.empty(n, dtype=np.intc)
        p = ctypes.byref(self._p)

        def part(i, j):
            self._lib.qs_att_split(j - i, _ptr(lo[i:j]), _ptr(hi[i:j]), p, _ptr(out[i:j], ctypes.c_int))
        if n:
            self._run(part, n)
        return out.astype(int)

    def close(self):
        """Stop the threads."""
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None
