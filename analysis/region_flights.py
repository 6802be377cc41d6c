"""The certified region of attraction checked by flying: starts on its boundary box, and one outside.

:func:`region_flights` flies the whole aircraft (the simulator of ``quadsym simulate``: the
sampled loop at the configured rate, RK4, the rotor speeds clipped to [omega_min,
omega_max]) under the certificate's assumption of instantaneous rotors (the vehicle's
``motor_tau`` set to 0; with a lag, the same corners are flown again with it and summarised
apart), from the corners of the certified box "attitude error <= A, ``|Omega_j| <= w``"
(:func:`quadsym_analysis.attitude_region.region_of_attraction`): the error a rotation by A
about each body axis and two diagonals, the body rates (+-w, +-w, +-w), hovering at the
origin, no disturbance.  Each flight converges when its attitude error is below
:data:`CONVERGED_DEG` at the end; it should not clip a rotor (the certificate says the
commanded torque stays within the rotors' limits, at hover thrust).  Then it flies a start
well outside: the same angle with the rate multiplied by 4, 8, ... until the rotors clip,
and records it (converging or not) for the figure.
"""
import itertools

import numpy as np

from quadsym.validation import ParameterError

#: Attitude error (deg) below which a flight has converged at its end.
CONVERGED_DEG = 0.5
#: Seconds of each flight.
DURATION = 6.0
#: The rotors' lag the certificate assumes (instantaneous rotors), s.
CERTIFIED_LAG_S = 0.0
#: Rotation axes of the corner starts (normalised).
AXES = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (1.0, 1.0, 1.0), (1.0, -1.0, 1.0))


def corner_starts(angle_deg, rate):
    """(q0, omega0) of every corner start: a rotation by ``angle_deg`` about each of
    :data:`AXES`, with body rates (+-rate, +-rate, +-rate) rad/s.

    Parameters
    ----------
    angle_deg : float
        Attitude error, the rotation angle (deg).
    rate : float
        Body rate about each axis (rad/s).

    Returns
    -------
    list of tuple
        (q0 scalar first, omega0) pairs.
    """
    half = np.radians(float(angle_deg)) / 2
    out = []
    for n in AXES:
        n = np.asarray(n) / np.linalg.norm(n)
        q0 = tuple(float(x) for x in np.r_[np.cos(half), np.sin(half) * n])
        for s in itertools.product((-1.0, 1.0), repeat=3):
            out.append((q0, tuple(float(rate) * x for x in s)))
    return out


def _fly(params, q0, omega0, duration):
    from dataclasses import replace

    from quadsym.params import Scenario
    from quadsym.simulation import simulate
    sc = Scenario(q0=q0, omega0=omega0, references=((0.0, (0.0, 0.0, 0.0)),), duration=duration)
    tr = simulate("ft", params=replace(params, scenario=sc))     # hover at p0, no disturbance
    e0 = np.clip(np.abs(tr.aux_column("e0")), 0.0, 1.0)
    err = np.degrees(2 * np.arccos(e0))
    return dict(t=tr.t, error_deg=err, clipped=tr.n_clipped, w=tr.w)


def region_flights(params, box, duration=DURATION):
    """Fly the corner starts of ``box`` and one start outside it (module docstring).

    Parameters
    ----------
    params : quadsym.Params
        Vehicle, gains (the certified ones) and configuration.
    box : dict
        ``angle_deg`` and ``rate_rad_s`` of the certified box.
    duration : float
        Seconds per flight.

    Returns
    -------
    dict
        ``inside`` (per corner: q0, omega0, final error, max rotors clipped, converged),
        ``all_converged``, ``none_clipped``, ``outside`` (the start, its final error and
        clipped steps), ``with_motor_lag`` (None, or the corners flown with the vehicle's
        lag: converged count, worst final error) and ``curves`` (times and errors for the
        figure; not for JSON).
    """
    from dataclasses import replace

    from quadsym.simulation import fly_many
    A, w = float(box["angle_deg"]), float(box["rate_rad_s"])
    if not (0 <= A <= 180 and np.isfinite(w) and w >= 0):
        raise ParameterError(f"box = {box!r}: angle_deg must be in [0, 180] and rate_rad_s a finite rate >= 0")
    if not (np.isfinite(duration) and duration > 0):
        raise ParameterError(f"duration = {duration!r} must be a finite number of seconds > 0")
    starts = corner_starts(A, w)
    lag = float(params.vehicle.motor_tau)
    lagged = params
    params = replace(params, vehicle=replace(params.vehicle, motor_tau=CERTIFIED_LAG_S))   # as certified
    inside, curves = [], []
    for (q0, om), run in zip(starts, fly_many(lambda s: _fly(params, s[0], s[1], duration), starts)):
        inside.append(dict(q0=list(q0), omega0=list(om), final_error_deg=float(run["error_deg"][-1]),
                           max_clipped=int(run["clipped"].max()),
                           converged=bool(run["error_deg"][-1] < CONVERGED_DEG)))
        curves.append((run["t"], run["error_deg"]))
    outside = None
    for k in (4, 8, 16, 32, 64):
        q0, om = corner_starts(max(A, 1.0), max(w, 0.05) * k)[7]     # x axis, rates (+, +, +)
        run = _fly(params, q0, om, duration)
        if run["clipped"].max() > 0:
            outside = dict(q0=list(q0), omega0=list(om), rate_factor=k,
                           final_error_deg=float(run["error_deg"][-1]),
                           clipped_steps=int(np.count_nonzero(run["clipped"])),
                           converged=bool(run["error_deg"][-1] < CONVERGED_DEG),
                           curve=(run["t"], run["error_deg"], run["w"]))
            break
    with_lag = None
    if lag > 0:
        finals = [float(run["error_deg"][-1]) for run in
                  fly_many(lambda s: _fly(lagged, s[0], s[1], duration), starts)]
        with_lag = dict(motor_tau_s=lag, converged=sum(f < CONVERGED_DEG for f in finals),
                        flights=len(finals), worst_final_error_deg=max(finals))
    return dict(box=dict(angle_deg=A, rate_rad_s=w), duration_s=float(duration), inside=inside,
                motor_tau_s=CERTIFIED_LAG_S, with_motor_lag=with_lag,
                all_converged=all(f["converged"] for f in inside),
                none_clipped=all(f["max_clipped"] == 0 for f in inside),
                converged_below_deg=CONVERGED_DEG, outside=outside, curves=curves)
