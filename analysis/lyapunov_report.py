"""``quadsym lyapunov``: the runner, plots and Markdown of :mod:`quadsym_analysis.lyapunov`.

:func:`run_lyapunov` computes (quadsym_analysis.lyapunov.lyapunov_results) and writes one output
set (quadsym.outputs: all of it or nothing) into ``out_dir``: ``lyapunov.json``,
``lyapunov.md``, ``manifest.json`` and the PNG plots.  Numbers, tables, JSON and figures
go through quadsym.report (non-finite JSON numbers are null).
"""
from dataclasses import replace

import numpy as np

from quadsym.outputs import OutputSet
from quadsym.params import CONTROLLERS, DEFAULT_CONTROLLER, Params
from quadsym.report import figure, fmt, md_table, save_figure, write_json, write_text
from quadsym.settings import record
from quadsym.validation import ParameterError

from .settings import LyapunovSettings



def run_lyapunov(out_dir, controller=DEFAULT_CONTROLLER, gains=None, settings=None,
                 plots=True, beta_2_scan=False, check_hybrid_law=False, robustness_n=None,
                 interval=None, params=None, params_record=None, verdict_budget=None, progress=None,
                 scan_boxes=None, region_flights=False):
    """Run every check and write ``lyapunov.json``, ``lyapunov.md`` and PNGs into ``out_dir``.

    Parameters
    ----------
    out_dir : str
        Destination folder: receives one complete output set (an earlier one there is
        replaced whole) or is left as it was (quadsym.outputs).
    controller : "ft" or "pd"
        Finite-time gains or the PD of Remark 3 (exponents 1).
    gains : quadsym.params.Gains, optional
        Default: the paper's section 4 gains.
    settings : quadsym_analysis.settings.LyapunovSettings, optional
        Sample sizes (states per domain), seed, boxes (rad/s, m, m/s), IPOPT starts, run
        lengths (s), rate (Hz) and Lemma 2 gain sets; default ``LyapunovSettings()``, at
        the rate of ``params``.
    plots : bool
        Write the PNG plots.
    beta_2_scan : bool
        Also bisect the smallest beta_2 at which every attitude inequality holds for these
        beta_1 and r (:func:`quadsym_analysis.beta2_scan.scan`): the ``beta_2_scan`` block.
    check_hybrid_law : bool
        Also check the sign-invariant hybrid attitude law
        (:func:`quadsym_analysis.attitude_law_lyapunov.run_attitude_law_lyapunov`): the
        ``attitude_law_hybrid`` block.
    robustness_n : int, optional
        Draws per robustness campaign of the beta_2 scan
        (:func:`quadsym_analysis.beta2_scan.robustness_comparison`, its ``robustness`` block);
        default :data:`quadsym_analysis.beta2_scan.ROBUSTNESS_N`; 0 leaves the block out.
    interval : dict, optional
        Settings (check, budget_s, progress) of the rigorous interval check of the attitude
        inequality for these gains (:func:`quadsym_analysis.attitude_interval.interval_check`):
        the ``interval_check`` block.  None (default): not run.
    params : quadsym.Params, optional
        The vehicle and configuration the simulations fly (default the paper's);
        ``gains``, when given, replace its gains.
    params_record : dict, optional
        Where ``params`` came from (:func:`quadsym.params_flags.resolve`), recorded in the
        output manifest.
    verdict_budget : float, optional
        Wall-clock budget (s) of each rigorous interval check of the verdicts
        (:func:`quadsym_analysis.verdicts.verdicts`); default
        :data:`quadsym_analysis.verdicts.INTERVAL_BUDGET_S`; 0: no interval check.
    progress : callable, optional
        Receives progress lines of the rigorous checks.
    scan_boxes : int, optional
        Budget in boxes per inequality of the rigorous beta_2 scan run beside the sampled
        checks (:mod:`quadsym_analysis.region_report`; the ``beta_2_threshold`` and
        ``region_of_attraction`` blocks); default
        :data:`quadsym_analysis.beta2_proof.SCAN_BOXES`; 0: neither block.
    region_flights : bool
        Also fly the certified region's box (:mod:`quadsym_analysis.region_flights`).

    Returns
    -------
    dict
        The content of ``lyapunov.json`` (its ``verdicts`` block first among the results).
    """
    if controller not in CONTROLLERS:
        raise ParameterError(f"controller = {controller!r} must be one of {CONTROLLERS}")
    from quadsym.outputs import check_output_set
    check_output_set(out_dir, "lyapunov")          # before the maths' imports (scipy, 0.5 s) and work
    from .lyapunov import lyapunov_results
    params = Params() if params is None else params
    s = LyapunovSettings(rate_hz=params.config.rate_hz) if settings is None else settings
    if not isinstance(s, LyapunovSettings):
        raise ParameterError(f"settings = {s!r} must be a LyapunovSettings")
    if gains is not None:
        params = replace(params, gains=gains)
    args = {k: v for k, v in record(s).items() if k != "seed"}
    if params_record is not None:
        args["params"] = params_record
    args.update(controller=controller, plots=bool(plots), gains=vars(params.gains),
                beta_2_scan=bool(beta_2_scan), robustness_n=robustness_n,
                check_hybrid_law=bool(check_hybrid_law))
    if interval:
        args.update(interval={k: v for k, v in interval.items() if k != "progress"})
    from .verdicts import INTERVAL_BUDGET_S, verdicts
    verdict_budget = INTERVAL_BUDGET_S if verdict_budget is None else float(verdict_budget)
    from .beta2_proof import SCAN_BOXES
    from . import region_report
    scan_boxes = SCAN_BOXES if scan_boxes is None else int(scan_boxes)
    args.update(verdict_budget=verdict_budget, scan_boxes=scan_boxes, region_flights=bool(region_flights))
    with OutputSet(out_dir, "lyapunov", args, seed=s.seed) as out:
        extras = region_report.start(params, controller, scan_boxes)
        try:
            result, data = lyapunov_results(controller, params, s)
        except BaseException:
            if extras is not None:
                extras.close()
            raise
        known = {}
        if interval:        # --interval's own check first, then reused by the verdicts
            from .attitude_interval import interval_check
            g = params.gains_for("ft")
            result["interval_check"] = interval_check(g.beta_1, g.beta_2, g.r, **interval)
            if controller == "ft":
                known[interval.get("check", "dV2")] = result["interval_check"]
        result = dict(verdicts=verdicts(result, verdict_budget, progress, known), **result)
        try:
            curves = region_report.finish(extras, result, data, params, region_flights)
        finally:
            if extras is not None:
                extras.close()
        g = params.gains_for("ft")
        if beta_2_scan:
            from .beta2_scan import SCAN_STARTS, scan
            result["beta_2_scan"] = scan(beta_1=g.beta_1, r=g.r, lower=g.beta_2,
                                         upper=max(20.0, 4 * g.beta_2), tol=0.05,
                                         samples=min(s.samples, 50_000), seed=s.seed,
                                         starts=min(s.starts, SCAN_STARTS))
            from .beta2_scan import flight_comparison
            compared = (g.beta_2, result["beta_2_scan"]["beta_2_min_empirical"])
            result["beta_2_scan"]["flight"] = flight_comparison(compared, params)
            from .beta2_scan import ROBUSTNESS_N, robustness_comparison
            n_rob = ROBUSTNESS_N if robustness_n is None else int(robustness_n)
            if n_rob > 0:
                result["beta_2_scan"]["robustness"] = robustness_comparison(compared, params, n=n_rob)
        if check_hybrid_law:
            from .attitude_law_lyapunov import run_attitude_law_lyapunov
            result["attitude_law_hybrid"] = run_attitude_law_lyapunov(
                None, samples=min(s.samples, 100_000), seed=s.seed, beta_1=g.beta_1,
                beta_2=g.beta_2, r=g.r)
        write_json(out.path / "lyapunov.json", result)
        names = _plots(out.path, data) if plots else []
        if plots and region_report.plot(out.path, result, curves):
            names.append("region_of_attraction.png")
        if plots and "beta_2_scan" in result:
            from .beta2_report import plot_robustness, plot_scan
            names.append(plot_scan(out.path, result["beta_2_scan"]))
            if "robustness" in result["beta_2_scan"]:
                names.append(plot_robustness(out.path, result["beta_2_scan"]["robustness"]))
        write_text(out.path / "lyapunov.md", markdown(result, names))
    return result


def panel_title(name, residual, domain, shown):
    """The title of a violations panel: the fraction that holds over the whole domain's
    sample, its count, the domain and how many points are drawn -- the same fraction and
    count as the report's per-domain column (:func:`quadsym_analysis.lyapunov_checks.summarise`).

    Parameters
    ----------
    name : str
        The inequality.
    residual : numpy.ndarray
        Its residual at every sampled state of the domain.
    domain : str
        The domain's name (``sampled_sphere_box``, ...).
    shown : int
        Points drawn.

    Returns
    -------
    str
        Two lines.
    """
    from . import lyapunov_checks as lc
    s = lc.summarise(residual, np.zeros((np.size(residual), 1)), ("x",))
    return (f"{name}: {fmt(s['holds_fraction'], decimals=4)} of {s['points']} hold\n"
            f"{domain}, {shown} shown")


def _violation_panels(path, x, y, outcomes, k, xlabel, ylabel, domain):
    """Three panels (dV2, eq48, eq52): states that hold in grey, violations in red.  Each
    title names the sampling domain (the ``sampled_*`` source of the report's table) and the
    count it shows and holds over; the table's per-domain fraction is the same number."""
    from . import lyapunov_checks as lc
    fig, axs = figure(1, 3, figsize=(15, 4.5), layout="constrained")
    for ax, name in zip(axs, ("dV2", "eq48", "eq52")):
        ok = outcomes[name][:k] <= lc.TOLERANCE
        ax.scatter(x[ok], y[ok], s=1, c="0.7", label="holds")
        ax.scatter(x[~ok], y[~ok], s=2, c="r", label="violated")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title(panel_title(name, outcomes[name], domain, k), fontsize=10)
        ax.legend(loc="upper right", markerscale=5)
    save_figure(fig, path)
    return path.name


def _plots(out, data):
    """Write the plots; returns their file names."""
    Xs, o_s, Xl, o_l, g = data["Xs"], data["o_s"], data["Xl"], data["o_l"], data["gains"]
    names = []
    ang = 2 * np.arccos(np.clip(np.abs(Xs[:, 0]), 0, 1))
    wn = np.linalg.norm(Xs[:, 4:7], axis=1)
    k = min(Xs.shape[0], 30000)
    names.append(_violation_panels(out / "violations_attitude.png", ang[:k], wn[:k], o_s, k,
                                   "angle error 2 arccos|e0| (rad)", "|Omega_e| (rad/s)",
                                   "sampled_sphere_box"))
    # near the equilibrium, in homogeneous coordinates: |e_v| against |sig^(1/r_2)(Omega_e)|
    k = min(Xl.shape[0], 30000)
    x = np.linalg.norm(Xl[:k, 1:4], axis=1)
    y = np.linalg.norm(np.abs(Xl[:k, 4:7]) ** (1.0 / g.r_2), axis=1)
    names.append(_violation_panels(out / "violations_attitude_local.png", x, y, o_l, k,
                                   "|e_v|", "|sig^(1/r_2)(Omega_e)|", "sampled_local (near e = 1)"))
    if data["pos_plot"] is not None:
        X, dV = data["pos_plot"]
        fig, ax = figure(figsize=(6, 5), layout="constrained")     # room for the colour bar
        sc = ax.scatter(X[:, 0], X[:, 1], c=dV, s=2, cmap="viridis")
        fig.colorbar(sc, label="dV/dt of (20)")
        ax.set_xlabel("e_x (m)")
        ax.set_ylabel("de_x/dt (m/s)")
        ax.set_title(f"position x: max dV/dt = {fmt(dV.max(), sig=3)}")
        names.append(save_figure(fig, out / "violations_position.png").name)
    curves = data["curves"]
    if curves:
        fig, ax = figure(figsize=(8, 5))
        styles = ("--", ":", "-.", (0, (5, 1, 1, 1)))
        for i, (label, (t, V2), res) in enumerate(curves):
            line, = ax.semilogy(t, np.maximum(V2, 1e-16), label=f"{label}")
            # bounds that coincide (the paper's gains and beta_2 = 10 both give 17.83 s: the
            # bound does not depend on beta_2) are told apart by their dash pattern
            ax.axvline(res["bound_paper_s"], color=line.get_color(), ls=styles[i % len(styles)],
                       lw=1.2, label=f"{label}: bound {fmt(res['bound_paper_s'], sig=4)} s")
        thr = curves[0][2]["settling_threshold_V2"]
        ax.axhline(thr, color="k", lw=0.5, label=f"settling threshold V2 = {fmt(thr)}")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("V2 (39)")
        ax.set_title("V2 along the simulated run; vertical: Lemma 2 bound with c of (52)")
        ax.legend(loc="upper right", fontsize=7)
        names.append(save_figure(fig, out / "lemma2.png").name)
    return names


def markdown(res, plots=()):
    """The Markdown report of :func:`run_lyapunov` (from its JSON content; ``plots``: the
    PNG names written, empty when none were).

    Parameters
    ----------
    res : dict
        Result of :func:`run_lyapunov` (the content of lyapunov.json).
    plots : sequence of str
        Names of the PNG files written.

    Returns
    -------
    str
        The report.
    """
    L = [f"# Lyapunov checks ({res['controller']})", ""]
    if "verdicts" in res:
        L += verdict_markdown(res["verdicts"])
    g = res["gains"]
    L.append(f"Gains: K_p = ({fmt(g['K_p'])}), K_d = ({fmt(g['K_d'])}), alpha_1 = {fmt(g['alpha_1'])}, "
             f"alpha_2 = {fmt(g['alpha_2'])}, beta_1 = {fmt(g['beta_1'])}, beta_2 = {fmt(g['beta_2'])}, "
             f"r = {fmt(g['r'])} (r_2 = {fmt(g['r_2'])}, r_3 = {fmt(g['r_3'])}).  Samples per domain: "
             f"{res['samples']}, seed {res['seed']}, tolerance {fmt(res['tolerance'])}.")
    d = res["domains"]
    ob = fmt(d["attitude_sphere_box"]["omega_box_rad_s"])
    eb, db = fmt(d["position_box"]["e_box_m"]), fmt(d["position_box"]["de_box_m_s"])
    L += ["", f"Domains: attitude e uniform on S^3 with Omega_e in [-{ob}, {ob}]^3 rad/s; "
          f"local: |e_v| <= {fmt(d['attitude_local']['ev_radius'])}, e0 > 0, |Omega_e,j| <= "
          f"{fmt(d['attitude_local']['omega_box_rad_s'], sig=3)} rad/s; position (e, de) in "
          f"[-{eb}, {eb}] m x [-{db}, {db}] m/s per axis; trajectory: "
          f"{fmt(d['trajectory']['duration_s'])} s of the section 4 run at "
          f"{fmt(d['trajectory']['rate_hz'])} Hz.", ""]
    rows = []
    for c in res["checks"]:
        w = c["worst"] or {}
        rows.append([c["name"], c["description"], _per_domain(c["by_source"]),
                     fmt(c["violations"]), fmt(w.get("value")), w.get("source", "-")])
    L.append(md_table(["check", "inequality", "holds per domain (fraction of count)", "violations",
                       "worst value", "worst found by"], rows, align=("l", "l", "l", "r", "r", "l")))
    L += ["Worst states (attitude: e0..e3, Omega_e rad/s; position: e m, de m/s):", ""]
    for c in res["checks"]:
        w = c["worst"]
        if w and w["value"] is not None and w["value"] > res["tolerance"]:
            st = ", ".join(f"{k}={fmt(v)}" for k, v in w["state"].items())
            L.append(f"- {c['name']}: {fmt(w['value'])} at ({st})")
    L += ["", "Where attitude violations concentrate (sphere x box samples):", ""]
    for c in res["checks"]:
        cc = c.get("concentration")
        if cc and cc.get("violations"):
            L.append(f"- {c['name']}: {cc['violations']} violations; e0 < 0 in "
                     f"{fmt(cc['fraction_e0_negative'], decimals=3)}; median |e_v| "
                     f"{fmt(cc['ev_norm_quartiles'][1], sig=3)}, median |Omega_e| "
                     f"{fmt(cc['omega_e_norm_quartiles'][1], sig=3)} rad/s, median |xi| "
                     f"{fmt(cc['xi_norm_quartiles'][1], sig=3)}, median angle error "
                     f"{fmt(cc['angle_error_quartiles_rad'][1], sig=3)} rad")
    L += ["", "## Constants of the proof", ""]
    for key, v in res["constants"].items():
        L.append(f"- {key}: {v if isinstance(v, str) else fmt(v)}")
    if res["lemma2"]:
        L += ["", "## Lemma 2", "",
              "T <= V2(0)^(1-a)/(c (1-a)) with a = (1+r_2)/2, c = rho^(-a) from (52); settling = "
              "first time after which V2 stays below the threshold; 'c empirical' is the largest c "
              "with dV2/dt + c V2^a <= 0 along the run ('-': none exists, dV2/dt > 0 somewhere on "
              "the run).", ""]
        rows = [[e["label"], fmt(e["beta_1"]), fmt(e["beta_2"]), fmt(e["r"]), fmt(e["V2_0"]),
                 fmt(e["bound_paper_s"]), fmt(e["settling_time_s"]), fmt(e["within_paper_bound"]),
                 fmt(e["c_empirical"]), fmt(e["bound_empirical_s"])] for e in res["lemma2"]]
        L.append(md_table(["gains", "beta_1", "beta_2", "r", "V2(0)", "bound (s)", "settling (s)",
                           "within", "c empirical", "bound with c empirical (s)"], rows,
                          align=("l",) + ("r",) * 6 + ("l", "r", "r")))
    if "beta_2_scan" in res:
        from .beta2_report import scan_markdown
        L += scan_markdown(res["beta_2_scan"])
    if "attitude_law_hybrid" in res:
        L += ["", "## The sign-invariant hybrid attitude law", "",
              "Checks of the hybrid law (docs/attitude_law.md) are in lyapunov.json under "
              "`attitude_law_hybrid`; `python -m quadsym_analysis.attitude_law_lyapunov --out-dir DIR` "
              "writes their own report."]
    L += interval_markdown(res)
    from .region_report import markdown as region_markdown
    L += region_markdown(res)
    L += ["", ("Plots: " + ", ".join(plots) + ".") if plots else "Plots: not written (--no-plots).", ""]
    return "\n".join(L)


def _per_domain(parts):
    """'0.9642 of 200000 sampled_sphere_box; ...': each domain's own fraction and count."""
    return "; ".join(f"{fmt(p['holds_fraction'], decimals=4)} of {p['points']} {k}"
                     for k, p in parts.items() if p and p.get("holds_fraction") is not None)


def verdict_markdown(block):
    """The verdict table that opens the report (:mod:`quadsym_analysis.verdicts`).

    Parameters
    ----------
    block : dict
        The ``verdicts`` block of lyapunov.json.

    Returns
    -------
    list of str
        Markdown lines.
    """
    from .verdicts import verdict_counts
    n = verdict_counts(block)
    L = ["## Verdicts", "",
         "proved: a rigorous enclosure shows it on the stated domain; refuted: a certified "
         "counterexample (the residual's interval enclosure at the state is > 0); not refuted: "
         "no counterexample in the samples and IPOPT searches; undecided: the rigorous check ran "
         "out of budget, or violations no certifier confirms.  Exit code 1 when anything is "
         "refuted (docs/analysis.md).", "",
         "Summary: " + ", ".join(f"{v} {k}" for k, v in n.items()) + ".", ""]
    rows = []
    for name, v in block.items():
        if v["verdict"] == "refuted":
            w = v["witness"]
            st = ", ".join(f"{k}={fmt(x)}" for k, x in w["state"].items())
            lo = w["value"][0]
            ev = f"residual >= {fmt(lo, sig=6)} at ({st})"
        elif v["verdict"] == "proved":
            ev = v["domain"]
        else:
            ev = v.get("reason", "")
            if v.get("coverage") is not None:
                ev += f" (coverage {fmt(v['coverage'], decimals=6)})"
        rows.append([name, f"**{v['verdict']}**", v["method"], ev, fmt(v["seconds"], decimals=2)])
    L.append(md_table(["inequality", "verdict", "method", "evidence", "seconds"], rows,
                      align=("l", "l", "l", "l", "r")))
    L.append("")
    return L


def interval_markdown(res):
    """Lines of the report section of the ``interval_check`` block (none without it).

    Parameters
    ----------
    res : dict
        Result of :func:`run_lyapunov`.

    Returns
    -------
    list of str
        Markdown lines; empty without an ``interval_check`` block.
    """
    b = res.get("interval_check")
    if not b:
        return []
    L = ["", "## Rigorous interval check of the attitude inequality", "",
         f"Gains beta_1 = {fmt(b['beta_1'])}, beta_2 = {fmt(b['beta_2'])}, r = {fmt(b['r'])}; statement: "
         f"{b['statement']}.", "",
         f"Domain: the homogeneous sphere {b['domain']['sphere']}; {b['domain']['faces']}; "
         f"{b['domain']['theta']}; excluded: {b['domain']['excluded']}.", ""]
    verdict = ("**Proved**: every box decided" if b["proved"] else
               "**Not proved**" + (" (counterexample found)" if b["counterexample"] else
                                   " within the budget"))
    L.append(md_table(["result", "coverage of the sphere", "boxes proved", "boxes undecided",
                       "boxes evaluated", "max depth", "seconds"],
                      [[verdict, fmt(b["coverage"], sig=6), fmt(b["boxes_proved"]),
                        fmt(b["boxes_undecided"]), fmt(b["boxes_evaluated"]), fmt(b["max_depth"]),
                        fmt(b["seconds"], sig=3)]], align=("l",) + ("r",) * 6))
    if b["counterexample"]:
        c = b["counterexample"]
        st = ", ".join(f"{k}={fmt(v, sig=4)}" for k, v in c["state"].items())
        L += [f"Counterexample: the interval lower bound of sup_theta G at a sphere point is "
              f"{fmt(c['lower_bound'], sig=4)} > 0; a state there: ({st}).", ""]
    if b["max_centre_value"] is not None:
        L += [f"Largest value of sup_theta G seen at a box centre: {fmt(b['max_centre_value'], sig=4)}.", ""]
    L.append(f"Arithmetic: {b['arithmetic']}.")
    return L
