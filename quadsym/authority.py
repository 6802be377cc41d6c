"""Actuator authority: the largest torque the rotors of eq. (10) can make while hovering.

Used to judge section 4.2's disturbance d(t) = (0.8 sin 1.5t, 0.5 sin 2t, 0.2 sin 2t):
printed as a torque in N m, it is compared with what four rotors limited to
[omega_min, omega_max] can produce about each axis while the thrust stays m g and the
other two torques stay 0 (a linear programme in the squared rotor speeds).
"""
import numpy as np
from scipy.optimize import linprog

from .model import mixer_matrix
from .params import Vehicle
from .validation import ParameterError


def torque_authority(vehicle=None, thrust=None):
    """Max ``|tau_i|`` (N m) for i = 1, 2, 3 at ``thrust`` (default m g), others held at 0.

    Parameters
    ----------
    vehicle : quadsym.Vehicle, optional
        The vehicle (mass, mixer of eq. (10), rotor speed limits in rad/s); default the
        paper's.
    thrust : float, optional
        Total thrust held during the manoeuvre, N; default m g (hover).

    Returns
    -------
    numpy.ndarray
        (3,) largest achievable ``abs(tau_i)`` about each body axis, N m.

    Raises
    ------
    ValueError
        If ``thrust`` is not a finite positive number or cannot be produced within the rotor
        limits.
    """
    v = Vehicle() if vehicle is None else vehicle
    T = v.m * v.g if thrust is None else float(thrust)
    if not (np.isfinite(T) and T > 0):
        raise ParameterError(f"thrust = {thrust!r} must be a finite number > 0")
    M = np.array(mixer_matrix(v.b, v.kappa, v.d, v.arm))     # eq. (10), the plant's own
    bounds = [(v.omega_min ** 2, v.omega_max ** 2)] * 4
    out = []
    for i in (1, 2, 3):
        others = [j for j in (1, 2, 3) if j != i]
        A_eq = M[[0] + others]
        b_eq = [T, 0.0, 0.0]
        res = linprog(-M[i], A_eq=A_eq, b_eq=b_eq, bounds=bounds, method="highs")
        if res.status != 0:
            raise ParameterError(f"thrust = {T!r} N cannot be produced within the rotor limits")
        out.append(float(-res.fun))
    return np.array(out)
