"""Chaotic modes as distributions: section 4 flown from one-ulp perturbed initial states.

In some closed loops (backward-difference Omega_d above all, docs/paper_notes.md note 19)
a last-bit change of the initial state moves the settling times, so one run is not a
result.  :func:`ensemble` flies ``n`` members whose initial quaternion differs from the
scenario's by exactly one ulp in one or more components (``np.nextafter``, each
component up, down or unchanged, a pattern drawn by ``seed``; positions are perturbed
too where they are not 0: the ulp of 0 is a subnormal that the first addition absorbs)
and reports, for each settling time under :data:`quadsym.band_study.HEADLINE` (1 mm
absolute, both reference segments of (53)), the fraction of members that settle and the
median, min, max, quartiles and IQR over all members, a member that does not settle
counting as +inf (so a median of inf means most do not settle).

Chaos flag: each member's divergence from the unperturbed run,
D = max over t of max_i ``abs(p_i(t) - p_nominal,i(t))`` (m), and its growth factor G = D /
delta, delta the member's initial perturbation (one ulp, ~1e-16).  The run is flagged
**chaotic** when some member's D reaches :data:`CHAOS_DIVERGENCE_M` = the headline band,
1 mm (G ~ 1e13): a one-ulp change of the initial state then moves the trajectory by as
much as the tolerance that defines "settled", so its settling times are not a property
of the nominal initial state.  Measured on section 4 (20 members, docs/paper_notes.md):
the runs not flagged keep D between 2e-15 m and 6e-10 m (G 20 to 1e7; rounding carried
along a contracting loop), except FT in plant mode with clipped rotors, 1.2e-4 m
(G 2e12: sensitive, yet a tenth of the band); the flagged ones reach 5 m to 1.1 km
(G 1e17 to 2e19).  The threshold sits in a gap of more than four decades, so the flag
does not depend on where in that gap it is put.

``python -m quadsym.ensembles`` flies every Omega_d mode, FT and PD, with clipped and
with ideal rotors (and the backward mode's other start-up) and prints the table of
docs/paper_notes.md.
"""
import argparse
import itertools
import json
import sys
from dataclasses import replace

import numpy as np

from .band_study import HEADLINE
from .defaults import SEED
from .params import CONTROLLERS, OMEGA_D_MODES, ROTOR_LIMITS, ParameterError, Params
from .readings import headline_times, with_readings
from .report import md_table, to_jsonable
from .simulation import SimulationError, fly_many, prebuild, simulate

#: Members of an ensemble by default.
ENSEMBLE_SIZE = 20
#: Divergence from the nominal run (m) at which a run is flagged chaotic: the headline band.
CHAOS_DIVERGENCE_M = HEADLINE["band"]
#: Initial-state components that may be perturbed (names of Scenario.p0 then q0).
COMPONENTS = ("x", "y", "z", "q0", "q1", "q2", "q3")


def _state_vector(scenario):
    return np.array([*scenario.p0, *scenario.q0])


def _with_state(scenario, vec):
    return replace(scenario, p0=tuple(vec[:3]), q0=tuple(vec[3:]))


def perturbations(scenario, n=ENSEMBLE_SIZE, seed=SEED):
    """``n`` distinct one-ulp perturbations of ``scenario``'s p0 and q0.

    Returns a list of ``(pattern, Scenario)``: ``pattern`` is a tuple over
    :data:`COMPONENTS` of -1, 0, +1 (one ulp down, unchanged, one ulp up, by
    ``np.nextafter``), never all 0; zero positions are never perturbed.  Patterns are drawn
    in a random order fixed by ``seed``; one whose perturbed q0 Scenario would renormalise
    to other numbers is skipped, so each returned Scenario holds exactly the perturbed
    values.  Raises ParameterError if fewer than ``n`` such patterns exist.

    Parameters
    ----------
    scenario : quadsym.Scenario
        The scenario whose initial position p0 (m) and quaternion q0 are perturbed.
    n : int
        Number of perturbations (>= 1).
    seed : int
        Seed of the order of the patterns (>= 0).

    Returns
    -------
    list of tuple
        ``(pattern, Scenario)`` pairs, ``n`` of them.

    Raises
    ------
    quadsym.params.ParameterError
        If ``n`` or ``seed`` is invalid or fewer than ``n`` patterns exist.
    """
    if not (isinstance(n, (int, np.integer)) and not isinstance(n, bool) and n >= 1):
        raise ParameterError(f"n = {n!r} must be an integer >= 1")
    if not (isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0):
        raise ParameterError(f"seed = {seed!r} must be an integer >= 0")
    base = _state_vector(scenario)
    free = [i for i, v in enumerate(base) if i >= 3 or v != 0.0]
    patterns = [p for p in itertools.product((-1, 0, 1), repeat=len(free)) if any(p)]
    order = np.random.default_rng(seed).permutation(len(patterns))
    out = []
    for k in order:
        full = np.zeros(len(COMPONENTS), dtype=int)
        full[free] = patterns[k]
        vec = np.array([np.nextafter(v, np.copysign(np.inf, d)) if d else v
                        for v, d in zip(base, full)])
        perturbed = _with_state(scenario, vec)
        if np.array_equal(_state_vector(perturbed), vec):
            out.append((tuple(int(d) for d in full), perturbed))
            if len(out) == n:
                return out
    raise ParameterError(f"n = {n} one-ulp perturbations were asked for; only {len(out)} exist "
                         f"for this initial state (components {[COMPONENTS[i] for i in free]})")


def spread(times):
    """Statistics of settling times ``times`` (1-d, ``inf`` = not settled).

    ``fraction_settled``; ``median``, ``min``, ``max`` over all of them; ``q25``, ``q75``
    the order statistics of numpy's ``"inverted_cdf"`` percentiles (no interpolation, so an
    inf never meets an inf); ``iqr = q75 - q25`` (inf when q75 is). Values are floats.

    Parameters
    ----------
    times : array_like
        1-d settling times, s (``inf`` = not settled; no NaN).

    Returns
    -------
    dict
        ``fraction_settled`` and ``median``, ``min``, ``max``, ``q25``, ``q75``, ``iqr`` (s).

    Raises
    ------
    quadsym.params.ParameterError
        If ``times`` is empty, not 1-d, or holds NaN.
    """
    t = np.asarray(times, dtype=float)
    if t.ndim != 1 or t.size == 0 or np.isnan(t).any():
        raise ParameterError(f"times = {times!r} must be a non-empty 1-d array without NaN")
    q25, q75 = (float(np.percentile(t, q, method="inverted_cdf")) for q in (25, 75))
    return dict(fraction_settled=float(np.isfinite(t).mean()), median=float(np.median(t)),
                min=float(t.min()), max=float(t.max()), q25=q25, q75=q75,
                iqr=q75 - q25 if np.isfinite(q75) else float("inf"))


def _fly(controller, omega_d, params):
    try:
        return simulate(controller=controller, omega_d=omega_d, params=params)
    except SimulationError:
        return None


def ensemble(controller, omega_d, params=None, n=ENSEMBLE_SIZE, seed=SEED, rotor_limits=None,
             backward_start=None, build=True):
    """Fly ``n`` one-ulp perturbed copies of section 4 and summarise them.

    ``controller`` "ft"/"pd", ``omega_d`` a mode of quadsym.params.OMEGA_D_MODES,
    ``params`` the base (default the paper's), ``rotor_limits`` / ``backward_start``
    override its vehicle's / config's.  Returns a dict: ``nominal`` (the unperturbed run's
    settling times, [[seg 1 x, y, z], [seg 2 x, y, z]], inf = not settled), ``members``
    (each member's ``pattern``, ``times``, ``divergence_m`` D, ``initial_offset`` delta,
    ``growth`` D / delta), ``stats`` (``[[spread of seg 1 x, y, z], [seg 2]]``, see
    :func:`spread`), ``divergence_m`` (median and max of D), ``growth`` (median and max of
    G), ``chaotic`` (max D >= CHAOS_DIVERGENCE_M), ``failed`` (members whose simulation
    raised SimulationError: counted as not settled, D = inf).

    Parameters
    ----------
    controller : {"ft", "pd"}
        Finite-time controller (16), (32) or the PD baseline of Remark 3.
    omega_d : str
        Omega_d mode, one of ``quadsym.params.OMEGA_D_MODES``.
    params : quadsym.Params, optional
        Base parameters; default the paper's.
    n : int
        Number of members (>= 1).
    seed : int
        Seed of the perturbation patterns (>= 0).
    rotor_limits : {"clipped", "ideal"}, optional
        Overrides ``params.vehicle.rotor_limits``.
    backward_start : {"hold", "zero_prev"}, optional
        Overrides ``params.config.backward_start``.
    build : bool
        Compile the horizon first (:func:`quadsym.simulation.prebuild`); False if the caller
        already has.

    Returns
    -------
    dict
        The summary described above (times in s, divergences in m).

    Raises
    ------
    quadsym.params.ParameterError
        For an unknown controller or Omega_d mode, or bad ``n`` / ``seed``.
    quadsym.simulation.SimulationError
        If the nominal run fails.
    """
    params = with_readings(params, rotor_limits, backward_start)
    if controller not in CONTROLLERS:
        raise ParameterError(f"controller = {controller!r} must be one of {CONTROLLERS}")
    if omega_d not in OMEGA_D_MODES:
        raise ParameterError(f"omega_d = {omega_d!r} must be one of {OMEGA_D_MODES}")
    members = perturbations(params.scenario, n, seed)
    if build:
        prebuild([dict(controller=controller, omega_d=omega_d, params=params)])
    nominal = _fly(controller, omega_d, params)
    if nominal is None:
        raise SimulationError(f"the nominal {controller}/{omega_d} run failed")
    base = _state_vector(params.scenario)
    rows, failed = [], 0
    flights = fly_many(lambda member: _fly(controller, omega_d, replace(params, scenario=member[1])),
                       members)
    for i, tr in enumerate(flights):      # in order, each dropped once summarised
        pattern, scenario = members[i]
        delta = float(np.abs(_state_vector(scenario) - base).max())
        if tr is None:
            failed += 1
            times, div = [[np.inf] * 3, [np.inf] * 3], np.inf
        else:
            times, div = headline_times(tr), float(np.abs(tr.p - nominal.p).max())
        rows.append(dict(pattern=pattern, times=times, divergence_m=div, initial_offset=delta,
                         growth=div / delta))
    T = np.array([r["times"] for r in rows])          # (n, segments, 3)
    D = np.array([r["divergence_m"] for r in rows])
    G = np.array([r["growth"] for r in rows])
    stats = [[spread(T[:, s, i]) for i in range(3)] for s in range(T.shape[1])]
    return dict(controller=controller, omega_d=omega_d, rotor_limits=params.vehicle.rotor_limits,
                backward_start=params.config.backward_start, n=n, seed=seed,
                headline=HEADLINE, nominal=headline_times(nominal), members=rows, stats=stats,
                divergence_m=dict(median=float(np.median(D)), max=float(D.max())),
                growth=dict(median=float(np.median(G)), max=float(G.max())),
                chaotic=bool(D.max() >= CHAOS_DIVERGENCE_M), failed=failed,
                chaos_threshold_m=CHAOS_DIVERGENCE_M)


def readings(n=ENSEMBLE_SIZE, seed=SEED, controllers=CONTROLLERS, modes=OMEGA_D_MODES,
             rotor_options=ROTOR_LIMITS, params=None, workers=None):
    """:func:`ensemble` of every (rotor option, mode, controller), plus the backward
    mode's non-default start-up with clipped rotors; the horizons are compiled first, in
    parallel (:func:`quadsym.simulation.prebuild`).  Returns a list of ensemble dicts.

    Parameters
    ----------
    n : int
        Members per ensemble (>= 1).
    seed : int
        Seed of the perturbation patterns (>= 0).
    controllers : tuple of str
        Controllers flown (``"ft"``, ``"pd"``).
    modes : tuple of str
        Omega_d modes flown.
    rotor_options : tuple of str
        Rotor options flown (``Vehicle.rotor_limits``).
    params : quadsym.Params, optional
        Base parameters; default the paper's.
    workers : int, optional
        Build processes of the prebuild; default the CPU count.

    Returns
    -------
    list of dict
        One :func:`ensemble` result per case.
    """
    params = Params() if params is None else params
    cases = [dict(controller=c, omega_d=m, rotor_limits=r)
             for r in rotor_options for m in modes for c in controllers]
    if "backward" in modes:
        cases += [dict(controller=c, omega_d="backward", backward_start="zero_prev")
                  for c in controllers]
    prebuild([dict(controller=k["controller"], omega_d=k["omega_d"],
                   params=with_readings(params, k.get("rotor_limits"), k.get("backward_start")))
              for k in cases], workers)
    return [ensemble(params=params, n=n, seed=seed, build=False, **k) for k in cases]


def _cell(s):
    def f(v):
        return "n.s." if not np.isfinite(v) else f"{v:.2f}"
    return f"{f(s['median'])} [{f(s['min'])}-{f(s['max'])}] {100 * s['fraction_settled']:.0f}%"


def table(results):
    """Markdown table of :func:`readings`' results (segment 1: median [min-max] % settled).

    Parameters
    ----------
    results : list of dict
        Ensemble dicts of :func:`readings` (or :func:`ensemble`).

    Returns
    -------
    str
        The Markdown table, one row per ensemble (times in s, D in m).
    """
    header = ["rotors", "mode", "start", "ctrl", "x seg. 1", "y seg. 1", "z seg. 1",
              "seg. 2: settled, widest IQR (s)", "max D (m)", "max G", "chaotic"]
    rows = []
    for r in results:
        seg2 = min(s["fraction_settled"] for s in r["stats"][1])
        iqr2 = max(s["iqr"] for s in r["stats"][1])
        start = r["backward_start"] if r["omega_d"] == "backward" else ""
        rows.append([r["rotor_limits"], r["omega_d"], start, r["controller"],
                     *(_cell(s) for s in r["stats"][0]), f"{100 * seg2:.0f}%, {iqr2:.2f}",
                     f"{r['divergence_m']['max']:.2g}", f"{r['growth']['max']:.2g}",
                     "yes" if r["chaotic"] else "no"])
    return md_table(header, rows, blank="").rstrip("\n")


def main(argv=None):
    """Run ``python -m quadsym.ensembles``: fly the ensembles and print their table.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments without the program name; default ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit code (0).
    """
    ap = argparse.ArgumentParser(prog="python -m quadsym.ensembles",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("-n", type=int, default=ENSEMBLE_SIZE, help="members per ensemble")
    ap.add_argument("--seed", type=int, default=SEED, help="seed of the perturbation patterns")
    ap.add_argument("--controllers", nargs="+", choices=CONTROLLERS, default=list(CONTROLLERS),
                    help="controllers flown (default: all)")
    ap.add_argument("--modes", nargs="+", choices=OMEGA_D_MODES, default=list(OMEGA_D_MODES),
                    help="Omega_d modes flown (default: all)")
    ap.add_argument("--rotors", nargs="+", choices=ROTOR_LIMITS, default=list(ROTOR_LIMITS),
                    help="rotor options flown (Vehicle.rotor_limits; default: all)")
    ap.add_argument("--out", help="write the results as JSON to this file")
    args = ap.parse_args(argv)
    res = readings(n=args.n, seed=args.seed, controllers=tuple(args.controllers),
                   modes=tuple(args.modes), rotor_options=tuple(args.rotors))
    print(table(res))
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(to_jsonable(res), fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
