"""``quadsym reproduce``: section 4 of the paper, next to the paper's numbers.

Writes into ``out_dir``:

- ``table1.md`` / ``table1.json``: convergence times (band_study.HEADLINE: 1 mm) of FT and
  PD per axis on the first reference segment of (53), beside Table 1's values;
- ``band_study.md`` / ``.json`` / ``.png``: Table 1 against the settling definition
  (absolute and relative bands, every Omega_d mode; quadsym.band_study);
- ``omega_d_modes.md`` / ``.json``: the same for every Omega_d mode (omega_d.py);
- ``disturbance.md`` / ``.json``: section 4.2's disturbance as printed (a torque) and as
  an angular acceleration, with the rotors' torque authority at hover;
- ``fig3_position_<case>.png``, ``fig4_attitude_<case>.png``, ``fig5_torque_<case>.png``
  for case = none, accel, torque (FT against PD, in the manner of Figs 3-5);
- ``filter_scan.md`` / ``.json``: the command filter's bandwidth against settling;
- ``convergence_log.png``: log10 of the position and attitude errors against time,
  finite-time against exponential convergence;
- ``summary.json``: everything above in one file; ``report.md``: all tables and figures,
  with the conventions; ``flight.gif`` with ``animation=True`` (quadsym.animation);
- ``manifest.json``: what produced the set (command, arguments, version, time, files).

The folder receives the whole set or is left as it was (quadsym.outputs); numbers, tables,
JSON and figures are written by quadsym.report (non-finite JSON numbers are null:
"not settled").
"""
import sys
import time
from dataclasses import replace
from functools import partial

import numpy as np

from . import band_study
from .band_study import HEADLINE, PAPER_TABLE1, improve
from .defaults import RELATIVE_BAND
from .metrics import convergence_times
from .outputs import OutputSet
from .params import (CONTROLLERS, FILTER_MODE, FILTER_WN_H_MAX, NO_DISTURBANCE, OMEGA_D_MODES,
                     ParameterError, Params)
from .report import BackgroundFigures, fmt, md_table, to_jsonable, write_json, write_text
from .section4_figures import case_figure_names, plot_case, plot_convergence_log, plot_ensembles
from .simulation import fly_many, prebuild, simulate

#: Section 4.2 disturbance cases flown, in report order (no disturbance first).
CASES = (NO_DISTURBANCE, "accel", "torque")
AXES = ("x", "y", "z")


def _progress(msg):
    print(msg, file=sys.stderr, flush=True)


def _t(v):
    """A convergence time (s) in a table: 3 decimals, or "not settled"."""
    return "not settled" if v is None or not np.isfinite(v) else fmt(v, decimals=3)


def _ts(times):
    return ", ".join(_t(v) for v in times)


#: filter_wn values (rad/s) of the command-filter bandwidth scan
SCAN_WN = (5.0, 8.0, 10.0, 15.0, 20.0, 30.0, 50.0)


#: What each disturbance case's figures correspond to in the paper (report.md's captions).
FIGURE_CASES = {
    "none": "No disturbance: the paper has no figure of this case; its Table 1 comes from it.",
    "accel": "Disturbance of section 4.2 read as an angular acceleration: the paper's Figs 3-5 "
             "under the reading in which both controllers keep the vehicle.",
    "torque": "Disturbance of section 4.2 as printed, a torque (N m): the paper's Figs 3-5 as "
              "printed; it exceeds what the rotors can produce, and both controllers lose the "
              "vehicle (marked in the figures)."}

#: The attitude's peak is reported after this time (s): before it, it is the initial attitude.
PEAK_AFTER_S = 1.0


def run_summary(tr, band):
    """Numbers of one run: settling per segment under the headline definition
    (band_study.HEADLINE) and under the relative ``band``, clipping, peaks, residuals.

    Parameters
    ----------
    tr : quadsym.simulation.Trajectory
        One run (SI units).
    band : float
        Relative settling band, a fraction of each step of the reference, in (0, 1).

    Returns
    -------
    dict
        ``convergence`` and ``convergence_relative_band`` (per segment: ``t_start`` and
        x, y, z ``times``, s), ``initial_attitude_deg``, ``peak_attitude_after_start_deg``,
        ``peak_attitude_deg`` (deg), ``clipped_samples``, ``peak_rotor_speed`` (rad/s),
        ``peak_abs_torque`` (N m), ``residual_position_10_20s`` (m),
        ``residual_attitude_deg_10_20s`` (deg) and ``final_position_error`` (m).
    """
    absolute = HEADLINE["kind"] == "absolute"
    ct = convergence_times(tr, HEADLINE["band"], absolute=absolute)
    rel = convergence_times(tr, band)
    late = (tr.t > 10) & (tr.t <= 20)
    after = tr.t >= PEAK_AFTER_S
    return dict(
        convergence=[dict(t_start=s["t_start"], times=s["times"]) for s in ct],
        convergence_relative_band=[dict(t_start=s["t_start"], times=s["times"]) for s in rel],
        initial_attitude_deg=np.degrees(np.abs(tr.euler[0])).tolist(),
        peak_attitude_after_start_deg=np.degrees(np.abs(tr.euler[after]).max(axis=0)).tolist(),
        clipped_samples=int(np.count_nonzero(tr.n_clipped)),
        peak_rotor_speed=float(tr.w.max()),
        peak_abs_torque=np.abs(tr.tau).max(axis=0).tolist(),
        peak_attitude_deg=np.degrees(np.abs(tr.euler).max(axis=0)).tolist(),
        residual_position_10_20s=np.abs(tr.p[late] - tr.ref[late]).max(axis=0).tolist(),
        residual_attitude_deg_10_20s=np.degrees(np.abs(tr.euler[late]).max(axis=0)).tolist(),
        final_position_error=(tr.p[-1] - tr.ref[-1]).tolist())


def _table1(summ, mode0, band, rate_hz):
    ft = summ[f"ft/none/{mode0}"]["convergence"][0]["times"]
    pd = summ[f"pd/none/{mode0}"]["convergence"][0]["times"]
    ft_r = summ[f"ft/none/{mode0}"]["convergence_relative_band"][0]["times"]
    pd_r = summ[f"pd/none/{mode0}"]["convergence_relative_band"][0]["times"]
    rel = {c: [None if not np.isfinite(m) else float(100 * (m - p) / p)
               for m, p in zip(v, PAPER_TABLE1[c])] for c, v in (("ft", ft), ("pd", pd))}
    table1 = dict(definition=(f"time after which |p_i - p_d,i| stays within {HEADLINE['band']:g} m "
                              "for the rest of the first segment of (53) (0 <= t < 20 s). The "
                              "paper never defines its convergence time; this reading of its "
                              "finite convergence time was chosen before comparing (why: "
                              "docs/paper_notes.md)"),
                  band_m=HEADLINE["band"], omega_d=mode0, rate_hz=rate_hz,
                  measured=dict(ft=ft, pd=pd, improve_percent=improve(ft, pd)),
                  paper=PAPER_TABLE1, difference_to_paper_percent=rel,
                  ft_beats_pd_on_every_axis=bool(all(np.isfinite(f) and f < p for f, p in zip(ft, pd))),
                  relative_band=dict(band=band, ft=ft_r, pd=pd_r, improve_percent=improve(ft_r, pd_r)))
    imp = table1["measured"]["improve_percent"]
    header = [""] + [f"{a} ({w})" for a in AXES for w in ("measured", "paper")]
    rows = [["FT controller"] + [c for i in range(3) for c in (_t(ft[i]), fmt(PAPER_TABLE1["ft"][i], decimals=3))],
            ["PD controller"] + [c for i in range(3) for c in (_t(pd[i]), fmt(PAPER_TABLE1["pd"][i], decimals=3))],
            ["Improve (%)"] + [c for i in range(3) for c in (
                "n/a" if imp[i] is None else fmt(imp[i], decimals=1),
                fmt(PAPER_TABLE1["improve_percent"][i], decimals=1))]]
    diff = "; ".join(f"{c.upper()} " + ", ".join("not settled" if v is None else f"{v:+.0f} %"
                                                  for v in rel[c]) for c in CONTROLLERS)
    md = ["## Table 1: convergence time (s), first segment of (53)", "",
          f"Definition (headline): {table1['definition']}. Omega_d mode `{mode0}`, "
          f"{fmt(rate_hz)} Hz, no disturbance.", "",
          md_table(header, rows), "",
          f"Measured minus the paper's, relative to the paper's (x, y, z): {diff}. FT beats PD on "
          f"every axis: {'yes' if table1['ft_beats_pd_on_every_axis'] else 'no'}.", "",
          f"Under a relative band of {fmt(100 * band)} % of each step instead: FT {_ts(ft_r)}; "
          f"PD {_ts(pd_r)} s (x, y, z). How Table 1 moves with the definition: "
          "band_study.md.", ""]
    conv_ft, conv_pd = summ[f"ft/none/{mode0}"]["convergence"], summ[f"pd/none/{mode0}"]["convergence"]
    if len(conv_ft) > 1:
        seg2_ft, seg2_pd = conv_ft[1]["times"], conv_pd[1]["times"]
        table1["measured_second_segment"] = dict(ft=seg2_ft, pd=seg2_pd,
                                                 improve_percent=improve(seg2_ft, seg2_pd))
        md += [f"Second segment (t > 20 s, not in the paper's table): FT {_ts(seg2_ft)}; "
               f"PD {_ts(seg2_pd)} s (x, y, z).", ""]
    return table1, "\n".join(md)


def _band_study(out, runs, mode0):
    res = band_study.study({(c, m): tr for (c, case, m), tr in runs.items() if case == "none"})
    band_study.plot(res, mode0, out / "band_study.png")
    rows = []
    for kind, bands, label in (("absolute", res["absolute"]["bands_m"], lambda b: f"{fmt(b)} m"),
                               ("relative", res["relative"]["bands"], lambda b: f"{fmt(100 * b)} %")):
        for k, b in enumerate(bands):
            t = res[kind]["times"][mode0]
            rows.append([label(b), _ts(t["ft"][k]), _ts(t["pd"][k]),
                         "yes" if all(np.isfinite(f) and f < p for f, p in zip(t["ft"][k], t["pd"][k]))
                         else "no"])
    md = ["## Table 1 against the settling definition", "",
          f"Settling times (s, x, y, z) of the first segment for absolute and relative bands, "
          f"Omega_d mode `{mode0}` (every mode: band_study.json). The paper's: FT "
          f"{_ts(PAPER_TABLE1['ft'])}, PD {_ts(PAPER_TABLE1['pd'])}.", "",
          md_table(["band", "FT", "PD", "FT faster on every axis"], rows), "",
          "![Table 1 against the band](band_study.png)"]
    return res, "\n".join(md)


def _modes_table(summ, mode0):
    modes = {m: {c: summ[f"{c}/none/{m}"] for c in CONTROLLERS} for m in OMEGA_D_MODES}
    rows = []
    for m in OMEGA_D_MODES:
        for c in CONTROLLERS:
            s = modes[m][c]
            seg = [_ts(g["times"]) for g in s["convergence"]]
            rows.append([f"{m}{' (default)' if m == mode0 else ''}", c.upper(), seg[0],
                         seg[1] if len(seg) > 1 else "", fmt(s["clipped_samples"]),
                         fmt(max(s["initial_attitude_deg"]), decimals=1),
                         fmt(max(s["peak_attitude_after_start_deg"]), decimals=1)])
    md = ["## Omega_d modes (no disturbance)", "",
          f"Settling under the headline definition ({fmt(HEADLINE['band'])} m). A clipped sample is "
          "a controller sample at which at least one rotor's commanded w^2 was outside "
          "[omega_min^2, omega_max^2] and was clipped. 'initial attitude' is the largest "
          "|roll|, |pitch|, |yaw| of the initial attitude of section 4 (the same start in every "
          f"row); 'peak attitude after t = {fmt(PEAK_AFTER_S)} s' is the largest |roll|, |pitch|, "
          "|yaw| (Euler angles Z-Y-X) from then on, so the initial attitude is left out; near "
          "180 it means the vehicle tumbled (the angles wrap), not that it settled there.", "",
          md_table(["mode", "controller", "settle x, y, z (s), segment 1", "segment 2",
                    "clipped samples", "initial attitude (deg)",
                    f"peak attitude after t = {fmt(PEAK_AFTER_S)} s (deg)"], rows)]
    return modes, "\n".join(md)


def _disturbance_table(summ, mode0, params):
    from .authority import torque_authority     # imports scipy.optimize (0.9 s): only here
    auth = torque_authority(params.vehicle)
    amp = np.array(params.scenario.disturbance_amplitude)
    dist = dict(torque_authority_at_hover=auth.tolist(), amplitude=amp.tolist(),
                amplitude_over_authority=(amp / auth).tolist(),
                runs={case: {c: summ[f"{c}/{case}/{mode0}"] for c in CONTROLLERS} for case in CASES})
    rows = [[case, c.upper(), fmt(dist["runs"][case][c]["residual_position_10_20s"], sig=3),
             fmt(dist["runs"][case][c]["residual_attitude_deg_10_20s"], sig=3),
             fmt(dist["runs"][case][c]["clipped_samples"])]
            for case in CASES for c in CONTROLLERS]
    v = params.vehicle
    md = ["## Section 4.2 disturbance", "",
          "Largest torque the rotors of (10) can make about each axis while T = m g and the other "
          f"torques are 0 (rotor speeds in [{fmt(v.omega_min)}, {fmt(v.omega_max)}] rad/s): "
          f"{fmt(auth, decimals=3)} N m. The printed amplitudes {fmt(amp)} N m are "
          + ", ".join(f"{100 * r:.0f} %" for r in amp / auth) + " of it.", "",
          md_table(["case", "controller", "residual |p - p_d| 10-20 s (m)",
                    "residual attitude 10-20 s (deg)", "clipped samples"], rows)]
    return dist, "\n".join(md)


def _filter_scan(params, duration, rate_hz, band):
    """The command filter's bandwidth against settling (the paper gives no Omega_d)."""
    scan = []
    for wn in SCAN_WN:
        p_wn = replace(params, config=replace(params.config, omega_d=FILTER_MODE, filter_wn=wn))
        row = dict(filter_wn=wn)
        for c in CONTROLLERS:
            _progress(f"filter scan: filter_wn={wn:g} controller={c}")
            s = run_summary(simulate(controller=c, duration=duration, rate_hz=rate_hz,
                                     params=p_wn), band)
            row[c] = dict(convergence=[g["times"] for g in s["convergence"]],
                          clipped_samples=s["clipped_samples"],
                          peak_attitude_deg=max(s["peak_attitude_after_start_deg"]))
        scan.append(row)
    nseg = max(len(row[c]["convergence"]) for row in scan for c in CONTROLLERS)
    rows = []
    for row in scan:
        for c in CONTROLLERS:
            r = row[c]
            segs = [_ts(seg) for seg in r["convergence"]]
            segs += [""] * (nseg - len(segs))
            rows.append([fmt(row["filter_wn"]), c.upper(), *segs, fmt(r["clipped_samples"]),
                         fmt(r["peak_attitude_deg"], decimals=1)])
    header = ["filter_wn (rad/s)", "controller", "settle seg. 1 (x, y, z)"]
    header += [f"settle seg. {k + 1}" for k in range(1, nseg)]
    header += ["clipped samples", f"peak attitude after t = {fmt(PEAK_AFTER_S)} s (deg)"]
    md = ["## Command-filter bandwidth scan (omega_d = filter)", "",
          f"Default filter_wn = {fmt(params.config.filter_wn)} rad/s, zeta = "
          f"{fmt(params.config.filter_zeta)}. The paper gives no Omega_d; the default bandwidth was "
          "chosen, in an earlier version of this project, as the fastest at which FT beats PD on "
          "every axis under a 2 % band: that is tuning toward the paper's claim, so this table "
          "shows how Table 1 (headline definition) moves with it.", "", md_table(header, rows)]
    return scan, "\n".join(md)


def _readings(out, params, n_ensemble=20):
    """The readings the paper points to (quadsym.readings, quadsym.ensembles): ideal
    actuators, the backward-difference start-up, and every mode as an ensemble of one-ulp
    perturbations; readings.json, readings.md and ensembles.png."""
    from . import ensembles, readings
    _progress("readings: ideal actuators, backward start-up")
    res = dict(headline=HEADLINE, ideal_actuators=readings.ideal_actuators(params=params),
               backward_start=readings.backward_start(params=params))
    _progress(f"readings: ensembles of {n_ensemble} one-ulp perturbations per mode")
    ens = ensembles.readings(n=n_ensemble)
    res["ensembles"] = to_jsonable(ens)
    plot_ensembles(out / "ensembles.png", ens)
    md = ["## Readings the paper points to", "",
          "Ideal actuators (signed thrust per rotor, no limits) and the clipped rotors, every "
          "Omega_d mode; settle = headline definition, segment 1; segment 2; 'n.s.' = not settled.",
          "", readings.tables(res), "",
          f"Every mode as an ensemble of {n_ensemble} runs one ulp apart in the initial state: "
          "median [min-max] of the settling time and the fraction that settle; D = largest "
          "distance between a member and the unperturbed run, G = D over the one-ulp offset; "
          "'chaotic' when D reaches the 1 mm band.", "", ensembles.table(ens), "",
          "![ensembles](ensembles.png)"]
    return res, "\n".join(md)


def check_arguments(band, duration, rate_hz):
    """Raise ParameterError (naming the argument, value and rule) on a bad argument.

    Parameters
    ----------
    band : float
        Relative settling band, in (0, 1) (a fraction of the step size).
    duration : float
        Simulated time (s), > 10 s plus two periods (the residuals are taken over 10-20 s).
    rate_hz : float
        Controller rate (Hz), at least 5 times the largest filter_wn of the scan (rad/s).

    Raises
    ------
    quadsym.params.ParameterError
        If an argument breaks its rule.
    """
    if not 0 < band < 1:
        raise ParameterError(f"band = {band!r} must be in (0, 1) (a fraction of the step size)")
    if not duration >= 10.0 + 2.0 / rate_hz:
        raise ParameterError(f"duration = {duration!r} s must be > 10 s (the residuals are "
                             "taken over 10-20 s)")
    if max(SCAN_WN) / rate_hz > FILTER_WN_H_MAX:
        raise ParameterError(f"rate_hz = {rate_hz!r} must be >= {max(SCAN_WN) / FILTER_WN_H_MAX:g} Hz "
                             f"(the filter scan flies filter_wn up to {max(SCAN_WN):g} rad/s, which "
                             f"needs filter_wn < {FILTER_WN_H_MAX:g} rate_hz)")


def reproduce(out_dir, band=RELATIVE_BAND, duration=None, rate_hz=None, params=None, animation=False,
              readings=False, params_record=None):
    """Run section 4 and write tables, figures and JSON into ``out_dir`` (see module doc).

    ``band`` is the relative band (fraction of each step) of the secondary settling table;
    the headline uses :data:`quadsym.band_study.HEADLINE`.  ``duration`` (s) and ``rate_hz``
    default to ``params.scenario.duration`` and ``params.config.rate_hz``; ``animation``
    also writes ``flight.gif`` (FT and PD side by side, about a minute); ``readings`` the
    readings the paper points to (ideal actuators, start-up, ensembles; about 2 minutes).

    ``out_dir`` receives one complete output set or is left as it was
    (:class:`quadsym.outputs.OutputSet`: an earlier set there is replaced whole).

    Parameters
    ----------
    out_dir : str or Path
        The output folder (missing, empty, or holding an earlier output set).
    band : float
        Relative settling band of the secondary table, in (0, 1) (fraction of each step).
    duration : float, optional
        Simulated time of each run (s); default ``params.scenario.duration``.
    rate_hz : float, optional
        Controller rate (Hz); default ``params.config.rate_hz``.
    params : quadsym.Params, optional
        The parameters (default: the paper's).
    animation : bool
        Also write ``flight.gif``.
    readings : bool
        Also fly the readings (``readings.md``, ``readings.json``, ``ensembles.png``).
    params_record : dict, optional
        Where ``params`` came from (:func:`quadsym.params_flags.resolve`: file, SHA-256,
        preset, overrides, resolved values), recorded in ``manifest.json``.

    Returns
    -------
    dict
        The summary written to ``summary.json`` (times in s, SI units, ``elapsed_s``).

    Raises
    ------
    quadsym.params.ParameterError
        If an argument is invalid (before any work).
    quadsym.outputs.OutputError
        If ``out_dir`` cannot receive an output set (before any work).
    """
    params = Params() if params is None else params
    duration = params.scenario.duration if duration is None else duration
    rate_hz = params.config.rate_hz if rate_hz is None else rate_hz
    check_arguments(band, duration, rate_hz)
    arguments = dict(band=band, duration=duration, rate_hz=rate_hz, animation=bool(animation),
                     readings=bool(readings))
    if params_record is not None:
        arguments["params"] = params_record
    with OutputSet(out_dir, "reproduce", arguments) as outset:
        summary, table1_md = _run(outset.path, band, duration, rate_hz, params, animation,
                                  readings)
        dest = outset.dest
    _progress(f"wrote {dest}/ (report.md, table1.md, summary.json, PNGs) in "
              f"{summary['elapsed_s']:.1f} s")
    print(table1_md)
    return summary


def _fly(jobs, duration, rate_hz, params):
    """The flights of ``jobs`` ((controller, case, mode) each), two at a time
    (:func:`quadsym.simulation.fly_many`)."""
    def fly(job):
        c, case, mode = job
        return simulate(controller=c, disturbance=case, duration=duration, rate_hz=rate_hz,
                        omega_d=mode, params=params)
    runs = {}
    for i, tr in enumerate(fly_many(fly, jobs), 1):
        runs[jobs[i - 1]] = tr
        c, case, mode = jobs[i - 1]
        _progress(f"[{i}/{len(jobs)}] simulated controller={c} disturbance={case} omega_d={mode}")
    return runs


def _run(out, band, duration, rate_hz, params, animation=False, readings=False):
    t0 = time.perf_counter()
    mode0 = params.config.omega_d
    jobs = [(c, case, mode0) for case in CASES for c in CONTROLLERS]
    jobs += [(c, "none", m) for m in OMEGA_D_MODES if m != mode0 for c in CONTROLLERS]
    n_built = prebuild([dict(controller=c, disturbance=case, duration=duration, rate_hz=rate_hz,
                             omega_d=mode, params=params) for c, case, mode in jobs])
    if n_built:
        _progress(f"compiled {n_built} closed loops in {time.perf_counter() - t0:.1f} s")
    runs = _fly(jobs, duration, rate_hz, params)
    # Figs 3-5 and the convergence plot are drawn on the other core while the summaries,
    # the tables, the band study and the filter scan are made here.
    _progress("drawing Figs 3-5 in the background")
    tasks = [partial(plot_case, out, {c: runs[(c, case, mode0)] for c in CONTROLLERS}, case)
             for case in CASES]
    tasks.append(partial(plot_convergence_log, out, {c: runs[(c, "none", mode0)] for c in CONTROLLERS}))
    with BackgroundFigures(tasks):
        summary, tables_md = _tables(out, runs, mode0, band, duration, rate_hz, params,
                                     animation, readings)
        _progress("plotting: tables written, waiting for Figs 3-5")
    summary["elapsed_s"] = time.perf_counter() - t0

    write_json(out / "summary.json", summary, indent=2)
    conventions = (
        "Conventions: inertial frame NED (x north, y east, z down: z = -3 m is 3 m up); "
        "quaternion scalar first, body to inertial, Hamilton product; Euler angles Z-Y-X "
        "(roll phi, pitch theta, yaw psi); SI units (m, s, rad/s, N, N m), angles in the "
        "tables in degrees. Omega_d mode of the main runs: "
        f"`{mode0}`; controller rate {fmt(rate_hz)} Hz; settling (headline): within "
        f"{fmt(HEADLINE['band'])} m for the rest of the segment; 'not settled': never within it.")
    fig_md = ["## Figures", "",
              "The paper's Figs 3-5 (position, attitude, torque) are all of the disturbed flight; "
              "here each comes for every disturbance case.", ""]
    for case in CASES:
        fig_md += [f"**{FIGURE_CASES[case]}**", ""]
        for n, what in zip(case_figure_names(case), ("position and its error (log scale, with "
                                                     "Table 1's 1 mm band)", "attitude and the "
                                                     "desired attitude of (26)", "torque the "
                                                     "rotors produce")):
            fig_md += [f"![{n}]({n})", "", f"*{n}: {what}.*", ""]
    fig_md += ["![convergence_log.png](convergence_log.png)"]
    if animation:
        fig_md += ["", "![flight.gif: FT and PD side by side](flight.gif)"]
    write_text(out / "report.md", "# quadsym reproduce: section 4\n\n" + conventions + "\n\n" + "\n".join(
        md.rstrip("\n") + "\n" for md in tables_md if md)
        + "\n" + "\n".join(fig_md) + "\n")
    return summary, tables_md[0]


def _tables(out, runs, mode0, band, duration, rate_hz, params, animation, readings):
    """Table 1, the band study, the Omega_d modes, the disturbance table and the filter
    scan (JSON and Markdown each), the animation and the readings if asked; returns the
    summary and the Markdown sections of report.md in order."""
    summ = {f"{c}/{case}/{mode}": run_summary(tr, band) for (c, case, mode), tr in runs.items()}
    table1, table1_md = _table1(summ, mode0, band, rate_hz)
    bands, bands_md = _band_study(out, runs, mode0)
    modes, modes_md = _modes_table(summ, mode0)
    dist, dist_md = _disturbance_table(summ, mode0, params)
    scan, scan_md = _filter_scan(params, duration, rate_hz, band)
    for stem, data, md in (("table1", table1, table1_md), ("band_study", bands, bands_md),
                           ("omega_d_modes", modes, modes_md),
                           ("disturbance", dist, dist_md), ("filter_scan", scan, scan_md)):
        write_text(out / f"{stem}.md", md)
        write_json(out / f"{stem}.json", data, indent=2)
    if animation:
        from .animation import FlightAnimation
        _progress("animation: flight.gif")
        FlightAnimation({"FT (16)+(32)": runs[("ft", "none", mode0)],
                         "PD (Remark 3)": runs[("pd", "none", mode0)]}).save(out / "flight.gif")

    readings_md = ""
    summary = dict(table1=table1, band_study=bands, omega_d_modes=modes, disturbance=dist,
                   filter_scan=scan, runs=summ)
    if readings:
        summary["readings"], readings_md = _readings(out, params)
        write_text(out / "readings.md", readings_md)
        write_json(out / "readings.json", summary["readings"], indent=1)
    return summary, (table1_md, bands_md, modes_md, dist_md, scan_md, readings_md)
