"""Sampling a campaign: run i's draw from ``SeedSequence([seed, i])``, and the per-run
input vectors of the campaign loop (:mod:`quadsym.campaign.loop`) built from draws.

Draws are made in chunks ``[start, stop)`` so that a large campaign is sampled as it is
flown (progress from the start, no N-sized loop input held in memory); a draw depends on
``(seed, i)`` only, never on N or on the chunk.
"""
import math
from dataclasses import replace

import numpy as np

from ..theta import plant_thetas
from ..quaternion_numpy import multiply, tilt_deg
from ..validation import ParameterError
from . import vectors

#: Drawn quantities, in the order they are drawn from each run's generator (fixed, so
#: switching one knob on does not change the others' draws).
DRAW_NAMES = (
    "m", "Jxx", "Jyy", "Jzz", "b", "kappa",
    "q0", "q1", "q2", "q3", "tilt0_deg",
    "px0", "py0", "pz0", "vx0", "vy0", "vz0", "xd", "yd", "zd",
    "dist_amp_1", "dist_amp_2", "dist_amp_3", "dist_freq_1", "dist_freq_2", "dist_freq_3",
    "tau_m", "loe_rotor", "loe", "omega_max_p", "omega_min_p",
    "noise_pos", "noise_vel", "noise_att", "noise_rate", "delay",
)
#: Drawn only by a campaign with ``flip="reset"`` (from a spare uniform of the stream, so
#: the other draws do not change): t_flip (s), when the measured quaternion's sign flips.
FLIP_DRAW_NAMES = ("t_flip",)
_NUNIFORM = 40  # uniforms drawn per run (some spare, so the stream layout can grow)
_U_FLIP = 35    # the uniform of t_flip = duration u[35]


def draw_names(spec):
    """The drawn quantities of ``spec``: :data:`DRAW_NAMES`, plus :data:`FLIP_DRAW_NAMES`
    when its flip pattern is ``"reset"`` (the columns of runs.csv, in order).

    Parameters
    ----------
    spec : CampaignSpec
        The campaign.

    Returns
    -------
    tuple of str
        The draw names.
    """
    return DRAW_NAMES + (FLIP_DRAW_NAMES if spec.flip == "reset" else ())


#: Relative tolerance of :func:`_brent_root`: 4 machine epsilons (scipy's brentq's least).
_BRENT_RTOL = 4 * 2.220446049250313e-16
_BRENT_MAXITER = 100


def _brent_root(f, a, b, xtol):
    """The root of ``f`` bracketed by [a, b], by Brent's method [Brent 1973, ch. 4] in the
    variant of scipy.optimize.brentq (bisection, secant and inverse quadratic steps, the
    same tests in the same order, rtol 4 eps, 100 iterations), so that a draw is bitwise
    what scipy gives (``tests/test_campaign_sampling.py`` compares them) without importing
    scipy.optimize (0.7 s in every worker of a campaign with an attitude knob).

    Raises
    ------
    ValueError
        f(a) and f(b) do not bracket a root.
    RuntimeError
        100 iterations do not converge.
    """
    x_old, x = a, b
    f_old, fx = f(x_old), f(x)
    if f_old * fx > 0:
        raise ValueError(f"f({a!r}) = {f_old!r} and f({b!r}) = {fx!r} must bracket a root")
    if f_old == 0:
        return x_old
    if fx == 0:
        return x
    x_far = f_far = 0.0            # the bracket's other end, and f there
    step_old = step = 0.0
    for _ in range(_BRENT_MAXITER):
        if f_old != 0 and fx != 0 and (f_old < 0) != (fx < 0):
            x_far, f_far = x_old, f_old
            step_old = step = x - x_old
        if abs(f_far) < abs(fx):   # x is the end nearer the root
            x_old, x, x_far = x, x_far, x
            f_old, fx, f_far = fx, f_far, fx
        tol = (xtol + _BRENT_RTOL * abs(x)) / 2
        half = (x_far - x) / 2
        if fx == 0 or abs(half) < tol:
            return x
        if abs(step_old) > tol and abs(fx) < abs(f_old):
            if x_old == x_far:     # secant through the two ends
                trial = -fx * (x - x_old) / (fx - f_old)
            else:                  # inverse quadratic through the three points
                d_old = (f_old - fx) / (x_old - x)
                d_far = (f_far - fx) / (x_far - x)
                trial = -fx * (f_far * d_far - f_old * d_old) / (d_far * d_old * (f_far - f_old))
            if 2 * abs(trial) < min(abs(step_old), 3 * abs(half) - tol):
                step_old, step = step, trial
            else:
                step_old = step = half
        else:
            step_old = step = half
        x_old, f_old = x, fx
        x += step if abs(step) > tol else (tol if half > 0 else -tol)
        fx = f(x)
    raise RuntimeError(f"Brent's method did not converge in {_BRENT_MAXITER} iterations on [{a!r}, {b!r}]")


def _random_rotation(u3, max_angle):
    """Unit quaternion uniform over rotations with angle <= max_angle (rad), from 3
    uniforms: the rotation angle has density (1 - cos a)/pi on [0, pi] (Haar measure),
    sampled by inverting its CDF restricted to [0, max_angle]; the axis is uniform."""
    cdf = lambda a: (a - math.sin(a)) / math.pi
    target = u3[0] * cdf(max_angle)
    a = 0.0 if target <= 0 else _brent_root(lambda x: cdf(x) - target, 0.0, max_angle, xtol=1e-14)
    z = 2 * u3[1] - 1
    phi = 2 * math.pi * u3[2]
    r = math.sqrt(max(0.0, 1 - z * z))
    axis = np.array([r * math.cos(phi), r * math.sin(phi), z])
    return np.concatenate([[math.cos(a / 2)], math.sin(a / 2) * axis])


def sample_draws(spec, start=0, stop=None):
    """Draws ``start .. stop - 1`` of a campaign (default: all N): a dict of arrays
    (stop - start,) keyed by :func:`draw_names`.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign.
    start : int
        First draw index (0 <= start <= stop).
    stop : int, optional
        One past the last draw index (<= N; default N).

    Returns
    -------
    dict of str to numpy.ndarray
        Each draw, shape (stop - start,), in its unit: m (kg), J (kg m^2), b
        (N/(rad/s)^2), kappa (N m/(rad/s)^2), q0..q3 (unit quaternion), tilt0_deg
        (deg), positions and set-point (m), velocities (m/s), disturbance amplitudes
        (as ``Scenario.disturbance_amplitude``) and frequencies (rad/s), tau_m (s),
        loe_rotor (index 0-3), loe (fraction), rotor limits (rad/s), noise standard
        deviations (m, m/s, rad, rad/s), delay (0 or 1), t_flip (s).

    Raises
    ------
    ValueError
        ``[start, stop)`` does not lie in ``[0, N]``.
    """
    stop = spec.n if stop is None else stop
    if not (0 <= start <= stop <= spec.n):
        raise ParameterError(f"draws [{start!r}, {stop!r}) must lie in [0, N = {spec.n}]")
    p = spec.params()
    v, sc = p.vehicle, p.scenario
    k = spec.knob
    J = v.J_matrix
    amp0 = np.array(sc.disturbance_amplitude) if spec.disturbance != "none" else np.zeros(3)
    freq0 = np.array(sc.disturbance_frequency)
    n = stop - start
    u = np.empty((n, _NUNIFORM))
    for i in range(start, stop):
        u[i - start] = np.random.default_rng(np.random.SeedSequence([spec.seed, i])).random(_NUNIFORM)
    s = 2 * u - 1  # U(-1, 1)
    q = np.tile(np.array(sc.q0, dtype=float), (n, 1))
    if k("attitude") > 0:   # one draw at a time: the angle root and the product as for one draw
        max_angle = math.radians(k("attitude"))
        for i in range(n):
            qi = multiply(_random_rotation(u[i, 6:9], max_angle), q[i])
            q[i] = qi / np.linalg.norm(qi) * (1.0 if u[i, 9] < 0.5 else -1.0)
    cols = [v.m * (1 + k("mass") * s[:, 0]),
            J[0, 0] * (1 + k("inertia") * s[:, 1]), J[1, 1] * (1 + k("inertia") * s[:, 2]),
            J[2, 2] * (1 + k("inertia") * s[:, 3]),
            v.b * (1 + k("b") * s[:, 4]), v.kappa * (1 + k("kappa") * s[:, 5]),
            *q.T, tilt_deg(q)]
    cols += list((np.array(sc.p0) + k("position") * s[:, 10:13]).T)
    cols += list((np.array(sc.v0) + k("velocity") * s[:, 13:16]).T)
    cols += list((np.array(sc.references[0][1]) + k("target") * s[:, 16:19]).T)
    cols += list((amp0 * (1 + k("dist_amp") * s[:, 19:22])).T)
    cols += list((freq0 * (1 + k("dist_freq") * s[:, 22:25])).T)
    cols += [v.motor_tau + k("motor_lag") * u[:, 25], np.minimum(3, (u[:, 26] * 4).astype(int)).astype(float),
             k("loe") * u[:, 27], v.omega_max * (1 - k("omega_max") * u[:, 28]),
             np.maximum(v.omega_min, k("omega_min") * u[:, 29])]
    cols += [k("noise_pos") * u[:, 30], k("noise_vel") * u[:, 31], k("noise_att") * u[:, 32],
             k("noise_rate") * u[:, 33], (u[:, 34] < k("delay")).astype(float)]
    if spec.flip == "reset":
        cols.append(spec.duration * u[:, _U_FLIP])
    return {name: np.array(col, dtype=float) for name, col in zip(draw_names(spec), cols, strict=True)}


def run_vectors(spec, draws):
    """Per-run inputs of the campaign loop for ``draws`` (arrays of any length n):
    (acc0 (n, NACC), run (n, NRUN)).  The controller's theta_c is nominal
    (:func:`quadsym.theta.controller_theta`); t_flip is 0 (unused) without a ``t_flip`` draw.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign.
    draws : dict of str to numpy.ndarray
        Draws keyed by :func:`draw_names` (as :func:`sample_draws` returns), length n.

    Returns
    -------
    acc0 : numpy.ndarray, shape (n, NACC)
        Initial accumulators (:func:`quadsym.campaign.vectors.initial_accumulator`).
    run : numpy.ndarray, shape (n, NRUN)
        Per-run parameters (:data:`quadsym.campaign.vectors.RUN_PARAM_NAMES`).
    """
    p = spec.params()
    v, sc = p.vehicle, p.scenario
    for k in DRAW_NAMES:
        if np.asarray(draws[k]).dtype.kind not in "iuf":
            raise ParameterError(f"draws[{k!r}] = {draws[k]!r} must be real numbers, "
                                 f"not {np.asarray(draws[k]).dtype}")
    d = {k: np.asarray(draws[k], dtype=float) for k in DRAW_NAMES}
    n = len(d[DRAW_NAMES[0]])
    J = np.tile(v.J_matrix, (n, 1, 1))
    for i, name in enumerate(("Jxx", "Jyy", "Jzz")):
        J[:, i, i] = d[name]
    eff = np.ones((n, 4))
    eff[np.arange(n), d["loe_rotor"].astype(int)] = 1.0 - d["loe"]
    amp = np.stack([d["dist_amp_1"], d["dist_amp_2"], d["dist_amp_3"]], axis=1)
    freq = np.stack([d["dist_freq_1"], d["dist_freq_2"], d["dist_freq_3"]], axis=1)
    scen = replace(sc, disturbance=spec.disturbance)
    for i in range(n):   # each flown vehicle and disturbance passes its class's rules (a bad
        # draw fails its batch)
        replace(v, m=float(d["m"][i]), b=float(d["b"][i]), kappa=float(d["kappa"][i]),
                J=tuple(map(tuple, J[i])))
    # each distinct disturbance once (without a dist_amp or dist_freq knob they are all one)
    for a, f in dict.fromkeys(zip(map(tuple, amp.tolist()), map(tuple, freq.tolist()))):
        replace(scen, disturbance_amplitude=a, disturbance_frequency=f)
    thp = plant_thetas(v, spec.disturbance, amp, freq, eff, m=d["m"], J=J, b=d["b"], kappa=d["kappa"])
    tau = d["tau_m"]
    h = spec.h
    lag = np.array([[1.0, math.exp(-h / (2 * t)), math.exp(-h / t)] if t > 0 else [0.0, 0.0, 0.0]
                    for t in tau.tolist()]).reshape(n, 3)
    t_flip = np.asarray(draws["t_flip"], dtype=float) if "t_flip" in draws else np.zeros(n)
    run = np.column_stack([thp, d["xd"], d["yd"], d["zd"], d["omega_min_p"], d["omega_max_p"], lag,
                           d["delay"], d["noise_pos"], d["noise_vel"], d["noise_att"],
                           d["noise_rate"], t_flip])
    x0 = np.column_stack([d["px0"], d["py0"], d["pz0"], d["vx0"], d["vy0"], d["vz0"],
                          d["q0"], d["q1"], d["q2"], d["q3"], np.tile(np.array(sc.omega0, dtype=float), (n, 1))])
    acc0 = vectors.initial_accumulators(x0, v.hover_rotor_speed)
    return acc0, run


def criteria_vector(spec):
    """The loop's shared criteria input (:data:`quadsym.campaign.vectors.CRITERIA_NAMES`).

    Parameters
    ----------
    spec : CampaignSpec
        The campaign.

    Returns
    -------
    numpy.ndarray, shape (5,)
        band (m), div_pos (m), div_rate (rad/s), t_window (s: start of the residual
        window, 0 if the window covers the run) and n_samples.
    """
    c = spec.criteria
    return np.array([c.band, c.div_pos, c.div_rate, spec.duration - c.window if c.window < spec.duration else 0.0,
                     spec.n_samples], dtype=float)


