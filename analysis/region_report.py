"""``quadsym lyapunov``'s rigorous extras: the proved beta_2 bracket, its verdicts, the region of attraction.

:func:`start` forks the rigorous beta_2 scan (:mod:`quadsym_analysis.beta2_proof`) and the
region of attraction (:mod:`quadsym_analysis.attitude_region`) for the run's gains and for the
scan's smallest passing beta_2 into a child process (:class:`quadsym.background.Background`,
one core) while the sampled checks run; :func:`finish` collects them, adds the verdicts at
that beta_2 and the certified regions to the result, optionally flies the region
(:mod:`quadsym_analysis.region_flights`); :func:`markdown` and :func:`plot` report them.
"""
from dataclasses import replace

import numpy as np

from quadsym.report import figure, fmt, md_table, save_figure

from .beta2_proof import CHECKS


def _extras(g, vehicle, boxes):
    from .attitude_region import region_of_attraction
    from .beta2_proof import scan
    out = dict(scan=scan(g.beta_1, g.r, boxes=boxes, threads=1))
    if g.beta_2 > out["scan"]["dV2"]["refuted_below"]:     # else dV2/dt fails there: no region
        out["region_own"] = region_of_attraction(g, vehicle)
    b = out["scan"]["smallest_passing"]
    if b is not None:
        out["region_scan"] = region_of_attraction(replace(g, beta_2=b), vehicle)
    return out


def start(params, controller, boxes):
    """Start the scan and the regions in a background child, or return None when they do not apply.

    Parameters
    ----------
    params : quadsym.Params
        The run's parameters (vehicle, gains).
    controller : str
        "ft" or "pd" (the extras are for the finite-time law only).
    boxes : int
        Budget of the scan in boxes per check (:func:`quadsym_analysis.beta2_proof.scan`); 0:
        nothing is started.

    Returns
    -------
    quadsym.background.Background or None
    """
    from quadsym.background import Background
    g = params.gains_for("ft")
    if controller != "ft" or not int(boxes) > 0 or not -0.5 < g.r < 0:
        return None
    return Background(lambda: _extras(g, params.vehicle, int(boxes)), "the rigorous beta_2 scan")


def finish(bg, result, samples, params, flights=False):
    """Add ``beta_2_threshold`` (with its verdicts) and ``region_of_attraction`` to ``result``.

    Parameters
    ----------
    bg : quadsym.background.Background or None
        What :func:`start` returned.
    result : dict
        The run's result with its ``verdicts``.
    samples : dict
        The sampled attitude states (``Xs``, ``Xl``) of the run.
    params : quadsym.Params
        The run's parameters.
    flights : bool
        Also fly the certified box (:func:`quadsym_analysis.region_flights.region_flights`).

    Returns
    -------
    dict or None
        The flights' curves for :func:`plot` (None without flights).
    """
    if bg is None:
        return None
    from .lyapunov import samples_at
    from .verdicts import verdicts_at
    ex = bg.result()
    scan = ex["scan"]
    g = params.gains_for("ft")
    b = scan["smallest_passing"]
    if b is not None:
        scan["verdicts"] = verdicts_at(b, result["verdicts"], samples_at(g, b, samples), scan)
    result["beta_2_threshold"] = scan
    own_proved = result["verdicts"].get("dV2", {}).get("verdict") == "proved"
    if own_proved:
        from .attitude_region import region_of_attraction
        own = dict(ex.get("region_own") or region_of_attraction(g, params.vehicle), certified=True)
    else:
        own = dict(beta_2=g.beta_2, certified=False,
                   reason="dV2/dt < 0 is not proved for these gains, so no sublevel set of V2 is "
                          "known to be invariant")
    roa = dict(own=own)
    if "region_scan" in ex:
        roa["scan"] = dict(ex["region_scan"], certified=True)
    curves = None
    pick = roa["own"] if own_proved else roa.get("scan")
    if flights and pick is not None and pick.get("boxes"):
        from .region_flights import region_flights
        fl = region_flights(replace(params, gains=replace(g, beta_2=pick["beta_2"])), pick["boxes"]["balanced"])
        curves = dict(inside=fl.pop("curves"), outside=fl["outside"].pop("curve") if fl["outside"] else None,
                      box=fl["box"], region=pick)
        pick["flights"] = fl
    result["region_of_attraction"] = roa
    return curves


def markdown(res):
    """The report's sections on the beta_2 bracket and the region of attraction.

    Parameters
    ----------
    res : dict
        The content of lyapunov.json.

    Returns
    -------
    list of str
        Markdown lines (empty without the blocks).
    """
    L = []
    t = res.get("beta_2_threshold")
    if t:
        L += ["", "## The smallest beta_2 the interval check proves", "",
              f"beta_1 = {fmt(t['beta_1'])}, r = {fmt(t['r'], sig=4)}; {t['statement']} "
              f"(budget {t['boxes']:,} boxes per inequality, {t['table_bits']}-bit tables of M).", ""]
        rows = []
        for c in CHECKS:
            rec = t[c]
            tries = "; ".join(f"{fmt(a['beta_2'], sig=4)}: {a['verdict']}" for a in rec["attempts"])
            rows.append([c, fmt(rec["refuted_below"], sig=4), rec["refuted_by"],
                         fmt(rec["proved_from"], sig=4), tries])
        L.append(md_table(["inequality", "refuted below", "by", "proved from", "attempts (beta_2: verdict)"],
                          rows, align=("l", "r", "l", "r", "l")))
        if t.get("verdicts"):
            b = t["smallest_passing"]
            L += ["", f"Verdicts at beta_2 = {fmt(b, sig=4)} (the smallest passing one found; the other "
                      "gains the run's):", ""]
            L.append(md_table(["inequality", "verdict", "method"],
                              [[n, f"**{v['verdict']}**", v.get("carried") or v["method"]]
                               for n, v in t["verdicts"].items()], align=("l", "l", "l")))
        else:
            L += ["", "Neither beta_2 tried proved both inequalities within the budget "
                      "(`--scan-boxes` gives it more)."]
    roa = res.get("region_of_attraction")
    if roa:
        L += ["", "## What the rotors can hold: the certified region of attraction", "",
              "The largest sublevel set {V2 <= c} (c < 4) on which the torque (32) commands at hover "
              "stays within what the rotors produce at thrust m g; with dV2/dt < 0 proved it is "
              "invariant and every flight from it converges (docs/analysis.md).", ""]
        rows = []
        for key, label in (("own", "run's gains"), ("scan", "smallest passing beta_2")):
            r = roa.get(key)
            if r is None:
                continue
            if not r.get("certified"):
                rows.append([label, fmt(r["beta_2"], sig=4), "-", "-", "-", r["reason"]])
                continue
            bx = r.get("boxes") or {}
            rows.append([label, fmt(r["beta_2"], sig=4), fmt(r["level"], sig=4),
                         ", ".join(fmt(v, sig=3) for v in r["torque_bound"]),
                         ", ".join(fmt(v, sig=3) for v in r["hover_authority"]),
                         r["statement"] if bx else "no box"])
        L.append(md_table(["gains", "beta_2", "level c", "torque bound (N m)", "hover authority (N m)",
                           "statement"], rows, align=("l", "r", "r", "l", "l", "l")))
        for key in ("own", "scan"):
            fl = (roa.get(key) or {}).get("flights")
            if fl:
                o = fl["outside"]
                L += ["", f"Flights from the box's {len(fl['inside'])} corners (error "
                          f"{fmt(fl['box']['angle_deg'], sig=3)} deg about 5 axes, rates "
                          f"{fmt(fl['box']['rate_rad_s'], sig=3)} rad/s with every sign pattern, "
                          f"{fmt(fl['duration_s'])} s): all converged below "
                          f"{fmt(fl['converged_below_deg'])} deg: {fmt(fl['all_converged'])}; no rotor "
                          f"clipped: {fmt(fl['none_clipped'])}."]
                lag = fl.get("with_motor_lag")
                if lag:
                    L.append(f"The certificate assumes instantaneous rotors, so these flights set motor_tau "
                             f"= 0. With the vehicle's {fmt(lag['motor_tau_s'])} s lag, {lag['converged']} of "
                             f"{lag['flights']} corners converge; the worst final error is "
                             f"{fmt(lag['worst_final_error_deg'], sig=3)} deg.")
                if o:
                    L.append(f"Outside: rates x{o['rate_factor']} ({fmt(o['omega0'][0], sig=3)} rad/s): "
                             f"rotors clipped in {o['clipped_steps']} steps, final error "
                             f"{fmt(o['final_error_deg'], sig=3)} deg (converged: {fmt(o['converged'])}).")
    return L


def plot(out, res, curves=None):
    """``region_of_attraction.png``: the certified boundary (and the flights, if flown).

    Parameters
    ----------
    out : pathlib.Path
        Output folder.
    res : dict
        The content of lyapunov.json.
    curves : dict, optional
        What :func:`finish` returned with flights.

    Returns
    -------
    str or None
        The file name, or None without a certified region.
    """
    roa = res.get("region_of_attraction") or {}
    regions = [(k, r) for k, r in (("own", roa.get("own")), ("scan", roa.get("scan")))
               if r and r.get("certified") and r.get("boundary")]
    if not regions:
        return None
    fig, axs = figure(1, 2 if curves else 1, figsize=(11, 4.5) if curves else (5.5, 4.5),
                      layout="constrained")
    ax = axs[0] if curves else axs
    for key, r in regions:
        a = np.asarray(r["boundary"]["angles_deg"])
        w = np.asarray(r["boundary"]["rates_rad_s"])
        ok = w >= 0
        ax.fill_between(a[ok], 0, w[ok], alpha=0.25,
                        label=f"beta_2 = {r['beta_2']:.4g}: c = {r['level']:.3g}")
        bx = r["boxes"]["balanced"]
        ax.plot([0, bx["angle_deg"], bx["angle_deg"]], [bx["rate_rad_s"], bx["rate_rad_s"], 0], "k--", lw=0.8)
    ax.set_xlabel("initial attitude error (rotation angle, deg)")
    ax.set_ylabel("initial body rate about each axis (rad/s)")
    ax.set_title("proved to converge with these rotors\n(boxes under the curve; dashed: the balanced box)",
                 fontsize=9)
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=8)
    if curves:
        ax2 = axs[1]
        floor = 1e-3                    # deg: below it the sampled loop's own ripple shows
        for t, e in curves["inside"]:
            ax2.semilogy(t, np.maximum(e, floor), color="0.6", lw=0.6)
        o = curves["outside"]
        if o is not None:
            ax2.semilogy(o[0], np.maximum(o[1], floor), color="tab:red", lw=1.2,
                         label="outside the box (rotors clip)")
        ax2.set_ylim(bottom=floor)
        ax2.plot([], [], color="0.6", label=f"{len(curves['inside'])} corner starts")
        ax2.set_xlabel("time (s)")
        ax2.set_ylabel("attitude error (deg)")
        ax2.set_title("flights of the whole aircraft (sampled loop, rotor limits on)", fontsize=9)
        ax2.legend(fontsize=8)
    save_figure(fig, out / "region_of_attraction.png")
    return "region_of_attraction.png"
