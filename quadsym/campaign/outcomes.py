"""Outcomes of a campaign's flights: whether each converged and, if not, its failure class.

Criteria (all on the true state at the samples t_k = k h, k = 0 .. n-1; the thresholds
are :class:`quadsym.campaign.spec.Criteria`):

* **converged**: not frozen, and every axis error ``|p_i - p_d,i|`` stays <= ``band`` from
  its convergence time t_conv,i on, with t_conv,i <= T - ``hold``  (T = n h).
  t_conv,i = (last sample with ``|e_i|`` > band) + h, or 0 if never outside.
* **failure class** of a run that did not converge, the first that applies:
  ``numerical`` (a non-finite state or command, or the batch raised), ``diverged``
  (``|p - p_d|_inf`` > ``div_pos`` or ``|Omega|_inf`` > ``div_rate``), ``attitude`` (outside
  Assumption 1 at a sample of the final ``window`` -- ``|phi|``, ``|theta| < pi/2`` is
  R33 = cos(phi) cos(theta) > 0, i.e. tilt < 90 deg -- or never inside it), ``saturated``
  (a rotor command was clipped in at least ``sat_frac`` of the samples), else
  ``not_converged`` (none of the above: slow, or a steady offset larger than the band).
  Excursions that were recovered from are reported, not classified: ``beyond_a1_frac``
  (time outside Assumption 1, a start upside down included) and ``a1_exit_frac`` (time
  outside it after having been inside: a flip in flight).
  A converged run has class ``none``.

Every column is computed run by run, so a batch's outcomes are those of the whole table.
"""
import numpy as np

from . import vectors

FAILURE_CLASSES = ("none", "numerical", "diverged", "attitude", "saturated", "not_converged")

#: Per-run outcome columns (per controller) of the table.
OUTCOME_NAMES = ("converged", "failure", "t_conv_x", "t_conv_y", "t_conv_z", "t_conv",
                 "peak_tilt_deg", "beyond_a1_frac", "a1_exit_frac", "peak_rotor_speed", "sat_frac",
                 "res_x", "res_y", "res_z", "res_norm", "peak_rate", "t_stop", "error")


def classify(spec, acc, errors):
    """Outcome columns (dict of arrays) from the final accumulators ``acc`` (n, NACC) of n runs and their error messages (n,).

    Parameters
    ----------
    spec : CampaignSpec
        The campaign (its period h in s, number of samples and :class:`Criteria`).
    acc : numpy.ndarray, shape (n, NACC)
        Final accumulators (:data:`quadsym.campaign.vectors.ACC_NAMES`); NaN rows for runs
        that could not be flown.
    errors : array_like of str, shape (n,)
        One-line error message per run, ``""`` when it flew.

    Returns
    -------
    dict of str to numpy.ndarray
        The columns of :data:`OUTCOME_NAMES` (times in s, tilt in deg, rotor speed and
        body rate in rad/s, residuals in m, fractions dimensionless; NaN where not
        defined) plus ``final_pos`` (n, 3) in m.
    """
    I = vectors.acc_index
    h, n, T = spec.h, spec.n_samples, spec.n_samples * spec.h
    crit = spec.criteria
    stop = acc[:, I("stop")]
    cause = acc[:, I("cause")]
    t_stop = acc[:, I("t_stop")]
    broken = ~np.all(np.isfinite(acc[:, I("stop"):]), axis=1) | (np.asarray(errors) != "")
    flown = np.where(stop > 0, np.round(t_stop / h), n)
    flown = np.where(flown > 0, flown, 1)
    t_conv = {}
    for a in "xyz":
        t_out = acc[:, I(f"t_out_{a}")]
        t_conv[a] = np.where(t_out >= 0, t_out + h, 0.0)
    t_max = np.maximum.reduce([t_conv[a] for a in "xyz"])
    converged = (~broken) & (stop == 0) & (t_max <= T - crit.hold + 1e-9 * h)
    sat_frac = acc[:, I("n_sat")] / flown
    a1 = acc[:, I("n_beyond_a1")]
    a1_end = (acc[:, I("n_a1_window")] > 0) | (acc[:, I("a1_entered")] == 0)
    fail = np.full(acc.shape[0], "not_converged", dtype=object)
    fail[sat_frac >= crit.sat_frac] = "saturated"
    fail[a1_end] = "attitude"
    fail[(stop > 0) & (cause == 2)] = "diverged"
    fail[broken | ((stop > 0) & (cause == 1))] = "numerical"
    fail[converged] = "none"
    nanc = lambda x: np.where(converged, x, np.nan)
    xf = acc[:, 0:3]
    out = {
        "converged": converged,
        "failure": fail,
        "t_conv_x": nanc(t_conv["x"]), "t_conv_y": nanc(t_conv["y"]), "t_conv_z": nanc(t_conv["z"]),
        "t_conv": nanc(t_max),
        "peak_tilt_deg": np.degrees(np.arccos(np.clip(acc[:, I("min_r33")], -1, 1))),
        "beyond_a1_frac": a1 / flown,
        "a1_exit_frac": acc[:, I("n_a1_exits")] / flown,
        "peak_rotor_speed": acc[:, I("peak_w")],
        "sat_frac": sat_frac,
        "res_x": acc[:, I("res_x")], "res_y": acc[:, I("res_y")], "res_z": acc[:, I("res_z")],
        "res_norm": acc[:, I("res_norm")],
        "peak_rate": acc[:, I("peak_rate")],
        "final_pos": xf,
        "t_stop": np.where(stop > 0, t_stop, np.nan),
        "error": np.asarray(errors, dtype=object),
    }
    for k in ("res_x", "res_y", "res_z", "res_norm"):
        out[k] = np.where((stop > 0) | broken, np.nan, out[k])
    return out


