"""``quadsym linearize``: the runner, plots and Markdown of :mod:`quadsym_analysis.linearize`.

:func:`run_linearize` computes (quadsym_analysis.linearize), then writes one output set
(quadsym.outputs: all of it or nothing) into ``out_dir``: ``linearize.json``,
``linearize.md``, ``manifest.json`` and the PNG plots (``poles_pd.png``, ``bode_pd.png``,
``step_pd.png``, ``disturbance_pd.png`` for PD; ``poles_ft.png`` for FT).  Numbers, tables, JSON and figures go
through quadsym.report (one policy each; non-finite JSON numbers are null, e.g. an
infinite gain margin).
"""
from dataclasses import replace

import numpy as np

from quadsym.defaults import SEED
from quadsym.outputs import OutputSet
from quadsym.params import CONTROLLERS, DEFAULT_CONTROLLER, Params
from quadsym.report import figure, fmt, md_table, save_figure, write_json, write_text
from quadsym.settings import record
from quadsym.validation import ParameterError

from .settings import LinearizeSettings


def _check(controller, settings):
    if controller not in CONTROLLERS:
        raise ParameterError(f"controller = {controller!r} must be one of {CONTROLLERS}")
    if not isinstance(settings, LinearizeSettings):
        raise ParameterError(f"settings = {settings!r} must be a LinearizeSettings")
    if not settings.step <= 1.0:
        raise ParameterError(f"LinearizeSettings.step = {settings.step!r} m must be in (0, 1] "
                             "(the linear region of sat)")


def _pairs(values):
    return [[float(l.real), float(l.imag)] for l in values]


def discrete_block(params, rate_hz, omega_d):
    """The ``discrete`` block of linearize.json: the PD loop as flown (quadsym_analysis.discrete).

    Linearized as the one-period map of the sampled loop at ``rate_hz`` in Omega_d mode
    ``omega_d`` (the simulator's default unless given), compared with the continuous-time
    exact-mode eigenvalues above.  The finite-time loop has no Jacobian at hover: for FT the
    block is the PD baseline's (``controller`` says so).

    Parameters
    ----------
    params : quadsym.Params
        Vehicle, gains and configuration.
    rate_hz : float
        Controller rate of the sampled loop (Hz).
    omega_d : str or None
        Omega_d mode; None uses the configuration's.

    Returns
    -------
    dict
        The ``discrete`` block (:func:`quadsym_analysis.discrete.discrete_report`).
    """
    from .discrete import LINEARIZABLE, discrete_report
    block, _ = discrete_report(params, LINEARIZABLE, omega_d, rate_hz)
    return block


def linearize_results(params, controller, rate_hz, step, duration, samples, omega_d=None):
    """``(res, pd, ft)``: the content of ``linearize.json`` and the raw analyses for plots.

    Parameters
    ----------
    params : quadsym.Params
        Vehicle, gains and configuration.
    controller : {"pd", "ft"}
        Which analysis to run.
    rate_hz : float
        Controller rate of the simulations (Hz).
    step : float
        Reference step of the linear-vs-nonlinear comparison (m).
    duration : float
        Length of the simulations (s).
    samples : int
        Operating points along the run (FT).
    omega_d : str or None
        Omega_d mode of the ``discrete`` block; None uses the configuration's.

    Returns
    -------
    tuple
        (res dict, pd analysis or None, ft analysis or None).
    """
    from . import linearize as lz      # imports python-control (1-3 s): only when needed
    A, B, wh = lz.hover_linearization(params)
    ctr, rank = lz.controllability(A, B)
    res = dict(command="linearize", controller=controller, state_names=list(lz.STATE_NAMES),
               input_names=list(lz.INPUT_NAMES), A=A.tolist(), B=B.tolist(),
               hover=dict(rotor_speed_rad_s=wh, omega_d_mode=lz.OMEGA_D_MODE,
                          minimal_state="q0 dropped, q0 = +sqrt(1 - |q_v|^2)"),
               controllable=bool(ctr), controllability_rank=rank,
               open_loop_eigenvalues=_pairs(np.linalg.eigvals(A)),
               homogeneity=lz.homogeneity(params.gains_for("ft") if not params.gains.is_pd
                                          else None))
    pd = ft = None
    if controller == "pd":
        pd = lz.pd_analysis(params, rate_hz, step, duration)
        res["closed_loop_eigenvalues"] = _pairs(pd["eig"])
        res["ideal_cascade_eigenvalues"] = _pairs(pd["ideal"])
        res["natural_frequencies_rad_s"] = [float(x) for x in pd["wn"]]
        res["damping_ratios"] = [float(x) for x in pd["zeta"]]
        res["A_cl"] = pd["Acl"].tolist()
        res["loops"] = [dict(channel=L["channel"], input=L["input"],
                             num=[float(c) for c in np.ravel(L["tf"].num[0][0])],
                             den=[float(c) for c in np.ravel(L["tf"].den[0][0])],
                             gain_margin=L["gain_margin"], phase_margin_deg=L["phase_margin_deg"],
                             gain_crossover_rad_s=L["gain_crossover_rad_s"],
                             phase_crossover_rad_s=L["phase_crossover_rad_s"],
                             **{k: L[k] for k in lz.MARGIN_KEYS})
                        for L in pd["loops"]]
        res["step_comparison"] = pd["step"]
        res["disturbance_response"] = pd["disturbance"]
    else:
        ft = lz.ft_analysis(params, rate_hz, duration, samples)
        rows = ft["rows"]
        res["finite_time"] = dict(
            equilibrium_jacobian=("unbounded: sig^a with 0 < a < 1 has derivative a |x|^(a-1) -> inf "
                                  "at x = 0 (d mu/d e = K_p alpha_1 |e|^(alpha_1 - 1), d tau/d xi ~ "
                                  "|xi|^(r_3 - 1)); the controller is not Lipschitz at hover, so no "
                                  "closed-loop eigenvalues exist there"),
            trajectory=rows, dilation=ft["dilation"],
            non_finite_points=int(sum(not r["finite"] for r in rows)),
            omega_d_mode=lz.OMEGA_D_MODE)
        tail = [r for r in rows if r["finite"] and r["ev_norm"] > 1e-9]
        if len(tail) > 4:
            ev = np.array([r["ev_norm"] for r in tail])
            sr = np.array([r["attitude_spectral_radius"] for r in tail])
            res["finite_time"]["trajectory_slope_attitude"] = float(
                np.polyfit(np.log(ev), np.log(sr), 1)[0])
    res["discrete"] = discrete_block(params, rate_hz, omega_d)
    return res, pd, ft


def run_linearize(out_dir, controller=DEFAULT_CONTROLLER, gains=None, rate_hz=None, settings=None,
                  seed=SEED, plots=True, omega_d=None, params=None, params_record=None):
    """Write ``linearize.json``, ``linearize.md`` and PNG plots into ``out_dir``.

    Parameters
    ----------
    out_dir : str
        Destination folder: receives one complete output set (an earlier one there is
        replaced whole) or is left as it was (quadsym.outputs).
    controller : "ft" or "pd"
        "pd": closed-loop linearization at hover, eigenvalues, margins, step comparison.
        "ft": the Jacobian at hover is unbounded; Jacobians along the simulated run and
        under dilation instead.  The plant linearization (A, B) is written for both.
    gains : quadsym.params.Gains, optional
        Default: the paper's section 4 gains.
    rate_hz : float, optional
        Controller rate of the simulations, Hz; default ``params.config.rate_hz``.
    settings : quadsym_analysis.settings.LinearizeSettings, optional
        The reference step (m), the simulated time (s) and the operating points of the FT
        linearization; default ``LinearizeSettings()``.
    seed : int
        Unused (the analysis is deterministic); accepted for a uniform command line.
    plots : bool
        Write the PNG plots.
    omega_d : str, optional
        Omega_d mode of the discrete-time linearization of the loop as flown (``discrete``
        block); default ``ControllerConfig.omega_d``, the simulator's.
    params : quadsym.Params, optional
        The vehicle (mass kg, inertia kg m^2, rotor coefficients) and configuration
        linearized; default the paper's.  ``gains``, when given, replace its gains.
    params_record : dict, optional
        Where ``params`` came from (:func:`quadsym.params_flags.resolve`), recorded in the
        output manifest.

    Returns
    -------
    dict
        The content of ``linearize.json`` (non-finite numbers as floats; null in the file).
    """
    settings = LinearizeSettings() if settings is None else settings
    _check(controller, settings)
    step, duration, samples = settings.step, settings.duration, settings.operating_points
    from quadsym.outputs import check_output_set
    check_output_set(out_dir, "linearize")          # before the maths' imports (python-control) and work
    params = Params() if params is None else params
    if gains is not None:
        params = replace(params, gains=gains)
    rate_hz = params.config.rate_hz if rate_hz is None else rate_hz
    omega_d = params.config.omega_d if omega_d is None else omega_d
    args = dict(controller=controller, rate_hz=rate_hz, settings=record(settings),
                plots=bool(plots), gains=vars(params.gains), omega_d=omega_d)
    if params_record is not None:
        args["params"] = params_record
    with OutputSet(out_dir, "linearize", args, seed=seed) as out:
        res, pd, ft = linearize_results(params, controller, rate_hz, step, duration, samples,
                                        omega_d)
        write_json(out.path / "linearize.json", res)
        names = _plots(out.path, pd, ft) if plots else []
        write_text(out.path / "linearize.md", markdown(res, names))
    return res


def _plot_pd(out, pd):
    import control
    fig, ax = figure(figsize=(6, 5))
    ax.plot(pd["eig"].real, pd["eig"].imag, "x", ms=9, label="Jacobian eigenvalues")
    ax.plot(pd["ideal"].real, pd["ideal"].imag, "+", ms=10, label="ideal cascade (true Omega_d)")
    ax.axvline(0, color="k", lw=0.5)
    ax.set_xlabel("Re (1/s)")
    ax.set_ylabel("Im (rad/s)")
    ax.set_title("PD closed loop at hover")
    ax.legend()
    save_figure(fig, out / "poles_pd.png")
    fig, axs = figure(2, 1, figsize=(8, 7), sharex=True)
    w = np.logspace(-2, 3, 500)
    for k, L in enumerate(pd["loops"]):
        resp = control.frequency_response(L["tf"], w)
        color = f"C{k}"
        wc, pm = L["gain_crossover_rad_s"], L["phase_margin_deg"]
        phase = np.degrees(np.unwrap(np.ravel(resp.phase)))
        if np.isfinite(wc) and np.isfinite(pm):     # the branch on which margin() read PM
            at_wc = np.interp(np.log(wc), np.log(w), phase)
            phase -= 360.0 * np.round((at_wc - (pm - 180.0)) / 360.0)
        gm_ = L["gain_margin"]
        label = (f"{L['channel']}: PM {pm:.0f} deg" if np.isfinite(pm) else L["channel"]) + (
            f", GM {gm_:.2g}" if np.isfinite(gm_) else ", GM inf")
        # roll and pitch nearly coincide (J_xx = J_yy): distinct dash patterns keep both visible
        ls = ("-", "--", ":", "-.")[k % 4]
        axs[0].loglog(w, np.ravel(resp.magnitude), color=color, ls=ls, label=label)
        axs[1].semilogx(w, phase, color=color, ls=ls, label=label)
        # the margins, marked where python-control's margin() found them
        if np.isfinite(wc) and np.isfinite(pm):
            axs[0].plot(wc, 1.0, "o", color=color, ms=5)
            axs[1].vlines(wc, -180, pm - 180, color=color, lw=2)
        wg, gm = L["phase_crossover_rad_s"], L["gain_margin"]
        if np.isfinite(wg) and np.isfinite(gm):
            axs[0].vlines(wg, 1.0 / gm, 1.0, color=color, lw=2, ls=":")
    axs[0].axhline(1, color="k", lw=0.5)
    axs[1].axhline(-180, color="k", lw=0.5)
    axs[0].set_ylabel("|L(jw)| (dimensionless)")
    axs[1].set_ylabel("phase (deg)")
    axs[1].set_xlabel("w (rad/s)")
    axs[0].legend(fontsize=8)
    axs[0].set_title("Loop transfer functions, broken at each generalised input "
                     "(bars: gain and phase margins;\nroll and pitch nearly coincide: "
                     "J_xx = J_yy)", fontsize=10)
    save_figure(fig, out / "bode_pd.png")
    fig, ax = figure(figsize=(8, 4.5))
    for i, nm in enumerate("xyz"):      # one colour per axis: solid nonlinear, dashed linear
        ax.plot(pd["t"], pd["y_nl"][:, i], color=f"C{i}", lw=1.5, label=f"{nm} nonlinear simulation")
        ax.plot(pd["t"], pd["y_lin"][:, i], "--", color=f"C{i}", lw=1.0, label=f"{nm} linear model")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("position (m)")
    ax.set_title(f"PD step of {fmt(pd['step']['step_m'])} m: max difference "
                 f"{fmt(pd['step']['max_abs_difference_m'], sig=3)} m")
    ax.legend(fontsize=8, ncol=2)
    save_figure(fig, out / "step_pd.png")
    d = pd["disturbance"]
    fig, ax = figure(figsize=(8, 4.5))
    for j, nm in enumerate(("roll torque tau1", "pitch torque tau2", "yaw torque tau3")):
        g = np.asarray(d["gain_m_per_N_m"][j])
        if np.any(g > 0):
            ax.loglog(d["omega_rad_s"], g, color=f"C{j}", ls=("-", "--", ":")[j], label=nm)
    for j, w in enumerate(d["section_4_2"]["frequency_rad_s"][:2]):
        ax.axvline(w, color=f"C{j}", lw=0.6)
    ax.set_xlabel("w (rad/s)")
    ax.set_ylabel("|p(jw)| / |d| (m per N m)")
    ax.set_title("PD at hover: body torque disturbance to position (2-norm); vertical: the "
                 "section 4.2 frequencies", fontsize=10)
    ax.legend(fontsize=8)
    save_figure(fig, out / "disturbance_pd.png")
    return ["poles_pd.png", "bode_pd.png", "step_pd.png", "disturbance_pd.png"]


def _plot_ft(out, ft):
    rows = [r for r in ft["rows"] if r["finite"]]
    fig, axs = figure(1, 2, figsize=(12, 4.5))
    ev = np.array([r["ev_norm"] for r in rows])
    axs[0].loglog(ev, [r["attitude_spectral_radius"] for r in rows], ".",
                  label="attitude error (30)+(32), 6x6")
    axs[0].loglog(ev, [r["full_spectral_radius"] for r in rows], ".", label="full closed loop, 12x12")
    axs[0].set_xlabel("|e_v| along the run")
    axs[0].set_ylabel("spectral radius of the Jacobian (1/s)")
    axs[0].legend(fontsize=8)
    axs[0].set_title("FT: Jacobian spectral radius against the error along the run")
    d = ft["dilation"]
    axs[1].loglog(d["lambdas"], d["position_spectral_radius"], "o-",
                  label=f"position, slope {fmt(d['position_slope'])} "
                        f"(alpha_1-1 = {fmt(d['position_expected'])})")
    axs[1].loglog(d["lambdas"], d["attitude_spectral_radius"], "s-",
                  label=f"attitude, slope {fmt(d['attitude_slope'])} (r = {fmt(d['attitude_expected'])})")
    axs[1].set_xlabel("dilation lambda")
    axs[1].set_ylabel("spectral radius of the Jacobian (1/s)")
    axs[1].legend(fontsize=8)
    axs[1].set_title("Under exact dilation")
    save_figure(fig, out / "poles_ft.png")
    return ["poles_ft.png"]


def _plots(out, pd, ft):
    """Write the plots of the analyses that ran; returns the file names."""
    return (_plot_pd(out, pd) if pd is not None else []) + (_plot_ft(out, ft) if ft is not None else [])


def _c(pair, sig=6):
    return fmt(complex(pair[0], pair[1]), sig=sig)


def _z(pair):
    """A discrete eigenvalue near 1: 6 significant digits of each part, as 1 - a +- b j."""
    re_, im = pair
    d = 1.0 - re_
    return (f"1 {'-' if d >= 0 else '+'} {fmt(abs(d), sig=4)} {'+' if im >= 0 else '-'} "
            f"{fmt(abs(im), sig=4)}j")


def _discrete_md(d, asked="pd"):
    rows = [[_z(z), fmt(1.0 - a, sig=4), _c(s, sig=4), fmt(wn), fmt(zeta)] for z, a, s, wn, zeta in zip(
        d["eigenvalues_z"], d["abs_z"], d["continuous_equivalent"],
        d["natural_frequency_rad_s"], d["damping"])]
    scan = [[fmt(r["rate_hz"]), "not allowed (filter_wn h > 0.2)" if r["spectral_radius"] is None
             else fmt(r["spectral_radius"], sig=6)] for r in d["rate_scan"]]
    loops = margin_table(d["loops"])
    b = d["stability_boundary"]
    why = ("" if asked == "pd" else
           "The finite-time loop has no Jacobian at hover (sig^a with a < 1 has an unbounded "
           "slope at 0), so the loop as flown is linearized for the PD baseline with the same "
           "gains (Remark 3). ")
    return ["", f"## The PD loop as flown: discrete time, Omega_d {d['omega_d_mode']}, "
                f"{fmt(d['rate_hz'])} Hz", "", why +
            "One period of the sampled loop (controller with its memory, ZOH, RK4 plant) "
            f"linearized at hover; states {', '.join(d['state_names'])}. Spectral radius "
            f"{fmt(d['spectral_radius'], sig=6)}: {'stable' if d['stable'] else 'UNSTABLE'}. "
            "Continuous equivalents s = log(z)/h.", "",
            md_table(["z", "1 - abs z", "s = log(z)/h (1/s)", "natural frequency (rad/s)", "damping"],
                     rows, align=("l", "r", "l", "r", "r")), "",
            *loops,
            md_table(["rate (Hz)", "spectral radius"], scan, align=("r", "r")), "",
            boundary_line(b, d["rate_scan"][-1]["rate_hz"]) + "."]


def margin_table(loops):
    """The margins table of loops broken one at a time, as engineers read them.

    Parameters
    ----------
    loops : list of dict
        Loop entries with the margins and the figures of
        :func:`quadsym_analysis.linearize.margin_figures`.

    Returns
    -------
    list of str
        The table and a line on how to read it.
    """
    def gain(l):
        if l["gain_margin_db"] is None:
            return "inf"
        return (f"{fmt(l['gain_margin'], sig=4)} ({fmt(l['gain_margin_db'], decimals=1)} dB, "
                f"{l['gain_margin_kind']})")
    rows = [[l["channel"], gain(l), fmt(l["phase_margin_deg"], decimals=1),
             fmt(l["gain_crossover_rad_s"], sig=4),
             "-" if l["delay_margin_s"] is None else fmt(1e3 * l["delay_margin_s"], sig=3),
             f"{fmt(l['sensitivity_peak'], sig=3)} at {fmt(l['sensitivity_peak_rad_s'], sig=3)}",
             f"{fmt(l['complementary_peak'], sig=3)} at {fmt(l['complementary_peak_rad_s'], sig=3)}"]
            for l in loops]
    return [md_table(["loop broken at", "gain margin", "phase margin (deg)", "crossover (rad/s)",
                      "delay margin (ms)", "Ms at rad/s", "Mt at rad/s"], rows,
                     align=("l", "l", "r", "r", "r", "r", "r")),
            "A \"gain reduction\" margin g < 1: the loop goes unstable when its gain falls to g "
            "times (it is conditionally stable); Ms = max |1/(1 + L)|, Mt = max |L/(1 + L)|; "
            "delay margin = phase margin / crossover.", ""]


def boundary_line(b, highest_hz):
    """One sentence on the stability boundary of the sampled loop (:func:`quadsym_analysis.
    discrete.stability_boundary`).

    Parameters
    ----------
    b : dict
        The ``stability_boundary`` block.
    highest_hz : float
        The highest scanned rate, Hz.

    Returns
    -------
    str
        The sentence, without its final full stop.
    """
    if b["rate_hz"] is None:
        return f"The PD loop at hover is not stable at any scanned rate up to {fmt(highest_hz)} Hz"
    if b["binds"] is None:
        return f"The PD loop at hover is stable at every scanned rate, from {fmt(b['rate_hz'])} Hz"
    if b["binds"].startswith("filter"):
        return (f"The PD loop at hover is stable down to {fmt(b['rate_hz'])} Hz, the lowest rate "
                f"the command filter allows ({b['binds']} binds; spectral radius "
                f"{fmt(b['spectral_radius'], sig=4)} there)")
    return (f"The PD loop at hover is stable from {fmt(b['rate_hz'])} Hz and unstable at "
            f"{fmt(b['unstable_below_hz'])} Hz (bisection to {fmt(b['tolerance_hz'])} Hz)")


def markdown(res, plots=()):
    """The Markdown report of :func:`run_linearize` (from its JSON content; ``plots``: the
    PNG names written, or empty when none were).

    Parameters
    ----------
    res : dict
        Result of :func:`run_linearize` (the content of linearize.json).
    plots : sequence of str
        Names of the PNG files written.

    Returns
    -------
    str
        The report.
    """
    names = res["state_names"]
    plot_line = ("Plots: " + ", ".join(plots) + ".") if plots else "Plots: not written (--no-plots)."
    L = [f"# Linearized stability ({res['controller']})", "",
         f"Minimal state (12): {', '.join(names)}; {res['hover']['minimal_state']}. "
         f"Inputs: {', '.join(res['input_names'])} (rad/s), hover at "
         f"{fmt(res['hover']['rotor_speed_rad_s'])} rad/s. "
         f"Controllable: {fmt(res['controllable'])} (rank {res['controllability_rank']} of 12). "
         "Open-loop eigenvalues: all 0 (a chain of integrators).", ""]
    A, B = np.array(res["A"]), np.array(res["B"])
    L.append("Nonzero entries of A: " + ", ".join(
        f"A[{names[i]},{names[j]}] = {fmt(A[i, j])}" for i, j in zip(*np.nonzero(A))))
    L.append("")
    L.append("Nonzero entries of B: " + ", ".join(
        f"B[{names[i]},{res['input_names'][j]}] = {fmt(B[i, j])}" for i, j in zip(*np.nonzero(B))))
    if "closed_loop_eigenvalues" in res:
        rows = [[_c(e), fmt(wn), fmt(z)] for e, wn, z in zip(
            res["closed_loop_eigenvalues"], res["natural_frequencies_rad_s"], res["damping_ratios"])]
        L += ["", "## PD baseline at hover (Omega_d exact)", "",
              "The continuous linearization needs Omega_d as a function of the state: the exact "
              "mode is that function (the filter and backward modes carry memory, which only the "
              "discrete loop as flown below has; it follows --omega-d).", "",
              md_table(["eigenvalue (CasADi Jacobian, 1/s)", "natural frequency (rad/s)", "damping"],
                       rows, align=("l", "r", "r"))]
        ideal = ", ".join(_c(e, 4) for e in res["ideal_cascade_eigenvalues"])
        L += ["The ideal cascade (Omega_d the true rate of q_d) would have: " + ideal + ". The roll "
              "and pitch poles differ because the exact Omega_d of quadsym differentiates q_d along "
              "the designed p'' = mu (the trace rises by K_dx + K_dy: damping is lost; with K_d > "
              "beta_2 hover is unstable).", ""]
        L += margin_table(res["loops"])
        dr = res["disturbance_response"]
        pa = dr["section_4_2"]["predicted_position_amplitude_m"]
        L += ["Disturbance to position (a body torque, the linear loop; `disturbance_pd.png`): "
              "static gain " + ", ".join(fmt(v, sig=3) for v in dr["static_gain_m_per_N_m"])
              + " m per N m for tau1, tau2, tau3; peak "
              + ", ".join(f"{fmt(v, sig=3)} at {fmt(w, sig=3)} rad/s" for v, w in
                          zip(dr["peak_gain_m_per_N_m"][:2], dr["peak_rad_s"][:2]))
              + ". Section 4.2's d(t), one axis at a time, predicts position amplitudes of "
              + ", ".join(fmt(v, sig=3) for v in pa["accel"]) + " m read as an angular "
              "acceleration, and " + ", ".join(fmt(v, sig=3) for v in pa["torque"])
              + " m read as a torque (N m, as printed).", ""]
        s = res["step_comparison"]
        L += [f"Step of {fmt(s['step_m'])} m on x, y, z from hover: the linear model and the nonlinear "
              f"simulation ({fmt(s['rate_hz'])} Hz) differ by at most "
              f"{fmt(s['max_abs_difference_m'], sig=3)} m ({fmt(100 * s['relative_to_step'], sig=3)} % "
              f"of the step); for a {fmt(s['small_step_m'])} m step "
              f"{fmt(s['small_step_max_abs_difference_m'], sig=3)} m "
              f"({fmt(100 * s['small_step_relative'], sig=3)} %): the difference is quadratic in the "
              "step size, i.e. nonlinear, not a modelling error.", "", plot_line]
    if "finite_time" in res:
        f = res["finite_time"]
        d = f["dilation"]
        L += ["", f"## Finite-time controller (Omega_d {f.get('omega_d_mode', 'exact')})", "",
              f"Jacobian at the equilibrium: {f['equilibrium_jacobian']}.", "",
              f"Under exact dilation the Jacobian spectral radius scales with slope {fmt(d['position_slope'])} "
              f"(position, expected alpha_1 - 1 = {fmt(d['position_expected'])}) and "
              f"{fmt(d['attitude_slope'])} (attitude, expected r = {fmt(d['attitude_expected'])}).", ""]
        if "trajectory_slope_attitude" in f:
            L.append(f"Along the run, log(spectral radius) vs log|e_v| has slope "
                     f"{fmt(f['trajectory_slope_attitude'], sig=3)}.")
        rows = [r for r in f["trajectory"] if r["finite"]]
        L += ["", "Isolated spikes of the spectral radius away from the equilibrium occur where one "
              "component of xi (or of e_v, Omega_e, the position errors) crosses 0: the Jacobian is "
              "unbounded on those sets too, not only at the equilibrium.", ""]
        table = [[fmt(r["t"], decimals=3), fmt(r["position_error_m"], sig=3), fmt(r["ev_norm"], sig=3),
                  fmt(r["attitude_spectral_radius"]), fmt(r["full_spectral_radius"])]
                 for r in rows[:: max(1, len(rows) // 12)]]
        L += [md_table(["t (s)", "|p_d - p| (m)", "|e_v|", "attitude spectral radius (1/s)",
                        "full spectral radius (1/s)"], table, align=("r",) * 5), plot_line]
    h = res["homogeneity"]
    L += ["", "## Homogeneity", "",
          f"- position (24): degree {h['position']['degree']} = {fmt(h['position']['degree_value'])}, "
          f"weights {h['position']['weights']} = ({fmt(h['position']['weights_value'])}); "
          f"{h['position']['eigenvalue_scaling']}",
          f"- attitude: degree {h['attitude']['degree']} = {fmt(h['attitude']['degree_value'])}, "
          f"weights {h['attitude']['weights']} = ({fmt(h['attitude']['weights_value'])}); "
          f"{h['attitude']['eigenvalue_scaling']}", ""]
    if "discrete" in res:
        L += _discrete_md(res["discrete"], res.get("controller", "pd")) + [""]
    return "\n".join(L)
