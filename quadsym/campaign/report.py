"""The outputs of a campaign: runs.csv (one row per draw and controller), summary.json
(:func:`quadsym.campaign.statistics.summarize`), summary.md and PNG figures, all written by
:func:`write_outputs`.
"""
import csv
import math
import os

import numpy as np

from ..params import Params
from ..report import figure, md_table, save_figure, write_json, write_text
from .outcomes import FAILURE_CLASSES, OUTCOME_NAMES
from .sampling import draw_names
from .statistics import summarize

#: Files every campaign writes (figures come in addition unless plots are off).
TABLE_FILES = ("runs.csv", "summary.json", "summary.md")


def write_outputs(out_dir, result, plots=True):
    """Write every output of a campaign: the one function that writes a campaign's files.

    Parameters
    ----------
    out_dir : str or path
        Folder of the outputs (created if missing): runs.csv, summary.json, summary.md
        and the figures; files of these names are replaced.
    result : CampaignResult
        What :func:`quadsym.campaign.runner.run_campaign` returned.
    plots : bool
        Also write histograms.png and (with an active knob) success_vs_knobs.png.

    Returns
    -------
    (list of str, dict)
        The names of the files written and the summary (as in summary.json).
    """
    os.makedirs(out_dir, exist_ok=True)
    write_csv(os.path.join(out_dir, "runs.csv"), result)
    s = summarize(result)
    write_json(os.path.join(out_dir, "summary.json"), s, indent=2)   # non-finite -> null
    write_text(os.path.join(out_dir, "summary.md"), markdown(s))
    files = list(TABLE_FILES)
    if plots:
        files += plot(out_dir, result)
    return files, s


def rows(result):
    """Per-run table: the header and an iterator over the rows (one per draw and controller).

    Parameters
    ----------
    result : CampaignResult
        What :func:`quadsym.campaign.runner.run_campaign` returned.

    Returns
    -------
    header : list of str
        ``draw``, ``controller``, the draw names, :data:`OUTCOME_NAMES` and
        ``final_x``, ``final_y``, ``final_z`` (m).
    rows : iterator of list
        One row per controller and draw, in that order.
    """
    names = draw_names(result.spec)
    header = ["draw", "controller", *names, *OUTCOME_NAMES, "final_x", "final_y", "final_z"]

    def each():
        for c, t in result.table.items():
            for i in range(result.spec.n):
                r = [i, c, *(result.draws[k][i] for k in names)]
                r += [t[n][i] for n in OUTCOME_NAMES]
                r += list(t["final_pos"][i])
                yield r
    return header, each()


def write_csv(path, result):
    """The per-run table as CSV (floats with 10 significant digits, NaN as empty, bools as 0/1).

    Parameters
    ----------
    path : str or path
        The file to write (runs.csv; replaced).
    result : CampaignResult
        What :func:`quadsym.campaign.runner.run_campaign` returned.
    """
    header, body = rows(result)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for r in body:
            w.writerow([_fmt(v) for v in r])


def plot(out_dir, result):
    """Histograms of the outcomes and success rate against each active knob (PNG); the file names.

    Parameters
    ----------
    out_dir : str or path
        Existing folder the figures are written to.
    result : CampaignResult
        What :func:`quadsym.campaign.runner.run_campaign` returned.

    Returns
    -------
    list of str
        ``histograms.png`` and, when a knob is > 0, ``success_vs_knobs.png``.
    """
    written = []
    colors = {"ft": "C0", "pd": "C1"}
    fig, axs = figure(1, 4, figsize=(16, 3.6))
    for ax, (col, lab) in zip(axs, (("t_conv", "convergence time (s)"),
                                     ("res_norm", "log10 residual |p - p_d| (m), last window"),
                                     ("peak_tilt_deg", "peak tilt (deg)"),
                                     ("sat_frac", "fraction of samples saturated"))):
        # the residual spans decades: its log10 on a linear axis (a log axis's minor tick
        # labels cost more than the rest of the figure)
        tr = (lambda x: np.log10(x[x > 0])) if col == "res_norm" else (lambda x: x)
        vals = {c: tr(t[col][np.isfinite(t[col])]) for c, t in result.table.items()}
        allv = np.concatenate(list(vals.values())) if vals else np.array([])
        if not allv.size:
            ax.text(0.5, 0.5, "no run", ha="center", va="center", transform=ax.transAxes)
        if allv.size:
            bins = np.linspace(allv.min(), allv.max() + 1e-12, 30)
            for c, v in vals.items():    # one artist per histogram (not one per bar)
                counts, _ = np.histogram(v, bins=bins)
                ax.stairs(counts, bins, fill=True, alpha=0.55, color=colors.get(c), label=c.upper())
        ax.set_xlabel(lab)
        if ax.get_legend_handles_labels()[0]:
            ax.legend()
    axs[0].set_ylabel("runs")
    save_figure(fig, os.path.join(out_dir, "histograms.png"))
    written.append("histograms.png")
    active = [k for k, v in result.spec.knobs if v > 0]
    if active:
        var = {k: col for k, (col, _) in KNOB_AXES.items()}
        ncol = min(4, len(active))
        nrow = -(-len(active) // ncol)
        fig, axs = figure(nrow, ncol, figsize=(4 * ncol, 3.2 * nrow),
                          squeeze=False)
        for ax, k in zip(axs.flat, active):
            x = _knob_value(result, k, var[k])
            edges = np.unique(np.quantile(x, np.linspace(0, 1, 9)))
            if edges.size < 2:
                edges = np.array([x.min(), x.max() + 1e-12])
            mids = 0.5 * (edges[1:] + edges[:-1])
            for c, t in result.table.items():
                idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, edges.size - 2)
                rate = [t["converged"][idx == j].mean() if np.any(idx == j) else np.nan
                        for j in range(edges.size - 1)]
                ax.plot(mids, rate, "o-", color=colors.get(c), label=c.upper())
            ax.set_ylim(-0.05, 1.05)
            ax.set_xlabel(f"{k}: {KNOB_AXES[k][1]}")    # what is plotted, in its own unit
            ax.set_ylabel("success rate")
            ax.legend()
        for ax in list(axs.flat)[len(active):]:
            ax.axis("off")
        save_figure(fig, os.path.join(out_dir, "success_vs_knobs.png"))
        written.append("success_vs_knobs.png")
    return written


#: knob -> (the draw column success is plotted against (None: the offset's norm), the axis
#: label with that column's unit).  A relative knob draws the true value, so its axis is
#: in the parameter's unit (kg for mass), not relative.
KNOB_AXES = {
    "mass": ("m", "true mass m (kg)"),
    "inertia": ("Jxx", "true inertia Jxx (kg m^2)"),
    "b": ("b", "true rotor lift coefficient b (N/(rad/s)^2)"),
    "kappa": ("kappa", "true rotor drag coefficient kappa (N m/(rad/s)^2)"),
    "attitude": ("tilt0_deg", "initial tilt (deg)"),
    "position": (None, "|p0 - p0_paper| (m)"),
    "velocity": (None, "|v0| (m/s)"),
    "target": (None, "|p_d - p_d,paper| (m)"),
    "dist_amp": ("dist_amp_1", "disturbance amplitude A_1 (the case's unit)"),
    "dist_freq": ("dist_freq_1", "disturbance frequency w_1 (rad/s)"),
    "motor_lag": ("tau_m", "motor time constant tau_m (s)"),
    "loe": ("loe", "loss of effectiveness of one rotor (fraction)"),
    "omega_max": ("omega_max_p", "true top rotor speed (rad/s)"),
    "omega_min": ("omega_min_p", "true idle rotor speed (rad/s)"),
    "noise_pos": ("noise_pos", "position noise std (m)"),
    "noise_vel": ("noise_vel", "velocity noise std (m/s)"),
    "noise_att": ("noise_att", "attitude noise std (rad)"),
    "noise_rate": ("noise_rate", "body-rate noise std (rad/s)"),
    "delay": ("delay", "probability of a one-sample delay"),
}


def _knob_value(result, k, col):
    d = result.draws
    if col is not None:
        return d[col]
    names = {"position": ("px0", "py0", "pz0"), "velocity": ("vx0", "vy0", "vz0"),
             "target": ("xd", "yd", "zd")}[k]
    base = {"position": Params().scenario.p0, "velocity": Params().scenario.v0,
            "target": Params().scenario.references[0][1]}[k]
    return np.linalg.norm(np.column_stack([d[n] - b for n, b in zip(names, base)]), axis=1)


def _fmt(v):
    if type(v) is float or type(v) is np.float64:      # most cells, first
        return f"{v:.10g}" if math.isfinite(v) else ""
    if isinstance(v, (bool, np.bool_)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return "" if not math.isfinite(v) else f"{v:.10g}"
    return v



def _gains_text(th):
    """The gains of a named theta_c (:func:`quadsym.campaign.spec.theta_c_json`) as text."""
    vec = lambda k: "(" + ", ".join(f"{th[k + a]:g}" for a in "xyz") + ")"
    return f"K_p = {vec('K_p')}, K_d = {vec('K_d')}, beta_1 = {th['beta_1']:g}, beta_2 = {th['beta_2']:g}"


def markdown(s):
    """summary.md from the summary dict ``s`` of :func:`quadsym.campaign.statistics.summarize`.

    Parameters
    ----------
    s : dict
        The summary (as in summary.json).

    Returns
    -------
    str
        The Markdown text: the campaign, the gains flown, a table per controller and,
        with FT and PD, the paired comparison.
    """
    spec = s["spec"]
    lines = [f"# Campaign: {spec['n']} draws, seed {spec['seed']}, {spec['duration']:g} s at {spec['rate_hz']:g} Hz",
             "", f"Knobs: {', '.join(f'{k}={v:g}' for k, v in spec['knobs'].items()) or 'none (paper scenario)'}; "
             f"disturbance: {spec['disturbance']}; attitude law: {spec['attitude_law']}; "
             f"measured quaternion sign: {spec['flip']}; backend: {s['backend']}; "
             f"run wall time {s['wall_s']:.2f} s.", "",
             f"Gains flown (theta_c; FT's exponents alpha_1 = {spec['gains']['alpha_1']:.4g}, "
             f"r = {spec['gains']['r']:.4g}; PD's 1 and 0, Remark 3): "
             + "; ".join(f"{c.upper()} {_gains_text(th)}" for c, th in s["theta_c"].items()) + ".", "",
             f"Converged: every axis error within {spec['criteria']['band']:g} m from t_conv on, "
             f"t_conv <= T - {spec['criteria']['hold']:g} s; residual = max |p - p_d| over the last "
             f"{spec['criteria']['window']:g} s. Failure classes in order of precedence "
             "(see quadsym.campaign.outcomes)."]
    f = lambda v, p=3: "-" if v is None else f"{v:.{p}g}"
    header = ["controller", "success", "95 % CI", *FAILURE_CLASSES[1:], "median t_conv (s)",
              "median residual (m)", "median peak tilt (deg)", "left Ass. 1 in flight"]
    rows = []
    for c, r in s["controllers"].items():
        lo, hi = r["success_ci95"]
        rows.append([c.upper(), f"{r['success_rate']:.3f}", f"[{lo:.3f}, {hi:.3f}]",
                     *(str(r["failures"][k]) for k in FAILURE_CLASSES[1:]),
                     f(r["t_conv_median_s"]), f(r["res_norm_median_m"]), f(r["peak_tilt_median_deg"]),
                     f"{r['left_a1_in_flight']} ({r['left_a1_in_flight_converged']} converged)"])
    lines += ["", md_table(header, rows).rstrip("\n")]
    if "paired" in s:
        p = s["paired"]
        lo, hi = p["success_diff_ci95"]
        lines += ["", "## FT vs PD, paired (same draws)", "",
                  f"- both converged {p['both_converged']}, FT only {p['ft_only']}, PD only {p['pd_only']}, "
                  f"neither {p['neither']}; success difference FT - PD = {p['success_diff_ft_minus_pd']:+.3f} "
                  f"(95 % CI [{lo:+.3f}, {hi:+.3f}], McNemar exact p = {p['mcnemar_exact_p']:.3g})."]
        d = p["t_conv_diff_ft_minus_pd_s"]
        if d["n"]:
            ci = "" if d["ci95"] is None else f", 95 % CI [{d['ci95'][0]:+.3f}, {d['ci95'][1]:+.3f}]"
            lines.append(f"- convergence time FT - PD over {d['n']} pairs: mean {d['mean']:+.3f} s{ci}, "
                         f"median {d['median']:+.3f} s; FT faster in {100 * p['ft_faster_frac']:.1f} %.")
        d = p["res_norm_diff_ft_minus_pd_m"]
        if d["n"]:
            lines.append(f"- residual error band FT - PD: median {d['median']:+.3g} m; median ratio FT/PD "
                         f"{p['res_norm_ratio_ft_over_pd_median']:.3g}.")
    return "\n".join(lines) + "\n"
