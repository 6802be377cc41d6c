"""The outputs of a campaign: runs.csv (one row per draw and controller), summary.json
(:func:`quadsym.campaign.statistics.summarize`), summary.md and PNG figures, all written by
:func:`write_outputs`.
"""
import csv
import math
import os

import numpy as np

from ..params import Params
from ..charts import Chart
from ..ticks import nice_ticks, padded
from ..report import md_table, write_json, write_text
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

    What they show is :func:`figure_data`; they are drawn with Pillow
    (:class:`quadsym.charts.Chart`: no matplotlib import, about 30 ms for both), at most
    5 ticks per axis, one legend per figure.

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
    data = figure_data(result)
    written = [_histograms(os.path.join(out_dir, "histograms.png"), data["histograms"])]
    if data["knobs"]:
        written.append(_success_vs_knobs(os.path.join(out_dir, "success_vs_knobs.png"),
                                         data["knobs"]))
    return written


#: Colour of each controller in every figure.
COLORS = {"ft": "C0", "pd": "C1"}

#: The histograms' panels: outcome column, x label.
HISTOGRAMS = (("t_conv", "convergence time (s)"),
              ("res_norm", "log10 residual |p - p_d| (m), last window"),
              ("peak_tilt_deg", "peak tilt (deg)"),
              ("sat_frac", "fraction of samples saturated"))


def figure_data(result):
    """What the figures show, as numbers: a small dict whatever the number of draws.

    Parameters
    ----------
    result : CampaignResult
        What :func:`quadsym.campaign.runner.run_campaign` returned.

    Returns
    -------
    dict
        ``histograms``: per panel of :data:`HISTOGRAMS`, its x label and ``None`` (no
        finite value) or ``(bin edges, {controller: counts})`` (the residual as its
        log10); ``knobs``: per active knob, its axis label (:data:`KNOB_AXES`), the middles
        of 8 quantile bins of the knob's value and ``{controller: success rate per bin}``
        (NaN for an empty bin).
    """
    hists = []
    for col, lab in HISTOGRAMS:
        # the residual spans decades: its log10 on a linear axis (a log axis's minor tick
        # labels cost more than the rest of the figure)
        tr = (lambda x: np.log10(x[x > 0])) if col == "res_norm" else (lambda x: x)
        vals = {c: tr(t[col][np.isfinite(t[col])]) for c, t in result.table.items()}
        allv = np.concatenate(list(vals.values())) if vals else np.array([])
        if not allv.size:
            hists.append((lab, None))
            continue
        bins = _bins(allv)
        hists.append((lab, (bins, {c: np.histogram(v, bins=bins)[0] for c, v in vals.items()})))
    knobs = []
    for k in (k for k, v in result.spec.knobs if v > 0):
        col, lab = KNOB_AXES[k]
        x = _knob_value(result, k, col)
        edges = np.unique(np.quantile(x, np.linspace(0, 1, 9)))
        if edges.size < 2:
            edges = np.array([x.min(), x.max() + 1e-12])
        idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, edges.size - 2)
        rates = {c: np.array([t["converged"][idx == j].mean() if np.any(idx == j) else np.nan
                              for j in range(edges.size - 1)])
                 for c, t in result.table.items()}
        knobs.append((f"{k}: {lab}", 0.5 * (edges[1:] + edges[:-1]), rates))
    return {"histograms": hists, "knobs": knobs}


def _bins(values):
    """29 bins over ``values``; a single value (or all equal) gets bins of +-5 % around it,
    or of width 0.1 from it for a value 0 (not a 1e-12-wide range, whose tick labels would
    be an unreadable offset; a zero fraction or time keeps a non-negative axis)."""
    lo, hi = float(values.min()), float(values.max())
    if hi - lo <= 1e-9 * max(1.0, abs(lo)):
        if lo == 0.0:
            hi = 0.1
        else:
            pad = 0.05 * abs(lo)
            lo, hi = lo - pad, hi + pad
    return np.linspace(lo, hi + 1e-12, 30)


def _histograms(path, panels):
    chart = Chart(1, len(panels), figsize=(16, 3.6))
    for ax, (lab, hist) in zip(chart.panels, panels):
        if hist is None:                # no ticks: there is no scale to read
            ax.limits((0, 1), (0, 1))
            ax.note("no run")
            ax.axes([], [], lab, "runs" if ax.index == 0 else "")
            continue
        bins, counts = hist
        top = max(max((int(n.max()) for n in counts.values()), default=0), 1)
        xlim, ylim = padded(bins[0], bins[-1]), (0.0, 1.05 * top)
        ax.limits(xlim, ylim)
        for c, n in counts.items():
            ax.stairs(bins, n, COLORS[c])
        ax.axes(nice_ticks(*xlim), nice_ticks(*ylim, integer=True), lab,
                "runs" if ax.index == 0 else "")
    chart.legend([(c.upper(), COLORS[c], "patch") for c in _controllers(panels)])
    return chart.save(path).name


def _controllers(panels):
    """The controllers of the histograms, in the order they are drawn."""
    for _, hist in panels:
        if hist is not None:
            return list(hist[1])
    return []


def _success_vs_knobs(path, knobs):
    ncol = min(4, len(knobs))
    nrow = -(-len(knobs) // ncol)
    # room between panels for tick labels and axis labels: 0.8 in between rows, 0.95 in
    # between columns
    chart = Chart(nrow, ncol, figsize=(4 * ncol, 3.2 * nrow), hgap=0.8, wgap=0.95)
    names = []
    for ax, (lab, mids, rates) in zip(chart.panels, knobs):
        xlim = padded(float(np.min(mids)), float(np.max(mids)))
        ax.limits(xlim, (-0.05, 1.05))
        for c, rate in rates.items():
            ax.line(mids, rate, COLORS[c])
            names += [] if c in names else [c]
        ax.axes(nice_ticks(*xlim), [0, 0.25, 0.5, 0.75, 1], lab, "success rate")
    chart.legend([(c.upper(), COLORS[c], "line") for c in names])
    return chart.save(path).name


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
