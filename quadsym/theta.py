"""The run-time parameter vectors theta_c (controller) and theta_p (plant).

The numeric parameters that may change at run time (masses, inertia, gains, limits, the
period h, the disturbance of section 4.2, rotor effectiveness, the airframe's arm
direction ``arm_cos``, ``arm_sin`` of :data:`quadsym.params.FRAME_ARM`) are flattened into two
vectors, so that one compiled controller or closed loop serves every parameter set of the
same structure.  Their orders are :data:`CONTROLLER_THETA_NAMES` and
:data:`PLANT_THETA_NAMES`; :func:`controller_theta` and :func:`plant_theta` fill them from
the dataclasses of :mod:`quadsym.params`, and :class:`Theta` reads a (numeric or CasADi
symbolic) vector by name.  The exponents and the Omega_d mode are structural and are not
in these vectors (see :mod:`quadsym.params`).
"""
from __future__ import annotations

import numpy as np

from . import validation as V
from .params import DISTURBANCE_MODES, ControllerConfig, Gains, Scenario, Vehicle

CONTROLLER_THETA_NAMES = (
    "m", "g", "Jxx", "Jxy", "Jxz", "Jyy", "Jyz", "Jzz", "b", "kappa", "d",
    "omega_min", "omega_max",
    "K_px", "K_py", "K_pz", "K_dx", "K_dy", "K_dz", "beta_1", "beta_2", "psi_d",
    "h", "filter_wn", "filter_zeta",
    "arm_cos", "arm_sin",
)

PLANT_THETA_NAMES = (
    "m", "g", "Jxx", "Jxy", "Jxz", "Jyy", "Jyz", "Jzz", "b", "kappa", "d",
    "Jixx", "Jixy", "Jixz", "Jiyy", "Jiyz", "Jizz",
    "dist_torque_1", "dist_torque_2", "dist_torque_3",
    "dist_accel_1", "dist_accel_2", "dist_accel_3",
    "dist_freq_1", "dist_freq_2", "dist_freq_3",
    "eff_1", "eff_2", "eff_3", "eff_4",
    "arm_cos", "arm_sin", "motor_tau",
)


def _require(fn, **objects):
    """Raise ParameterError unless each ``name=(value, cls)`` is an instance of ``cls``."""
    for name, (value, cls) in objects.items():
        if not isinstance(value, cls):
            V.fail(fn, name, value, f"must be a quadsym.{cls.__name__}")


def _vehicle_vector(v: Vehicle):
    J = v.J_matrix
    return [v.m, v.g, J[0, 0], J[0, 1], J[0, 2], J[1, 1], J[1, 2], J[2, 2], v.b, v.kappa, v.d]


def controller_theta(vehicle: Vehicle, gains: Gains, config: ControllerConfig):
    """Run-time controller parameters in the order of :data:`CONTROLLER_THETA_NAMES`.

    Parameters
    ----------
    vehicle : quadsym.params.Vehicle
        Mass (kg), g (m/s^2), inertia (kg m^2), b, kappa, arm d (m), rotor limits (rad/s).
    gains : quadsym.params.Gains
        K_p, K_d (m/s^2), beta_1, beta_2 and psi_d (rad).
    config : quadsym.params.ControllerConfig
        The period h (s) and the command filter's wn (rad/s) and zeta.

    Returns
    -------
    numpy.ndarray
        theta_c, float (len(CONTROLLER_THETA_NAMES),), SI units.

    Raises
    ------
    quadsym.params.ParameterError
        If an argument is not an instance of its class.
    """
    _require("controller_theta", vehicle=(vehicle, Vehicle), gains=(gains, Gains),
             config=(config, ControllerConfig))
    vals = _vehicle_vector(vehicle) + [vehicle.omega_min, vehicle.omega_max]
    vals += list(gains.K_p) + list(gains.K_d) + [gains.beta_1, gains.beta_2, gains.psi_d]
    vals += [config.h, config.filter_wn, config.filter_zeta]
    vals += list(vehicle.arm)
    return np.array(vals, dtype=float)


def plant_theta(vehicle: Vehicle, scenario: Scenario, effectiveness=(1.0, 1.0, 1.0, 1.0)):
    """Plant parameters in the order of :data:`PLANT_THETA_NAMES`.

    Parameters
    ----------
    vehicle : quadsym.params.Vehicle
        Mass (kg), g (m/s^2), inertia J (kg m^2; J^-1 is precomputed), b, kappa, arm d (m).
    scenario : quadsym.params.Scenario
        The disturbance of section 4.2: kind (``"torque"``, N m, or ``"accel"``, m/s^2),
        amplitude per axis and frequency per axis (rad/s).
    effectiveness : sequence of float
        Effectiveness of rotors 1-4, each in [0, 1] (1 = healthy; scales the rotor's
        thrust and torque, dimensionless).

    Returns
    -------
    numpy.ndarray
        theta_p, float (len(PLANT_THETA_NAMES),), SI units.

    Raises
    ------
    quadsym.params.ParameterError
        If an argument has the wrong class or ``effectiveness`` is not 4 values in [0, 1].
    """
    _require("plant_theta", vehicle=(vehicle, Vehicle), scenario=(scenario, Scenario))
    amp = np.array(scenario.disturbance_amplitude, dtype=float)
    eff = V.vector("plant_theta", "effectiveness", effectiveness, 4, "rotors 1-4")
    if not all(0 <= e <= 1 for e in eff):
        V.fail("plant_theta", "effectiveness", effectiveness, "must be 4 values in [0, 1]")
    return plant_thetas(vehicle, scenario.disturbance, amp[None], np.array(scenario.disturbance_frequency)[None],
                        np.array(eff, dtype=float)[None])[0]


def plant_thetas(vehicle, disturbance, amplitude, frequency, effectiveness, m=None, J=None,
                 b=None, kappa=None):
    """Plant parameters of n vehicles at once, rows in the order of :data:`PLANT_THETA_NAMES`:
    ``vehicle`` with its mass, inertia and rotor coefficients replaced per row (the
    campaign's draws).  The rows are meant to be the values of validated
    :class:`~quadsym.params.Vehicle` and :class:`~quadsym.params.Scenario` objects
    (:func:`plant_theta`, :func:`quadsym.campaign.sampling.run_vectors`); here the kind,
    the shapes, the finiteness and the effectiveness range are checked.

    Parameters
    ----------
    vehicle : quadsym.params.Vehicle
        The vehicle whose g, arm d, frame and motor_tau every row shares (and whose m, J,
        b, kappa a row takes where the argument is None).
    disturbance : str
        The disturbance kind of section 4.2: ``"torque"`` (N m), ``"accel"`` (m/s^2) or
        ``"none"``.
    amplitude, frequency : numpy.ndarray, shape (n, 3)
        Disturbance amplitude per axis (in the kind's unit) and frequency (rad/s).
    effectiveness : numpy.ndarray, shape (n, 4)
        Effectiveness of rotors 1-4, each in [0, 1].
    m, b, kappa : numpy.ndarray, shape (n,), optional
        Mass (kg), lift (N/(rad/s)^2) and drag torque (N m/(rad/s)^2) coefficients.
    J : numpy.ndarray, shape (n, 3, 3), optional
        Inertia matrices (kg m^2).

    Returns
    -------
    numpy.ndarray, shape (n, len(PLANT_THETA_NAMES))
        theta_p of each row, float, SI units.

    Raises
    ------
    quadsym.params.ParameterError
        If ``disturbance`` is not a kind of :data:`~quadsym.params.DISTURBANCE_MODES`, an
        array has the wrong shape or is not real, a value is not finite, or an
        effectiveness lies outside [0, 1] (the message names the first bad row).
    """
    c = "plant_thetas"
    if disturbance not in DISTURBANCE_MODES:
        V.fail(c, "disturbance", disturbance, f"must be one of {DISTURBANCE_MODES}")
    n = np.shape(amplitude)[0] if np.ndim(amplitude) == 2 else None
    if n is None or np.shape(amplitude)[1] != 3:
        V.fail(c, "amplitude", amplitude, f"must have shape (n, 3); its shape is {np.shape(amplitude)}")
    for name, x, tail in (("amplitude", amplitude, (3,)), ("frequency", frequency, (3,)),
                          ("effectiveness", effectiveness, (4,)), ("m", m, ()), ("J", J, (3, 3)),
                          ("b", b, ()), ("kappa", kappa, ())):
        if x is None:
            continue
        a = np.asarray(x)
        if a.shape != (n,) + tail:
            V.fail(c, name, x, f"must have shape {(n,) + tail} (the n = {n} rows of amplitude); "
                               f"its shape is {a.shape}")
        if a.dtype.kind not in "iuf":
            V.fail(c, name, x, f"must be real numbers, not {a.dtype}")
        bad = ~np.isfinite(a.reshape(n, -1)).all(axis=1)
        if bad.any():
            i = int(np.argmax(bad))
            V.fail(c, f"{name}[{i}]", a[i], "must be finite (no NaN or Inf)")
    amp = np.asarray(amplitude, dtype=float)
    eff = np.asarray(effectiveness, dtype=float)
    out = ~((eff >= 0) & (eff <= 1)).all(axis=1)
    if out.any():
        i = int(np.argmax(out))
        V.fail(c, f"effectiveness[{i}]", eff[i], "must be 4 values in [0, 1] (rotors 1-4)")
    col = lambda x, default: np.broadcast_to(np.asarray(default if x is None else x, dtype=float), (n,))  # noqa: E731
    Js = np.broadcast_to(vehicle.J_matrix if J is None else np.asarray(J, dtype=float), (n, 3, 3))
    Ji = np.linalg.inv(Js)  # precomputed: the plant multiplies by J^-1
    zeros = np.zeros((n, 3))
    cols = [col(m, vehicle.m), col(None, vehicle.g), Js[:, 0, 0], Js[:, 0, 1], Js[:, 0, 2], Js[:, 1, 1],
            Js[:, 1, 2], Js[:, 2, 2], col(b, vehicle.b), col(kappa, vehicle.kappa), col(None, vehicle.d),
            Ji[:, 0, 0], Ji[:, 0, 1], Ji[:, 0, 2], Ji[:, 1, 1], Ji[:, 1, 2], Ji[:, 2, 2]]
    return np.column_stack(cols + [amp if disturbance == "torque" else zeros,
                                   amp if disturbance == "accel" else zeros,
                                   np.asarray(frequency, dtype=float), np.asarray(effectiveness, dtype=float),
                                   np.tile(np.array(vehicle.arm, dtype=float), (n, 1)),
                                   col(None, vehicle.motor_tau)])


class Theta:
    """Attribute access to a flattened parameter vector (numeric or CasADi symbolic).

    ``Theta(vec, CONTROLLER_THETA_NAMES).K_p`` gives the 3-vector (K_px, K_py, K_pz);
    ``.J`` the symmetric 3x3 inertia (``.J_inv`` its inverse, plant only); any name in the list gives that entry.

    Parameters
    ----------
    vec : numpy.ndarray or casadi.SX or casadi.MX
        The flattened vector (theta_c or theta_p), SI units, one entry per name.
    names : tuple of str
        The names of its entries in order (:data:`CONTROLLER_THETA_NAMES` or
        :data:`PLANT_THETA_NAMES`).

    Raises
    ------
    ValueError
        If ``vec`` does not have one entry per name.
    """

    def __init__(self, vec, names):
        import casadi as ca
        if vec.shape[0] != len(names):
            raise ValueError(f"theta has {vec.shape[0]} entries, expected {len(names)}")
        self._vec, self._names, self._ca = vec, names, ca

    def __getattr__(self, name):
        names = self.__dict__.get("_names", ())
        if name in names:
            return self._vec[names.index(name)]
        if name in ("J", "J_inv"):
            g, k = self.__getattr__, "J" if name == "J" else "Ji"
            return self._ca.vertcat(
                self._ca.horzcat(g(k + "xx"), g(k + "xy"), g(k + "xz")),
                self._ca.horzcat(g(k + "xy"), g(k + "yy"), g(k + "yz")),
                self._ca.horzcat(g(k + "xz"), g(k + "yz"), g(k + "zz")))
        if name in ("K_p", "K_d"):
            ax = "pd"[name == "K_d"]
            return self._ca.vertcat(*(self.__getattr__(f"K_{ax}{a}") for a in "xyz"))
        raise AttributeError(name)


__all__ = ["CONTROLLER_THETA_NAMES", "PLANT_THETA_NAMES", "controller_theta", "plant_theta", "Theta"]
