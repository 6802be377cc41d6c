"""``quadsym lyapunov``: numerical checks of the Lyapunov arguments of Theorems 1 and 2, and Lemma 2.

:func:`run_lyapunov` evaluates every inequality on sampled states, along a simulated
closed-loop run and by IPOPT falsification, checks Lemma 2's settling-time bound against
simulations, and writes ``lyapunov.json``, ``lyapunov.md`` and PNG plots to ``out_dir``.
The JSON keys are documented in ``docs/analysis.md`` (JSON keys).
"""
import json
import os
from dataclasses import replace

import numpy as np

from quadsym.params import Params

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

#: Lemma 2 gain sets: (label, beta_1, beta_2, r).
LEMMA2_GAINS = (
    ("paper", 6.0, 5.0, -2 / 7),
    ("beta_2=10", 6.0, 10.0, -2 / 7),
    ("r=-0.1", 6.0, 5.0, -0.1),
    ("proof-consistent beta_1=2, beta_2=50", 2.0, 50.0, -2 / 7),
)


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


def local_attitude_samples(n, rng, eps, omega_scale=5.0, r=-2 / 7):
    """States near the equilibrium in homogeneous coordinates: |e_v| <= eps (uniform in the
    ball), e0 = +sqrt(1 - |e_v|^2), Omega_e uniform in [-1, 1]^3 * omega_scale eps^(r_2)."""
    r2, _ = al.exponents(r)
    ev = rng.standard_normal((n, 3))
    ev *= (eps * rng.uniform(0, 1, (n, 1)) ** (1 / 3)) / np.linalg.norm(ev, axis=1, keepdims=True)
    e0 = np.sqrt(1 - np.sum(ev ** 2, 1))
    We = rng.uniform(-1, 1, (n, 3)) * omega_scale * eps ** r2
    return np.column_stack([e0, ev, We])


def settling_time(t, v, threshold):
    """First time after which v stays <= threshold (s); None if it never does."""
    above = np.nonzero(v > threshold)[0]
    if above.size == 0:
        return float(t[0])
    k = above[-1] + 1
    return float(t[k]) if k < t.size else None


def lemma2(params, label, beta_1, beta_2, r, duration, threshold, rate_hz):
    """Lemma 2 bound V2(0)^(1-a)/(c(1-a)) vs the settling time of V2 in simulation.

    a = (1 + r_2)/2 and c = rho^(-a) are those of (52).  ``c_empirical`` is the largest c
    with dV2/dt + c V2^a <= 0 along the run (while V2 > threshold); it is None (no valid
    c) if dV2/dt > 0 somewhere on the run.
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
    ts = settling_time(tr.t, V2, threshold)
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


def run_lyapunov(out_dir, controller="ft", gains=None, samples=200_000, seed=0, omega_box=5.0,
                 e_box=5.0, de_box=5.0, local_eps=1e-3, starts=20, duration=20.0, rate_hz=1000.0,
                 lemma2_duration=10.0, settle_threshold=1e-6, lemma2_gains=LEMMA2_GAINS,
                 plots=True):
    """Run every check and write ``lyapunov.json``, ``lyapunov.md`` and PNGs into ``out_dir``.

    Parameters
    ----------
    out_dir : str
        Directory to write into (created).
    controller : "ft" or "pd"
        Finite-time gains or the PD of Remark 3 (exponents 1).
    gains : quadsym.params.Gains, optional
        Default: the paper's section 4 gains.
    samples : int
        Sampled states per domain (attitude sphere x box, attitude local, position box).
    seed : int
        Seed of numpy's default_rng.
    omega_box : float
        Half-width of the Omega_e box, rad/s.
    e_box, de_box : float
        Half-widths of the position-error box, m and m/s.
    local_eps : float
        Radius of |e_v| of the local (near-equilibrium) samples (dimensionless).
    starts : int
        IPOPT starts per inequality (half from the worst sampled states, half random).
    duration : float
        Seconds of the closed-loop run whose states are checked.
    rate_hz : float
        Controller rate of the simulations, Hz.
    lemma2_duration : float
        Seconds of each Lemma 2 simulation.
    settle_threshold : float
        V2 level (dimensionless) below which a run counts as settled.
    lemma2_gains : sequence of (label, beta_1, beta_2, r)
        Gain sets for Lemma 2 (finite-time controller only).
    plots : bool
        Write the PNG plots.

    Returns
    -------
    dict
        The content of ``lyapunov.json``.
    """
    from quadsym.simulation import simulate
    if int(samples) < 10:
        raise ValueError(f"samples = {samples!r} must be >= 10")
    for name, v in (("omega_box", omega_box), ("e_box", e_box), ("de_box", de_box),
                    ("local_eps", local_eps), ("duration", duration)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name} = {v!r} must be a finite number > 0")
    if not 0 < local_eps < 1:
        raise ValueError(f"local_eps = {local_eps!r} must be in (0, 1)")
    os.makedirs(out_dir, exist_ok=True)
    params = Params() if gains is None else Params(gains=gains)
    g = params.gains_for(controller)
    rng = np.random.default_rng(seed)
    n = int(samples)
    checks = []

    # ---- position loop (Theorem 1), per axis ----------------------------------------
    tr = simulate(controller, duration=duration, rate_hz=rate_hz, params=params)
    Xa_traj, Xp_traj = lc.trajectory_states(tr)
    pfun = pl.check_function(g.alpha_1, g.alpha_2)
    pos_plot = None
    for name in pl.CHECK_NAMES:
        parts = {}
        for i, ax in enumerate("xyz"):
            P = np.array([g.K_p[i], g.K_d[i]])
            Xs = lc.sample_position(n, rng, e_box, de_box)
            o = lc.evaluate(pfun, Xs, P)
            if name == "eq18":
                keep = np.hypot(Xs[:, 0], Xs[:, 1]) > 1e-9
            else:
                keep = None
            parts[f"sampled_{ax}"] = lc.summarise(o[name], Xs, pl.STATE_NAMES, keep)
            ot = lc.evaluate(pfun, Xp_traj[:, i, :], P)
            keep_t = np.hypot(*Xp_traj[:, i, :].T) > 1e-9 if name == "eq18" else None
            parts[f"trajectory_{ax}"] = lc.summarise(ot[name], Xp_traj[:, i, :], pl.STATE_NAMES, keep_t)
            if name != "eq20_identity":
                st = list(Xs[np.argsort(-o[name])[: max(1, starts // 2)]]) + \
                     list(lc.sample_position(max(1, starts - starts // 2), rng, e_box, de_box))
                res = lc.falsify(pfun, name, P, st, [-e_box, -de_box], [e_box, de_box],
                                 unit_quaternion=False)
                parts[f"falsification_{ax}"] = _falsify_summary(res, pl.STATE_NAMES)
            if name == "eq20" and ax == "x":
                pos_plot = (Xs[:20000], o["dV"][:20000])
        checks.append(_merge(name, parts, dict(e_box_m=e_box, de_box_m_s=de_box)))

    # ---- attitude loop (Theorem 2) ----------------------------------------------------
    r = g.r
    afun = al.check_function(r)
    P = al.params_vector(g.beta_1, g.beta_2)
    Xs = lc.sample_attitude(n, rng, omega_box)
    Xl = local_attitude_samples(n, rng, local_eps, omega_box, r)
    o_s, o_l, o_t = (lc.evaluate(afun, X, P) for X in (Xs, Xl, Xa_traj))
    lb = [-1.0] * 4 + [-omega_box] * 3
    ub = [1.0] * 4 + [omega_box] * 3
    att_names = ("eq37", "dV2", "eq48", "eq51", "eq52")
    for name in att_names:
        key = name
        for hemi in (False, True):
            if hemi and name not in ("eq51", "eq52"):
                continue
            ms = Xs[:, 0] >= 0 if hemi else None
            mt = Xa_traj[:, 0] >= 0 if hemi else None
            parts = dict(
                sampled_sphere_box=lc.summarise(o_s[key], Xs, al.STATE_NAMES, ms),
                sampled_local=lc.summarise(o_l[key], Xl, al.STATE_NAMES),
                trajectory=lc.summarise(o_t[key], Xa_traj, al.STATE_NAMES, mt),
            )
            if starts > 0:
                order = np.argsort(-np.where(ms if ms is not None else True, o_s[key], -np.inf))
                st = list(Xs[order[: max(1, starts // 2)]]) + \
                     list(lc.sample_attitude(max(1, starts - starts // 2), rng, omega_box))
                lbh = list(lb)
                if hemi:
                    lbh[0] = 0.0
                    st = [np.r_[abs(x[0]), x[1:]] for x in st]
                res = lc.falsify(afun, name, P, st, lbh, ub)
                parts["falsification"] = _falsify_summary(res, al.STATE_NAMES)
            c = _merge(name + ("_e0_nonneg" if hemi else ""), parts,
                       dict(sphere="e uniform on S^3" + (", e0 >= 0" if hemi else ""),
                            omega_box_rad_s=omega_box, local_ev_radius=local_eps,
                            local_omega_box=omega_box * local_eps ** g.r_2))
            c["concentration"] = lc.attitude_concentration(
                o_s[key] if not hemi else np.where(ms, o_s[key], -np.inf), Xs, P, r)
            checks.append(c)

    consts = proof_constants(g.beta_1, g.beta_2, r) if r < 0 else dict(
        rho=al.rho(r), note="PD (r = 0): the constants of the finite-time proof do not apply")

    # ---- Lemma 2 -------------------------------------------------------------------------
    l2, curves = [], []
    if controller == "ft":
        for label, b1, b2, rr in lemma2_gains:
            res, curve = lemma2(params, label, b1, b2, rr, lemma2_duration, settle_threshold, rate_hz)
            l2.append(res)
            curves.append((label, curve, res))

    result = dict(
        command="lyapunov", controller=controller, gains=_gains_dict(g), samples=n, seed=seed,
        tolerance=lc.TOLERANCE,
        state_names=dict(attitude=list(al.STATE_NAMES), position=list(pl.STATE_NAMES)),
        domains=dict(attitude_sphere_box=dict(omega_box_rad_s=omega_box),
                     attitude_local=dict(ev_radius=local_eps, omega_box_rad_s=omega_box * local_eps ** g.r_2),
                     position_box=dict(e_box_m=e_box, de_box_m_s=de_box),
                     trajectory=dict(duration_s=duration, rate_hz=rate_hz, samples=int(tr.t.size))),
        quadrature=dict(method="split at s = 0 (else the midpoint); Gauss-Jacobi for the weight "
                               "|s - f*|^(1 - r_2) on [f*, m], Gauss-Legendre on [m, f]",
                        nodes_per_piece=al.GL_NODES),
        constants=consts,
        checks=checks,
        lemma2=l2,
    )
    with open(os.path.join(out_dir, "lyapunov.json"), "w") as fh:
        json.dump(result, fh, indent=1, default=float)
    if plots:
        _plots(out_dir, Xs, o_s, pos_plot, curves, g, Xl, o_l)
    with open(os.path.join(out_dir, "lyapunov.md"), "w") as fh:
        fh.write(markdown(result) if plots else
                 markdown(result).replace(_PLOTS_LINE, "Plots: not written (--no-plots)."))
    return result


def _violation_panels(path, x, y, outcomes, k, xlabel, ylabel, where):
    """Three panels (dV2, eq48, eq52): states that hold in grey, violations in red."""
    import matplotlib.pyplot as plt
    fig, axs = plt.subplots(1, 3, figsize=(15, 4.5))
    for ax, name in zip(axs, ("dV2", "eq48", "eq52")):
        ok = outcomes[name][:k] <= lc.TOLERANCE
        ax.scatter(x[ok], y[ok], s=1, c="0.7", label="holds")
        ax.scatter(x[~ok], y[~ok], s=2, c="r", label="violated")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title(f"{name}{where}: {100 * np.mean(outcomes[name] <= lc.TOLERANCE):.2f}% hold")
        ax.legend(loc="upper right", markerscale=5)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plots(out_dir, Xs, o_s, pos_plot, curves, g, Xl=None, o_l=None):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ang = 2 * np.arccos(np.clip(np.abs(Xs[:, 0]), 0, 1))
    wn = np.linalg.norm(Xs[:, 4:7], axis=1)
    k = min(Xs.shape[0], 30000)
    _violation_panels(os.path.join(out_dir, "violations_attitude.png"), ang[:k], wn[:k], o_s, k,
                      "angle error 2 arccos|e0| (rad)", "|Omega_e| (rad/s)", "")
    if Xl is not None:
        # near the equilibrium, in homogeneous coordinates: |e_v| against |sig^(1/r_2)(Omega_e)|
        k = min(Xl.shape[0], 30000)
        x = np.linalg.norm(Xl[:k, 1:4], axis=1)
        y = np.linalg.norm(np.abs(Xl[:k, 4:7]) ** (1.0 / g.r_2), axis=1)
        _violation_panels(os.path.join(out_dir, "violations_attitude_local.png"), x, y, o_l, k,
                          "|e_v|", "|sig^(1/r_2)(Omega_e)|", " near e = 1")
    if pos_plot is not None:
        X, dV = pos_plot
        fig, ax = plt.subplots(figsize=(6, 5))
        sc = ax.scatter(X[:, 0], X[:, 1], c=dV, s=2, cmap="viridis")
        fig.colorbar(sc, label="dV/dt of (20)")
        ax.set_xlabel("e_x (m)")
        ax.set_ylabel("de_x/dt (m/s)")
        ax.set_title(f"position x: max dV/dt = {dV.max():.2e}")
        fig.tight_layout()
        fig.savefig(os.path.join(out_dir, "violations_position.png"), dpi=110)
        plt.close(fig)
    if curves:
        fig, ax = plt.subplots(figsize=(8, 5))
        for label, (t, V2), res in curves:
            line, = ax.semilogy(t, np.maximum(V2, 1e-16), label=f"{label}")
            ax.axvline(res["bound_paper_s"], color=line.get_color(), ls="--", lw=0.8)
        ax.axhline(curves[0][2]["settling_threshold_V2"], color="k", lw=0.5)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("V2 (39)")
        ax.set_title("V2 along the simulated run; dashed: Lemma 2 bound with c of (52)")
        ax.legend()
        fig.tight_layout()
        fig.savefig(os.path.join(out_dir, "lemma2.png"), dpi=110)
        plt.close(fig)


def _fmt(x):
    if x is None:
        return "-"
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)


def markdown(res):
    """The Markdown report of :func:`run_lyapunov` (from its JSON content)."""
    L = [f"# Lyapunov checks ({res['controller']})", ""]
    g = res["gains"]
    L.append(f"Gains: K_p = {g['K_p']}, K_d = {g['K_d']}, alpha_1 = {g['alpha_1']:.4g}, "
             f"alpha_2 = {g['alpha_2']:.4g}, beta_1 = {g['beta_1']:.4g}, beta_2 = {g['beta_2']:.4g}, "
             f"r = {g['r']:.4g} (r_2 = {g['r_2']:.4g}, r_3 = {g['r_3']:.4g}).  Samples per domain: "
             f"{res['samples']}, seed {res['seed']}, tolerance {res['tolerance']:g}.")
    d = res["domains"]
    L += ["", "Domains: attitude e uniform on S^3 with Omega_e in "
          f"[-{d['attitude_sphere_box']['omega_box_rad_s']:g}, {d['attitude_sphere_box']['omega_box_rad_s']:g}]^3 rad/s; "
          f"local: |e_v| <= {d['attitude_local']['ev_radius']:g}, e0 > 0, |Omega_e,j| <= "
          f"{d['attitude_local']['omega_box_rad_s']:.3g} rad/s; position (e, de) in "
          f"[-{d['position_box']['e_box_m']:g}, {d['position_box']['e_box_m']:g}] m x "
          f"[-{d['position_box']['de_box_m_s']:g}, {d['position_box']['de_box_m_s']:g}] m/s per axis; "
          f"trajectory: {d['trajectory']['duration_s']:g} s of the section 4 run at "
          f"{d['trajectory']['rate_hz']:g} Hz.", "",
          "| check | inequality | points | holds | violations | worst value | worst found by |",
          "|---|---|---:|---:|---:|---:|---|"]
    for c in res["checks"]:
        w = c["worst"] or {}
        L.append(f"| {c['name']} | {c['description']} | {c['points']} | "
                 f"{_fmt(c['holds_fraction'])} | {c['violations']} | {_fmt(w.get('value'))} | "
                 f"{w.get('source', '-')} |")
    L += ["", "Worst states (attitude: e0..e3, Omega_e rad/s; position: e m, de m/s):", ""]
    for c in res["checks"]:
        w = c["worst"]
        if w and w["value"] > res["tolerance"]:
            st = ", ".join(f"{k}={v:.4g}" for k, v in w["state"].items())
            L.append(f"- {c['name']}: {w['value']:.4g} at ({st})")
    L += ["", "Where attitude violations concentrate (sphere x box samples):", ""]
    for c in res["checks"]:
        cc = c.get("concentration")
        if cc and cc.get("violations"):
            L.append(f"- {c['name']}: {cc['violations']} violations; e0 < 0 in "
                     f"{cc['fraction_e0_negative']:.3f}; median |e_v| {cc['ev_norm_quartiles'][1]:.3g}, "
                     f"median |Omega_e| {cc['omega_e_norm_quartiles'][1]:.3g} rad/s, median |xi| "
                     f"{cc['xi_norm_quartiles'][1]:.3g}, median angle error "
                     f"{cc['angle_error_quartiles_rad'][1]:.3g} rad")
    k = res["constants"]
    L += ["", "## Constants of the proof", ""]
    for key, v in k.items():
        L.append(f"- {key}: {_fmt(v) if not isinstance(v, str) else v}")
    if res["lemma2"]:
        L += ["", "## Lemma 2", "",
              "T <= V2(0)^(1-a)/(c (1-a)) with a = (1+r_2)/2, c = rho^(-a) from (52); settling = "
              "first time after which V2 stays below the threshold; 'c empirical' is the largest c "
              "with dV2/dt + c V2^a <= 0 along the run ('-': none exists, dV2/dt > 0 somewhere on "
              "the run).", "",
              "| gains | beta_1 | beta_2 | r | V2(0) | bound (s) | settling (s) | within | c empirical | bound with c empirical (s) |",
              "|---|---:|---:|---:|---:|---:|---:|---|---:|---:|"]
        for e in res["lemma2"]:
            L.append(f"| {e['label']} | {e['beta_1']:g} | {e['beta_2']:g} | {e['r']:.4g} | "
                     f"{e['V2_0']:.4g} | {e['bound_paper_s']:.4g} | {_fmt(e['settling_time_s'])} | "
                     f"{e['within_paper_bound']} | {_fmt(e['c_empirical'])} | {_fmt(e['bound_empirical_s'])} |")
    L += ["", _PLOTS_LINE, ""]
    return "\n".join(L)


_PLOTS_LINE = ("Plots: violations_attitude.png (sphere x box), violations_attitude_local.png (near the "
               "equilibrium, homogeneous coordinates), violations_position.png, lemma2.png.")
