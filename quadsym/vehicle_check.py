"""What a designer checks first on a vehicle and its gains: `quadsym params show/check`.

:func:`derived` computes, without flying, the hover rotor speed, thrust to weight, the
largest torque and angular acceleration the rotors can produce about each axis while
hovering (:func:`quadsym.authority.torque_authority`), the largest thrust the saturated
law (16), (26) can ask for, Remark 2's K_pz + K_dz < g and the command filter's rate
limit.  :func:`manoeuvre` flies the scenario (section 4 by default) with each controller
on the clipped rotors and compares the torque (32) and thrust (26) it asks for with what
the rotors can give; :func:`findings` turns both into the reasons a vehicle cannot fly
its gains, each naming the axis and the numbers.
"""
from __future__ import annotations

import math

import numpy as np

from .authority import torque_authority
from .params import CONTROLLERS, FILTER_WN_H_MAX, Params
from .validation import ParameterError

#: A flight "converges" when its final position error is below this (m).
CONVERGED_M = 0.01
#: Longest part of the flight with a rotor at its limit that `params check` accepts: a
#: transient saturation (the first samples of a large attitude error) is flown through by
#: the clipped rotors; a design that leans on saturation for longer is one the theorems
#: (unlimited torque) do not cover.
SATURATED_FRACTION_MAX = 0.05
AXES = ("roll", "pitch", "yaw")


def derived(params):
    """The derived quantities of a vehicle and its gains (no flight).

    Parameters
    ----------
    params : Params
        Vehicle (SI units), gains, configuration.

    Returns
    -------
    dict
        ``hover_speed`` (rad/s), ``hover_fraction`` (of omega_max), ``thrust_to_weight``,
        ``max_thrust`` (N), ``torque_authority`` (3, N m at hover), ``accel_authority``
        (3, rad/s^2: (J^-1)_ii tau_i), ``max_thrust_asked`` (N: the largest
        ``m |(mu_x, mu_y, g - mu_z)|`` of (26)), ``max_tilt_asked`` (deg, from (16)'s bounds),
        ``remark2`` (K_pz + K_dz, g), ``filter_wn_h`` (filter_wn / rate_hz and its limit).
    """
    if not isinstance(params, Params):
        raise ParameterError(f"params = {params!r} must be a quadsym.Params")
    v, g, c = params.vehicle, params.gains, params.config
    weight = v.m * v.g
    max_thrust = 4 * v.b * v.omega_max ** 2
    tau = torque_authority(v) if v.rotor_limits == "clipped" else np.full(3, math.inf)
    J_inv = np.linalg.inv(v.J_matrix)
    bound = [kp + kd for kp, kd in zip(g.K_p, g.K_d)]
    asked = v.m * math.hypot(bound[0], bound[1], v.g + bound[2])
    tilt = math.degrees(math.atan2(math.hypot(bound[0], bound[1]), v.g - bound[2]))
    return dict(hover_speed=v.hover_rotor_speed, hover_fraction=v.hover_rotor_speed / v.omega_max,
                thrust_to_weight=max_thrust / weight, max_thrust=max_thrust,
                torque_authority=tau, accel_authority=np.diag(J_inv) * tau,
                max_thrust_asked=asked, max_tilt_asked=tilt,
                remark2=(bound[2], v.g), filter_wn_h=(c.filter_wn / c.rate_hz, FILTER_WN_H_MAX))


def manoeuvre(params, controllers=CONTROLLERS):
    """Fly the scenario with each controller; what it asks of the rotors.

    Parameters
    ----------
    params : Params
        Vehicle, gains, configuration and scenario (the flight's duration, s).
    controllers : sequence of str
        Controllers to fly (``"ft"``, ``"pd"``).

    Returns
    -------
    dict
        ``{controller: {"peak_tau_cmd": (3,) N m, "peak_T_cmd": N, "clipped_samples":
        int (rotor-samples), "saturated_s": s with a rotor clipped, "final_error_m": m,
        "converged": bool}}``.
    """
    from .simulation import prebuild, simulate
    prebuild([dict(controller=c, params=params) for c in controllers])   # side by side
    out = {}
    for ctrl in controllers:
        tr = simulate(controller=ctrl, params=params)
        err = float(np.linalg.norm(tr.p[-1] - tr.ref[-1]))
        finite = bool(np.all(np.isfinite(tr.p)))
        out[ctrl] = dict(peak_tau_cmd=np.max(np.abs(tr.tau_cmd), axis=0),
                         peak_T_cmd=float(np.max(tr.T_cmd)),
                         clipped_samples=int(tr.n_clipped.sum()),
                         saturated_s=float(np.count_nonzero(tr.n_clipped) / params.config.rate_hz),
                         final_error_m=err if finite else math.inf,
                         converged=finite and err < CONVERGED_M)
    return out


def findings(params, flights=None):
    """Reasons the vehicle cannot fly its gains, and warnings.

    A **failure**: the law can ask for more thrust than the rotors give; a controller does
    not converge on the clipped rotors; or a rotor is at its limit for more than
    :data:`SATURATED_FRACTION_MAX` of the flight.  A **warning**: the manoeuvre asks for
    more torque about an axis than the rotors can give at hover, but only for a transient.

    Parameters
    ----------
    params : Params
        The vehicle and gains.
    flights : dict, optional
        :func:`manoeuvre`'s result; without it only the static checks run.

    Returns
    -------
    failures : list of str
        One line each, naming the axis or quantity and the numbers.
    warnings : list of str
        Likewise.
    """
    d = derived(params)
    failures, warnings = [], []
    if d["max_thrust_asked"] > d["max_thrust"]:
        failures.append(f"thrust: the saturated law (16), (26) can ask for {d['max_thrust_asked']:.4g} "
                        f"N, the rotors give at most 4 b omega_max^2 = {d['max_thrust']:.4g} N")
    duration = params.scenario.duration
    for ctrl, f in (flights or {}).items():
        long_saturation = f["saturated_s"] > SATURATED_FRACTION_MAX * duration
        for i, axis in enumerate(AXES):
            need, have = f["peak_tau_cmd"][i], d["torque_authority"][i]
            if need > have:
                (failures if long_saturation else warnings).append(
                    f"{axis} ({ctrl}): the manoeuvre asks for a torque of {need:.4g} N m, the rotors "
                    f"give at most {have:.4g} N m at hover ({100 * need / have:.0f} %); a rotor is "
                    f"at its limit for {f['saturated_s']:.3g} s of {duration:g} s")
        if long_saturation and not any(f"({ctrl})" in line for line in failures):
            failures.append(f"saturation ({ctrl}): a rotor is at its limit for {f['saturated_s']:.3g} s "
                            f"of {duration:g} s (> {100 * SATURATED_FRACTION_MAX:g} %)")
        if f["peak_T_cmd"] > d["max_thrust"]:
            (failures if long_saturation else warnings).append(
                f"thrust ({ctrl}): the manoeuvre asks for {f['peak_T_cmd']:.4g} N, the rotors give "
                f"at most {d['max_thrust']:.4g} N")
        if not f["converged"]:
            failures.append(f"convergence ({ctrl}): the final position error is "
                            f"{f['final_error_m']:.3g} m (> {CONVERGED_M} m) on the clipped rotors")
    return failures, warnings


def report_lines(params, flights=None):
    """The text `quadsym params show/check` prints.

    Parameters
    ----------
    params : Params
        The vehicle and gains.
    flights : dict, optional
        :func:`manoeuvre`'s result, printed when given.

    Returns
    -------
    list of str
        Lines of text (no newlines).
    """
    from .report import md_table
    d, v = derived(params), params.vehicle
    lines = ["values:"]
    from .params_file import TABLES
    for table in TABLES:
        part = getattr(params, table)
        lines.append(f"  [{table}] " + ", ".join(f"{k} = {getattr(part, k)!r}"
                                                 for k in part.__dataclass_fields__))
    lines += ["", "derived:",
              f"  hover rotor speed sqrt(m g / 4 b): {d['hover_speed']:.5g} rad/s "
              f"({100 * d['hover_fraction']:.0f} % of omega_max = {v.omega_max:.5g} rad/s)",
              f"  thrust to weight 4 b omega_max^2 / m g: {d['thrust_to_weight']:.3g}",
              f"  largest thrust the law (26) can ask: {d['max_thrust_asked']:.4g} N of "
              f"{d['max_thrust']:.4g} N; largest tilt from (16)'s bounds {d['max_tilt_asked']:.1f} deg",
              f"  Remark 2: K_pz + K_dz = {d['remark2'][0]:.4g} < g = {d['remark2'][1]:.4g} m/s^2",
              f"  command filter: filter_wn / rate_hz = {d['filter_wn_h'][0]:.4g} rad "
              f"(<= {d['filter_wn_h'][1]}), rate {params.config.rate_hz:g} Hz",
              "", "authority at hover (thrust m g, the other torques 0):"]
    rows = [[axis, f"{d['torque_authority'][i]:.4g}", f"{d['accel_authority'][i]:.4g}"]
            for i, axis in enumerate(AXES)]
    if flights:
        header = ["axis", "torque (N m)", "ang. accel. (rad/s^2)",
                  *[f"{c} asks (N m)" for c in flights]]
        for i, row in enumerate(rows):
            row += [f"{f['peak_tau_cmd'][i]:.4g}" for f in flights.values()]
    else:
        header = ["axis", "torque (N m)", "ang. accel. (rad/s^2)"]
    lines += md_table(header, rows).splitlines()
    if flights:
        lines += ["", f"manoeuvre ({params.scenario.duration:g} s, clipped rotors):"]
        for ctrl, f in flights.items():
            lines.append(f"  {ctrl}: peak thrust asked {f['peak_T_cmd']:.4g} N, clipped rotor-samples "
                         f"{f['clipped_samples']} ({f['saturated_s']:.3g} s saturated), final position error {f['final_error_m']:.3g} m "
                         f"({'converged' if f['converged'] else 'NOT converged'})")
    return lines


__all__ = ["derived", "manoeuvre", "findings", "report_lines", "CONVERGED_M", "SATURATED_FRACTION_MAX"]
