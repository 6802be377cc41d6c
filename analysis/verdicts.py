"""One verdict per inequality of Theorems 1 and 2: proved, refuted, not refuted or undecided.

The sampled and optimised checks of :mod:`quadsym_analysis.lyapunov` find where an
inequality fails, but a sample is not a proof either way.  This module turns them into
verdicts a CI job can act on:

* **proved** -- a rigorous enclosure shows the inequality on the stated domain (the
  interval branch and bound of :mod:`quadsym_analysis.attitude_interval`, on the whole
  state space by homogeneity);
* **refuted** -- a certified counterexample: a state at which outward-rounded interval
  arithmetic (:class:`quadsym_analysis.interval.Iv`) shows the residual is > 0.  Two
  certifiers: the closed form on e_v = 0 (:func:`closed_form_witness`), and the interval
  branch and bound's counterexample box;
* **not refuted** -- no counterexample in the samples of every domain and the optimiser's
  searches, and no proof;
* **undecided** -- the rigorous check ran out of its budget (its covered fraction is
  given), or the samples found violations that no certifier confirms.

The closed form on e_v = 0.  With e_v = 0 (e0 = +-1) the error f* of (36) is 0, so
a = 0, xi = sig^(1/r_2)(Omega_e), the integral of (39) is ``W_j = (r_2/2) |Omega_e,j|^(2/r_2)``
and M(0, b) = r_2 b in :mod:`quadsym_analysis.attitude_interval`'s (*).  With
q = (1 + r_2)/r_2, ``S = sum_j |Omega_e,j|^q``, c = beta_1^(1/r_2), p = 2 - r_2 and
k = p c r_2 / 2::

    dV2/dt = S (e0 k - beta_2),           V2 = (e0 - 1)^2 + (r_2/2) sum_j |Omega_e,j|^(2/r_2),
    (48): S (1 + e0 k - beta_2),          (52) at Omega_e = (w, 0, 0), e0 = 1:
                                          w^q (k - beta_2 + (r_2 / (2 rho))^((1+r_2)/2)),
    (51) at Omega_e = 0, e0 = -1: V2 - rho (...) = 4.

So on e_v = 0, e0 = 1 the attitude loop's dV2/dt < 0 needs beta_2 > k: the paper's
beta_1 = 6, beta_2 = 5, r = -2/7 give k = 5.64 > 5, and dV2/dt, (48) and (52) fail at
every state (e0, e_v, Omega_e) = (1, 0, Omega_e != 0).  The coefficients are evaluated
in :class:`Iv` arithmetic, so the sign of the residual at the witness is certain.

:func:`decide` is the generic rule (the same for the paper's inequalities and for a toy
linear system in the tests); :func:`verdicts` applies it to a ``lyapunov.json`` result.
"""
import time

from quadsym.validation import ParameterError

#: The four verdicts, in the order of their strength.
VERDICTS = ("proved", "refuted", "not refuted", "undecided")
#: Exit codes of ``quadsym lyapunov``: nothing refuted; something refuted.  ``--require
#: proved`` also gives EXIT_REFUTED for "not refuted" and "undecided".  Usage errors are 2.
EXIT_OK, EXIT_REFUTED = 0, 1
#: What ``--require`` accepts: at least "not refuted" everywhere (the default), or "proved".
REQUIREMENTS = ("not-refuted", "proved")
#: The inequalities that get a verdict (position ones per axis), in report order.
VERDICT_NAMES = tuple(f"{n}_{a}" for n in ("eq18", "eq20") for a in "xyz") + (
    "eq37", "dV2", "eq48", "eq51", "eq51_e0_nonneg", "eq52", "eq52_e0_nonneg")
#: Default wall-clock budget of each rigorous interval check in the verdicts, seconds.
INTERVAL_BUDGET_S = 10.0
#: The checks whose residual has an interval enclosure on the homogeneous sphere (the home of
#: :data:`quadsym_analysis.attitude_interval.CHECKS` and of ``--interval-check``'s choices).
INTERVAL_CHECKS = ("dV2", "eq48", "eq52_e0_nonneg")
#: Why an inequality has no rigorous check on its whole domain (it gets "not refuted" at
#: best there); (18), (20), (37) and (51) on e0 >= 0 are proved in closed form
#: (:func:`static_proof`).
NO_ENCLOSURE = {
    "eq51": "(51) fails at e0 = -1 whatever the gains; on e0 >= 0 it is proved",
    "eq52": "(52) fails at e0 = -1 with the paper's V2 (the proof needs e0 >= 0); on e0 >= 0 "
            "the interval check encloses it (eq52_e0_nonneg)",
}


def decide(name, samples, witness=None, enclosure=None, budget_s=INTERVAL_BUDGET_S, domain="", proof=None):
    """The verdict of one inequality from its evidence.

    Parameters
    ----------
    name : str
        The inequality (e.g. ``"dV2"``).
    samples : dict
        ``{domain: summary}`` of the sampled and optimised checks, each with ``points``,
        ``holds_fraction``, ``violations`` and ``worst`` (:func:`quadsym_analysis.
        lyapunov_checks.summarise`).
    witness : dict, optional
        A certified counterexample (``certified`` True, ``state``, ``value`` [lo, hi]).
    enclosure : callable, optional
        ``enclosure(budget_s) -> dict`` of a rigorous check (``proved``, ``coverage``,
        ``counterexample``, ``seconds``), run when no witness refutes first.
    budget_s : float
        Its wall-clock budget, seconds (0: not run).
    domain : str
        The domain the verdict is about, in words.
    proof : dict, optional
        A proof already made (``proved`` True, ``method``, ``domain``): the closed form of
        (37), the per-axis bound of (51) on e0 >= 0 (:func:`static_proof`).

    Returns
    -------
    dict
        ``verdict`` (one of :data:`VERDICTS`), ``method``, ``domain``, ``samples`` (per
        domain: count, fraction that holds, worst value), ``worst``, ``witness``,
        ``coverage`` and ``seconds``.
    """
    t0 = time.perf_counter()
    per = {k: dict(count=int(v["points"]), holds_fraction=v["holds_fraction"],
                   violations=int(v.get("violations", 0)),
                   worst=None if not v.get("worst") else v["worst"]["value"])
           for k, v in samples.items() if v}
    worst = max((v for v in samples.values() if v and v.get("worst")),
                key=lambda v: v["worst"]["value"], default=None)
    violated = sum(v["violations"] for v in per.values())
    out = dict(name=name, domain=domain, samples=per,
               worst=None if worst is None else worst["worst"], witness=None, coverage=None)
    if witness is not None and witness.get("certified"):
        out.update(verdict="refuted", method=witness["method"], witness=witness)
    elif proof is not None and proof.get("proved"):
        out.update(verdict="proved", method=proof["method"], domain=proof.get("domain", domain),
                   coverage=1.0)
    elif enclosure is not None and budget_s > 0:
        res = enclosure(budget_s)
        out["coverage"] = res.get("coverage")
        if res.get("proved"):
            out.update(verdict="proved", method=res["method"], domain=res.get("domain", domain))
        elif res.get("counterexample"):
            out.update(verdict="refuted", method=res["method"], witness=res["counterexample"])
        else:
            out.update(verdict="undecided", method=res["method"],
                       reason=res.get("reason") or f"the rigorous check covered "
                       f"{res.get('coverage') or 0:.4f} of its domain in "
                       f"{res.get('seconds', budget_s):.3g} s")
    elif violated:
        out.update(verdict="undecided", method="samples and IPOPT",
                   reason=f"{violated} sampled or optimised states violate it, none certified")
    else:
        out.update(verdict="not refuted", method="samples and IPOPT",
                   reason="no counterexample in "
                          + ", ".join(f"{v['count']} {k}" for k, v in per.items()))
    if out["verdict"] in ("not refuted", "undecided") and name.split("_")[0] in NO_ENCLOSURE \
            and enclosure is None and proof is None:
        out["no_enclosure"] = NO_ENCLOSURE[name.split("_")[0]]
    out["seconds"] = time.perf_counter() - t0
    return out


def static_proof(name, gains):
    """A proof of (18), (20), (37) or (51) on e0 >= 0 that needs no search, or None.

    (18): V = K_p int_0^e sat_alpha1 + de^2/2 > 0 off the origin when K_p > 0 (the integral is
    ``|e|^(1+a)/(1+a)`` or ``1/(1+a) + |e| - 1``, both > 0 for e != 0).  (20): (16) gives
    d^2e/dt^2 = -K_p sat_alpha1(e) - K_d sat_alpha2(de), so dV/dt = -K_d de sat_alpha2(de) <= 0
    when K_d >= 0 (sat is odd and keeps the sign; the AD of the simulator's (16) matches this
    to rounding, the ``eq20_identity`` check).  (37): along (30) dV1/dt = e_v.Omega_e
    (``V1 = (e0 - 1)^2 + |e_v|^2``, any e) and ``e_v.f* = -beta_1 sum |e_j|^(1+r_2)``, so its residual
    is identically 0.  (51) on e0 >= 0: per axis W <= 2 xi^2
    (:func:`quadsym_analysis.attitude_region.prove_eq51_hemisphere`; W = xi^2 / 2 when r = 0).

    Parameters
    ----------
    name : str
        The inequality (``eq18``, ``eq20``, ``eq37``, ``eq51_e0_nonneg``; others give None).
    gains : dict
        The run's gains (``K_p``, ``K_d`` per axis, ``r``).

    Returns
    -------
    dict or None
        ``proved``, ``method``, ``domain``.
    """
    r = gains["r"]
    if name == "eq18" and min(gains["K_p"]) > 0:
        return dict(proved=True, domain="every (e, de) of the axis (the whole plane)",
                    method="closed form: K_p int_0^e sat_alpha1(s) ds > 0 for e != 0 and de^2/2 >= 0")
    if name == "eq20" and min(gains["K_d"]) >= 0:
        return dict(proved=True, domain="every (e, de) of the axis (the whole plane)",
                    method="closed form: (16) in (17) gives dV/dt = -K_d de sat_alpha2(de) <= 0 "
                           "(the identity (20); the AD of the simulator's law matches it, eq20_identity)")
    if name == "eq37":
        return dict(proved=True, domain="every state (an identity)",
                    method="closed form: dV1/dt = e_v.Omega_e along (30) and e_v.f* = -beta_1 "
                           "sum|e_j|^(1+r_2), so (37) holds with equality")
    if name == "eq51_e0_nonneg":
        if float(r) == 0.0:
            return dict(proved=True, domain="every state with e0 >= 0",
                        method="closed form: r = 0 gives W = xi^2 / 2 <= 2 xi^2, V1 <= 2|e_v|^2 on e0 >= 0")
        if -0.5 < float(r) < 0:
            from importlib.util import find_spec
            if find_spec("flint") is None:
                return None
            from .attitude_region import prove_eq51_hemisphere
            return prove_eq51_hemisphere(r)
    return None


def _attitude_coefficients(beta_1, beta_2, r):
    """k = p c r_2 / 2 and the other coefficients of the closed form on e_v = 0, as Iv."""
    from .interval import Iv
    r2 = 1.0 + float(r)
    one = Iv(1.0)
    c = Iv(float(beta_1)).abs_pow(1.0 / r2)
    p = Iv(2.0) - Iv(r2)
    k = p * c * Iv(r2) * Iv(0.5)
    return dict(r2=r2, k=k, b2=Iv(float(beta_2)), one=one)


def closed_form_witness(name, beta_1, beta_2, r):
    """A certified counterexample of an attitude inequality on e_v = 0, if there is one.

    Parameters
    ----------
    name : str
        ``"dV2"``, ``"eq48"``, ``"eq52"``, ``"eq52_e0_nonneg"`` or ``"eq51"``.
    beta_1, beta_2 : float
        Gains of (32), > 0.
    r : float
        Exponent of (32), in (-1/2, 0] (0: the PD of Remark 3, r_2 = 1).

    Returns
    -------
    dict or None
        ``state`` (e0..e3, We1..We3), ``value`` ([lo, hi] enclosure of the residual at it),
        ``certified`` (lo > 0), ``method``; None when the closed form shows no violation
        on e_v = 0 (or the inequality has none there).
    """
    if name == "eq51":     # V2 = V1 = (e0 - 1)^2 = 4 at e0 = -1, Omega_e = 0, for any gains
        return dict(state=dict(e0=-1.0, e1=0.0, e2=0.0, e3=0.0, We1=0.0, We2=0.0, We3=0.0),
                    value=[4.0, 4.0], certified=True,
                    method="closed form at e = (-1, 0, 0, 0), Omega_e = 0 (exact)")
    if not -0.5 < float(r) <= 0.0:
        return None
    from .interval import Iv
    C = _attitude_coefficients(beta_1, beta_2, r)
    r2, k, b2, one = C["r2"], C["k"], C["b2"], C["one"]
    state = dict(e0=1.0, e1=0.0, e2=0.0, e3=0.0, We1=1.0, We2=0.0, We3=0.0)
    base = name.split("_e0")[0]
    if base == "dV2":
        v = k - b2                              # S (e0 k - beta_2) with S = 1
    elif base == "eq48":
        v = one + k - b2
    elif base == "eq52":
        from .attitude_lyapunov import rho
        kap = (1.0 + r2) / 2.0
        v = k - b2 + Iv(r2 / (2.0 * rho(r))).abs_pow(kap)
    else:
        return None
    lo, hi = float(v.lo), float(v.hi)
    if not hi > 0:
        return None
    return dict(state=state, value=[lo, hi], certified=bool(lo > 0),
                method="closed form on e_v = 0, outward-rounded interval arithmetic")


def _interval_enclosure(check, beta_1, beta_2, r, progress=None, known=None):
    """``enclosure(budget_s)`` of :func:`decide` for dV2/eq48 (attitude_interval); ``known``
    an interval_check block of the same check and gains to use instead of a new run."""
    def run(budget_s):
        from importlib.util import find_spec
        method = "interval branch and bound on the homogeneous sphere (attitude_interval)"
        if known is not None:
            res = known
        elif find_spec("flint") is None:
            return dict(proved=False, coverage=0.0, counterexample=None, method=method,
                        reason="python-flint (a dependency of quadsym) is not installed: pip install python-flint")
        else:
            from .attitude_interval import interval_check
            res = interval_check(beta_1, beta_2, r, check=check, budget_s=budget_s,
                                 progress=progress)
        cex = res["counterexample"]
        witness = None if cex is None else dict(
            state=cex["state"], value=[cex["lower_bound"], None], certified=True,
            sphere_point=cex["sphere_point"], theta=cex["theta"], method=method)
        out = dict(proved=res["proved"], coverage=res["coverage"], counterexample=witness,
                   method=method, domain=res["statement"], seconds=res["seconds"])
        if res.get("sufficient_bound_fails_at"):
            out["reason"] = ("the bound V2 <= lam^2 (2|e^|^2 + sum W^) is too weak at a state "
                             "(not a counterexample of (52))")
        return out
    return run


def verdicts(result, budget_s=INTERVAL_BUDGET_S, progress=None, known=None):
    """The ``verdicts`` block of lyapunov.json from its ``checks`` (and the interval checks).

    Parameters
    ----------
    result : dict
        The result of :func:`quadsym_analysis.lyapunov.lyapunov_results` (its ``checks``,
        ``gains`` and ``controller``).
    budget_s : float
        Wall-clock budget of each rigorous interval check (dV2, (48)), seconds; 0: none.
    progress : callable, optional
        Receives progress lines of the interval checks.
    known : dict, optional
        ``{check: interval_check block}`` already computed for these gains (``--interval``),
        used instead of running that check again.

    Returns
    -------
    dict
        ``{inequality: verdict record}`` (:func:`decide`), position inequalities per axis.
    """
    g = result["gains"]
    ft = -0.5 < g["r"] < 0
    out = {}
    for c in result["checks"]:
        name = c["name"]
        if name == "eq20_identity":
            continue                      # a consistency check of the AD, not an inequality
        parts = c["by_source"]
        if name in ("eq18", "eq20"):
            for ax in "xyz":
                own = {k: v for k, v in parts.items() if k.endswith("_" + ax)}
                out[f"{name}_{ax}"] = decide(f"{name}_{ax}", own, proof=static_proof(name, g),
                                             domain=f"axis {ax}: (e, de) in the position box")
            continue
        witness = closed_form_witness(name, g["beta_1"], g["beta_2"], g["r"])
        proof = static_proof(name, g)
        enclosure = None
        if ft and name in INTERVAL_CHECKS:
            enclosure = _interval_enclosure(name, g["beta_1"], g["beta_2"], g["r"], progress,
                                            (known or {}).get(name))
        dom = c["domain"].get("sphere", "")
        out[name] = decide(name, parts, witness, enclosure, budget_s, domain=dom, proof=proof)
    return out


#: Inequalities whose residual does not depend on beta_2 (their verdict carries over).
BETA_2_FREE = ("eq18", "eq20", "eq37", "eq51")


def verdicts_at(beta_2, base, samples, scan):
    """The verdicts at another beta_2 (the scan's smallest passing one), same beta_1 and r.

    dV2/dt, (48) and (52) on e0 >= 0 are proved there by the rigorous scan (a proof at a
    smaller beta_2 holds above it, :mod:`quadsym_analysis.beta2_proof`); (18), (20), (37) and
    (51) do not depend on beta_2, so their verdicts carry over; (52) on the whole sphere is
    decided again from the closed form on e_v = 0 and the same sampled states, evaluated at
    this beta_2.

    Parameters
    ----------
    beta_2 : float
        The gain the verdicts are for.
    base : dict
        The verdicts of the run's own gains (:func:`verdicts`).
    samples : dict
        ``{name: {domain: summary}}`` of eq52 and eq52_e0_nonneg at ``beta_2``.
    scan : dict
        The result of :func:`quadsym_analysis.beta2_proof.scan`.

    Returns
    -------
    dict
        ``{inequality: verdict record}``, in the order of ``base``.
    """
    from .beta2_proof import CHECKS as scan_checks
    g_b1, g_r = scan["beta_1"], scan["r"]
    out = {}
    for name, rec in base.items():
        root = name.split("_")[0]
        if root in BETA_2_FREE:
            out[name] = dict(rec, carried="does not depend on beta_2: the verdict of the run's gains")
        elif name in scan_checks:
            b = scan[name]["proved_from"]
            out[name] = dict(name=name, verdict="proved", domain=rec.get("domain", ""),
                             method=f"interval branch and bound at beta_2 = {b:.6g} <= {beta_2:.6g} "
                                    "(the residual falls as beta_2 grows)",
                             samples={}, worst=None, witness=None, coverage=1.0, seconds=0.0)
        else:
            w = closed_form_witness(name, g_b1, beta_2, g_r)
            out[name] = decide(name, samples.get(name, {}), w, domain=rec.get("domain", ""))
    return out


def exit_code(verdict_block, require=REQUIREMENTS[0], ignore=()):
    """The exit code of ``quadsym lyapunov`` for these verdicts.

    Parameters
    ----------
    verdict_block : dict
        ``{inequality: record}`` of :func:`verdicts`.
    require : str
        ``"not-refuted"`` (exit 1 only on a refutation) or ``"proved"`` (also on "not
        refuted" and "undecided").
    ignore : sequence of str
        Inequalities left out of the exit code (still reported), e.g. ``"eq51"``, which
        fails at e0 = -1 whatever the gains.

    Returns
    -------
    int
        :data:`EXIT_OK` or :data:`EXIT_REFUTED`.

    Raises
    ------
    ValueError
        ``require`` is not one of :data:`REQUIREMENTS`.
    """
    if require not in REQUIREMENTS:
        raise ParameterError(f"require = {require!r} must be one of {REQUIREMENTS}")
    unknown = sorted(set(ignore) - set(verdict_block))
    if unknown:
        raise ParameterError(f"ignore = {unknown!r} must name inequalities of the verdicts "
                         f"{tuple(verdict_block)}")
    got = [v["verdict"] for k, v in verdict_block.items() if k not in ignore]
    if "refuted" in got:
        return EXIT_REFUTED
    if require == "proved" and any(v != "proved" for v in got):
        return EXIT_REFUTED
    return EXIT_OK


def verdict_counts(verdict_block):
    """``{verdict: count}`` over :data:`VERDICTS` (for the one-line summary).

    Parameters
    ----------
    verdict_block : dict
        ``{inequality: record}`` of :func:`verdicts`.

    Returns
    -------
    dict
        Count of each verdict.
    """
    got = [v["verdict"] for v in verdict_block.values()]
    return {v: got.count(v) for v in VERDICTS}


__all__ = ["VERDICTS", "VERDICT_NAMES", "REQUIREMENTS", "decide", "closed_form_witness", "verdicts",
           "verdicts_at", "exit_code", "verdict_counts"]
