"""Outward-rounded interval arithmetic on numpy arrays, and a branch and bound that decides a sign.

:class:`Iv` holds arrays of closed intervals [lo, hi].  Every ``+``, ``-``, ``*``, ``1/x``, ``x^2`` and sqrt is
rounded outward with ``np.nextafter`` (IEEE 754 makes these operations correctly rounded, so
one ulp outward contains the exact result).  Powers ``|x|^k`` and ``sig^k(x) = sign(x)|x|^k`` use
libm's ``pow`` at the end points (they are monotone), widened by :data:`POW_REL` relative and
:data:`POW_ABS` absolute: glibc documents pow to <= 1 ulp, and the widening also covers the
rounding of a rational exponent such as 5/7 to a double for ``|ln x| < 400``; the test suite
checks pow against arb (python-flint).

:func:`branch_and_bound` proves that a function is < 0 on a union of boxes, or finds a point
where it is > 0, from any interval enclosure of it (used by
:mod:`quadsym_analysis.attitude_interval`; tested on a quadratic V of a linear system).
"""
import time

import numpy as np

#: Relative and absolute widening of every libm power (see the module docstring).
POW_REL, POW_ABS = 1e-13, 1e-100
_DN, _UP = -np.inf, np.inf


class Iv:
    """Arrays of closed intervals [lo, hi], every operation rounded outward.

    Parameters
    ----------
    lo : array_like
        Lower end points (units of the enclosed quantity).
    hi : array_like or None
        Upper end points, same shape as ``lo``; None makes point intervals [lo, lo].
    """

    __slots__ = ("lo", "hi")

    def __init__(self, lo, hi=None):
        self.lo = np.asarray(lo, float)
        self.hi = self.lo if hi is None else np.asarray(hi, float)

    @staticmethod
    def out(lo, hi):
        """The interval [lo, hi] rounded outward by one ulp at each end.

        Parameters
        ----------
        lo, hi : numpy.ndarray
            End points computed in floating point (units of the enclosed quantity).

        Returns
        -------
        Iv
            [lo, hi] widened by one ulp on each side.
        """
        return Iv(np.nextafter(lo, _DN), np.nextafter(hi, _UP))

    def __getitem__(self, k):
        return Iv(self.lo[k], self.hi[k])

    def __add__(self, o):
        o = _iv(o)
        return Iv.out(self.lo + o.lo, self.hi + o.hi)

    __radd__ = __add__

    def __neg__(self):
        return Iv(-self.hi, -self.lo)

    def __sub__(self, o):
        return self + (-_iv(o))

    def __rsub__(self, o):
        return _iv(o) + (-self)

    def __mul__(self, o):
        o = _iv(o)
        p = np.stack([self.lo * o.lo, self.lo * o.hi, self.hi * o.lo, self.hi * o.hi])
        return Iv.out(p.min(0), p.max(0))

    __rmul__ = __mul__

    def recip_positive(self):
        """1/x for intervals in (0, inf), rounded outward.

        Returns
        -------
        Iv
            Enclosure of 1/x.

        Raises
        ------
        ValueError
            If an interval does not lie in (0, inf).
        """
        if np.any(self.lo <= 0):
            raise ValueError("recip_positive: the interval must lie in (0, inf)")
        return Iv.out(1.0 / self.hi, 1.0 / self.lo)

    def mag(self):
        """``max |x|`` (exact).

        Returns
        -------
        numpy.ndarray
            ``max |x|`` of each interval.
        """
        return np.maximum(np.abs(self.lo), np.abs(self.hi))

    def mig(self):
        """``min |x|`` (exact; 0 if the interval contains 0).

        Returns
        -------
        numpy.ndarray
            ``min |x|`` of each interval.
        """
        return np.where((self.lo <= 0) & (self.hi >= 0), 0.0, np.minimum(np.abs(self.lo), np.abs(self.hi)))

    def sqr(self):
        """x^2, rounded outward (its lower end from ``min |x|``).

        Returns
        -------
        Iv
            Enclosure of x^2.
        """
        return Iv(np.maximum(np.nextafter(self.mig() ** 2, _DN), 0.0), np.nextafter(self.mag() ** 2, _UP))

    def sqrt(self):
        """sqrt(x) for intervals in [0, inf), rounded outward.

        Returns
        -------
        Iv
            Enclosure of sqrt(x).

        Raises
        ------
        ValueError
            If an interval reaches below 0.
        """
        if np.any(self.lo < 0):
            raise ValueError("sqrt: the interval must lie in [0, inf)")
        return Iv.out(np.sqrt(self.lo), np.sqrt(self.hi))

    def abs_pow(self, k):
        """``|x|^k`` for a fixed k > 0 (increasing in ``|x|``).

        Parameters
        ----------
        k : float
            Exponent, > 0 (dimensionless).

        Returns
        -------
        Iv
            Enclosure of ``|x|^k``, widened by :data:`POW_REL` and :data:`POW_ABS`.
        """
        return _pow_out(self.mig(), self.mag(), k)

    def sig_pow(self, k):
        """``sig^k(x) = sign(x) |x|^k``, k > 0 (odd and increasing).

        Parameters
        ----------
        k : float
            Exponent, > 0 (dimensionless).

        Returns
        -------
        Iv
            Enclosure of sig^k(x), widened by :data:`POW_REL` and :data:`POW_ABS`.
        """
        L, H = np.abs(self.lo), np.abs(self.hi)
        pl, ph = _pow_out(L, L, k), _pow_out(H, H, k)
        return Iv(np.where(self.lo >= 0, pl.lo, -pl.hi), np.where(self.hi >= 0, ph.hi, -ph.lo))

    def nonneg(self):
        """The same interval with lo clamped at 0: only for quantities known to be >= 0.

        Returns
        -------
        Iv
            [max(lo, 0), hi].
        """
        return Iv(np.maximum(self.lo, 0.0), self.hi)

    def pos(self):
        """max(x, 0).

        Returns
        -------
        Iv
            Enclosure of max(x, 0).
        """
        return Iv(np.maximum(self.lo, 0.0), np.maximum(self.hi, 0.0))


def check_boxes(lo, hi, ncols=None):
    """(lo, hi) as 2-d float arrays; ValueError naming the rule if a box is empty, NaN or infinite.

    Parameters
    ----------
    lo, hi : array_like
        Lower and upper corners of the boxes, (N, d) or (d,) (units of the coordinates).
    ncols : int or None
        Required number of coordinates d; None accepts any.

    Returns
    -------
    tuple of numpy.ndarray
        (lo, hi) as (N, d) float arrays.

    Raises
    ------
    ValueError
        If the shapes differ, a bound is not finite, or lo > hi somewhere.
    """
    lo, hi = np.atleast_2d(np.asarray(lo, float)), np.atleast_2d(np.asarray(hi, float))
    if lo.shape != hi.shape or (ncols is not None and lo.shape[1] != ncols):
        raise ValueError(f"lo, hi of shapes {lo.shape}, {hi.shape} must be equal (N, {ncols or 'd'}) arrays")
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ValueError("lo, hi must be finite (a box with NaN or Inf bounds)")
    if np.any(lo > hi):
        i = int(np.nonzero(np.any(lo > hi, axis=1))[0][0])
        raise ValueError(f"box {i}: lo = {lo[i].tolist()} must be <= hi = {hi[i].tolist()}")
    return lo, hi


def _iv(x):
    return x if isinstance(x, Iv) else Iv(x)


def _pow_out(lo, hi, k):
    """[lo^k, hi^k] for 0 <= lo <= hi, widened (libm pow; see POW_REL)."""
    with np.errstate(divide="ignore"):
        pl, ph = np.power(lo, k), np.power(hi, k)
    return Iv(np.maximum(pl * (1 - POW_REL) - POW_ABS, 0.0), ph * (1 + POW_REL) + POW_ABS)


# ---- branch and bound -------------------------------------------------------------------

def _split_axis(enclose, l, h, split):
    """The side of each box to bisect: the widest, or (``"best"``) the side whose collapse to its
    midpoint lowers the upper bound most (the side the enclosure's overestimation comes from),
    among the sides at least 1/64 of the widest (so that no side is split without end)."""
    w = h - l
    if split == "widest":
        return np.argmax(w, axis=1)
    score = np.full(w.shape, np.inf)
    wide = w >= w.max(axis=1, keepdims=True) / 64
    for i in range(w.shape[1]):
        live = wide[:, i] & (w[:, i] > 0)
        if live.any():
            li, hi_ = l[live].copy(), h[live].copy()
            li[:, i] = hi_[:, i] = 0.5 * (l[live, i] + h[live, i])
            g = enclose(li, hi_).hi
            score[live, i] = np.where(np.isfinite(g), g, np.inf)
    k = np.argmin(score, axis=1)
    none = ~np.isfinite(score.min(axis=1))
    return np.where(none, np.argmax(w, axis=1), k)


def _progress_line(st, total, stack, seconds):
    return (f"interval check: {st['boxes_evaluated']} boxes, {st['boxes_proved']} proved, "
            f"coverage {st['proved_measure'] / total:.6f}, queue {sum(len(s[0]) for s in stack)}, "
            f"{seconds:.0f} s")


def branch_and_bound(enclose, lo, hi, budget_s=60.0, max_boxes=10 ** 7, max_depth=60, batch=8192,
                     stop_on_counterexample=True, progress=None, split="best", split_fn=None):
    """Decide the sign of a function on boxes: prove ``upper < 0`` or find a point with ``lower > 0``.

    ``enclose(lo, hi)`` returns an :class:`Iv` enclosing the function on each box (rows of
    (N, d) arrays).  A box is proved when its upper bound is < 0; a counterexample when the
    lower bound at its centre is > 0 (the search stops there if ``stop_on_counterexample``);
    otherwise it is bisected along the side :func:`_split_axis` picks (``split``), up to
    ``max_depth`` bisections, until the queue is empty, ``budget_s`` seconds or ``max_boxes``
    evaluated boxes.  Boxes are taken in batches of ``batch`` (numpy-vectorised), newest first.
    Non-finite bounds never prove a box.  ``proved`` in the result is True only if every box
    was decided, with no counterexample and no non-finite enclosure on the way; ``coverage``
    is the proved fraction of the roots' measure (product of the non-zero side lengths).
    ``progress`` (callable) receives a line about every 2 s.

    Parameters
    ----------
    enclose : callable
        ``enclose(lo, hi) -> Iv`` of shape (N,): an enclosure of the function on each box.
    lo, hi : array_like
        Corners of the root boxes, (N, d).
    budget_s : float
        Wall-clock budget (s).
    max_boxes : int
        Budget in evaluated boxes.
    max_depth : int
        Bisections of a root box after which a box is given up (undecided).
    batch : int
        Boxes per call of ``enclose``.
    stop_on_counterexample : bool
        Stop at the first box whose centre has a lower bound > 0.
    progress : callable or None
        Receives a progress line (str) about every 2 s, and a final one.
    split : {"best", "widest"}
        Rule choosing the side to bisect (:func:`_split_axis`).
    split_fn : callable or None
        ``split_fn(lo, hi) -> sides`` used instead of :func:`_split_axis` (a compiled
        version of the same rule, :mod:`quadsym_analysis.attitude_interval_c`).

    Returns
    -------
    dict
        Counters (``boxes_evaluated``, ``boxes_proved``, ``boxes_undecided``, ...),
        ``coverage``, ``proved``, ``counterexamples`` (points and lower bounds),
        ``certified_sup``, ``max_centre_value``, the undecided hull and ``seconds``.

    Raises
    ------
    ValueError
        If the boxes are invalid (:func:`check_boxes`) or ``split`` is unknown.
    """
    t0 = time.perf_counter()
    lo, hi = check_boxes(lo, hi)
    if split not in ("best", "widest"):
        raise ValueError(f"split = {split!r} must be 'best' or 'widest'")

    def measure(l, h):          # the fixed coordinate of a face has width 0
        return np.prod(np.where(h > l, h - l, 1.0), axis=1)

    total = float(measure(lo, hi).sum())
    stack = [(lo, hi, np.zeros(len(lo), int))]
    st = dict(boxes_evaluated=0, boxes_proved=0, proved_measure=0.0, max_depth=0, non_finite=0,
              counterexamples=[], max_centre_value=-np.inf, certified_sup=-np.inf, at_max_depth=0)
    given_up = []
    last = t0
    while stack:
        if time.perf_counter() - t0 > budget_s or st["boxes_evaluated"] >= max_boxes:
            break
        l, h, d = stack.pop()
        if len(l) > batch:
            stack.append((l[batch:], h[batch:], d[batch:]))
            l, h, d = l[:batch], h[:batch], d[:batch]
        g = enclose(l, h)
        st["boxes_evaluated"] += len(l)
        st["max_depth"] = max(st["max_depth"], int(d.max()))
        finite = np.isfinite(g.hi) & np.isfinite(g.lo)
        st["non_finite"] += int((~finite).sum())
        ok = finite & (g.hi < 0)
        st["boxes_proved"] += int(ok.sum())
        st["proved_measure"] += float(measure(l[ok], h[ok]).sum())
        if ok.any():
            st["certified_sup"] = max(st["certified_sup"], float(g.hi[ok].max()))
        rest = ~ok
        l, h, d = l[rest], h[rest], d[rest]
        if len(l):
            c = 0.5 * (l + h)
            gc = enclose(c, c)
            bad = np.isfinite(gc.lo) & (gc.lo > 0)
            fin = np.isfinite(gc.hi)
            if fin.any():
                st["max_centre_value"] = max(st["max_centre_value"], float(gc.hi[fin].max()))
            for i in np.nonzero(bad)[0][:5]:
                st["counterexamples"].append(dict(point=c[i].tolist(), lower_bound=float(gc.lo[i]),
                                                  depth=int(d[i])))
            if bad.any() and stop_on_counterexample:
                given_up.append((l, h))
                break
            deep = d >= max_depth
            st["at_max_depth"] += int(deep.sum())
            if deep.any():
                given_up.append((l[deep], h[deep]))
            l, h, d = l[~deep], h[~deep], d[~deep]
            if len(l):
                k = split_fn(l, h) if split_fn is not None else _split_axis(enclose, l, h, split)
                mid = 0.5 * (l[np.arange(len(l)), k] + h[np.arange(len(l)), k])
                h1, l2 = h.copy(), l.copy()
                h1[np.arange(len(l)), k] = mid
                l2[np.arange(len(l)), k] = mid
                stack.append((np.vstack([l, l2]), np.vstack([h1, h]), np.concatenate([d, d]) + 1))
        if progress is not None and time.perf_counter() - last > 2.0:
            last = time.perf_counter()
            progress(_progress_line(st, total, stack, last - t0))
    if progress is not None:                        # the final line
        progress(_progress_line(st, total, stack, time.perf_counter() - t0))
    left = given_up + [(s[0], s[1]) for s in stack]
    undecided = sum(len(g[0]) for g in left)
    if left:
        ul, uh = np.vstack([g[0] for g in left]), np.vstack([g[1] for g in left])
        st["undecided_hull"] = dict(lo=ul.min(0).tolist(), hi=uh.max(0).tolist())
        st["undecided_sample"] = [dict(lo=l.tolist(), hi=h.tolist()) for l, h in zip(ul[:20], uh[:20])]
    st.update(boxes_undecided=int(undecided), total_measure=total,
              coverage=st["proved_measure"] / total if total else 0.0,
              proved=bool(undecided == 0 and not st["counterexamples"] and st["non_finite"] == 0),
              seconds=time.perf_counter() - t0)
    for key in ("max_centre_value", "certified_sup"):
        if not np.isfinite(st[key]):
            st[key] = None
    return st
