"""The report of ``quadsym lyapunov --beta-2-scan``: its Markdown section and its two figures.

The empirical scan (:mod:`quadsym_analysis.beta2_scan`): the smallest beta_2 at which every
attitude inequality holds on the samples and survives IPOPT, what it costs in the section 4
flight, and the robustness campaigns at the paper's beta_2 and at that one.
"""
import numpy as np

from quadsym.report import figure, fmt, md_table, save_figure


def scan_markdown(b):
    """The Markdown section of the ``beta_2_scan`` block.

    Parameters
    ----------
    b : dict
        The ``beta_2_scan`` block of lyapunov.json.

    Returns
    -------
    list of str
        Markdown lines.
    """
    L = ["", "## The smallest beta_2 the attitude inequalities hold for", "",
          f"beta_1 = {fmt(b['beta_1'])}, r = {fmt(b['r'])}: every attitude inequality holds on the "
          f"sampled domains and survives IPOPT from beta_2 = {fmt(b['beta_2_min_empirical'], sig=3)} "
          f"(bracket: {fmt(b['bracket'][0], sig=3)} fails, {fmt(b['bracket'][1], sig=3)} holds; "
          f"both ends verified); the proof's own bound (47) needs beta_2 >= "
          f"{fmt(b['beta_2_min_proof'], sig=4)} (as printed: {fmt(b['beta_2_min_proof_as_printed'], sig=4)}).", ""]
    L.append(md_table(["beta_2", "holds", "worst residual (check: value)"],
                      [[fmt(st["beta_2"], sig=4), fmt(st["holds"]),
                        "; ".join(f"{k}: {fmt(v['value'], sig=3)}" for k, v in st["worst"].items())]
                       for st in b["steps"]], align=("r", "l", "l")))
    if b.get("flight"):
        L += ["", "What the gains cost or buy in flight (FT, section 4; Table 1 under the "
              "headline 1 mm settling definition; residual over 10-20 s under the 4.2 "
              "disturbance as an angular acceleration):", "",
              md_table(["beta_2", "settling x, y, z (s)", "disturbed residual x, y, z (m)",
                        "peak rotor speed (rad/s)", "clipped samples"],
                       [[fmt(f["beta_2"], sig=4), ", ".join(fmt(v, decimals=3) for v in f["table1_ft_s"]),
                         ", ".join(fmt(v, sig=3) for v in f["disturbed_residual_m"]),
                         fmt(f["peak_rotor_speed_rad_s"], decimals=1), fmt(f["clipped_samples"])]
                        for f in b["flight"]], align=("r", "l", "l", "r", "r"))]
    if b.get("robustness"):
        L += robustness_markdown(b["robustness"])
    return L


def plot_scan(out, b):
    """beta2_scan.png: the worst residual of each attitude inequality at every bisected beta_2
    (symmetric log scale: > 0 is a violation), the bracket shaded, the proof's bound named.

    Parameters
    ----------
    out : pathlib.Path
        Output folder.
    b : dict
        The ``beta_2_scan`` block of lyapunov.json.

    Returns
    -------
    str
        The file name.
    """
    from . import lyapunov_checks as lc
    steps = sorted(b["steps"], key=lambda st: st["beta_2"])
    fig, ax = figure(figsize=(8, 4.5))
    x = [st["beta_2"] for st in steps]
    for name in steps[0]["worst"]:
        y = [st["worst"][name]["value"] for st in steps]
        ax.plot(x, y, "o-", ms=4, label=name)
    ax.set_yscale("symlog", linthresh=1e-6)
    ax.axhline(lc.TOLERANCE, color="k", lw=0.6)
    ax.axvspan(*b["bracket"], color="0.85", label="final bracket [fails, holds]")
    ax.set_xlabel("beta_2 of (32), 1/s (beta_1 = %g, r = %.4g)" % (b["beta_1"], b["r"]))
    ax.set_ylabel("worst residual (> 0: violated)")
    ax.set_title(f"Attitude inequalities hold from beta_2 = {b['beta_2_min_empirical']:.3g}; "
                 f"the proof's (47) needs {b['beta_2_min_proof']:.4g}")
    ax.legend(fontsize=8, loc="upper right")
    save_figure(fig, out / "beta2_scan.png")
    return "beta2_scan.png"


def plot_robustness(out, rob):
    """beta2_robustness.png: per robustness campaign, the outcome fractions of FT and PD for
    each beta_2 (stacked bars) and the success rate per octile of the motor-lag draw.

    Parameters
    ----------
    out : pathlib.Path
        Output folder.
    rob : dict
        The ``robustness`` block of the scan.

    Returns
    -------
    str
        The file name.
    """
    classes = [k for k in rob["campaigns"][0]["runs"][0]["controllers"]["ft"]["fractions"]]
    ncamp = len(rob["campaigns"])
    fig, axs = figure(ncamp, 2, figsize=(12, 3.8 * ncamp), layout="constrained", squeeze=False)
    for (ax_bar, ax_tau), camp in zip(axs, rob["campaigns"]):
        bars = [(f"{c.upper()}\nbeta_2 = {fmt(run['beta_2'], sig=4)}", run["controllers"][c]["fractions"])
                for c in _run_controllers(camp) for run in camp["runs"]]
        bottoms = np.zeros(len(bars))
        for j, k in enumerate(classes):
            h = np.array([fr[k] for _, fr in bars])
            if np.any(h > 0):
                ax_bar.bar(range(len(bars)), h, bottom=bottoms, color=f"C{j}", label=k)
            bottoms += h
        ax_bar.set_xticks(range(len(bars)), [lab for lab, _ in bars], fontsize=8)
        ax_bar.set_ylabel("fraction of runs")
        ax_bar.set_ylim(0, 1)
        knobs = ", ".join(f"{k}={fmt(v)}" for k, v in camp["knobs"].items())
        ax_bar.set_title(f"{camp['name']} ({knobs}): outcomes", fontsize=9)
        ax_bar.legend(fontsize=7, loc="upper right")
        e = np.array(camp["tau_m_edges_s"])
        mids = 0.5 * (e[1:] + e[:-1])
        for c, ls in zip(_run_controllers(camp), ("-", "--")):
            for i, run in enumerate(camp["runs"]):
                y = [np.nan if v is None else v for v in run["success_by_tau_m"][c]]
                ax_tau.plot(mids * 1e3, y, "o" + ls, color=f"C{i}", ms=4,
                            label=f"{c.upper()}, beta_2 = {fmt(run['beta_2'], sig=4)}")
        ax_tau.set_ylim(-0.05, 1.05)
        ax_tau.set_xlabel("motor time constant tau_m drawn (ms), octiles")
        ax_tau.set_ylabel("success rate")
        ax_tau.set_title(f"{camp['name']}: success against motor lag", fontsize=9)
        ax_tau.legend(fontsize=7)
    save_figure(fig, out / "beta2_robustness.png")
    return "beta2_robustness.png"


def _run_controllers(camp):
    """The controllers a robustness campaign flew, in order."""
    return list(camp["runs"][0]["controllers"])


def robustness_markdown(rob):
    """The robustness part of the beta_2 section: outcome fractions and statistics per
    campaign, beta_2 and controller, and the paired comparison of the beta_2 values.

    Parameters
    ----------
    rob : dict
        The ``robustness`` block of the scan.

    Returns
    -------
    list of str
        Markdown lines.
    """
    ref = rob["beta_2"][0]
    crit = rob["criteria"]
    L = ["", "### Robustness: the same campaigns for each beta_2", "",
         "The campaigns " + "; ".join(f"{c['name']} ({', '.join(f'{k}={fmt(v)}' for k, v in c['knobs'].items())})"
                                      for c in rob["campaigns"])
         + f" ({rob['n']} draws, seed {rob['seed']}, "
         f"{fmt(rob['duration_s'])} s, band {fmt(crit['band'])} m), flown by FT and PD for beta_2 = "
         + ", ".join(fmt(b, sig=4) for b in rob["beta_2"]) + " (the other gains unchanged; PD is "
         "Remark 3's with the same beta), the same draws and noise for every beta_2; "
         f"{fmt(rob['wall_s'], decimals=1)} s of flying. Fractions of the runs per outcome "
         "class; medians over the runs where defined; 'flipped' = left Assumption 1 in flight.", ""]
    classes = list(rob["campaigns"][0]["runs"][0]["controllers"]["ft"]["fractions"])
    rows = []
    for camp in rob["campaigns"]:
        for run in camp["runs"]:
            for c, r in run["controllers"].items():
                lo, hi = r["success_ci95"]
                rows.append([camp["name"], fmt(run["beta_2"], sig=4), c.upper(),
                             fmt(run["theta_c_beta_2"][c], sig=4)]
                            + [fmt(r["fractions"][k], decimals=3) for k in classes]
                            + [f"[{fmt(lo, decimals=3)}, {fmt(hi, decimals=3)}]",
                               fmt(r["t_conv_median_s"], sig=3), fmt(r["res_norm_median_m"], sig=3),
                               fmt(r["peak_tilt_median_deg"], sig=3), fmt(r["left_a1_in_flight"])])
    L.append(md_table(["campaign", "beta_2", "controller", "beta_2 in theta_c"] + classes
                      + ["success 95 % CI", "median t_conv (s)", "median residual (m)",
                         "median peak tilt (deg)", "flipped"], rows,
                      align=("l", "r", "l", "r") + ("r",) * (len(classes) + 5)))
    L += [f"Paired by draw against beta_2 = {fmt(ref, sig=4)} (the same draw converges with this "
          "beta_2 only / with the reference only; Newcombe 95 % interval; exact McNemar test; "
          "'runs differing': draws whose final position differs, i.e. the gains reached the loop):", ""]
    rows = []
    for camp in rob["campaigns"]:
        for pair in camp["paired_beta_2"]:
            for c in _run_controllers(camp):
                p = pair[c]
                lo, hi = p["success_diff_ci95"]
                rows.append([camp["name"], fmt(pair["beta_2"], sig=4), c.upper(), fmt(p["this_only"]),
                             fmt(p["reference_only"]), fmt(p["both"]), fmt(p["neither"]),
                             f"{p['success_diff']:+.3f}", f"[{lo:+.3f}, {hi:+.3f}]",
                             fmt(p["mcnemar_exact_p"], sig=3), fmt(p["runs_differing"])])
    L.append(md_table(["campaign", "beta_2", "controller", "this only", "reference only", "both",
                       "neither", "success difference", "95 % CI", "McNemar p", "runs differing"],
                      rows, align=("l", "r", "l") + ("r",) * 8))
    L += ["Each campaign again: " + "; ".join(f"`{cmd}`" for camp in rob["campaigns"]
                                               for cmd in camp["commands"]) + "."]
    return L
