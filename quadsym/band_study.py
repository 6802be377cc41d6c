"""Table 1 against the definition of "convergence time" (the paper never states one).

The settling time of each axis on the first reference segment of (53) is computed for
absolute bands ``|p_i - p_d,i| <= b`` (b from 1e-4 m to 1e-1 m) and for relative bands
``b |step|`` (0.5 % to 5 %), for every flown (controller, Omega_d mode), and set beside the
paper's six numbers.

Headline definition (:data:`HEADLINE`): an absolute band of 1 mm.  Reasons, from the
paper's text and the physics, not from the match: the paper's claim is finite-time
convergence, and its only definition of a convergence time is Lemma 2's T, the time at
which the error *reaches* zero; a flown loop never reaches exactly zero (the finite-time
loop ends in a residual of ~5e-5 m set by the command filter, docs/analysis.md), so
"reached" must mean "within a tolerance small against the steps (2-3 m) yet above that
residual and independent of the step's size".  1 mm is 1/2000 to 1/3000 of the steps,
twenty times the residual, and the accuracy of a motion-capture position fix; a relative
band (2 % = 4-6 cm here) measures how fast the *bulk* of the step is done, which favours
the exponential PD tail less than the finite-time claim is about.
"""
import numpy as np

from .metrics import convergence_times

#: Table 1 of the paper (s): x, y, z; "improve" = 100 (PD - FT) / PD.
PAPER_TABLE1 = {"ft": [3.524, 3.931, 4.519], "pd": [4.784, 5.477, 5.810],
                "improve_percent": [26.34, 28.23, 22.22]}
ABSOLUTE_BANDS_M = (1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2, 2e-2, 5e-2, 1e-1)
RELATIVE_BANDS = (0.005, 0.01, 0.015, 0.02, 0.03, 0.04, 0.05)
#: The headline definition of Table 1 (see the module docstring).
HEADLINE = dict(kind="absolute", band=1e-3)


def segment_times(tr, band, absolute):
    """Settling times (s) of x, y, z on the first reference segment (inf: not settled).

    Parameters
    ----------
    tr : quadsym.simulation.Trajectory
        A simulated run.
    band : float
        Settling band: in m if ``absolute``, else a fraction of the step.
    absolute : bool
        ``band`` is absolute (m) rather than relative to the step.

    Returns
    -------
    list of float
        (3,) settling times of x, y, z, s.
    """
    return convergence_times(tr, band, absolute=absolute)[0]["times"]


def improve(ft, pd):
    """100 (PD - FT) / PD per axis (None where either did not settle).

    Parameters
    ----------
    ft : sequence of float
        (3,) settling times of the finite-time controller, s.
    pd : sequence of float
        (3,) settling times of the PD baseline, s.

    Returns
    -------
    list of float or None
        (3,) improvement per axis, percent.
    """
    return [float(100 * (p - f) / p) if np.isfinite(f) and np.isfinite(p) and p > 0 else None
            for f, p in zip(ft, pd)]


def study(runs):
    """Settling times against the band for every (controller, mode) of ``runs``.

    ``runs`` maps ``(controller, omega_d_mode)`` to an undisturbed Trajectory.  Returns
    ``{"absolute": {"bands_m": [...], "times": {mode: {controller: [[x, y, z], ...]}}},
    "relative": {"bands": [...], "times": ...}, "paper": PAPER_TABLE1, "headline": HEADLINE}``
    with ``inf`` for a run that does not settle in that band.

    Parameters
    ----------
    runs : dict
        ``{(controller, omega_d_mode): Trajectory}`` of undisturbed runs.

    Returns
    -------
    dict
        Settling times (s) per band, mode and controller, with the paper's Table 1 and the
        headline definition (layout above).
    """
    out = dict(absolute=dict(bands_m=list(ABSOLUTE_BANDS_M), times={}),
               relative=dict(bands=list(RELATIVE_BANDS), times={}),
               paper=PAPER_TABLE1, headline=HEADLINE)
    for (c, mode), tr in runs.items():
        out["absolute"]["times"].setdefault(mode, {})[c] = [
            segment_times(tr, b, True) for b in ABSOLUTE_BANDS_M]
        out["relative"]["times"].setdefault(mode, {})[c] = [
            segment_times(tr, b, False) for b in RELATIVE_BANDS]
    return out


def headline(runs, mode):
    """Table 1 under :data:`HEADLINE` for ``mode``: FT, PD, improvement, the paper's, the
    relative differences to the paper, and whether FT beats PD on every axis.

    Parameters
    ----------
    runs : dict
        ``{(controller, omega_d_mode): Trajectory}``; must hold ``("ft", mode)`` and
        ``("pd", mode)``.
    mode : str
        Omega_d mode of the runs compared.

    Returns
    -------
    dict
        The definition, band (m), FT and PD settling times (s), improvement (percent), the
        paper's Table 1, the relative differences to it and ``ft_beats_pd_on_every_axis``.
    """
    absolute = HEADLINE["kind"] == "absolute"
    ft = segment_times(runs[("ft", mode)], HEADLINE["band"], absolute)
    pd = segment_times(runs[("pd", mode)], HEADLINE["band"], absolute)
    rel = {c: [float((m - p) / p) if np.isfinite(m) else None
               for m, p in zip(v, PAPER_TABLE1[c])] for c, v in (("ft", ft), ("pd", pd))}
    return dict(definition=(f"time after which |p_i - p_d,i| stays within {HEADLINE['band']:g} m "
                            "for the rest of the first segment of (53) (0 <= t < 20 s)"),
                band_m=HEADLINE["band"], omega_d=mode, ft=ft, pd=pd, improve_percent=improve(ft, pd),
                paper=PAPER_TABLE1, relative_difference_to_paper=rel,
                ft_beats_pd_on_every_axis=bool(all(np.isfinite(f) and f < p for f, p in zip(ft, pd))))


def plot(res, mode, path):
    """One figure: the six settling times against the band (absolute, relative), the paper's
    six as horizontal lines.  Not-settled points are left out (and counted in the titles).

    Parameters
    ----------
    res : dict
        The result of :func:`study`.
    mode : str
        Omega_d mode whose runs are plotted.
    path : str or pathlib.Path
        Output file of the figure.
    """
    from .report import figure, save_figure
    fig, axes = figure(1, 2, figsize=(11, 4.2), sharey=True)
    colors = dict(x="C0", y="C1", z="C2")
    for ax, kind, xs, xlabel in ((axes[0], "absolute", res["absolute"]["bands_m"], "absolute band (m)"),
                                 (axes[1], "relative", [100 * b for b in res["relative"]["bands"]],
                                  "relative band (% of the step)")):
        times = res[kind]["times"][mode]
        missing = 0
        for c, ls, mk in (("ft", "-", "o"), ("pd", "--", "s")):
            T = np.array(times[c], float)
            for i, a in enumerate("xyz"):
                y = np.where(np.isfinite(T[:, i]), T[:, i], np.nan)
                missing += int(np.isnan(y).sum())
                ax.plot(xs, y, ls=ls, marker=mk, ms=3, color=colors[a], label=f"{c.upper()} {a}")
                ax.axhline(PAPER_TABLE1[c][i], color=colors[a], ls=ls, lw=0.8, alpha=0.5)
        ax.set_xscale("log")
        if kind == "relative":          # plain percentages at the bands studied, no 3x10^0
            from matplotlib.ticker import FixedLocator, NullLocator
            ax.xaxis.set_major_locator(FixedLocator(xs))
            ax.xaxis.set_minor_locator(NullLocator())
            ax.set_xticklabels([f"{x:g}" for x in xs])
        ax.set_xlabel(xlabel)
        ax.set_title(f"{kind} band" + (f" ({missing} points not settled)" if missing else ""))
        ax.grid(alpha=0.3, which="both")
        if kind == "absolute":
            ax.axvline(HEADLINE["band"], color="0.5", ls=":", lw=1,
                       label=f"{HEADLINE['band'] * 1e3:g} mm: the headline Table 1")
            ax.legend(handles=ax.get_legend_handles_labels()[0][-1:], fontsize=7, loc="upper right")
    axes[0].set_ylabel("settling time, first segment (s)")
    axes[1].legend(fontsize=7, ncol=2, loc="upper right",
                   title="thin lines: the paper's Table 1", title_fontsize=7)
    fig.suptitle(f"Table 1 against the settling definition (Omega_d mode {mode}, no disturbance)")
    save_figure(fig, path)
