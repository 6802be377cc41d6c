"""Where an axis's ticks go and how they read: round steps (:func:`nice_ticks`), labels
that write each tick exactly (:func:`tick_labels`) and the room around data
(:func:`padded`).  Used by the charts of :mod:`quadsym.charts`; numbers only, no drawing.
"""
import math
from numbers import Integral

from . import validation as V
from .report import fmt

#: Tick steps, times a power of ten (matplotlib's ``MaxNLocator`` default steps).
STEPS = (1, 1.5, 2, 2.5, 3, 4, 5, 6, 8, 10)


def nice_ticks(lo, hi, intervals=4, integer=False):
    """Ticks at round values inside ``[lo, hi]``: at most ``intervals + 1`` of them.

    The step is the smallest of :data:`STEPS` times a power of ten (with ``integer``, the
    smallest such integer, at least 1) that cuts ``[lo, hi]`` into at most ``intervals``
    steps, as matplotlib's ``MaxNLocator(intervals)`` chooses it; the ticks are its
    multiples in ``[lo, hi]``.

    Parameters
    ----------
    lo, hi : float
        The axis's limits, finite, ``lo < hi``.
    intervals : int
        The most steps between ticks (default 4: at most 5 ticks).
    integer : bool
        Integer ticks only (counts).

    Returns
    -------
    list of float
        The ticks, increasing, every one in ``[lo, hi]``: at least 2, except with
        ``integer`` over a range shorter than 2 (then the integers in it, maybe none).

    Raises
    ------
    quadsym.validation.ParameterError
        If a limit is not finite, ``lo >= hi``, ``hi - lo`` is outside [1e-300, 1e300] or
        ``intervals`` is not an integer >= 1.
    """
    lo, hi = V.real("nice_ticks", "lo", lo), V.real("nice_ticks", "hi", hi)
    if not lo < hi:
        V.fail("nice_ticks", "hi", hi, f"must be > lo = {lo!r}")
    if isinstance(intervals, bool) or not isinstance(intervals, Integral) or intervals < 1:
        V.fail("nice_ticks", "intervals", intervals, "must be an integer >= 1")
    if not 1e-300 <= hi - lo <= 1e300:
        V.fail("nice_ticks", "hi", hi, f"minus lo = {lo!r} must be in [1e-300, 1e300] to be ticked")
    raw = (hi - lo) / intervals
    e = math.floor(math.log10(raw)) - 1
    # each step as (tenths of a STEPS value, power of ten): step = n * 10**e exactly, so
    # that a tick k * n / 10**-e is the float nearest to its decimal value (3.6, not
    # 3.6000000000000005)
    steps = [(int(round(10 * m)), e) for m in STEPS + (20,)]
    if integer:
        steps = [(n, e) for n, e in steps if e >= 0 or n % 10 ** -e == 0]
        steps = [(n * 10 ** e, 0) if e >= 0 else (n // 10 ** -e, 0) for n, e in steps]
        steps = [(n, e) for n, e in steps if n >= 1] or [(1, 0)]

    def value(k, n, e):
        return float(k * n * 10 ** e) if e >= 0 else k * n / 10 ** -e
    n, e = next(((n, e) for n, e in steps if value(1, n, e) >= raw * (1 - 1e-9)), steps[-1])
    step = value(1, n, e)
    k = math.ceil(lo / step - 1e-9)
    ticks = []
    while value(k, n, e) <= hi + 1e-9 * step:
        ticks.append(value(k, n, e) + 0.0)          # + 0.0: no -0.0
        k += 1
    return ticks


def tick_labels(values):
    """Tick labels that write each tick exactly, with the fewest digits.

    Parameters
    ----------
    values : sequence of float
        The ticks of one axis.

    Returns
    -------
    list of str
        One label per tick, the same number of decimals for all (the fewest, at most 12,
        with which every label reads back as its tick to 1e-6 of the ticks' span; a tick
        that close to 0 is ``0``): ``0.425``, ``0.450`` (not ``0.42``), ``150``; when
        the largest tick is below 1e-3 or from 1e6 on, the fewest significant figures
        instead (:func:`quadsym.report.fmt`: ``2.8e-5``, ``2.88e-5``).

    Raises
    ------
    quadsym.validation.ParameterError
        If a value is not a finite number.
    """
    values = [V.real("tick_labels", "values", v) for v in values]
    if not values:
        return []
    tol = 1e-6 * ((max(values) - min(values)) or max(abs(v) for v in values) or 1.0)
    values = [0.0 if abs(v) <= tol else v for v in values]
    big = max(abs(v) for v in values)
    fixed = big == 0 or 1e-3 <= big < 1e6
    for digits in range(13):
        labels = [f"{v:.{digits}f}" if fixed else fmt(v, digits + 1) for v in values]
        if all(abs(float(lab) - v) <= tol for lab, v in zip(labels, values)):
            break
    return labels


def padded(lo, hi, margin=0.05):
    """``(lo, hi)`` widened by ``margin`` of its span on each side (matplotlib's default
    margins); a single value gets +-5 % of itself, or +-0.5 if it is 0.

    Parameters
    ----------
    lo, hi : float
        The data's smallest and largest value, finite, ``lo <= hi``.
    margin : float
        Fraction of ``hi - lo`` added on each side (default 0.05).

    Returns
    -------
    (float, float)
        The limits of an axis that shows the data with that room.

    Raises
    ------
    quadsym.validation.ParameterError
        If a value is not finite or ``lo > hi``.
    """
    lo, hi = V.real("padded", "lo", lo), V.real("padded", "hi", hi)
    if hi < lo:
        V.fail("padded", "hi", hi, f"must be >= lo = {lo!r}")
    if hi == lo:
        d = 0.05 * abs(lo) or 0.5
        return lo - d, hi + d
    d = margin * (hi - lo)
    return lo - d, hi + d
