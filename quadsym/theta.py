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
from .params import ControllerConfig, Gains, Scenario, Vehicle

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
    amp = np.array(scenario.disturbance_amplitude)
    torque = amp if scenario.disturbance == "torque" else np.zeros(3)
    accel = amp if scenario.disturbance == "accel" else np.zeros(3)
    eff = V.vector("plant_theta", "effectiveness", effectiveness, 4, "rotors 1-4")
    if not all(0 <= e <= 1 for e in eff):
        V.fail("plant_theta", "effectiveness", effectiveness, "must be 4 values in [0, 1]")
    Ji = np.linalg.inv(vehicle.J_matrix)  # precomputed: the plant multiplies by J^-1
    vals = _vehicle_vector(vehicle) + [Ji[0, 0], Ji[0, 1], Ji[0, 2], Ji[1, 1], Ji[1, 2], Ji[2, 2]]
    vals += list(torque) + list(accel)
    vals += list(scenario.disturbance_frequency) + list(eff)
    vals += list(vehicle.arm) + [vehicle.motor_tau]
    return np.array(vals, dtype=float)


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
