"""Numerical checks of the Lyapunov arguments of Theorems 1 and 2, and Lemma 2 (the maths).

:func:`lyapunov_results` evaluates every inequality on sampled states, along a simulated
closed-loop run and by IPOPT falsification, and checks Lemma 2's settling-time bound
against simulations; the settings are one :class:`quadsym_analysis.settings.LyapunovSettings`.  The command's
runner, plots and Markdown (``quadsym lyapunov``) are in :mod:`quadsym_analysis.lyapunov_report`.
"""
from dataclasses import replace

import numpy as np


from quadsym.metrics import settled_from
from quadsym.params import Gains

from . import attitude_lyapunov as al
from . import lyapunov_checks as lc
from . import position_lyapunov as pl
from .constants import proof_constants

DESCRIPTIONS = {
    "eq18": "V of (18) is positive: residual -V",
    "eq20": "dV/dt <= 0 along (17) (eq. 22); dV/dt by AD, residual dV/dt",
    "eq20_identity": "|AD dV/dt - rhs of (20)|, should be 0",
    "eq37": "dV1/dt <= -beta_1 sum|e_j|^(1+r_2) + e_v.(f - f*) (37)",
    "dV2": "dV2/dt <= 0 (V2 of (39) decreases)",
    "eq48": "dV2/dt <= -sum|e_j|^(1+r_2) - sum|xi_j|^(1+r_2) (48)",
    "eq51": "V2 <= rho (sum e_j^2 + sum xi_j^2) (51), rho = 2",
    "eq52": "dV2/dt + rho^(-(1+r_2)/2) V2^((1+r_2)/2) <= 0 (52), '2 + tau' read as 1 + r_2",
}



def _gains_dict(g):
    return dict(K_p=list(g.K_p), K_d=list(g.K_d), alpha_1=g.alpha_1, alpha_2=g.alpha_2,
                beta_1=g.beta_1, beta_2=g.beta_2, r=g.r, r_2=g.r_2, r_3=g.r_3)


def _merge(name, parts, equation_domain):
    """Aggregate per-source summaries (sampled, local, trajectory, falsification)."""
    pts = sum(p["points"] for p in parts.values() if p and p.get("holds_fraction") is not None)
    held = sum(p["points"] * p["holds_fraction"] for p in parts.values()
               if p and p.get("holds_fraction") is not None)
    worst, src = None, None
    for k, p in parts.items():
        if p and p.get("worst") and (worst is None or p["worst"]["value"] > worst["value"]):
            worst, src = dict(p["worst"]), k
    if worst is not None:
        worst["source"] = src
    return dict(name=name, description=DESCRIPTIONS.get(name.split("_e0")[0], ""),
                domain=equation_domain, points=int(pts),
                holds_fraction=(held / pts if pts else None),
                violations=int(sum(p.get("violations", 0) for p in parts.values() if p)),
                worst=worst, by_source=parts)


def _falsify_summary(res, names):
    values = np.array(res["values"], float)
    ok = values.size > 0
    return dict(points=int(values.size), starts=res["starts"], ipopt_solved=res["solved"],
                ipopt_failed=res["failed"],
                non_finite=0, tolerance=lc.TOLERANCE,
                holds_fraction=float(np.mean(values <= lc.TOLERANCE)) if ok else None,
                violations=int(np.sum(values > lc.TOLERANCE)),
                worst=(dict(value=float(res["best_value"]),
                            state=dict(zip(names, map(float, res["best_state"])))) if ok else None))


def local_attitude_samples(n, rng, eps, omega_scale=5.0, r=Gains.r):
    """States near the equilibrium in homogeneous coordinates: ``|e_v| <= eps`` (uniform in the
    ball), ``e0 = +sqrt(1 - |e_v|^2)``, Omega_e uniform in [-1, 1]^3 * omega_scale eps^(r_2).

    Parameters
    ----------
    n : int
        Number of states.
    rng : numpy.random.Generator
        Random generator.
    eps : float
        Radius of the ball of e_v, in (0, 1) (dimensionless).
    omega_scale : float
        Scale of the box of Omega_e (rad/s at eps = 1).
    r : float
        Exponent r of Theorem 2, in (-1/2, 0] (dimensionless).

    Returns
    -------
    numpy.ndarray
        (n, 7) states (e0, e_v, Omega_e).
    """
    r2, _ = al.exponents(r)
    ev = rng.standard_normal((n, 3))
    ev *= (eps * rng.uniform(0, 1, (n, 1)) ** (1 / 3)) / np.linalg.norm(ev, axis=1, keepdims=True)
    e0 = np.sqrt(1 - np.sum(ev ** 2, 1))
    We = rng.uniform(-1, 1, (n, 3)) * omega_scale * eps ** r2
    return np.column_stack([e0, ev, We])


def lemma2(params, label, beta_1, beta_2, r, duration, threshold, rate_hz):
    """Lemma 2 bound V2(0)^(1-a)/(c(1-a)) vs the settling time of V2 in simulation.

    a = (1 + r_2)/2 and c = rho^(-a) are those of (52).  ``c_empirical`` is the largest c
    with dV2/dt + c V2^a <= 0 along the run (while V2 > threshold); it is None (no valid
    c) if dV2/dt > 0 somewhere on the run.

    Parameters
    ----------
    params : quadsym.params.Params
        Simulation parameters; their gains are replaced by ``beta_1``, ``beta_2``, ``r``.
    label : str
        Name of the gain set.
    beta_1 : float
        Attitude gain beta_1 of eqs. (32), (36) (1/s).
    beta_2 : float
        Attitude gain beta_2 of eqs. (32), (47).
    r : float
        Exponent r of Theorem 2, in (-1/2, 0) (dimensionless).
    duration : float
        Length of the simulation (s).
    threshold : float
        V2 level below which the run counts as settled (dimensionless).
    rate_hz : float
        Controller rate (Hz).

    Returns
    -------
    tuple
        (result dict with the bound ``bound_paper_s`` (s), ``settling_time_s`` (s),
        ``c_empirical`` ..., (t, V2) of the run).
    """
    from quadsym.simulation import simulate
    g = replace(params.gains, beta_1=beta_1, beta_2=beta_2, r=r)
    p = replace(params, gains=g)
    tr = simulate("ft", duration=duration, rate_hz=rate_hz, params=p)
    Xa, _ = lc.trajectory_states(tr)
    V2 = al.v2_numpy(Xa, beta_1, r)
    out = lc.evaluate(al.check_function(r), Xa, al.params_vector(beta_1, beta_2))
    r2, _ = al.exponents(r)
    a = (1 + r2) / 2
    c = al.rho(r) ** (-a)
    bound = V2[0] ** (1 - a) / (c * (1 - a))
    ts = settled_from(tr.t, V2 > threshold)
    live = V2 > threshold
    ratio = -out["dV2"][live] / V2[live] ** a
    c_emp = float(np.min(ratio)) if ratio.size else None
    c_emp = c_emp if (c_emp is not None and c_emp > 0) else None
    return dict(label=label, beta_1=beta_1, beta_2=beta_2, r=r, alpha=a, c_paper=c,
                V2_0=float(V2[0]), bound_paper_s=float(bound), settling_time_s=ts,
                settling_threshold_V2=threshold, within_paper_bound=bool(ts is not None and ts <= bound),
                c_empirical=c_emp,
                bound_empirical_s=(float(V2[0] ** (1 - a) / (c_emp * (1 - a))) if c_emp else None),
                eq52_holds_fraction_on_run=float(np.mean(out["eq52"][live] <= lc.TOLERANCE)) if live.any() else None,
                V2_final=float(V2[-1]), duration_s=duration), (tr.t, V2)


def position_checks(g, s, rng, Xp_traj):
    """Theorem 1's inequalities per axis: sampled box, trajectory, IPOPT falsification.

    Returns (checks, (states, dV) of the x axis for the plot).

    Parameters
    ----------
    g : quadsym.params.Gains
        Gains of the controller (K_p, K_d, alpha_1, alpha_2 of (16)).
    s : quadsym_analysis.settings.LyapunovSettings
        Sample sizes, boxes and IPOPT starts.
    rng : numpy.random.Generator
        Random generator.
    Xp_traj : numpy.ndarray
        Position states (N, 3, 2) along the run (e in m, de in m/s).

    Returns
    -------
    tuple
        (list of check dicts, (states, dV) of the x axis or None).
    """
    n, starts = int(s.samples), s.starts
    pfun = pl.check_function(g.alpha_1, g.alpha_2)
    pos_plot = None
    checks = []
    for name in pl.CHECK_NAMES:
        parts = {}
        for i, ax in enumerate("xyz"):
            P = np.array([g.K_p[i], g.K_d[i]])
            Xs = lc.sample_position(n, rng, s.e_box, s.de_box)
            o = lc.evaluate(pfun, Xs, P)
            keep = np.hypot(Xs[:, 0], Xs[:, 1]) > 1e-9 if name == "eq18" else None
            parts[f"sampled_{ax}"] = lc.summarise(o[name], Xs, pl.STATE_NAMES, keep)
            ot = lc.evaluate(pfun, Xp_traj[:, i, :], P)
            keep_t = np.hypot(*Xp_traj[:, i, :].T) > 1e-9 if name == "eq18" else None
            parts[f"trajectory_{ax}"] = lc.summarise(ot[name], Xp_traj[:, i, :], pl.STATE_NAMES, keep_t)
            if name != "eq20_identity":
                st = list(Xs[np.argsort(-o[name])[: max(1, starts // 2)]]) + \
                     list(lc.sample_position(max(1, starts - starts // 2), rng, s.e_box, s.de_box))
                res = lc.falsify(pfun, name, P, st, [-s.e_box, -s.de_box], [s.e_box, s.de_box],
                                 unit_quaternion=False)
                parts[f"falsification_{ax}"] = _falsify_summary(res, pl.STATE_NAMES)
            if name == "eq20" and ax == "x":
                pos_plot = (Xs[:20000], o["dV"][:20000])
        checks.append(_merge(name, parts, dict(e_box_m=s.e_box, de_box_m_s=s.de_box)))
    return checks, pos_plot


ATTITUDE_CHECKS = ("eq37", "dV2", "eq48", "eq51", "eq52")


def attitude_checks(g, s, rng, Xa_traj):
    """Theorem 2's inequalities on the sphere x box, near e = 1, along the run, by IPOPT.

    Returns (checks, samples) with samples = dict(Xs, o_s, Xl, o_l) for the plots.

    Parameters
    ----------
    g : quadsym.params.Gains
        Gains of the controller (beta_1, beta_2, r of (32)).
    s : quadsym_analysis.settings.LyapunovSettings
        Sample sizes, boxes and IPOPT starts.
    rng : numpy.random.Generator
        Random generator.
    Xa_traj : numpy.ndarray
        Attitude states (N, 7) along the run (e, Omega_e in rad/s).

    Returns
    -------
    tuple
        (list of check dicts, dict of the sampled states and outputs).
    """
    n, starts, r = int(s.samples), s.starts, g.r
    afun = al.check_function(r)
    P = al.params_vector(g.beta_1, g.beta_2)
    Xs = lc.sample_attitude(n, rng, s.omega_box)
    Xl = local_attitude_samples(n, rng, s.local_eps, s.omega_box, r)
    o_s, o_l, o_t = (lc.evaluate(afun, X, P) for X in (Xs, Xl, Xa_traj))
    lb = [-1.0] * 4 + [-s.omega_box] * 3
    ub = [1.0] * 4 + [s.omega_box] * 3
    checks = []
    for name in ATTITUDE_CHECKS:
        for hemi in (False, True):
            if hemi and name not in ("eq51", "eq52"):
                continue
            ms = Xs[:, 0] >= 0 if hemi else None
            mt = Xa_traj[:, 0] >= 0 if hemi else None
            parts = dict(
                sampled_sphere_box=lc.summarise(o_s[name], Xs, al.STATE_NAMES, ms),
                sampled_local=lc.summarise(o_l[name], Xl, al.STATE_NAMES),
                trajectory=lc.summarise(o_t[name], Xa_traj, al.STATE_NAMES, mt),
            )
            if starts > 0:
                order = np.argsort(-np.where(ms if ms is not None else True, o_s[name], -np.inf))
                st = list(Xs[order[: max(1, starts // 2)]]) + \
                     list(lc.sample_attitude(max(1, starts - starts // 2), rng, s.omega_box))
                lbh = list(lb)
                if hemi:
                    lbh[0] = 0.0
                    st = [np.r_[abs(x[0]), x[1:]] for x in st]
                res = lc.falsify(afun, name, P, st, lbh, ub)
                parts["falsification"] = _falsify_summary(res, al.STATE_NAMES)
            c = _merge(name + ("_e0_nonneg" if hemi else ""), parts,
                       dict(sphere="e uniform on S^3" + (", e0 >= 0" if hemi else ""),
                            omega_box_rad_s=s.omega_box, local_ev_radius=s.local_eps,
                            local_omega_box=s.omega_box * s.local_eps ** g.r_2))
            c["concentration"] = lc.attitude_concentration(
                o_s[name] if not hemi else np.where(ms, o_s[name], -np.inf), Xs, P, r)
            checks.append(c)
    return checks, dict(Xs=Xs, o_s=o_s, Xl=Xl, o_l=o_l)


def samples_at(g, beta_2, samples, names=("eq52",)):
    """Per-domain summaries of attitude checks at another beta_2, on the run's own sampled states.

    Parameters
    ----------
    g : quadsym.params.Gains
        The run's gains (beta_1, r).
    beta_2 : float
        The gain to evaluate at.
    samples : dict
        ``Xs`` (sphere x box) and ``Xl`` (local) states of :func:`attitude_checks`.
    names : sequence of str
        Checks to summarise (each also on e0 >= 0 where :func:`attitude_checks` does).

    Returns
    -------
    dict
        ``{name: {domain: summary}}`` (names with ``_e0_nonneg`` for the hemisphere).
    """
    afun = al.check_function(g.r)
    P = al.params_vector(g.beta_1, beta_2)
    Xs, Xl = samples["Xs"], samples["Xl"]
    o_s, o_l = lc.evaluate(afun, Xs, P), lc.evaluate(afun, Xl, P)
    out = {}
    for name in names:
        for hemi in (False, True):
            ms = Xs[:, 0] >= 0 if hemi else None
            out[name + ("_e0_nonneg" if hemi else "")] = dict(
                sampled_sphere_box=lc.summarise(o_s[name], Xs, al.STATE_NAMES, ms),
                sampled_local=lc.summarise(o_l[name], Xl, al.STATE_NAMES))
    return out


def lyapunov_results(controller, params, s):
    """Every check for ``controller`` under ``params`` and settings ``s``.

    Returns (result, plot_data): ``result`` is the content of ``lyapunov.json``;
    ``plot_data`` holds the sampled states and curves the plots need.

    Parameters
    ----------
    controller : str
        Controller name ("ft" or "pd").
    params : quadsym.params.Params
        Simulation parameters.
    s : quadsym_analysis.settings.LyapunovSettings
        What to sample and simulate.

    Returns
    -------
    tuple
        (result dict, plot data dict).
    """
    from quadsym.simulation import simulate
    g = params.gains_for(controller)
    rng = np.random.default_rng(s.seed)
    tr = simulate(controller, duration=s.duration, rate_hz=s.rate_hz, params=params)
    Xa_traj, Xp_traj = lc.trajectory_states(tr)
    pchecks, pos_plot = position_checks(g, s, rng, Xp_traj)
    achecks, att = attitude_checks(g, s, rng, Xa_traj)
    r = g.r
    consts = proof_constants(g.beta_1, g.beta_2, r) if r < 0 else dict(
        rho=al.rho(r), note="PD (r = 0): the constants of the finite-time proof do not apply")
    l2, curves = [], []
    if controller == "ft":
        for label, b1, b2, rr in s.lemma2_gains:
            res, curve = lemma2(params, label, b1, b2, rr, s.lemma2_duration, s.settle_threshold,
                                s.rate_hz)
            l2.append(res)
            curves.append((label, curve, res))
    result = dict(
        command="lyapunov", controller=controller, gains=_gains_dict(g), samples=int(s.samples),
        seed=s.seed, tolerance=lc.TOLERANCE,
        state_names=dict(attitude=list(al.STATE_NAMES), position=list(pl.STATE_NAMES)),
        domains=dict(attitude_sphere_box=dict(omega_box_rad_s=s.omega_box),
                     attitude_local=dict(ev_radius=s.local_eps,
                                         omega_box_rad_s=s.omega_box * s.local_eps ** g.r_2),
                     position_box=dict(e_box_m=s.e_box, de_box_m_s=s.de_box),
                     trajectory=dict(duration_s=s.duration, rate_hz=s.rate_hz,
                                     samples=int(tr.t.size))),
        quadrature=dict(method="split at s = 0 (else the midpoint); Gauss-Jacobi for the weight "
                               "|s - f*|^(1 - r_2) on [f*, m], Gauss-Legendre on [m, f]",
                        nodes_per_piece=al.GL_NODES),
        constants=consts,
        checks=pchecks + achecks,
        lemma2=l2,
    )
    return result, dict(pos_plot=pos_plot, curves=curves, gains=g, **att)
