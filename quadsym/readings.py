"""The readings the paper points to (its rotor model (10) and Omega_d, docs/paper_notes.md), flown on section 4.

* **Ideal actuators** (:func:`ideal_actuators`): the paper reads a negative omega_i^2 as
  a reversed rotor and gives no speed limit; ``Vehicle.rotor_limits = "ideal"`` flies
  that (signed rotor speeds, thrust ``b w abs(w)``, the mixer (10) used as is) beside today's
  clipped rotors, in every Omega_d mode.
* **Finite-difference start-up** (:func:`backward_start`): the two first-sample
  conventions of the backward-difference Omega_d (``ControllerConfig.backward_start``),
  with what they ask of the actuators at the first samples.

Settling times are under the headline definition of Table 1
(:data:`quadsym.band_study.HEADLINE`, 1 mm absolute) on both reference segments of (53);
``None`` in a returned structure means "not settled" (JSON has no infinity).
Run ``python -m quadsym.readings`` for the tables in docs/paper_notes.md.
"""
import argparse
import json
import sys
from dataclasses import replace

import numpy as np

from . import layout
from .band_study import HEADLINE
from .metrics import convergence_times
from .params import BACKWARD_STARTS, CONTROLLERS, OMEGA_D_MODES, ROTOR_LIMITS, ParameterError, Params
from .report import md_table
from .simulation import prebuild, simulate

#: Samples at the start whose commands :func:`backward_start` reports one by one.
FIRST_SAMPLES = 4


def with_readings(params=None, rotor_limits=None, backward_start=None):
    """``params`` (default the paper's) with the rotors and/or the backward start-up replaced.

    Parameters
    ----------
    params : quadsym.Params, optional
        The parameters to start from (default: the paper's).
    rotor_limits : str, optional
        ``Vehicle.rotor_limits``, one of :data:`quadsym.params.ROTOR_LIMITS` (None: kept).
    backward_start : str, optional
        ``ControllerConfig.backward_start``, one of :data:`quadsym.params.BACKWARD_STARTS`
        (None: kept).

    Returns
    -------
    quadsym.Params
        The parameters with those fields replaced.

    Raises
    ------
    quadsym.params.ParameterError
        If ``params`` is not a Params or a replaced value is invalid.
    """
    params = Params() if params is None else params
    if not isinstance(params, Params):
        raise ParameterError(f"params = {params!r} must be a quadsym.Params")
    vehicle, config = params.vehicle, params.config
    if rotor_limits is not None:
        vehicle = replace(vehicle, rotor_limits=rotor_limits)
    if backward_start is not None:
        config = replace(config, backward_start=backward_start)
    return replace(params, vehicle=vehicle, config=config)


#: Decimals (s) settling times are rounded to: far below the sample period, far above the
#: rounding of t_k - t_start (so 4.818 is not printed 4.8180000000000005).
TIME_DECIMALS = 6


def headline_times(tr):
    """Settling times (s) under HEADLINE: ``[[x, y, z] of segment 1, [x, y, z] of segment 2]``
    (``inf``: not settled), rounded to :data:`TIME_DECIMALS`.

    Parameters
    ----------
    tr : quadsym.simulation.Trajectory
        A run (SI units).

    Returns
    -------
    list of list of float
        Per reference segment of (53), the x, y, z settling times (s) within 1 mm.
    """
    return [[round(t, TIME_DECIMALS) if np.isfinite(t) else t for t in seg["times"]]
            for seg in convergence_times(tr, HEADLINE["band"],
                                         absolute=HEADLINE["kind"] == "absolute")]


def _json_times(times):
    return [[float(t) if np.isfinite(t) else None for t in seg] for seg in times]


def rotor_summary(tr):
    """Peak rotor commands of a run: largest speed, lowest (negative: reversed) speed,
    largest ``abs(w)`` (rad/s), samples with a reversed rotor, samples with a clipped rotor.

    Parameters
    ----------
    tr : quadsym.simulation.Trajectory
        A run (SI units).

    Returns
    -------
    dict
        ``w_max``, ``w_min``, ``abs_w_max`` (rad/s), ``reversed_samples`` and
        ``clipped_samples`` (counts of samples).
    """
    w = tr.w
    return dict(w_max=float(w.max()), w_min=float(w.min()), abs_w_max=float(np.abs(w).max()),
                reversed_samples=int(np.any(w < 0, axis=1).sum()),
                clipped_samples=int(np.count_nonzero(tr.n_clipped)))


def peak_tilt_after_start_deg(tr, t_after=1.0):
    """Largest tilt from level (deg) after ``t_after`` s (the start is the given q0's):
    the tilt of :func:`quadsym.quaternion_numpy.tilt_deg`, not an Euler angle.

    Parameters
    ----------
    tr : quadsym.simulation.Trajectory
        A run (SI units).
    t_after : float
        Start of the window (s).

    Returns
    -------
    float
        The largest tilt at t >= ``t_after`` (deg).
    """
    from .quaternion_numpy import tilt_deg
    return float(tilt_deg(tr.q[tr.t >= t_after]).max())


def _runs(controllers, modes, rotor_options, params):
    return [dict(controller=c, omega_d=m, params=with_readings(params, rotor_limits=r))
            for r in rotor_options for m in modes for c in controllers]


def ideal_actuators(controllers=CONTROLLERS, modes=OMEGA_D_MODES, params=None, workers=None):
    """Section 4 (no disturbance) with clipped and with ideal rotors in every Omega_d mode.

    Returns ``{mode: {controller: {rotor_limits: {"settle": [[seg 1 x, y, z], [seg 2]],
    "rotors": rotor_summary, "peak_tilt_after_1s_deg": float}}}}`` with ``None`` for a
    time that does not settle.

    Parameters
    ----------
    controllers : sequence of str
        Controllers flown (:data:`quadsym.params.CONTROLLERS`).
    modes : sequence of str
        Omega_d modes flown (:data:`quadsym.params.OMEGA_D_MODES`).
    params : quadsym.Params, optional
        The parameters (default: the paper's); the rotor limits are replaced.
    workers : int, optional
        Processes that build the compiled horizons (default: the CPU count).

    Returns
    -------
    dict
        The nested results described above (times in s, speeds in rad/s, tilt in deg).
    """
    runs = _runs(controllers, modes, ROTOR_LIMITS, params)
    prebuild(runs, workers)
    out = {}
    for kw in runs:
        tr = simulate(**kw)
        out.setdefault(kw["omega_d"], {}).setdefault(kw["controller"], {})[
            kw["params"].vehicle.rotor_limits] = dict(
                settle=_json_times(headline_times(tr)), rotors=rotor_summary(tr),
                peak_tilt_after_1s_deg=peak_tilt_after_start_deg(tr))
    return out


def first_samples(tr, n=FIRST_SAMPLES):
    """dOmega_d (rad/s^2), Omega_d (rad/s), commanded torque (32) (N m) and rotor speeds
    (rad/s) at the first ``n`` samples, as lists (one entry a sample).

    Parameters
    ----------
    tr : quadsym.simulation.Trajectory
        A run (SI units).
    n : int
        Number of samples, in [1, N].

    Returns
    -------
    dict
        ``t`` (s), ``Omega_d`` (rad/s), ``dOmega_d`` (rad/s^2), ``tau_cmd`` (N m), ``w``
        (rad/s) and ``n_clipped`` (rotors), each a list of ``n`` entries.

    Raises
    ------
    quadsym.params.ParameterError
        If ``n`` is not an integer in [1, N].
    """
    if not (isinstance(n, (int, np.integer)) and not isinstance(n, bool) and 1 <= n <= tr.t.size):
        raise ParameterError(f"n = {n!r} must be an integer in [1, {tr.t.size}] (the run's samples)")
    ai = layout.aux_index
    a = tr.aux[:n]
    return dict(t=tr.t[:n].tolist(),
                Omega_d=a[:, ai("Wd1"):ai("Wd3") + 1].tolist(),
                dOmega_d=a[:, ai("dWd1"):ai("dWd3") + 1].tolist(),
                tau_cmd=tr.tau_cmd[:n].tolist(), w=tr.w[:n].tolist(),
                n_clipped=tr.n_clipped[:n].astype(int).tolist())


def backward_start(controllers=CONTROLLERS, params=None, workers=None, n_first=FIRST_SAMPLES):
    """The backward-difference Omega_d under both start-up conventions (section 4, no
    disturbance).

    Returns ``{controller: {start: {"settle": ..., "first": first_samples(...),
    "peak_abs_tau_cmd_first_10": [3 floats], "rotors": rotor_summary}}}``.

    Parameters
    ----------
    controllers : sequence of str
        Controllers flown (:data:`quadsym.params.CONTROLLERS`).
    params : quadsym.Params, optional
        The parameters (default: the paper's); ``backward_start`` is replaced.
    workers : int, optional
        Processes that build the compiled horizons (default: the CPU count).
    n_first : int
        Samples reported one by one by :func:`first_samples`.

    Returns
    -------
    dict
        The nested results described above (times in s, torques in N m, speeds in rad/s).
    """
    runs = [dict(controller=c, omega_d="backward", params=with_readings(params, backward_start=s))
            for s in BACKWARD_STARTS for c in controllers]
    prebuild(runs, workers)
    out = {}
    for kw in runs:
        tr = simulate(**kw)
        out.setdefault(kw["controller"], {})[kw["params"].config.backward_start] = dict(
            settle=_json_times(headline_times(tr)), first=first_samples(tr, n_first),
            peak_abs_tau_cmd_first_10=np.abs(tr.tau_cmd[:10]).max(axis=0).tolist(),
            rotors=rotor_summary(tr))
    return out


def _fmt(times):
    return "; ".join(", ".join("n.s." if t is None else f"{t:.3f}" for t in seg) for seg in times)


def tables(res):
    """The two Markdown tables of docs/paper_notes.md from ``ideal_actuators()`` and
    ``backward_start()`` results.

    Parameters
    ----------
    res : dict
        ``{"ideal_actuators": ideal_actuators(), "backward_start": backward_start()}``.

    Returns
    -------
    str
        The two tables, separated by a blank line.
    """
    ideal = []
    for mode, by_c in res["ideal_actuators"].items():
        for c, by_r in by_c.items():
            for r, v in by_r.items():
                ro = v["rotors"]
                ideal.append([mode, c, r, _fmt(v["settle"]), f"{ro['w_max']:.0f}, {ro['w_min']:.0f}",
                              f"{ro['reversed_samples']} / {ro['clipped_samples']}",
                              f"{v['peak_tilt_after_1s_deg']:.1f}"])

    def vec(x, fmt):
        return ", ".join(format(e, fmt) for e in x)
    backward = []
    for c, by_s in res["backward_start"].items():
        for s, v in by_s.items():
            f1 = v["first"]
            backward.append([c, s, _fmt(v["settle"]), vec(f1["dOmega_d"][1], ".0f"),
                             vec(f1["tau_cmd"][1], ".3g"), vec(f1["w"][1], ".0f"),
                             vec(v["peak_abs_tau_cmd_first_10"], ".3g")])
    return (md_table(["mode", "ctrl", "rotors", "settle seg. 1; seg. 2 (s)", "w max, min (rad/s)",
                      "reversed / clipped samples", "peak tilt after 1 s (deg)"], ideal)
            + "\n" + md_table(["ctrl", "backward_start", "settle seg. 1; seg. 2 (s)",
                               "sample 1: dOmega_d (rad/s^2)", "sample 1: tau_cmd (N m)",
                               "sample 1: w (rad/s)", "max abs(tau_cmd), samples 0-9 (N m)"],
                              backward)).rstrip("\n")


def main(argv=None):
    """``python -m quadsym.readings``: fly both readings and print their tables.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default ``sys.argv[1:]``): ``--controllers``, ``--modes``,
        ``--out FILE`` (the results as JSON).

    Returns
    -------
    int
        The exit status, 0.
    """
    ap = argparse.ArgumentParser(prog="python -m quadsym.readings", description=__doc__.split("\n")[0])
    ap.add_argument("--controllers", nargs="+", choices=CONTROLLERS, default=list(CONTROLLERS),
                    help="controllers flown (default: all)")
    ap.add_argument("--modes", nargs="+", choices=OMEGA_D_MODES, default=list(OMEGA_D_MODES),
                    help="Omega_d modes of the ideal-actuator reading (default: all)")
    ap.add_argument("--out", help="write the results as JSON to this file")
    args = ap.parse_args(argv)
    controllers = tuple(args.controllers)
    res = dict(headline=HEADLINE, ideal_actuators=ideal_actuators(controllers, tuple(args.modes)),
               backward_start=backward_start(controllers))
    print(tables(res))
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(res, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
