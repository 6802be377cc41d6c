"""Statistics of a campaign: Wilson and Newcombe intervals, paired FT vs PD comparisons,
and the JSON summary :func:`summarize` of a :class:`quadsym.campaign.runner.CampaignResult`.
"""
import fractions
import math

import numpy as np

from . import kernel as campaign_kernel
from .outcomes import FAILURE_CLASSES
from .spec import spec_json, theta_c_json
from ..validation import ParameterError


def wilson(k, n, z=1.959963984540054):
    """Wilson score interval (95 %) for a binomial proportion k/n.

    Parameters
    ----------
    k : int
        Successes.
    n : int
        Trials (>= 0; n = 0 gives NaN bounds).
    z : float
        Standard-normal quantile of the confidence level (default: 95 %, two-sided).

    Returns
    -------
    (float, float)
        Lower and upper bound of the proportion, in [0, 1].
    """
    if n == 0:
        return (float("nan"), float("nan"))
    p = k / n
    den = 1 + z * z / n
    c = (p + z * z / (2 * n)) / den
    hw = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, c - hw), min(1.0, c + hw))


def newcombe_paired(a, b, c, d, z=1.959963984540054):
    """95 % CI of p1 - p2 for paired proportions (Newcombe 1998, method 10).

    a: both succeed, b: only 1, c: only 2, d: neither.

    Parameters
    ----------
    a, b, c, d : int
        Pair counts: both succeed, only the first, only the second, neither (a + b + c + d > 0).
    z : float
        Standard-normal quantile of the confidence level (default: 95 %, two-sided).

    Returns
    -------
    (float, float)
        Lower and upper bound of p1 - p2, in [-1, 1].
    """
    n = a + b + c + d
    p1, p2 = (a + b) / n, (a + c) / n
    l1, u1 = wilson(a + b, n, z)
    l2, u2 = wilson(a + c, n, z)
    denom = (a + b) * (c + d) * (a + c) * (b + d)
    phi = 0.0 if denom == 0 else (a * d - b * c) / math.sqrt(denom)
    if a * d - b * c > 0:
        phi = max(0.0, (a * d - b * c - n / 2) / math.sqrt(denom))
    dd = p1 - p2
    lo = dd - math.sqrt(max(0.0, (p1 - l1) ** 2 - 2 * phi * (p1 - l1) * (u2 - p2) + (u2 - p2) ** 2))
    hi = dd + math.sqrt(max(0.0, (p2 - l2) ** 2 - 2 * phi * (p2 - l2) * (u1 - p1) + (u1 - p1) ** 2))
    return (max(-1.0, lo), min(1.0, hi))


def _betacf(a, b, x):
    """Continued fraction of the regularized incomplete beta function (modified Lentz)."""
    tiny = 1e-300
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 400):
        m2 = 2 * m
        for aa in (m * (b - m) * x / ((qam + m2) * (a + m2)),
                   -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))):
            d = 1.0 + aa * d
            d = 1.0 / (d if abs(d) > tiny else tiny)
            c = 1.0 + aa / c
            c = c if abs(c) > tiny else tiny
            h *= d * c
        if abs(d * c - 1.0) < 1e-16:
            break
    return h


def betainc(a, b, x):
    """The regularized incomplete beta function I_x(a, b), a, b > 0, x in [0, 1].

    Parameters
    ----------
    a, b : float
        Shape parameters, > 0.
    x : float
        Point in [0, 1].

    Returns
    -------
    float
        I_x(a, b) (about 1e-15 absolute).
    """
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    lbt = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x)
    if x < (a + 1.0) / (a + b + 2.0):
        return math.exp(lbt) * _betacf(a, b, x) / a
    return 1.0 - math.exp(lbt) * _betacf(b, a, 1.0 - x) / b


def student_t_quantile(p, df):
    """The p quantile of Student's t with ``df`` degrees of freedom, p in (0.5, 1).

    Solves 1 - I_(df/(df + t^2))(df/2, 1/2) / 2 = p by bisection to the last bits (no
    scipy: a campaign's summary then loads no scipy.stats, 1.6 s of imports).

    Parameters
    ----------
    p : float
        Probability, in (0.5, 1) (0.975 for a two-sided 95 % interval).
    df : int or float
        Degrees of freedom, > 0.

    Returns
    -------
    float
        t_p, > 0.
    """
    if not (0.5 < p < 1.0 and df > 0):
        raise ParameterError(f"p = {p!r} must be in (0.5, 1) and df = {df!r} > 0")
    target = 2.0 * (1.0 - p)
    lo, hi = 0.0, 1.0
    while betainc(df / 2.0, 0.5, df / (df + hi * hi)) > target:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        if betainc(df / 2.0, 0.5, df / (df + mid * mid)) > target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def binomial_test_half(b, n):
    """Two-sided exact binomial test of b successes in n trials against p = 1/2 (McNemar).

    With p = 1/2 the distribution is symmetric, so the p-value is
    min(1, 2 P(X <= min(b, n - b))), computed in exact integer arithmetic.

    Parameters
    ----------
    b : int
        Successes, 0 <= b <= n.
    n : int
        Trials, >= 1.

    Returns
    -------
    float
        The p-value, in (0, 1].
    """
    m = min(b, n - b)
    if 2 * m == n:
        return 1.0
    tail = sum(math.comb(n, k) for k in range(m + 1))
    return min(1.0, float(fractions.Fraction(2 * tail, 2 ** n)))


def _mean_ci(x):
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return dict(n=0, mean=None, median=None, ci95=None)
    m = float(x.mean())
    if x.size > 1:
        hw = float(student_t_quantile(0.975, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size))
        ci = [m - hw, m + hw]
    else:
        ci = None
    return dict(n=int(x.size), mean=m, median=float(np.median(x)), ci95=ci)


def machine_json():
    """The machine the flights ran on, as far as it decides their last bits: architecture
    and the SIMD features of :data:`quadsym.simd.CPU_FLAGS` it has.  summary.json's floats
    are bit-identical on one machine (any worker count or backend) and agree to 1e-9
    relative across machines (docs/campaigns.md, "Determinism").

    Returns
    -------
    dict
        ``arch`` (str, :func:`platform.machine`) and ``cpu_features`` (sorted list of
        str, the CPU's flags among those of :data:`quadsym.simd.CPU_FLAGS`).
    """
    import platform
    from .. import simd
    known = set().union(*simd.CPU_FLAGS.values())
    return {"arch": platform.machine(), "cpu_features": sorted(simd.cpu_flags() & known)}


def summarize(result):
    """The JSON summary : per controller the success rate with its Wilson 95 % interval, failure counts and medians; with FT and PD the paired comparison (Newcombe interval, exact McNemar test).

    Parameters
    ----------
    result : CampaignResult
        What :func:`quadsym.campaign.runner.run_campaign` returned.

    Returns
    -------
    dict
        ``spec``, ``kernel``, ``backend``, ``wall_s`` (s), ``theta_c``, ``controllers``
        (per controller: counts, rates, medians and 90th percentiles with their unit in
        the key, ``_s``, ``_m``, ``_deg``) and, with FT and PD, ``paired``; JSON-ready.
    """
    spec, tab = result.spec, result.table
    out = {"spec": spec_json(spec), "kernel": campaign_kernel.resolve_kernel(spec.kernel),
           "backend": result.backend, "wall_s": result.wall, "machine": machine_json(),
           "theta_c": theta_c_json(spec), "controllers": {}}
    for c, t in tab.items():
        k = int(t["converged"].sum())
        cls = {f: int((t["failure"] == f).sum()) for f in FAILURE_CLASSES}
        med = lambda x: None if not np.isfinite(x).any() else float(np.nanmedian(x))
        pct = lambda x, q: None if not np.isfinite(x).any() else float(np.nanpercentile(x, q))
        out["controllers"][c] = {
            "n": spec.n, "converged": k, "success_rate": k / spec.n,
            "success_ci95": list(wilson(k, spec.n)), "failures": cls,
            "t_conv_median_s": med(t["t_conv"]), "t_conv_p90_s": pct(t["t_conv"], 90),
            "res_norm_median_m": med(t["res_norm"]), "res_norm_p90_m": pct(t["res_norm"], 90),
            "peak_tilt_median_deg": med(t["peak_tilt_deg"]),
            "left_a1_in_flight": int(np.sum(t["a1_exit_frac"] > 0)),
            "left_a1_in_flight_converged": int(np.sum((t["a1_exit_frac"] > 0) & t["converged"])),
            "peak_rotor_speed_max": float(np.nanmax(t["peak_rotor_speed"])) if np.isfinite(t["peak_rotor_speed"]).any() else None,
            "sat_frac_mean": float(np.nanmean(t["sat_frac"])) if np.isfinite(t["sat_frac"]).any() else None,
        }
    if "ft" in tab and "pd" in tab:
        f, p = tab["ft"]["converged"], tab["pd"]["converged"]
        a, b, c, d = (int(np.sum(f & p)), int(np.sum(f & ~p)), int(np.sum(~f & p)), int(np.sum(~f & ~p)))
        pval = binomial_test_half(b, b + c) if b + c > 0 else 1.0
        both = f & p
        out["paired"] = {
            "both_converged": a, "ft_only": b, "pd_only": c, "neither": d,
            "success_diff_ft_minus_pd": (a + b - a - c) / spec.n,
            "success_diff_ci95": list(newcombe_paired(a, b, c, d)),
            "mcnemar_exact_p": pval,
            "t_conv_diff_ft_minus_pd_s": _mean_ci((tab["ft"]["t_conv"] - tab["pd"]["t_conv"])[both]),
            "ft_faster_frac": float(np.mean(tab["ft"]["t_conv"][both] < tab["pd"]["t_conv"][both])) if a else None,
            "res_norm_diff_ft_minus_pd_m": _mean_ci((tab["ft"]["res_norm"] - tab["pd"]["res_norm"])[both]),
            "res_norm_ratio_ft_over_pd_median": (float(np.median(tab["ft"]["res_norm"][both] / np.maximum(tab["pd"]["res_norm"][both], 1e-300))) if a else None),
        }
    return out


