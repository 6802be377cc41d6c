"""Parameters: frozen dataclasses with the paper's section 4 values as defaults.

Every value is validated on construction; a bad value raises :class:`ParameterError`
whose message names the field, the value and the rule it breaks.

The numeric parameters that may change at run time (masses, gains, limits, rate) are
flattened into the parameter vectors ``theta_c`` (controller) and ``theta_p`` (plant)
whose orders are :data:`CONTROLLER_THETA_NAMES` and :data:`PLANT_THETA_NAMES`.  The
exponents (alpha_1, alpha_2, r) and the Omega_d mode are *structural*: they fix the
shape of the CasADi expression (an exponent of exactly 1 is the linear PD of Remark 3)
and are chosen when a controller is built.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


class ParameterError(ValueError):
    """A parameter value breaks a rule; the message names field, value and rule."""


def _finite(cls, name, value):
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{cls}.{name} = {value!r} must be finite (no NaN or Inf)")
    return arr


def _positive(cls, name, value):
    arr = _finite(cls, name, value)
    if np.any(arr <= 0):
        raise ParameterError(f"{cls}.{name} = {value!r} must be > 0")
    return arr


def _vec3(cls, name, value):
    arr = _finite(cls, name, value)
    if arr.shape != (3,):
        raise ParameterError(f"{cls}.{name} = {value!r} must have 3 elements (x, y, z)")
    return tuple(float(a) for a in arr)


@dataclass(frozen=True)
class Vehicle:
    """Quadrotor of section 4 (values "as in [29]").

    The rotor-speed limits are not in the paper; ``omega_max`` = 400 rad/s (thrust to
    weight 4) does not bind on the paper's position manoeuvre.
    """

    m: float = 0.468          # kg, mass
    g: float = 9.81           # m/s^2, gravity (NED: +z is down)
    J: tuple = ((0.0049, 0.0, 0.0), (0.0, 0.0049, 0.0), (0.0, 0.0, 0.0088))  # kg m^2
    b: float = 2.9e-5         # N/(rad/s)^2, rotor lift f_i = b w_i^2 (eq. 10)
    kappa: float = 1.1e-6     # N m/(rad/s)^2, rotor drag torque Q_i = kappa w_i^2
    d: float = 0.225          # m, rotor arm
    omega_min: float = 0.0    # rad/s, lowest rotor speed (negative w^2 is clipped here)
    omega_max: float = 400.0  # rad/s, highest rotor speed (not in the paper)

    def __post_init__(self):
        c = "Vehicle"
        for name in ("m", "g", "b", "kappa", "d", "omega_max"):
            _positive(c, name, getattr(self, name))
        _finite(c, "omega_min", self.omega_min)
        if self.omega_min < 0:
            raise ParameterError(f"{c}.omega_min = {self.omega_min!r} must be >= 0")
        if self.omega_min >= self.omega_max:
            raise ParameterError(
                f"{c}.omega_min = {self.omega_min!r} must be < omega_max = {self.omega_max!r}")
        weight, thrust_max = self.m * self.g, 4 * self.b * self.omega_max ** 2
        if not thrust_max > weight:
            raise ParameterError(
                f"{c}.omega_max = {self.omega_max!r} rad/s must exceed the hover speed "
                f"sqrt(m g / 4 b) = {math.sqrt(weight / (4 * self.b)):.6g} rad/s (4 rotors must lift m g)")
        if not 4 * self.b * self.omega_min ** 2 < weight:
            raise ParameterError(
                f"{c}.omega_min = {self.omega_min!r} rad/s must be below the hover speed "
                f"{math.sqrt(weight / (4 * self.b)):.6g} rad/s (the idle thrust would exceed m g)")
        J = _finite(c, "J", self.J)
        if J.shape != (3, 3):
            raise ParameterError(f"{c}.J = {self.J!r} must be a 3x3 matrix")
        if not np.allclose(J, J.T, rtol=0, atol=1e-12 * max(1.0, np.abs(J).max())):
            raise ParameterError(f"{c}.J = {self.J!r} must be symmetric")
        if np.linalg.eigvalsh(J).min() <= 0:
            raise ParameterError(
                f"{c}.J = {self.J!r} must be positive definite "
                f"(smallest eigenvalue {np.linalg.eigvalsh(J).min():.3g})")
        object.__setattr__(self, "J", tuple(tuple(float(x) for x in row) for row in J))

    @property
    def J_matrix(self):
        return np.array(self.J)

    @property
    def hover_rotor_speed(self):
        """Rotor speed (rad/s) at which four rotors carry the weight: sqrt(m g / 4 b)."""
        return math.sqrt(self.m * self.g / (4 * self.b))


@dataclass(frozen=True)
class Gains:
    """Gains of the position controller (16) and attitude controller (32), section 4.

    ``alpha_1`` in (0, 1) and ``r`` in (-1/2, 0) give the finite-time controller;
    ``alpha_1 = alpha_2 = 1`` and ``r = 0`` give the PD baseline of Remark 3
    (use :meth:`pd`).  ``alpha_2 = 2 alpha_1 / (1 + alpha_1)`` (Theorem 1) is enforced
    unless ``free_alpha_2`` is set.
    """

    K_p: tuple = (4.2, 4.5, 4.5)   # m/s^2 per m (saturated), K_px, K_py, K_pz
    K_d: tuple = (3.8, 3.8, 3.8)   # m/s^2 (saturated), K_dx, K_dy, K_dz
    alpha_1: float = 3 / 4
    alpha_2: float = 6 / 7
    beta_1: float = 6.0            # attitude "position" gain of (32)
    beta_2: float = 5.0            # attitude gain of (32)
    r: float = -2 / 7              # r_2 = 1 + r, r_3 = 1 + 2 r
    psi_d: float = 0.0             # rad, desired yaw (section 3.2 chooses 0)
    free_alpha_2: bool = False

    def __post_init__(self):
        c = "Gains"
        object.__setattr__(self, "K_p", _vec3(c, "K_p", self.K_p))
        object.__setattr__(self, "K_d", _vec3(c, "K_d", self.K_d))
        _positive(c, "K_p", self.K_p)
        _positive(c, "K_d", self.K_d)
        for name in ("alpha_1", "alpha_2", "beta_1", "beta_2", "r", "psi_d"):
            _finite(c, name, getattr(self, name))
        _positive(c, "beta_1", self.beta_1)
        _positive(c, "beta_2", self.beta_2)
        if not (0.0 < self.alpha_1 <= 1.0):
            raise ParameterError(
                f"{c}.alpha_1 = {self.alpha_1!r} must be in (0, 1) (Theorem 1), "
                "or exactly 1 for the PD baseline (Remark 3)")
        if not (0.0 < self.alpha_2 <= 1.0):
            raise ParameterError(f"{c}.alpha_2 = {self.alpha_2!r} must be in (0, 1]")
        a2 = 2 * self.alpha_1 / (1 + self.alpha_1)
        if not self.free_alpha_2 and abs(self.alpha_2 - a2) > 1e-9:
            raise ParameterError(
                f"{c}.alpha_2 = {self.alpha_2!r} must equal 2 alpha_1/(1 + alpha_1) = {a2!r} "
                "(Theorem 1); set free_alpha_2=True to allow another value")
        if not (-0.5 < self.r <= 0.0):
            raise ParameterError(
                f"{c}.r = {self.r!r} must be in (-1/2, 0] (Theorem 2; r = 0 is the PD of Remark 3)")
        if abs(self.psi_d) >= math.pi / 2:
            raise ParameterError(
                f"{c}.psi_d = {self.psi_d!r} must satisfy |psi_d| < pi/2 (Assumption 1)")

    @classmethod
    def pd(cls, **overrides):
        """The PD baseline of Remark 3: the same gains with alpha_1 = alpha_2 = 1, r = 0."""
        return cls(**{**dict(alpha_1=1.0, alpha_2=1.0, r=0.0), **overrides})

    @property
    def r_2(self):
        return 1.0 + self.r

    @property
    def r_3(self):
        return 1.0 + 2.0 * self.r

    @property
    def is_pd(self):
        return self.alpha_1 == 1.0 and self.alpha_2 == 1.0 and self.r == 0.0

    def exponents(self):
        """The structural exponents (alpha_1, alpha_2, r_2, r_3)."""
        return (float(self.alpha_1), float(self.alpha_2), self.r_2, self.r_3)


OMEGA_D_MODES = ("filter", "backward", "exact", "plant", "zero")
#: Quaternion errors fed to (32) (quadsym.attitude_law): (29) as printed, or sign-invariant.
ATTITUDE_LAWS = ("paper", "hybrid")
#: Largest filter_wn * h (rad) for which the discrete command filter is accurate.
FILTER_WN_H_MAX = 0.2


@dataclass(frozen=True)
class ControllerConfig:
    """How the controller runs: sample rate, how Omega_d is obtained (see omega_d.py)."""

    rate_hz: float = 1000.0       # Hz, controller sample rate (zero-order hold)
    omega_d: str = "filter"       # one of OMEGA_D_MODES
    filter_wn: float = 15.0       # rad/s, natural frequency of the attitude command filter
    #                               (chosen by the scan in `quadsym reproduce`, filter_scan.md)
    filter_zeta: float = 1.0      # damping of the attitude command filter
    exact_floor: float = 1e-4     # |x| floor inside sig^a when its derivative is taken
    attitude_law: str = "paper"   # one of ATTITUDE_LAWS: (29) as printed, or "hybrid"
    #                               (invariant to the sign of the measured q; attitude_law.py)
    hysteresis_band: float = 0.1  # delta of the hybrid law, dimensionless, in (0, 1)

    def __post_init__(self):
        c = "ControllerConfig"
        for name in ("rate_hz", "filter_wn", "filter_zeta", "exact_floor"):
            _positive(c, name, getattr(self, name))
        if self.omega_d not in OMEGA_D_MODES:
            raise ParameterError(
                f"{c}.omega_d = {self.omega_d!r} must be one of {OMEGA_D_MODES}")
        if self.filter_wn / self.rate_hz > FILTER_WN_H_MAX:
            raise ParameterError(
                f"{c}.filter_wn = {self.filter_wn!r} rad/s must be < {FILTER_WN_H_MAX} rate_hz = "
                f"{FILTER_WN_H_MAX * self.rate_hz!r} for the discrete command filter to be accurate")
        if self.attitude_law not in ATTITUDE_LAWS:
            raise ParameterError(
                f"{c}.attitude_law = {self.attitude_law!r} must be one of {ATTITUDE_LAWS}")
        _finite(c, "hysteresis_band", self.hysteresis_band)
        if not 0.0 < self.hysteresis_band < 1.0:
            raise ParameterError(
                f"{c}.hysteresis_band = {self.hysteresis_band!r} must be in (0, 1) "
                "(the hybrid law's band delta on e0; Mayhew, Sanfelice & Teel 2011)")

    @property
    def h(self):
        return 1.0 / self.rate_hz


DISTURBANCE_MODES = ("none", "torque", "accel")


@dataclass(frozen=True)
class Scenario:
    """Section 4: initial state, reference (53) and the disturbance of section 4.2.

    ``references`` is a sequence of ``(t_start, (xd, yd, zd))``; the reference holds
    from ``t_start`` (exclusive, except for the first) to the next entry's start, as
    (53) does at t = 20 s.  ``q0`` is normalised if its norm is within
    ``quaternion_tolerance`` of 1 (the paper's 0.8832, 0.3, -0.2, -0.3 has norm
    1.0000211) and rejected otherwise.
    """

    p0: tuple = (0.0, 0.0, 0.0)                 # m
    v0: tuple = (0.0, 0.0, 0.0)                 # m/s
    q0: tuple = (0.8832, 0.3, -0.2, -0.3)       # scalar first
    omega0: tuple = (0.0, 0.0, 0.0)             # rad/s
    references: tuple = ((0.0, (2.0, 2.0, -3.0)), (20.0, (3.0, 1.0, 1.0)))
    disturbance: str = "none"                   # one of DISTURBANCE_MODES
    disturbance_amplitude: tuple = (0.8, 0.5, 0.2)   # N m ("torque") or rad/s^2 ("accel")
    disturbance_frequency: tuple = (1.5, 2.0, 2.0)   # rad/s
    quaternion_tolerance: float = 1e-3

    def __post_init__(self):
        c = "Scenario"
        for name in ("p0", "v0", "omega0", "disturbance_amplitude", "disturbance_frequency"):
            object.__setattr__(self, name, _vec3(c, name, getattr(self, name)))
        _positive(c, "quaternion_tolerance", self.quaternion_tolerance)
        q = _finite(c, "q0", self.q0)
        if q.shape != (4,):
            raise ParameterError(f"{c}.q0 = {self.q0!r} must have 4 elements (scalar first)")
        n = float(np.linalg.norm(q))
        if not n > 0:
            raise ParameterError(f"{c}.q0 = {self.q0!r} has norm 0; it must be a unit quaternion")
        if abs(n - 1.0) > self.quaternion_tolerance:
            raise ParameterError(
                f"{c}.q0 = {self.q0!r} has norm {n:.6g}; it must be within "
                f"{self.quaternion_tolerance} of 1 (it is then normalised)")
        object.__setattr__(self, "q0", tuple(float(x) for x in q / n))
        if self.disturbance not in DISTURBANCE_MODES:
            raise ParameterError(
                f"{c}.disturbance = {self.disturbance!r} must be one of {DISTURBANCE_MODES}")
        refs = tuple(self.references)
        if len(refs) < 1:
            raise ParameterError(f"{c}.references = {self.references!r} must not be empty")
        clean, last = [], -math.inf
        for i, entry in enumerate(refs):
            try:
                t0, pos = entry
            except (TypeError, ValueError):
                raise ParameterError(
                    f"{c}.references[{i}] = {entry!r} must be (t_start, (xd, yd, zd))") from None
            t0 = float(_finite(c, f"references[{i}].t_start", t0))
            if t0 <= last:
                raise ParameterError(
                    f"{c}.references[{i}].t_start = {t0!r} must be > the previous start {last!r}")
            last = t0
            clean.append((t0, _vec3(c, f"references[{i}].position", pos)))
        object.__setattr__(self, "references", tuple(clean))

    def reference_at(self, t):
        """Desired position (N, 3) at times ``t`` (s): eq. (53) by default."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        starts = np.array([t0 for t0, _ in self.references[1:]])
        positions = np.array([pos for _, pos in self.references])
        if t.ndim == 1 and t.size > 1 and np.all(t[1:] >= t[:-1]):
            # sorted times (a simulation grid): fill one slice per segment
            out = np.empty((t.size, 3))
            edges = [0, *np.searchsorted(t, starts, side="right"), t.size]
            for k, pos in enumerate(positions):
                out[edges[k]:edges[k + 1]] = pos
            return out
        return positions[np.searchsorted(starts, t, side="left")]   # starts strictly before t

    def initial_state(self):
        return np.concatenate([self.p0, self.v0, self.q0, self.omega0])


# ---- flattened run-time parameter vectors --------------------------------------------

CONTROLLER_THETA_NAMES = (
    "m", "g", "Jxx", "Jxy", "Jxz", "Jyy", "Jyz", "Jzz", "b", "kappa", "d",
    "omega_min", "omega_max",
    "K_px", "K_py", "K_pz", "K_dx", "K_dy", "K_dz", "beta_1", "beta_2", "psi_d",
    "h", "filter_wn", "filter_zeta",
)

PLANT_THETA_NAMES = (
    "m", "g", "Jxx", "Jxy", "Jxz", "Jyy", "Jyz", "Jzz", "b", "kappa", "d",
    "Jixx", "Jixy", "Jixz", "Jiyy", "Jiyz", "Jizz",
    "dist_torque_1", "dist_torque_2", "dist_torque_3",
    "dist_accel_1", "dist_accel_2", "dist_accel_3",
    "dist_freq_1", "dist_freq_2", "dist_freq_3",
    "eff_1", "eff_2", "eff_3", "eff_4",
)


def _vehicle_vector(v: Vehicle):
    J = v.J_matrix
    return [v.m, v.g, J[0, 0], J[0, 1], J[0, 2], J[1, 1], J[1, 2], J[2, 2], v.b, v.kappa, v.d]


def controller_theta(vehicle: Vehicle, gains: Gains, config: ControllerConfig):
    """Run-time controller parameters in the order of :data:`CONTROLLER_THETA_NAMES`."""
    vals = _vehicle_vector(vehicle) + [vehicle.omega_min, vehicle.omega_max]
    vals += list(gains.K_p) + list(gains.K_d) + [gains.beta_1, gains.beta_2, gains.psi_d]
    vals += [config.h, config.filter_wn, config.filter_zeta]
    return np.array(vals, dtype=float)


def plant_theta(vehicle: Vehicle, scenario: Scenario, effectiveness=(1.0, 1.0, 1.0, 1.0)):
    """Plant parameters in the order of :data:`PLANT_THETA_NAMES`."""
    amp = np.array(scenario.disturbance_amplitude)
    torque = amp if scenario.disturbance == "torque" else np.zeros(3)
    accel = amp if scenario.disturbance == "accel" else np.zeros(3)
    eff = _finite("plant_theta", "effectiveness", effectiveness)
    if eff.shape != (4,) or np.any(eff < 0) or np.any(eff > 1):
        raise ParameterError(
            f"plant_theta.effectiveness = {effectiveness!r} must be 4 values in [0, 1]")
    Ji = np.linalg.inv(vehicle.J_matrix)  # precomputed: the plant multiplies by J^-1
    vals = _vehicle_vector(vehicle) + [Ji[0, 0], Ji[0, 1], Ji[0, 2], Ji[1, 1], Ji[1, 2], Ji[2, 2]]
    vals += list(torque) + list(accel)
    vals += list(scenario.disturbance_frequency) + list(eff)
    return np.array(vals, dtype=float)


class Theta:
    """Attribute access to a flattened parameter vector (numeric or CasADi symbolic).

    ``Theta(vec, CONTROLLER_THETA_NAMES).K_p`` gives the 3-vector (K_px, K_py, K_pz);
    ``.J`` the symmetric 3x3 inertia (``.J_inv`` its inverse, plant only); any name in the list gives that entry.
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


__all__ = [
    "ParameterError", "Vehicle", "Gains", "ControllerConfig", "Scenario",
    "OMEGA_D_MODES", "ATTITUDE_LAWS", "DISTURBANCE_MODES", "CONTROLLER_THETA_NAMES", "PLANT_THETA_NAMES",
    "controller_theta", "plant_theta", "Theta", "Params", "CONTROLLERS",
]


CONTROLLERS = ("ft", "pd")


@dataclass(frozen=True)
class Params:
    """Everything a run needs: vehicle, gains, controller configuration and scenario.

    Checks Remark 2 across its parts: K_pz + K_dz < g keeps g - mu_z > 0 in (26).
    """

    vehicle: Vehicle = None
    gains: Gains = None
    config: ControllerConfig = None
    scenario: Scenario = None

    def __post_init__(self):
        for name, cls in (("vehicle", Vehicle), ("gains", Gains),
                          ("config", ControllerConfig), ("scenario", Scenario)):
            val = getattr(self, name)
            if val is None:
                object.__setattr__(self, name, cls())
            elif not isinstance(val, cls):
                raise ParameterError(f"Params.{name} = {val!r} must be a {cls.__name__}")
        s = self.gains.K_p[2] + self.gains.K_d[2]
        if not s < self.vehicle.g:
            raise ParameterError(
                f"K_pz + K_dz = {s:.6g} must be < g = {self.vehicle.g:.6g} (Remark 2)")

    def gains_for(self, controller):
        """The finite-time gains (``"ft"``) or the PD baseline of Remark 3 (``"pd"``)."""
        if controller == "ft":
            if self.gains.is_pd:
                raise ParameterError("Params.gains are the PD exponents; controller='ft' needs "
                                     "alpha_1 < 1 and r < 0")
            return self.gains
        if controller == "pd":
            g = self.gains
            return Gains.pd(K_p=g.K_p, K_d=g.K_d, beta_1=g.beta_1, beta_2=g.beta_2, psi_d=g.psi_d)
        raise ParameterError(f"controller = {controller!r} must be one of {CONTROLLERS}")
