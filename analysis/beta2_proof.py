"""The smallest beta_2 the interval check proves, for given beta_1 and r: a rigorous bracket.

dV2/dt and the residuals of (48) and (52) are affine in beta_2 with slope ``-sum_j |xi_j|^(1+r_2) <= 0``
((*) of :mod:`quadsym_analysis.attitude_interval`).  So a proof at beta_2 holds for every
larger beta_2, and a certified counterexample at beta_2 for every smaller one.  The closed
form on e_v = 0 refutes dV2/dt for beta_2 < k and (48) for beta_2 < k + 1
(k = (2 - r_2) beta_1^(1/r_2) r_2 / 2, :mod:`quadsym_analysis.verdicts`), and (52) (on
e0 >= 0 too, where the paper's V2 is meant) for beta_2 < k + (r_2 / (2 rho))^((1+r_2)/2).

:func:`scan` starts there: it tries to prove each check at 3 (k or k + 1), then at 5 and 8
times it, until one is proved, and then steps down from the smallest proved beta_2 towards the largest
refuted one, each attempt an interval branch and bound
(:func:`~quadsym_analysis.attitude_interval.interval_check`) within what is left of the
check's budget of boxes (each step a quarter of the way down, :data:`STEP`).  An attempt
that runs out of time is "undecided" and ends the steps (the bracket is then wider than it
could be; more boxes narrow it).  The result names, per check, the
bracket [refuted below, proved from] and every attempt; ``smallest_passing`` is the larger
of the "proved from" values: at and above it dV2/dt < 0 and (48) are proved on the whole
state space and (52) where e0 >= 0.
"""
import time

from .verdicts import _attitude_coefficients
from quadsym.validation import ParameterError

#: What the scan brackets (each residual falls as beta_2 grows).
CHECKS = ("dV2", "eq48", "eq52_e0_nonneg")
#: Default budget of the scan, in boxes evaluated per check (deterministic: the same answer on
#: any machine; about 4 s per check on one core of the 2-core development machine).
SCAN_BOXES = 700_000
#: Wall-clock cap of each check, seconds (a safety net on a very slow machine: an attempt it
#: stops is "undecided", and only then can the answer depend on the machine).
SCAN_CAP_S = 120.0
#: Multiples of the closed-form bound tried first, in order, until one is proved.
FIRST_TRIES = (3.0, 5.0, 8.0)
#: Each step below the smallest proved beta_2 goes this fraction of the way to the refuted end
#: (proofs near the threshold cost most, so the steps are short).
STEP = 0.25
#: The steps stop when the bracket is narrower than this fraction of its upper end.
RESOLUTION = 0.02


def closed_form_bound(check, beta_1, r):
    """The beta_2 below which the closed form on e_v = 0 certifies a counterexample.

    Parameters
    ----------
    check : {"dV2", "eq48"}
        The inequality.
    beta_1 : float
        Gain beta_1 of (32), > 0.
    r : float
        Exponent r, in (-1/2, 0).

    Returns
    -------
    float
        k (dV2) or k + 1 (eq48), rounded down (every beta_2 below it is refuted).
    """
    k = _attitude_coefficients(beta_1, 1.0, r)["k"]
    if check == "eq52_e0_nonneg":        # the closed form of (52) at e = (1, 0, 0, 0)
        from .attitude_lyapunov import rho
        from .interval import Iv
        r2 = 1.0 + float(r)
        return float((k + Iv(r2 / (2.0 * rho(r))).abs_pow((1.0 + r2) / 2.0)).lo)
    return float(k.lo) + (1.0 if check == "eq48" else 0.0)


def scan(beta_1, r, boxes=SCAN_BOXES, threads=None, table_bits=12, progress=None, cap_s=SCAN_CAP_S):
    """Bracket the smallest beta_2 at which dV2/dt < 0, (48) and (52) on e0 >= 0 are proved (module docstring).

    Parameters
    ----------
    beta_1 : float
        Gain beta_1 of (32), > 0.
    r : float
        Exponent r, in (-1/2, 0).
    boxes : int
        Boxes each check may evaluate over all its attempts (>= 1).
    threads : int or None
        Threads of the compiled enclosure (None: every core).
    table_bits : int
        Tables of M with 2^table_bits + 1 nodes.
    progress : callable, optional
        Receives one line per attempt.
    cap_s : float
        Wall-clock cap of each check, seconds.

    Returns
    -------
    dict
        ``{check: {refuted_below, proved_from, attempts}}`` for dV2 and eq48, and
        ``smallest_passing`` (None if a check was never proved), ``boxes``, ``seconds``.

    Raises
    ------
    ValueError
        If beta_1, r or the budget are out of range.
    """
    from .attitude_interval import interval_check
    if not (int(boxes) >= 1):
        raise ParameterError(f"boxes = {boxes!r} must be an integer >= 1")
    if not -0.5 < float(r) < 0:
        raise ParameterError(f"r = {r!r} must be in (-1/2, 0): the finite-time exponents of Theorem 2")
    if not (float(beta_1) > 0):
        raise ParameterError(f"beta_1 = {beta_1!r} must be > 0")
    t0 = time.perf_counter()
    out = dict(beta_1=float(beta_1), r=float(r), boxes=int(boxes), table_bits=int(table_bits),
               statement="dV2/dt and the residuals of (48) and (52) fall as beta_2 grows, so a proof "
                         "at beta_2 holds above it and a counterexample below it")
    for check in CHECKS:
        tc = time.perf_counter()
        used = [0]
        low = closed_form_bound(check, beta_1, r)
        rec = dict(refuted_below=low, refuted_by="closed form on e_v = 0", proved_from=None, attempts=[])

        def attempt(b2):
            left, left_s = int(boxes) - used[0], cap_s - (time.perf_counter() - tc)
            if left < 1 or left_s <= 0:
                return None
            res = interval_check(beta_1, b2, r, check, budget_s=left_s, max_boxes=left,
                                 table_bits=table_bits, engine="c", threads=threads)
            used[0] += res["boxes_evaluated"]
            verdict = "proved" if res["proved"] else "refuted" if res["counterexample"] else "undecided"
            rec["attempts"].append(dict(beta_2=b2, verdict=verdict, coverage=res["coverage"],
                                        boxes=res["boxes_evaluated"], seconds=res["seconds"]))
            if progress is not None:
                progress(f"beta_2 scan: {check} at beta_2 = {b2:.4g}: {verdict} "
                         f"(coverage {res['coverage']:.4f}, {res['seconds']:.1f} s)")
            return verdict
        for m in FIRST_TRIES:
            v = attempt(m * low)
            if v == "proved":
                rec["proved_from"] = m * low
                break
            if v == "refuted":
                rec["refuted_below"], rec["refuted_by"] = m * low, "interval branch and bound"
            if v is None:
                break
        while rec["proved_from"] is not None and \
                rec["proved_from"] - rec["refuted_below"] > RESOLUTION * rec["proved_from"]:
            mid = rec["proved_from"] - STEP * (rec["proved_from"] - rec["refuted_below"])
            v = attempt(mid)
            if v == "proved":
                rec["proved_from"] = mid
            elif v == "refuted":
                rec["refuted_below"], rec["refuted_by"] = mid, "interval branch and bound"
            else:
                break
        rec["seconds"] = time.perf_counter() - tc
        out[check] = rec
    proved = [out[c]["proved_from"] for c in CHECKS]
    out["smallest_passing"] = None if None in proved else max(proved)
    out["seconds"] = time.perf_counter() - t0
    return out
