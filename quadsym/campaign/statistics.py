"""Statistics of a campaign: Wilson and Newcombe intervals, paired FT vs PD comparisons,
and the JSON summary :func:`summarize` of a :class:`quadsym.campaign.runner.CampaignResult`.
"""
import math

import numpy as np

from . import kernel as campaign_kernel
from .outcomes import FAILURE_CLASSES
from .spec import spec_json, theta_c_json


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


def _mean_ci(x):
    from scipy import stats
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return dict(n=0, mean=None, median=None, ci95=None)
    m = float(x.mean())
    if x.size > 1:
        hw = float(stats.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size))
        ci = [m - hw, m + hw]
    else:
        ci = None
    return dict(n=int(x.size), mean=m, median=float(np.median(x)), ci95=ci)


def machine_json():
    """The machine the flights ran on, as far as it decides their last bits: architecture
    and the SIMD features of :data:`quadsym.simd.CPU_FLAGS` it has.  summary.json's floats
    are bit-identical on one machine (any worker count or backend) and agree to 1e-9
    relative across machines (docs/campaigns.md, "Determinism")."""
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
    from scipy import stats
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
        pval = float(stats.binomtest(b, b + c, 0.5).pvalue) if b + c > 0 else 1.0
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


