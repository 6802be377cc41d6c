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
    values flown) at which FT's x residual is below PD's, and what that costs."""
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


def _plot(out_dir, entry, pred):
    qs = list(pr.QUANTITIES)
    fig, axes = figure(1, len(qs), figsize=(4 * len(qs), 3.4), layout="constrained")
    x = np.array(entry["values"], float)
    for ax, q in zip(axes, qs):
        for c, style in (("ft", "o-"), ("pd", "s--")):
            y = np.array(entry["bounds"][c][q], float)
            ax.loglog(x, np.where(y > 0, y, np.nan), style, label=c.upper())
        p = (pred or {}).get(q) if pred else None
        if p is not None:
            y0 = np.array(entry["bounds"]["ft"][q], float)
            k = int(np.argmin(np.abs(np.log(x) - np.log(x).mean())))
            ax.loglog(x, y0[k] * (x / x[k]) ** p, ":", color="0.4", label=f"predicted x^{p:.2g}")
        ax.set_xlabel(f"{entry['factor']} ({entry['unit']})")
        ax.set_ylabel(QUANTITY_LABELS[q])
        ax.legend(fontsize=7)
    fig.suptitle(f"Ultimate bound against {entry['factor']}, disturbance {entry['disturbance']}")
    name = f"precision_{entry['factor']}_{entry['disturbance']}.png"
    save_figure(fig, Path(out_dir) / name)
    return name


def markdown(res):
    lines = ["# Where finite-time precision is lost", "",
             f"Ultimate bound = max over t in [{res['t_window_s']:g}, {res['duration_s']:g}) s of the "
             "first reference segment of (53); each factor varied alone (others at their defaults: "
             f"{res['defaults']['rate_hz']:g} Hz, filter_wn {res['defaults']['filter_wn']:g} rad/s, "
             f"Omega_d {res['defaults']['omega_d']}).", "",
             "## Fitted exponents p of bound ~ x^p (FT; r^2 in brackets) against homogeneity", ""]
    rows = []
    for e in res["factors"]:
        if e["kind"] == "categorical":
            continue
        pe = e["predicted_exponent"].get("ft") or {}
        pc = e["predicted_exponent"].get("ft_cascade") or {}
        for q in pr.QUANTITIES:
            f = e["fit"]["ft"][q]
            rows.append([e["factor"], e["disturbance"], q, f"{_g(f['exponent'])} ({_g(f['r2'], 3)})",
                         _g(pe.get(q)), _g(pc.get(q))])
    lines += [md_table(["factor", "disturbance", "quantity", "measured p",
                        "predicted p (loop alone)", "predicted p (cascade)"], rows),
              "", "## Bounds", ""]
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
                lines.append(f"- {f}, disturbance {d}: FT's x residual is below PD's from "
                             f"{f} = {a['smallest_value_ft_beats_pd_x']:g} ({_g(a['ft_x_residual_m'])} m "
                             f"vs {_g(a['pd_x_residual_m'])} m), at a peak tilt of "
                             f"{_g(a['ft_peak_tilt_deg'], 3)} deg and {a['ft_clipped_samples']} clipped rotor-samples.")
    lines += ["", "Reading the fits: a prediction holds only where its factor dominates. The command "
              "filter's time constant (1/15 s at the default bandwidth) is far longer than the "
              "sampling period, the motor lags (up to 20 ms) and the delay tried, so FT's residual "
              "sits on the filter's floor (about 5e-5 m) until a factor exceeds it: the fits "
              "against those factors are flat with a low r^2, which is the finding, not a "
              "failure of homogeneity. Motor lag, delay and noise are flown through the "
              "campaign's fault loop, which records the position residuals only.", ""]
    lines += ["", "Derivation of the predictions: " + " ".join(
        pr.predicted_exponents.__doc__.split("\n\n")[1].split())]
    return "\n".join(lines) + "\n"


def run_precision(out_dir, params=None, factors=tuple(pr.FACTORS), disturbances=(NO_DISTURBANCE, "accel"),
                  plots=True, progress=None):
    """Measure, fit, and write precision.json, precision.md and the PNGs into ``out_dir``
    (one output set, quadsym.outputs: whole or not at all; checked before any work)."""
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
                    e["figure"] = _plot(o.path, e, e["predicted_exponent"].get("ft"))
        write_json(o.path / "precision.json", res)
        write_text(o.path / "precision.md", markdown(res))
    return res
