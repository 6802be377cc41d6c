"""Performance measures of a trajectory; "convergence time" as Table 1 uses it.

The paper does not define its convergence time.  Here: for each axis and each reference
segment, the first time after which ``|p_i - p_d,i|`` stays within ``band`` times the size
of that segment's step ``|p_d,i - p_i(start)|`` for the rest of the segment (``band`` = 0.02,
a 2 % settling time, by default; absolute instead with ``absolute=True``, in m).
"""
import numpy as np

from .defaults import RELATIVE_BAND


def settled_from(t, outside):
    """First sample time from which a signal stays settled: ``outside`` is False from there on.

    The one settling rule of the project: :func:`settling_time` applies it to
    ``abs(y - target) > tol``, the Lyapunov reports to ``V2 > threshold`` and the flip test
    to its position and angle tolerances.

    Parameters
    ----------
    t : array_like
        Sample times, s.
    outside : array_like of bool
        Per sample, whether the signal is outside its settled set.

    Returns
    -------
    float or None
        ``t[k]`` for the first k with ``outside[k:]`` all False, s (``t[0]`` if it is never
        outside); None if it is outside at the last sample (never settles).
    """
    above = np.nonzero(outside)[0]
    if above.size == 0:
        return float(t[0])
    k = above[-1] + 1
    return float(t[k]) if k < len(t) else None


def settling_time(t, y, target, band, t_start=None, t_end=None, absolute=False):
    """Settling time (s, from ``t_start``) of ``y`` to ``target`` within ``band``.

    Returns ``inf`` if the signal is outside the band at ``t_end`` (never settles),
    0 if it never leaves the band, and NaN for a relative band on a zero-size step
    (undefined: use ``absolute=True``).

    Parameters
    ----------
    t : array_like
        Sample times, s.
    y : array_like
        Signal samples (e.g. a position coordinate, m), one per time.
    target : float
        Value the signal settles to, in the unit of ``y``.
    band : float
        Tolerance (> 0): a fraction of the step size ``abs(target - y(t_start))``, or,
        with ``absolute=True``, an absolute tolerance in the unit of ``y``.
    t_start : float, optional
        Start of the window, s; default the first sample time.
    t_end : float, optional
        End of the window, s; default the last sample time.
    absolute : bool
        ``band`` is absolute instead of relative to the step.

    Returns
    -------
    float
        Settling time measured from ``t_start``, s (``inf``, 0 or NaN as above).
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    t_start = t[0] if t_start is None else t_start
    t_end = t[-1] if t_end is None else t_end
    if not band > 0:
        raise ValueError(f"band = {band!r} must be > 0")
    sel = (t >= t_start) & (t <= t_end)
    if not sel.any():
        raise ValueError(f"no samples in [{t_start}, {t_end}]")
    ts, ys = t[sel], y[sel]
    tol = band if absolute else band * abs(target - ys[0])
    if tol == 0:
        return float("nan")
    out = np.abs(ys - target) > tol
    if not out.any():
        return 0.0
    settled = settled_from(ts, out)
    return float("inf") if settled is None else float(settled - t_start)


def convergence_times(traj, band=RELATIVE_BAND, absolute=False):
    """Per reference segment, per axis settling times: list of dicts.

    Each dict: ``t_start``, ``t_end``, ``target`` (3,), ``times`` (3,) in s.

    Parameters
    ----------
    traj : quadsym.simulation.Trajectory
        A simulated run (its ``t`` in s, ``p`` and ``ref`` in m).
    band : float
        Settling band: a fraction of each segment's step (0.02 = 2 %), or in m with
        ``absolute=True``.
    absolute : bool
        ``band`` is an absolute tolerance in m.

    Returns
    -------
    list of dict
        One dict per reference segment: ``t_start``, ``t_end`` (s), ``target`` (3, m) and
        ``times`` (3, s; see :func:`settling_time`).
    """
    t, ref = traj.t, traj.ref
    change = np.nonzero(np.any(np.diff(ref, axis=0) != 0, axis=1))[0] + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [t.size]])
    out = []
    for a, b in zip(starts, ends):
        times = [settling_time(t[a:b], traj.p[a:b, i], ref[a, i], band, absolute=absolute)
                 for i in range(3)]
        out.append(dict(t_start=float(t[a]), t_end=float(t[b - 1]), target=ref[a].tolist(),
                        times=times))
    return out
