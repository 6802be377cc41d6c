"""``quadsym precision``: precision.json, log-log figures and precision.md (quadsym_analysis.precision)."""
from pathlib import Path

import numpy as np

from quadsym.outputs import OutputSet
from quadsym.params import CONTROLLERS, NO_DISTURBANCE, Params
from quadsym.report import figure, md_table, save_figure, write_json, write_text

from . import precision as pr

QUANTITY_LABELS = {"pos_x": "|x - x_d| (m)", "pos_y": "|y - y_d| (m)", "pos_z": "|z - z_d| (m)",
                   "att": "|e_v|", "rate": "|Omega_e| (rad/s)"}


def _g(v, digits=2):
    return "n/a" if v is None else f"{v:.{digits}g}"


def practitioner(factors):
    """Answers from the measured bounds: the smallest filter bandwidth and rate (among the
    values flown) at which FT's x residual is below PD's, and what that costs.

    Parameters
    ----------
    factors : list of dict
        The ``factors`` entries of :func:`quadsym_analysis.precision.measure`.

    Returns
    -------
    dict
        ``{factor: {disturbance: {...}}}`` with the smallest value (unit of the factor), the
        x residuals (m), FT's peak tilt (deg) and clipped samples.
    """
    out = {}
    for e in factors:
        if e["kind"] == "categorical":
            continue
        ft, pd = e["bounds"]["ft"], e["bounds"]["pd"]
        hit = [i for i, (a, b) in enumerate(zip(ft["pos_x"], pd["pos_x"])) if a < b]
        i = hit[0] if hit else None
        out.setdefault(e["factor"], {})[e["disturbance"]] = dict(
            smallest_value_ft_beats_pd_x=(e["values"][i] if i is not None else None),
            ft_x_residual_m=(ft["pos_x"][i] if i is not None else None),
            pd_x_residual_m=(pd["pos_x"][i] if i is not None else None),
            ft_peak_tilt_deg=(ft["peak_tilt_deg"][i] if i is not None else None),
            ft_clipped_samples=(ft["clipped_samples"][i] if i is not None else None),
            note=None if i is not None else "FT does not beat PD at any value flown")
    return out


def _plot(out_dir, entry):
    qs = list(pr.QUANTITIES)
    fig, axes = figure(1, len(qs), figsize=(4 * len(qs), 3.4), layout="constrained")
    x = np.array(entry["values"], float)
    k = int(np.argmin(np.abs(np.log(x) - np.log(x).mean())))
    pe = entry["predicted_exponent"]
    for ax, q in zip(axes, qs):
        for c, style in (("ft", "o-"), ("pd", "s--")):
            y = np.array([np.nan if v is None else v for v in entry["bounds"][c][q]], float)
            ax.loglog(x, np.where(y > 0, y, np.nan), style, label=c.upper())
            for key, ls in ((c, ":"), (c + "_cascade", "-.")):
                p = (pe.get(key) or {}).get(q)
                if p is not None and np.isfinite(y[k]) and y[k] > 0:
                    ax.loglog(x, y[k] * (x / x[k]) ** p, ls, color="0.4" if c == "ft" else "0.7",
                              label=f"{key.upper()} predicted x^{p:.2g}")
        if entry.get("regime"):
            ax.axvspan(*entry["regime"], color="0.9", zorder=0, label="fit regime")
        ax.set_xlabel(f"{entry['factor']} ({entry['unit']})")
        ax.set_ylabel(QUANTITY_LABELS[q])
        ax.legend(fontsize=6)
    fig.suptitle(f"Ultimate bound against {entry['factor']}, disturbance {entry['disturbance']}")
    name = f"precision_{entry['factor']}_{entry['disturbance']}.png"
    save_figure(fig, Path(out_dir) / name)
    return name


def _entry(res, factor, disturbance):
    for e in res["factors"]:
        if e["factor"] == factor and e["disturbance"] == disturbance:
            return e
    return None


def _span(v):
    v = [a for a in v if a is not None]
    return f"{_g(min(v))} to {_g(max(v))}" if v else "n/a"


def reading(res):
    """The report's reading of the fits, as bullets, with the numbers of ``res``.

    The sentences say what the measurements of the default configuration showed
    (docs/paper_notes.md, note 13); the numbers are this run's.

    Parameters
    ----------
    res : dict
        Result of :func:`run_precision`.

    Returns
    -------
    list of str
        Markdown bullet lines.
    """
    out = ["A prediction holds only where its factor dominates. The command filter's time "
           "constant (1/15 s at the default bandwidth) is far longer than the sampling period, "
           "the motor lags and the delay tried, so FT's lateral (x) residual sits on the "
           "filter's floor (about 5e-5 m) until a factor exceeds it: flat fits with a low r^2 "
           "there are the finding, not a failure of homogeneity."]
    e = _entry(res, "motor_lag", "none")
    if e:
        fr, ft = e["fit_regime"]["ft"], e["bounds"]["ft"]
        lo, hi = e["regime"]
        inside = [i for i, v in enumerate(e["values"]) if v <= hi]
        out.append(
            f"- Motor lag, undisturbed: FT's attitude residual grows as tau_m^{_g(fr['att']['exponent'])} "
            f"and its rate error as tau_m^{_g(fr['rate']['exponent'])} over {lo:g}-{hi:g} s (r^2 "
            f"{_g(fr['att']['r2'], 3)}, {_g(fr['rate']['r2'], 3)}), near the attitude loop's "
            f"homogeneity prediction ({_g(e['predicted_exponent']['ft']['att'])}, "
            f"{_g(e['predicted_exponent']['ft']['rate'])}) and below it; the slopes between "
            f"neighbouring lags are {', '.join(_g(v) for v in e['local_exponent']['ft']['att'])} "
            "(the sampling floor at the shortest lags, the loop's degradation at the longest). "
            f"The x residual stays at {_span([ft['pos_x'][i] for i in inside])} m up to {hi:g} s "
            f"(the filter's floor: no law of the lag) and reaches {_g(ft['pos_x'][-1])} m at "
            f"{e['values'][-1]:g} s. z, which the filter does not touch, follows the lag as "
            f"tau_m^{_g(fr['pos_z']['exponent'])}: far from the z loop's own 8, nearer the cascade "
            f"law 4/3 x (attitude exponent) = {_g(4 / 3 * fr['att']['exponent'])}, as if the "
            "attitude residual's rotor activity, lagged, reached the thrust (a reading, not "
            "a derivation). PD's undisturbed "
            "bounds against a time scale are the decaying transient's value over the window "
            f"(x {_span(e['bounds']['pd']['pos_x'])} m), not an ultimate bound: their fits read no law.")
    e = _entry(res, "delay", "none")
    if e:
        r = e["relative_to_first"]["ft"]
        out.append(
            f"- One-sample delay, undisturbed: FT's |e_v| x{_g(r['att'][1], 3)}, |Omega_e| "
            f"x{_g(r['rate'][1], 3)}, x residual x{_g(r['pos_x'][1], 3)}: a delay of one period "
            "(1 ms) is a small time scale beside the filter's; no exponent can be read from two values.")
    e = _entry(res, "noise_pos", "none")
    if e:
        fr, pe = e["fit_regime"], e["predicted_exponent"]
        out.append(
            f"- Position noise, undisturbed: PD's residuals grow linearly, every quantity (p = "
            f"{', '.join(_g(e['fit']['pd'][q]['exponent']) for q in pr.QUANTITIES)} for "
            f"{', '.join(pr.QUANTITIES)}), as in any linear loop. FT's z residual grows as "
            f"noise^{_g(e['fit']['ft']['pos_z']['exponent'])} (r^2 {_g(e['fit']['ft']['pos_z']['r2'], 3)}; "
            "predicted 1 for a bounded measurement error: the sampled white noise is partly "
            "averaged by the loop). FT's x residual stays on the filter floor "
            "until the noise exceeds it (it even drops to "
            f"{_g(min(v for v in e['bounds']['ft']['pos_x'] if v is not None))} m at intermediate "
            f"noise) and then grows as noise^{_g(e['local_exponent']['ft']['pos_x'][-1])} between the two "
            f"largest values. Its attitude and rate errors grow as noise^{_g(fr['ft']['att']['exponent'])} "
            f"and noise^{_g(fr['ft']['rate']['exponent'])} over {e['regime'][0]:g}-{e['regime'][1]:g} m, "
            f"beside the cascade's alpha_1 = {_g(pe['ft_cascade']['att'])} and alpha_1 r_2 = "
            f"{_g(pe['ft_cascade']['rate'])}: the noise reaches the attitude loop through the tilt "
            "command, sig^alpha_1 of the measured position, which amplifies small errors.")
    dist = [e for e in res["factors"] if e["disturbance"] != "none" and e["factor"] in pr.FAULT_FACTORS]
    if dist:
        fx = [v for e in dist for v in e["bounds"]["ft"]["pos_x"][:-1] if v is not None]
        px = [v for e in dist for v in e["bounds"]["pd"]["pos_x"] if v is not None]
        fa = [v for e in dist for v in e["bounds"]["ft"]["att"][:-1] if v is not None]
        out.append(
            "- With the disturbance, the disturbance sets the lateral and attitude bounds of every "
            f"fault factor over the ranges flown (FT x {_span(fx)} m and |e_v| {_span(fa)} without "
            f"the largest value of each factor; PD x {_span(px)} m): flat fits (p near 0, as "
            "predicted for PD), up to the largest motor lags, where FT's bounds grow again. FT's "
            "z residual, which the disturbance (an angular acceleration) barely reaches, still "
            "follows the position noise"
            + (f" (p = {_g(_entry(res, 'noise_pos', 'accel')['fit']['ft']['pos_z']['exponent'])})"
               if _entry(res, "noise_pos", "accel") else "") + ".")
    return out


def markdown(res):
    """The Markdown report of :func:`run_precision`.

    Parameters
    ----------
    res : dict
        Result of :func:`run_precision` (the content of precision.json).

    Returns
    -------
    str
        The report.
    """
    lines = ["# Where finite-time precision is lost", "",
             f"Ultimate bound = max over t in [{res['t_window_s']:g}, {res['duration_s']:g}) s of the "
             "first reference segment of (53); each factor varied alone (others at their defaults: "
             f"{res['defaults']['rate_hz']:g} Hz, filter_wn {res['defaults']['filter_wn']:g} rad/s, "
             f"Omega_d {res['defaults']['omega_d']}).", "",
             "## Fitted exponents p of bound ~ x^p against homogeneity", "",
             "Measured p over all values (r^2 in brackets) and over the fault factors' stated "
             "regime, where the factor dominates; predicted p for the loop alone and through the "
             "cascade (pos: position loop (16), att/rate: attitude loop (32)); n/a where no law "
             "applies (see the derivation below).", ""]
    rows = []
    for e in res["factors"]:
        if e["kind"] == "categorical":
            continue
        pe = e["predicted_exponent"]
        for q in pr.QUANTITIES:
            row = [e["factor"], e["disturbance"], q]
            for c in CONTROLLERS:
                f = e["fit"][c][q]
                fr = (e.get("fit_regime") or {}).get(c, {}).get(q) or {}
                row += [f"{_g(f['exponent'])} ({_g(f['r2'], 3)})",
                        f"{_g(fr.get('exponent'))} ({_g(fr.get('r2'), 3)})" if fr else "-",
                        _g((pe.get(c) or {}).get(q))]
                if c == "ft":
                    row.append(_g((pe.get("ft_cascade") or {}).get(q)))
            rows.append(row)
    lines += [md_table(["factor", "disturbance", "quantity", "FT p", "FT p in regime",
                        "FT predicted (loop alone)", "FT predicted (cascade)", "PD p",
                        "PD p in regime", "PD predicted"], rows), ""]
    cats = [e for e in res["factors"] if e["kind"] == "categorical" and "relative_to_first" in e]
    if cats:
        lines += ["Categorical factors: bound relative to the first value "
                  "(no power law; the note of each says why).", ""]
        rows = []
        for e in cats:
            for i, v in enumerate(e["values"][1:], 1):
                rows.append([e["factor"], e["disturbance"], f"{v} / {e['values'][0]}"] +
                            [_g(e["relative_to_first"][c][q][i], 3) for c in CONTROLLERS
                             for q in pr.QUANTITIES])
        lines += [md_table(["factor", "disturbance", "values"] +
                           [f"{c.upper()} {q}" for c in CONTROLLERS for q in pr.QUANTITIES], rows),
                  ""]
        lines += [f"- {e['factor']}: {e['note']}." for e in cats if e["disturbance"] == "none"]
    lines += ["", "## Bounds", ""]
    for e in res["factors"]:
        header = (["value"] + [f"{c.upper()} {q}" for c in CONTROLLERS for q in pr.QUANTITIES]
                  + ["FT peak tilt (deg)", "FT clipped"])
        rows = []
        for i, v in enumerate(e["values"]):
            row = [str(v)] + [_g(e["bounds"][c][q][i]) for c in CONTROLLERS for q in pr.QUANTITIES]
            clipped = e["bounds"]["ft"]["clipped_samples"][i]
            row += [_g(e["bounds"]["ft"]["peak_tilt_deg"][i], 3),
                    "n/a" if clipped is None else str(clipped)]
            rows.append(row)
        lines += [f"### {e['factor']} ({e['unit']}), disturbance {e['disturbance']}", "",
                  md_table(header, rows)]
        if e.get("figure"):
            lines += ["", f"![{e['factor']}]({e['figure']})"]
        lines.append("")
    lines += ["## A practitioner's questions", ""]
    for f, by in res["practitioner"].items():
        for d, a in by.items():
            if a["smallest_value_ft_beats_pd_x"] is None:
                lines.append(f"- {f}, disturbance {d}: {a['note']}.")
            else:
                cost = ("flight cost not measured (the campaign loop's peak tilt covers the "
                        "initial attitude, and it counts clipped samples, not rotor-samples)"
                        if a["ft_peak_tilt_deg"] is None else
                        f"at a peak tilt of {_g(a['ft_peak_tilt_deg'], 3)} deg and "
                        f"{a['ft_clipped_samples']} clipped rotor-samples")
                lines.append(f"- {f}, disturbance {d}: FT's x residual is below PD's from "
                             f"{f} = {a['smallest_value_ft_beats_pd_x']:g} ({_g(a['ft_x_residual_m'])} m "
                             f"vs {_g(a['pd_x_residual_m'])} m), {cost}.")
    lines += ["", "## Reading the fits", ""] + reading(res) + [""]
    lines += ["", "Derivation of the predictions: " + " ".join(
        pr.predicted_exponents.__doc__.split("\n\n")[1].split())]
    return "\n".join(lines) + "\n"


def run_precision(out_dir, params=None, factors=tuple(pr.FACTORS), disturbances=(NO_DISTURBANCE, "accel"),
                  plots=True, progress=None):
    """Measure, fit, and write precision.json, precision.md and the PNGs into ``out_dir``
    (one output set, quadsym.outputs: whole or not at all; checked before any work).

    Parameters
    ----------
    out_dir : str
        Destination folder of the output set.
    params : quadsym.Params or None
        Vehicle, gains and configuration (default ``Params()``).
    factors : sequence of str
        Factors from :data:`quadsym_analysis.precision.FACTORS`.
    disturbances : sequence of str
        Disturbances to fly (e.g. "none", "accel").
    plots : bool
        Write the PNG plots.
    progress : callable or None
        Receives a progress line (str) per run.

    Returns
    -------
    dict
        The content of ``precision.json``.
    """
    params = Params() if params is None else params
    outset = OutputSet(out_dir, "precision", dict(factors=list(factors),
                                                  disturbances=list(disturbances), plots=plots))
    res = dict(command="precision", duration_s=pr.DURATION_S, t_window_s=pr.T_WINDOW_S,
               defaults=dict(rate_hz=params.config.rate_hz, filter_wn=params.config.filter_wn,
                             omega_d=params.config.omega_d),
               quantities=pr.QUANTITIES,
               factors=pr.measure(params, factors, disturbances=disturbances, progress=progress),
               homogeneity=pr.predicted_exponents(params.gains))
    res["practitioner"] = practitioner(res["factors"])
    with outset as o:
        if plots:
            for e in res["factors"]:
                if e["kind"] != "categorical":
                    e["figure"] = _plot(o.path, e)
        write_json(o.path / "precision.json", res)
        write_text(o.path / "precision.md", markdown(res))
    return res
