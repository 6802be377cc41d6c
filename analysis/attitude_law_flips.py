"""Flights with the sign of the measured quaternion flipped: the paper's law vs the hybrid law.

q and -q are the same attitude; an estimator may hand out either, and the
paper's law (32) does not treat them alike (it steers e0 to +1, never -1).  This module
flies the closed loop -- :func:`quadsym.closed_loop.closed_loop_period` with the one
controller builder (``attitude_law``), RK4, one step per period, no disturbance -- with
the controller fed ``s_k c_k q_k`` instead of the plant's q_k
(:func:`quadsym.closed_loop.signed_measurement`), where

* ``s_k`` in {-1, +1} is a flip pattern (:data:`PATTERNS`):
  ``"none"`` (+1), ``"alternate"`` ((-1)^k, the worst case flight-stack attitude tests use),
  ``"resets"`` (the sign toggles at ``RESETS`` random instants, like filter resets),
  ``"random"`` (an independent fair sign every sample);
* ``c_k`` = sign(q0) (+1 at 0) for ``"canonical"`` (the estimator's q0 >= 0 output), else 1.

Every flight starts at the set-point (p = ref = 0, v = 0, Omega = 0) from an attitude of
:func:`initial_attitudes` (tilted, inverted, yawed half a turn, random) and holds the
reference.  A flight *converges* when over its last second the position error stays below
``POSITION_TOL`` m and the tilt/yaw error 2 acos|q_d . q| below ``ANGLE_TOL`` rad.

``python -m quadsym_analysis.attitude_law_flips`` prints the table of docs/attitude_law.md.
The flights run in the compiled C loop of :mod:`quadsym.horizon` around one step
(:func:`flip_step`), built once per (controller, law) into the ``$QUADSYM_CACHE``
(quadsym.native).
"""
import argparse
import math
from functools import lru_cache

import casadi as ca
import numpy as np

from quadsym import layout, native, toolchain
from quadsym.controller import controller_function, hoist_parameters
from quadsym.structure import BUILDER_MODULES
from quadsym.closed_loop import closed_loop_period
from quadsym.defaults import SEED
from quadsym.metrics import settled_from
from quadsym.native_loop import CompiledHorizon, loop_job
from quadsym.params import ATTITUDE_LAWS, CONTROLLERS, ControllerConfig, Params
from quadsym.report import md_table
from quadsym.structure import SIGN_PATTERNS, LoopStructure
from quadsym.theta import CONTROLLER_THETA_NAMES, PLANT_THETA_NAMES, controller_theta, plant_theta

#: The flip patterns of the study, named and described in quadsym.structure.SIGN_PATTERNS
#: (``resets`` toggles the sign :data:`RESETS` times; the campaign's ``reset`` once).
PATTERNS = tuple(k for k in SIGN_PATTERNS
                 if k in ("none", "alternate", "resets", "random", "canonical"))
#: Sign toggles of the "resets" pattern per flight.
RESETS = 6
#: Convergence: position error (m) and attitude error (rad) over the last second.
POSITION_TOL = 0.05
ANGLE_TOL = 0.05
#: A flight whose position error ever exceeds this (m) is counted as lost.
LOST_DISTANCE = 50.0
DURATION = 12.0      # s
RATE_HZ = ControllerConfig.rate_hz     # Hz


def _axis_angle(axis, angle):
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    return np.r_[math.cos(angle / 2), math.sin(angle / 2) * a]


def initial_attitudes(n_random=8, seed=SEED):
    """(labels, (N, 4) unit quaternions): tilts of 45, 90, 135, 170 and 180 deg about x, y
    and (1, 1, 0), yaw 90 and 180 deg (upright), and ``n_random`` uniform on S^3.

    Parameters
    ----------
    n_random : int
        Number of random attitudes, uniform on S^3.
    seed : int
        Seed of numpy's default_rng for the random attitudes.

    Returns
    -------
    tuple
        (labels : list of str, quaternions : numpy.ndarray (N, 4)).
    """
    labels, qs = [], []
    for name, axis in (("x", (1, 0, 0)), ("y", (0, 1, 0)), ("xy", (1, 1, 0))):
        for deg in (45, 90, 135, 170, 180):
            labels.append(f"{deg} deg about {name}")
            qs.append(_axis_angle(axis, math.radians(deg)))
    for deg in (90, 180):
        labels.append(f"yaw {deg} deg")
        qs.append(_axis_angle((0, 0, 1), math.radians(deg)))
    rng = np.random.default_rng(seed)
    for i in range(n_random):
        q = rng.standard_normal(4)
        labels.append(f"random {i}")
        qs.append(q / np.linalg.norm(q))
    return labels, np.array(qs)


def flip_signs(pattern, n, rng):
    """(s (n,), canonical flag) of a flip pattern over n samples (see the module docstring).

    Parameters
    ----------
    pattern : str
        One of :data:`PATTERNS`.
    n : int
        Number of samples, >= 1.
    rng : numpy.random.Generator
        Random generator (patterns "resets" and "random").

    Returns
    -------
    tuple
        (s : numpy.ndarray (n,) of +-1, canonical : float, 1.0 for "canonical" else 0.0).

    Raises
    ------
    ValueError
        If ``pattern`` is unknown or ``n`` is not an integer >= 1.
    """
    if pattern not in PATTERNS:
        raise ValueError(f"pattern = {pattern!r} must be one of {PATTERNS}")
    if not (isinstance(n, (int, np.integer)) and n >= 1):
        raise ValueError(f"n = {n!r} must be an integer >= 1")
    s = np.ones(n)
    if pattern == "alternate":
        s[1::2] = -1.0
    elif pattern == "resets":
        for k in np.sort(rng.choice(np.arange(1, n), size=min(RESETS, n - 1), replace=False)):
            s[k:] *= -1.0
    elif pattern == "random":
        s = rng.choice([-1.0, 1.0], size=n)
    return s, float(pattern == "canonical")


def flip_key(controller, law, hysteresis_band):
    """What determines the generated code of a flip harness's compiled loop.

    Parameters
    ----------
    controller : str
        "pd" or "ft".
    law : str
        Attitude law, one of ``quadsym.params.ATTITUDE_LAWS``.
    hysteresis_band : float
        Hysteresis band delta of the hybrid law, in (0, 1) (dimensionless, on e0).

    Returns
    -------
    dict
        The cache key of the compiled loop.
    """
    return dict(kind="flip_horizon", controller=controller, law=law,
                hysteresis_band=float(hysteresis_band),
                builders=toolchain.source_version(*BUILDER_MODULES, "quadsym_analysis.attitude_law_flips"))


@lru_cache(maxsize=None)
def flip_step(controller, law, hysteresis_band=ControllerConfig.hysteresis_band):
    """``(cl_step, flip_params)``: one flip-harness period split at the parameters.

    ``cl_step(x, mem, t, s, phi) -> (x_next, mem_next, y)`` with y = (``|p - ref|`` (m),
    ``2 acos|q_d . q|`` (rad)) at the controller instant, q_d the controller's desired
    quaternion (26)-(27) and q the plant's attitude; ``phi = flip_params(theta_c, theta_p,
    ref, canonical)``: the parameter-only subexpressions, the reference and the flag.

    Parameters
    ----------
    controller : str
        "pd" or "ft".
    law : str
        Attitude law, one of ``quadsym.params.ATTITUDE_LAWS``.
    hysteresis_band : float
        Hysteresis band delta of the hybrid law, in (0, 1) (dimensionless, on e0).

    Returns
    -------
    tuple of casadi.Function
        (cl_step, flip_params).
    """
    params = Params(config=ControllerConfig(attitude_law=law, hysteresis_band=hysteresis_band))
    ctrl = controller_function(LoopStructure.of(params, controller, disturbance=False))
    x, mem = ca.SX.sym("x", layout.NX), ca.SX.sym("mem", layout.NMEM)
    t, s, canon = ca.SX.sym("t"), ca.SX.sym("s"), ca.SX.sym("canonical")
    ref = ca.SX.sym("ref", layout.NREF)
    thc = ca.SX.sym("theta_c", len(CONTROLLER_THETA_NAMES))
    thp = ca.SX.sym("theta_p", len(PLANT_THETA_NAMES))
    # the one closed-loop period, the controller fed s c q (no disturbance)
    cl = closed_loop_period(ctrl, x, ref, mem, thc, thp, t, disturbance=False, q_sign=s,
                            canonical=canon)
    qd = cl.aux[layout.aux_index("qd0"):layout.aux_index("qd3") + 1]
    angle = 2 * ca.acos(ca.fmin(ca.fabs(ca.dot(qd, x[layout.Q])), 1.0))
    y = ca.vertcat(ca.norm_2(x[layout.P] - ref), angle)
    # parameter-only subexpressions out of the sample loop (evaluated once per flight)
    phi, phi_expr, outs = hoist_parameters([cl.x_next, cl.mem_next, y], ca.vertcat(thc, thp))
    phi_all = ca.vertcat(phi, ref, canon)
    step = ca.Function("cl_step", [x, mem, t, s, phi_all], outs)
    params_fn = ca.Function("flip_params", [thc, thp, ref, canon],
                            [ca.vertcat(phi_expr, ref, canon)])
    return step, params_fn


@lru_cache(maxsize=None)
def flip_horizon(controller, law, hysteresis_band=ControllerConfig.hysteresis_band):
    """``run(x0, t (n,), s (n,), ref, canonical, theta_c, theta_p) -> y (n, 2)`` from
    mem = 0 (y of :func:`flip_step`): the step's generated C in the C loop of
    :mod:`quadsym.horizon`, one build per (controller, law, band), any n, cached in
    ``$QUADSYM_CACHE`` (quadsym.native); the step is built only on a miss.

    Parameters
    ----------
    controller : str
        "pd" or "ft".
    law : str
        Attitude law, one of ``quadsym.params.ATTITUDE_LAWS``.
    hysteresis_band : float
        Hysteresis band delta of the hybrid law, in (0, 1) (dimensionless, on e0).

    Returns
    -------
    callable
        ``run(x0, t, s, ref, canonical, theta_c, theta_p)``: t in s, ref in m; returns
        y (n, 2), position error (m) and attitude error (rad) per sample.
    """
    job = loop_job("flip", flip_key(controller, law, hysteresis_band),
                   lambda: flip_step(controller, law, hysteresis_band)[0])
    loop = CompiledHorizon(native.build(**job))

    def run(x0, t, s, ref, canonical, theta_c, theta_p):
        _, params_fn = flip_step(controller, law, hysteresis_band)
        phi = np.array(params_fn(theta_c, theta_p, ref, canonical), dtype=float).reshape(-1)
        n = len(t)
        X, Y = np.empty((n, layout.NX)), np.empty((n, 2))
        loop(np.ascontiguousarray(x0, dtype=float), np.zeros(layout.NMEM),
             np.ascontiguousarray(t, dtype=float),
             np.ascontiguousarray(np.reshape(s, (n, 1)), dtype=float), phi, X, Y)
        return Y
    return run


def fly(controller, law, q0, pattern, seed=SEED, duration=DURATION, rate_hz=RATE_HZ,
        hysteresis_band=ControllerConfig.hysteresis_band):
    """One flight from attitude ``q0`` at the set-point; returns a dict of outcomes.

    ``converged`` (bool), ``lost`` (max position error > LOST_DISTANCE), ``max_distance_m``,
    ``final_distance_m``, ``final_angle_rad``, ``settle_s`` (first time after which the
    convergence tolerances hold to the end; None if never).

    Parameters
    ----------
    controller : str
        "pd" or "ft".
    law : str
        Attitude law, one of ``quadsym.params.ATTITUDE_LAWS``.
    q0 : array_like
        Initial attitude quaternion (normalised here).
    pattern : str
        Flip pattern, one of :data:`PATTERNS`.
    seed : int
        Seed of the flip pattern's random generator.
    duration : float
        Length of the flight (s).
    rate_hz : float
        Controller rate, one RK4 step per period (Hz).
    hysteresis_band : float
        Hysteresis band delta of the hybrid law, in (0, 1) (dimensionless, on e0).

    Returns
    -------
    dict
        The outcomes listed above (distances in m, angle in rad, time in s).
    """
    n = int(round(duration * rate_hz))
    params = Params(config=ControllerConfig(rate_hz=rate_hz, attitude_law=law,
                                            hysteresis_band=hysteresis_band))
    gains = params.gains_for(controller)
    thc = controller_theta(params.vehicle, gains, params.config)
    thp = plant_theta(params.vehicle, params.scenario)
    s, canon = flip_signs(pattern, n, np.random.default_rng(seed))
    q0 = np.asarray(q0, float) / np.linalg.norm(q0)
    x0 = np.r_[np.zeros(6), q0, np.zeros(3)]
    t = np.arange(n) / rate_hz
    y = flip_horizon(controller, law, hysteresis_band)(x0, t, s, np.zeros(3), canon, thc, thp)
    dist, ang = y[:, 0], y[:, 1]
    finite = bool(np.all(np.isfinite(y)))
    ok = (dist < POSITION_TOL) & (ang < ANGLE_TOL)
    last = int(round(rate_hz))
    converged = finite and bool(np.all(ok[-last:]))
    settle = settled_from(t, ~ok) if converged else None
    max_d = float(np.nanmax(dist)) if finite else math.inf
    return dict(converged=converged, lost=(not finite) or max_d > LOST_DISTANCE,
                max_distance_m=max_d, final_distance_m=float(dist[-1]),
                final_angle_rad=float(ang[-1]), settle_s=settle)


def campaign(controllers=CONTROLLERS, laws=ATTITUDE_LAWS, patterns=PATTERNS, n_random=8, seed=SEED,
             duration=DURATION):
    """Every (controller, law, pattern) over :func:`initial_attitudes`; list of row dicts.

    Parameters
    ----------
    controllers : sequence of str
        Controllers to fly.
    laws : sequence of str
        Attitude laws to fly.
    patterns : sequence of str
        Flip patterns, from :data:`PATTERNS`.
    n_random : int
        Number of random initial attitudes (:func:`initial_attitudes`).
    seed : int
        Seed of the random attitudes and (plus the flight index) of the flip patterns.
    duration : float
        Length of each flight (s).

    Returns
    -------
    list of dict
        One row per (controller, law, pattern): flights, converged, lost, worst max
        distance (m), worst settle time (s) and the failed initial attitudes.
    """
    labels, qs = initial_attitudes(n_random, seed)
    rows = []
    for c in controllers:
        for law in laws:
            for pat in patterns:
                res = [fly(c, law, q, pat, seed=seed + i, duration=duration) for i, q in enumerate(qs)]
                settles = [r["settle_s"] for r in res if r["settle_s"] is not None]
                rows.append(dict(
                    controller=c, law=law, pattern=pat, flights=len(res),
                    converged=sum(r["converged"] for r in res), lost=sum(r["lost"] for r in res),
                    worst_max_distance_m=max(r["max_distance_m"] for r in res),
                    worst_settle_s=max(settles) if settles else None,
                    failed=[lab for lab, r in zip(labels, res) if not r["converged"]]))
    return rows


def markdown_table(rows):
    """The rows of :func:`campaign` as the Markdown table of docs/attitude_law.md.

    Parameters
    ----------
    rows : list of dict
        Rows of :func:`campaign`.

    Returns
    -------
    str
        The table.
    """
    return md_table(["controller", "law", "pattern", "converged", "lost (> 50 m)",
                     "worst max distance (m)", "worst settle (s)"],
                    [[r["controller"], r["law"], r["pattern"], f"{r['converged']}/{r['flights']}",
                      r["lost"], f"{r['worst_max_distance_m']:.3g}",
                      "-" if r["worst_settle_s"] is None else f"{r['worst_settle_s']:.2f}"]
                     for r in rows]).rstrip("\n")


def main(argv=None):
    """Command line: print the flip-test table (``python -m quadsym_analysis.attitude_law_flips``).

    Parameters
    ----------
    argv : list of str or None
        Command-line arguments; None reads ``sys.argv``.

    Returns
    -------
    int
        Exit status 0.
    """
    p = argparse.ArgumentParser(prog="python -m quadsym_analysis.attitude_law_flips",
                                description="flip-test table of docs/attitude_law.md")
    p.add_argument("--duration", type=float, default=DURATION, help="seconds per flight")
    p.add_argument("--random", type=int, default=8, help="random initial attitudes")
    p.add_argument("--seed", type=int, default=SEED)
    p.add_argument("--failed", action="store_true", help="also list the failed initial attitudes")
    a = p.parse_args(argv)
    rows = campaign(n_random=a.random, seed=a.seed, duration=a.duration)
    print(markdown_table(rows))
    if a.failed:
        for r in rows:
            if r["failed"]:
                print(f"{r['controller']} {r['law']} {r['pattern']}: {', '.join(r['failed'])}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
