"""The smallest beta_2 the attitude proof covers: empirically, and by the proof's own constants.

For the paper's beta_1 and r, the attitude inequalities of Theorem 2 ((37), dV2/dt <= 0,
(48) on the whole sphere x box; (51), (52) on the hemisphere e_0 >= 0, where the paper's
V2 is meant) are checked on sampled states (uniform on S^3 x [-omega_box, omega_box]^3
and near the equilibrium in homogeneous coordinates) and then attacked by IPOPT from the
worst sampled states (:func:`quadsym_analysis.lyapunov_checks.falsify`).  ``holds(beta_2)`` is
True when no sampled state and no IPOPT solution violates any of them.

:func:`scan` brackets the smallest passing beta_2 (it verifies that the lower end fails
and the upper end holds) and bisects the bracket.  The proof's own bound is (47),
beta_2 >= 1 + c_1 + c_2, with the constants of :mod:`quadsym_analysis.constants`.
"""
import numpy as np

from . import attitude_lyapunov as al
from . import lyapunov_checks as lc
from quadsym.params import CONTROLLERS, Gains

from .constants import proof_constants
from .lyapunov import local_attitude_samples

#: (check, on the hemisphere e_0 >= 0 only)
CHECKS = (("eq37", False), ("dV2", False), ("eq48", False), ("eq51", True), ("eq52", True))


def holds(beta_1, beta_2, r, samples=50_000, seed=0, omega_box=5.0, local_eps=1e-3, starts=6):
    """Whether every attitude inequality holds for (beta_1, beta_2, r); and the worst residuals.

    Returns ``(ok, worst)`` with ``worst[check] = (largest residual, source)``; a residual
    above :data:`quadsym_analysis.lyapunov_checks.TOLERANCE` is a violation.
    """
    if not (np.isfinite(beta_2) and beta_2 > 0):
        raise ValueError(f"beta_2 = {beta_2!r} must be a finite number > 0")
    rng = np.random.default_rng(seed)
    f = al.check_function(r)
    P = al.params_vector(beta_1, beta_2)
    Xs = lc.sample_attitude(int(samples), rng, omega_box)
    Xl = local_attitude_samples(int(samples), rng, local_eps, omega_box, r)
    o_s, o_l = lc.evaluate(f, Xs, P), lc.evaluate(f, Xl, P)
    lb, ub = [-1.0] * 4 + [-omega_box] * 3, [1.0] * 4 + [omega_box] * 3
    worst, ok = {}, True
    for name, hemi in CHECKS:
        mask = Xs[:, 0] >= 0 if hemi else np.ones(len(Xs), bool)
        vs = np.where(mask & np.isfinite(o_s[name]), o_s[name], -np.inf)
        vl = np.where(np.isfinite(o_l[name]), o_l[name], -np.inf)
        w = (float(np.max(vs)), "sampled")
        if np.max(vl) > w[0]:
            w = (float(np.max(vl)), "local")
        if starts > 0:
            st = list(Xs[np.argsort(-vs)[:starts]])
            lbh = list(lb)
            if hemi:
                lbh[0] = 0.0
            res = lc.falsify(f, name, P, st, lbh, ub)
            if res["values"] and res["best_value"] > w[0]:
                w = (float(res["best_value"]), "falsification")
        worst[name] = w
        ok = ok and w[0] <= lc.TOLERANCE
    return ok, worst


def scan(beta_1=Gains.beta_1, r=Gains.r, lower=Gains.beta_2, upper=20.0, tol=0.05, **kw):
    """Bisect the smallest beta_2 in [lower, upper] at which :func:`holds` is True.

    Both ends are verified first (``ValueError`` if ``lower`` holds or ``upper`` fails,
    naming the end).  ``tol`` is the relative width at which bisection stops.  Returns
    the ``beta_2_scan`` block of lyapunov.json: ``beta_1``, ``r``,
    ``beta_2_min_empirical`` (the upper end of the final bracket), ``bracket``
    [fails, holds], ``beta_2_min_proof`` ((47) with the corrected c_2) and the steps.
    """
    steps = []

    def test(b2):
        ok, worst = holds(beta_1, b2, r, **kw)
        steps.append(dict(beta_2=float(b2), holds=bool(ok),
                          worst={k: dict(value=v[0], source=v[1]) for k, v in worst.items()}))
        return ok

    if test(lower):
        raise ValueError(f"lower = {lower!r}: every attitude inequality already holds there; "
                         "choose a smaller lower end")
    if not test(upper):
        raise ValueError(f"upper = {upper!r}: the attitude inequalities still fail there; "
                         "choose a larger upper end")
    lo, hi = float(lower), float(upper)
    while (hi - lo) > tol * hi:
        mid = 0.5 * (lo + hi)
        if test(mid):
            hi = mid
        else:
            lo = mid
    pc = proof_constants(beta_1, hi, r)
    return dict(beta_1=float(beta_1), r=float(r), beta_2_min_empirical=hi, bracket=[lo, hi],
                beta_2_min_proof=pc["beta_2_min_corrected"],
                beta_2_min_proof_as_printed=pc["beta_2_min_as_printed"],
                relative_tolerance=tol, settings=dict(kw), steps=steps)


def flight_comparison(beta_2_values, params=None):
    """What a beta_2 costs or buys in flight (FT, section 4): Table 1 under the headline
    settling definition (quadsym.band_study.HEADLINE) and the residual under section 4.2's
    disturbance as an angular acceleration, per beta_2 (the other gains the paper's)."""
    from dataclasses import replace

    from quadsym import band_study
    from quadsym.params import Params
    from quadsym.simulation import prebuild, simulate
    params = Params() if params is None else params
    ft = CONTROLLERS[0]          # the finite-time controller: beta_2 is its gain
    runs = []
    for b2 in beta_2_values:
        p = replace(params, gains=replace(params.gains, beta_2=float(b2)))
        runs.append((b2, dict(controller=ft, params=p),
                     dict(controller=ft, params=p, disturbance="accel")))
    prebuild([kw for _, a, b in runs for kw in (a, b)])
    out = []
    for b2, calm_kw, dist_kw in runs:
        calm, dist = simulate(**calm_kw), simulate(**dist_kw)
        absolute = band_study.HEADLINE["kind"] == "absolute"
        late = (dist.t > 10) & (dist.t <= 20)
        out.append(dict(
            beta_2=float(b2),
            table1_ft_s=band_study.segment_times(calm, band_study.HEADLINE["band"], absolute),
            disturbed_residual_m=np.abs(dist.p[late] - dist.ref[late]).max(axis=0).tolist(),
            peak_rotor_speed_rad_s=float(calm.w.max()),
            clipped_samples=int(np.count_nonzero(calm.n_clipped))))
    return out
