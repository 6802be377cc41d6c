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
from quadsym.defaults import SEED, STUDY_DURATION_S
from quadsym.lazy import lazy_module
from quadsym.params import CONTROLLERS, Gains
from quadsym.validation import ParameterError

from .settings import LyapunovSettings

np = lazy_module("numpy", __name__)   # numpy on first use: the command line reads this module's defaults

#: (check, on the hemisphere e_0 >= 0 only)
CHECKS = (("eq37", False), ("dV2", False), ("eq48", False), ("eq51", True), ("eq52", True))

#: The robustness campaigns of :func:`robustness_comparison`: (name, knobs of
#: :data:`quadsym.campaign.spec.KNOBS`), those of docs/campaigns.md's findings on motor lag
#: alone and on the faults combined.
ROBUSTNESS_CAMPAIGNS = (
    ("motor_lag", (("motor_lag", 0.2),)),
    ("faults", (("delay", 0.5), ("loe", 0.3), ("motor_lag", 0.05), ("noise_pos", 0.01),
                ("omega_max", 0.3))),
)
#: Draws per robustness campaign (each flown by FT and PD, for every compared beta_2).
ROBUSTNESS_N = 400
#: Seed of the robustness campaigns: every beta_2 flies the same draws and noise.
ROBUSTNESS_SEED = 1
#: Flight time of each robustness run, s.
ROBUSTNESS_DURATION = STUDY_DURATION_S


#: IPOPT starts per check and scan step (at most: ``lyapunov --starts`` lowers it).
SCAN_STARTS = 6


def holds(beta_1, beta_2, r, samples=50_000, seed=SEED, omega_box=LyapunovSettings.omega_box,
          local_eps=LyapunovSettings.local_eps,
          starts=SCAN_STARTS):
    """Whether every attitude inequality holds for (beta_1, beta_2, r); and the worst residuals.

    Returns ``(ok, worst)`` with ``worst[check] = (largest residual, source)``; a residual
    above :data:`quadsym_analysis.lyapunov_checks.TOLERANCE` is a violation.

    Parameters
    ----------
    beta_1 : float
        Attitude gain beta_1 of eqs. (32), (36) (1/s).
    beta_2 : float
        Attitude gain beta_2 of eqs. (32), (47) (1/s for r = 0), finite and > 0.
    r : float
        Exponent r of Theorem 2, in (-1/2, 0] (dimensionless).
    samples : int
        Sampled states per domain (sphere x box, local).
    seed : int
        Seed of numpy's default_rng.
    omega_box : float
        Half-width of the box of Omega_e (rad/s).
    local_eps : float
        Radius of ``|e_v|`` of the local samples, in (0, 1) (dimensionless).
    starts : int
        IPOPT starts per check; 0 skips falsification.

    Returns
    -------
    tuple
        (ok : bool, worst : dict check -> (largest residual, source)).

    Raises
    ------
    ValueError
        If ``beta_2`` is not a finite number > 0.
    """
    if not (np.isfinite(beta_2) and beta_2 > 0):
        raise ParameterError(f"beta_2 = {beta_2!r} must be a finite number > 0")
    from . import attitude_lyapunov as al      # the maths' imports (scipy, CasADi) when used:
    from . import lyapunov_checks as lc        # the command line reads this module's defaults
    from .lyapunov import local_attitude_samples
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

    Parameters
    ----------
    beta_1 : float
        Attitude gain beta_1 of eqs. (32), (36) (1/s).
    r : float
        Exponent r of Theorem 2, in (-1/2, 0) (dimensionless).
    lower : float
        Lower end of the bracket of beta_2 (1/s for r = 0); must fail.
    upper : float
        Upper end of the bracket of beta_2 (1/s for r = 0); must hold.
    tol : float
        Relative width of the bracket at which bisection stops (dimensionless).
    **kw : dict
        Further keyword arguments of :func:`holds` (samples, seed, omega_box, ...).

    Returns
    -------
    dict
        The ``beta_2_scan`` block described above.

    Raises
    ------
    ValueError
        If ``lower`` already holds or ``upper`` still fails.
    """
    from .constants import proof_constants
    steps = []

    def test(b2):
        ok, worst = holds(beta_1, b2, r, **kw)
        steps.append(dict(beta_2=float(b2), holds=bool(ok),
                          worst={k: dict(value=v[0], source=v[1]) for k, v in worst.items()}))
        return ok

    if test(lower):
        raise ParameterError(f"lower = {lower!r}: every attitude inequality already holds there; "
                         "choose a smaller lower end")
    if not test(upper):
        raise ParameterError(f"upper = {upper!r}: the attitude inequalities still fail there; "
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
    disturbance as an angular acceleration, per beta_2 (the other gains the paper's).

    Parameters
    ----------
    beta_2_values : sequence of float
        Values of beta_2 of (32) to fly (1/s for r = 0).
    params : quadsym.Params or None
        Whose other gains are flown (default: the paper's).

    Returns
    -------
    list of dict
        Per beta_2: ``beta_2``, ``table1_ft_s`` (settling times, s),
        ``disturbed_residual_m`` (m, per axis), ``peak_rotor_speed_rad_s`` (rad/s),
        ``clipped_samples``.
    """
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


def robustness_comparison(beta_2_values, params=None, n=ROBUSTNESS_N, seed=ROBUSTNESS_SEED,
                          duration=ROBUSTNESS_DURATION, campaigns=ROBUSTNESS_CAMPAIGNS, workers=None):
    """The campaign's robustness findings for each beta_2 (the other gains ``params``'): the
    same seeded campaigns (:data:`ROBUSTNESS_CAMPAIGNS`: motor lag, faults), FT and PD,
    flown once per beta_2 (:class:`quadsym.campaign.CampaignSpec` with ``gains``), so every
    beta_2 meets the same draws and noise and the runs pair up draw by draw.

    Parameters
    ----------
    beta_2_values : sequence of float
        beta_2 of (32), 1/s for r = 0; the first is the reference the others are paired
        against (the paper's 5, then the smallest passing one).
    params : quadsym.Params, optional
        Whose gains are flown with beta_2 replaced (default: the paper's).
    n, seed, duration : int, int, float
        Draws per campaign (int >= 1), their seed (int >= 0) and the flight time (s).
    campaigns : sequence of (name, knobs)
        The campaigns, knobs as (name, value) pairs of :data:`quadsym.campaign.spec.KNOBS`.
    workers : int, optional
        Local worker processes (default: all cores).

    Returns
    -------
    dict
        The ``robustness`` block of ``beta_2_scan``: ``beta_2``, ``n``, ``seed``,
        ``duration_s``, ``criteria``, ``wall_s`` and ``campaigns`` [{``name``, ``knobs``,
        ``commands`` (the ``quadsym campaign`` command of each beta_2), ``runs`` [{``beta_2``,
        ``theta_c_beta_2`` {controller: beta_2 in the theta_c flown}, ``controllers``
        {controller: the summary of :func:`quadsym.campaign.summarize` plus ``fractions``
        per outcome class}, ``paired_ft_minus_pd``, ``success_by_tau_m`` {controller: rate
        per octile of the tau_m draw}}], ``tau_m_edges_s``, ``paired_beta_2`` [{``beta_2``,
        controller: {``both``, ``this_only``, ``reference_only``, ``neither``,
        ``success_diff``, ``success_diff_ci95``, ``mcnemar_exact_p``, ``runs_differing``}}]}].
    """
    from dataclasses import asdict, replace

    from quadsym.campaign import CampaignSpec, LocalBackend, newcombe_paired, run_campaign, summarize
    from quadsym.campaign.outcomes import FAILURE_CLASSES
    from quadsym.params import Params
    from scipy import stats
    params = Params() if params is None else params
    values = [float(b) for b in beta_2_values]
    if not values:
        raise ParameterError(f"beta_2_values = {beta_2_values!r} must hold at least one beta_2")
    gains = [replace(params.gains, beta_2=b) for b in values]   # Gains checks each beta_2
    backend = LocalBackend(workers)
    out = dict(beta_2=values, n=int(n), seed=int(seed), duration_s=float(duration), campaigns=[])
    wall = 0.0
    for name, knobs in campaigns:
        knobs = dict(knobs)
        knob_arg = ",".join(f"{k}={v:g}" for k, v in sorted(knobs.items()))
        entry = dict(name=name, knobs=knobs, runs=[], paired_beta_2=[], commands=[
            f"quadsym campaign -n {n} --seed {seed} --duration {duration:g} --knob {knob_arg} "
            f"--beta-2 {b!r} --out-dir OUT" for b in values])
        tables, draws = [], None
        for b2, g in zip(values, gains):
            spec = CampaignSpec(n=n, seed=seed, duration=duration, knobs=knobs, gains=g)
            res = run_campaign(spec, backend, progress=False)
            wall += res.wall
            s = summarize(res)
            if draws is None:
                draws = res.draws
                q = np.unique(np.quantile(draws["tau_m"], np.linspace(0, 1, 9)))
                edges = q if q.size >= 2 else np.array([q[0], q[0] + 1e-12])
                entry["tau_m_edges_s"] = edges.tolist()
                out["criteria"] = asdict(spec.criteria)
            elif any(not np.array_equal(draws[k], res.draws[k]) for k in draws):
                raise RuntimeError(f"campaign {name}: beta_2 = {b2!r} drew other runs than "
                                   f"beta_2 = {values[0]!r} with the same seed")   # a bug
            bins = np.clip(np.searchsorted(edges, draws["tau_m"], side="right") - 1, 0, edges.size - 2)
            ctrl = {}
            for c, r in s["controllers"].items():
                cls = r["failures"]
                ctrl[c] = dict(r, fractions={("converged" if k == "none" else k): cls[k] / spec.n
                                             for k in FAILURE_CLASSES})
            entry["runs"].append(dict(
                beta_2=b2, theta_c_beta_2={c: th["beta_2"] for c, th in s["theta_c"].items()},
                wall_s=res.wall, controllers=ctrl, paired_ft_minus_pd=s.get("paired"),
                success_by_tau_m={c: [float(t["converged"][bins == j].mean()) if np.any(bins == j)
                                      else None for j in range(edges.size - 1)]
                                  for c, t in res.table.items()}))
            tables.append(res.table)
        for b2, tab in zip(values[1:], tables[1:]):
            pair = dict(beta_2=b2)
            for c in tab:
                this, ref = tab[c]["converged"], tables[0][c]["converged"]
                a, b = int(np.sum(this & ref)), int(np.sum(this & ~ref))
                cc, d = int(np.sum(~this & ref)), int(np.sum(~this & ~ref))
                fa, fb = tab[c]["final_pos"], tables[0][c]["final_pos"]
                same = (fa == fb) | (np.isnan(fa) & np.isnan(fb))
                pair[c] = dict(both=a, this_only=b, reference_only=cc, neither=d,
                               success_diff=(b - cc) / n, success_diff_ci95=list(newcombe_paired(a, b, cc, d)),
                               mcnemar_exact_p=float(stats.binomtest(b, b + cc, 0.5).pvalue) if b + cc else 1.0,
                               runs_differing=int(np.sum(~np.all(same, axis=1))))
            entry["paired_beta_2"].append(pair)
        out["campaigns"].append(entry)
    out["wall_s"] = wall
    return out
