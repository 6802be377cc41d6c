"""The figures of ``quadsym reproduce``: Figs 3-5 of section 4 and the convergence plot.

Each function draws FT against PD from the :class:`quadsym.simulation.Trajectory` of the
runs and saves PNGs through :mod:`quadsym.report` (one draw, no layout pass).
"""
import numpy as np

from . import layout
from .params import CONTROLLERS
from .report import figure, save_figure


def lost_index(tr):
    """First sample with the tilt beyond 90 deg (outside Assumption 1), or None.

    Parameters
    ----------
    tr : quadsym.simulation.Trajectory
        A run (SI units).

    Returns
    -------
    int or None
        The index of the first sample with cos(tilt) <= 0, or None if there is none.
    """
    from .quaternion_numpy import tilt_cosine
    bad = np.nonzero(tilt_cosine(tr.q) <= 0)[0]
    return int(bad[0]) if bad.size else None


def attitude_until_lost(tr):
    """Euler angles (deg) up to the first sample outside Assumption 1 (NaN after it: a
    tumbling vehicle's Euler angles wrap and mean nothing), unwrapped before it.

    Parameters
    ----------
    tr : quadsym.simulation.Trajectory
        A run (SI units).

    Returns
    -------
    numpy.ndarray
        Roll, pitch, yaw (N, 3) (deg) by eq. (6), NaN from :func:`lost_index` on.
    """
    e = np.degrees(np.unwrap(tr.euler, axis=0))
    k = lost_index(tr)
    if k is not None:
        e[k:] = np.nan
    return e


#: The figures of one disturbance case: Figs 3, 4 and 5 of the paper.
CASE_FIGURES = ("fig3_position", "fig4_attitude", "fig5_torque")


def case_figure_names(case):
    """The PNG file names of Figs 3-5 for one disturbance case.

    Parameters
    ----------
    case : str
        The disturbance case (``"none"``, ``"accel"`` or ``"torque"``).

    Returns
    -------
    list of str
        ``<stem>_<case>.png`` for each stem of :data:`CASE_FIGURES`.
    """
    return [f"{stem}_{case}.png" for stem in CASE_FIGURES]


def plot_case(out, trs, case):
    """Figs 3-5 for one disturbance case: position (m) with the reference, attitude (deg)
    with the desired attitude of (26), and the torque the clipped rotors produce (N m).

    Parameters
    ----------
    out : pathlib.Path
        The folder the PNGs are written to.
    trs : dict
        Controller (``"ft"``, ``"pd"``) -> its :class:`quadsym.simulation.Trajectory`.
    case : str
        The disturbance case (``"none"``, ``"accel"`` or ``"torque"``), in titles and names.

    Returns
    -------
    list of str
        The file names written (:func:`case_figure_names`).
    """
    styles = {"ft": dict(color="C3", label="FT (16)+(32)"),
              "pd": dict(color="C0", ls="--", label="PD (Remark 3)")}
    title = {"none": "no disturbance", "accel": "disturbance as angular acceleration",
             "torque": "disturbance as printed (torque, N m)"}[case]
    specs = [(CASE_FIGURES[0], "position (m, NED: z down)", lambda tr: tr.p,
              ("x (m)", "y (m)", "z (m)")),
             (CASE_FIGURES[1], "attitude (deg), dotted: desired (26)", attitude_until_lost,
              ("roll phi (deg)", "pitch theta (deg)", "yaw psi (deg)")),
             (CASE_FIGURES[2], "torque the speed-limited rotors produce (N m)", lambda tr: tr.tau,
              ("tau1 (N m)", "tau2 (N m)", "tau3 (N m)"))]
    names = []
    for stem, ylabel, get, labels in specs:
        if stem == CASE_FIGURES[0]:         # + the error on a log scale: Table 1's 1 mm shows
            fig, axs = figure(4, 1, figsize=(8, 9.5), sharex=True)
            err_ax, axs = axs[3], axs[:3]
        else:
            fig, axs = figure(3, 1, figsize=(8, 7.5), sharex=True)
            err_ax = None
        for c, tr in trs.items():
            y = get(tr)
            for i, ax in enumerate(axs):
                ax.plot(tr.t, y[:, i], lw=1.0, **styles[c])
                if stem == "fig4_attitude":
                    yd = np.degrees(np.unwrap(tr.desired_euler, axis=0))
                    ax.plot(tr.t, yd[:, i], lw=0.8, ls=":", color=styles[c]["color"])
                    k = lost_index(tr)
                    if k is not None:
                        ax.axvline(tr.t[k], color=styles[c]["color"], lw=0.8)
                        if i == 0:
                            ax.text(tr.t[k], 0.9 if c == "ft" else 0.78, f" {c.upper()} lost (tilt > 90 deg) at "
                                    f"{tr.t[k]:.2f} s: Euler angles end here",
                                    transform=ax.get_xaxis_transform(), fontsize=7,
                                    color=styles[c]["color"])
        if stem == "fig3_position":
            _position_extras(axs, err_ax, trs, styles)
        if stem == "fig5_torque":
            # scale by the bulk of the signal, not by one start-up spike (and say so)
            for i, ax in enumerate(axs):
                vals = np.concatenate([np.abs(get(tr)[:, i]) for tr in trs.values()])
                lim = float(np.quantile(vals, 0.995)) * 1.2
                if 0 < lim < vals.max():
                    ax.set_ylim(-lim, lim)
                    ax.text(0.99, 0.03, f"axis cut at +-{lim:.2g} (peak {vals.max():.2g})",
                            transform=ax.transAxes, ha="right", fontsize=7)
        for i, ax in enumerate(axs):
            ax.set_ylabel(labels[i])
            ax.grid(alpha=0.3)
        if err_ax is None:
            axs[0].legend(loc="upper right", fontsize=8)
        axs[0].set_title(f"{ylabel}: {title}")
        (axs[-1] if err_ax is None else err_ax).set_xlabel("t (s)")
        save_figure(fig, out / f"{stem}_{case}.png")
        names.append(f"{stem}_{case}.png")
    return names


#: The band of the headline Table 1 (m), drawn on the error panel of Fig 3.
_HEADLINE_BAND_M = 1e-3


def _position_extras(axs, err_ax, trs, styles):
    """Fig 3's reference, the loss of a run, and the error panel (log scale, 1 mm line)."""
    ref = trs["ft"].ref
    for i, ax in enumerate(axs):
        ax.plot(trs["ft"].t, ref[:, i], color="k", lw=0.6, ls=":", label="reference (53)")
    lost = {c: lost_index(tr) for c, tr in trs.items()}
    if any(k is not None for k in lost.values()):
        # a lost vehicle leaves for kilometres: keep the reference readable, say where it went
        for i, ax in enumerate(axs):
            lo, hi = float(ref[:, i].min()), float(ref[:, i].max())
            pad = max(1.0, 0.5 * (hi - lo))
            ax.set_ylim(lo - pad, hi + pad)
        for c, k in lost.items():
            if k is None:
                continue
            tr = trs[c]
            far = float(np.abs(tr.p - tr.ref).max())
            for i, ax in enumerate(axs):
                ax.axvline(tr.t[k], color=styles[c]["color"], lw=0.8)
            axs[0].text(tr.t[k], 0.92 if c == "ft" else 0.8,
                        f" {c.upper()} lost (tilt > 90 deg) at {tr.t[k]:.2f} s; it leaves the "
                        f"axes (largest error {far:.3g} m)", transform=axs[0].get_xaxis_transform(),
                        fontsize=7, color=styles[c]["color"])
    for c, tr in trs.items():
        e = np.linalg.norm(tr.p - tr.ref, axis=1)
        err_ax.semilogy(tr.t, np.maximum(e, 1e-300), lw=1.0, **styles[c])
    err_ax.axhline(_HEADLINE_BAND_M, color="k", lw=0.7, ls="-.", label="1 mm (Table 1's band)")
    err_ax.set_ylim(1e-9, None)          # below 1 nm: off the axis, not a floor line
    err_ax.set_ylabel("|p - p_d| (m)")
    err_ax.grid(alpha=0.3, which="both")
    handles = axs[0].get_legend_handles_labels()[0][-1:] + err_ax.get_legend_handles_labels()[0]
    err_ax.legend(handles=handles, loc="lower left", fontsize=8, ncol=2)


def plot_convergence_log(out, trs):
    """``convergence_log.png``: ``log |p - p_d|`` (m) and ``log |e_v|`` of (29) on the first segment.

    Finite-time (FT) against exponential (PD) convergence, for t <= 20 s.

    Parameters
    ----------
    out : pathlib.Path
        The folder the PNG is written to.
    trs : dict
        Controller (``"ft"``, ``"pd"``) -> its :class:`quadsym.simulation.Trajectory`.
    """
    fig, axs = figure(2, 1, figsize=(8, 6), sharex=True)
    for c, tr in trs.items():
        sel = tr.t <= 20
        ep = np.linalg.norm(tr.p[sel] - tr.ref[sel], axis=1)
        ev = np.linalg.norm(tr.aux[sel, layout.aux_index("e1"):layout.aux_index("e3") + 1], axis=1)
        kw = dict(color="C3") if c == "ft" else dict(color="C0", ls="--")
        axs[0].semilogy(tr.t[sel], np.maximum(ep, 1e-16), label=c.upper(), **kw)
        axs[1].semilogy(tr.t[sel], np.maximum(ev, 1e-16), label=c.upper(), **kw)
    axs[0].set_ylabel("|p - p_d| (m)")
    axs[1].set_ylabel("|e_v| of (29) (dimensionless)")
    axs[1].set_xlabel("t (s)")
    axs[0].set_title("Finite-time (FT) vs exponential (PD) convergence, first segment of (53)\n"
                     "(exponential = straight line; FT bends down to the command filter's residual)")
    for ax in axs:
        ax.grid(alpha=0.3, which="both")
        ax.legend(loc="upper right")
    save_figure(fig, out / "convergence_log.png")


def plot_ensembles(path, ens):
    """ensembles.png: per Omega_d mode and actuator model, every ensemble member's settling
    time of x on the first segment (quadsym.ensembles.readings), FT and PD side by side.

    Parameters
    ----------
    path : str or Path
        The PNG file to write.
    ens : list of dict
        The ensembles of :func:`quadsym.ensembles.readings` (``controller``, ``omega_d``,
        ``rotor_limits``, ``backward_start``, ``chaotic``, ``members`` with their settling
        ``times`` in s).
    """
    fig, axs = figure(1, 2, figsize=(12, 4.5), layout="constrained", sharey=True)
    for ax, c in zip(axs, CONTROLLERS):
        rows = [r for r in ens if r["controller"] == c]
        data = [np.where(np.isfinite(np.array([m["times"][0][0] for m in r["members"]], float)),
                         np.array([m["times"][0][0] for m in r["members"]], float), np.nan)
                for r in rows]
        labels = [f"{r['omega_d']}\n{r['rotor_limits']}"
                  + ("\n" + r["backward_start"] if r["omega_d"] == "backward" else "")
                  + ("\nCHAOTIC" if r["chaotic"] else "") for r in rows]
        pos = np.arange(len(rows))
        for k, d in enumerate(data):
            ok = d[np.isfinite(d)]
            ax.plot(np.full(ok.size, pos[k]), ok, "o", ms=3, alpha=0.6, color="C3" if rows[k]["chaotic"] else "C0")
            ax.text(pos[k], 1.01, f"{100 * ok.size / max(1, d.size):.0f}%", ha="center", fontsize=7,
                    transform=ax.get_xaxis_transform())
        ax.set_xticks(pos, labels, fontsize=6)
        ax.set_title(f"{c.upper()}: settling time of x, segment 1, per member (above: % settled)",
                     pad=14)
        ax.grid(alpha=0.3)
    axs[0].set_ylabel("settling time (s), 1 mm band")
    save_figure(fig, path)
