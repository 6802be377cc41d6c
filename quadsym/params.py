"""Parameters: frozen dataclasses with the paper's section 4 values as defaults.

This module is the one home of every default and every choice list of a run: the CLI
flags, their help (:func:`describe`) and every API entry point read them from here.
Every value is validated on construction (:mod:`quadsym.validation`) and stored
normalised (floats, tuples of floats); a bad value raises :class:`ParameterError`
whose message names the field, the value and the rule it breaks, and so does a value
whose derived quantities (the weight m g, the hover speed, J^-1, h = 1/rate_hz,
beta_1^(1/r_2), the largest thrust (26) can ask for ...) overflow a float.

The numeric parameters that may change at run time (masses, gains, limits, rate) are
flattened into the parameter vectors ``theta_c`` (controller) and ``theta_p`` (plant) of
:mod:`quadsym.theta`.  The
exponents (alpha_1, alpha_2, r) and the Omega_d mode are *structural*: they fix the
shape of the CasADi expression (an exponent of exactly 1 is the linear PD of Remark 3)
and are chosen when a controller is built.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from .lazy import lazy_module

np = lazy_module("numpy", __name__)   # numpy loads on first use: `quadsym --help` needs none

from . import plausible
from . import validation as V
from .validation import ParameterError

#: The controllers: the finite-time one of (16), (32) and the PD baseline of Remark 3.
#: The first is the default everywhere.
CONTROLLERS = ("ft", "pd")
DEFAULT_CONTROLLER = CONTROLLERS[0]
#: How Omega_d and its derivative are obtained (quadsym.omega_d).
OMEGA_D_MODES = ("filter", "backward", "exact", "plant", "zero")
#: The mode with the attitude command filter (the one filter_wn and filter_zeta act in).
FILTER_MODE = OMEGA_D_MODES[0]
#: Quaternion errors fed to (32) (quadsym.attitude_law): (29) as printed, or sign-invariant.
ATTITUDE_LAWS = ("paper", "hybrid")
#: Section 4.2's d(t): absent, as a torque (N m), or as an angular acceleration (rad/s^2).
DISTURBANCE_MODES = ("none", "torque", "accel")
#: The undisturbed plant (what linearizations and the precision study's baseline fly).
NO_DISTURBANCE = DISTURBANCE_MODES[0]
#: The rotors: speeds clipped to [omega_min, omega_max] (the default), or ideal actuators
#: (no limits: signed speed per rotor, thrust ``b w abs(w)``, the mixer (10) used as is).
ROTOR_LIMITS = ("clipped", "ideal")
#: The airframes: the paper's "+" layout of (10) (rotor 1 on the body x axis, the
#: default), and the "x" layout (the same rotors turned 45 degrees: rotor 1 front right).
#: The frame is a run-time parameter (theta's arm_cos, arm_sin), not a structural one.
FRAMES = ("plus", "x")
#: Rotor 1's arm angle from the body x axis (rad, positive towards +y, right) per frame,
#: as its exact (cos, sin): the other rotors follow at -90 degree steps (2 left, 3 back,
#: 4 right on the "+" frame).
FRAME_ARM = {"plus": (1.0, 0.0), "x": (math.sqrt(0.5), math.sqrt(0.5))}
#: Spin of rotors 1-4 seen from above: +1 counter-clockwise (drag torque +kappa w^2 about
#: the body z axis, which points down), -1 clockwise; the sign pattern of (10)'s last row.
ROTOR_SPIN = (1, -1, 1, -1)
#: First samples of the backward-difference Omega_d (quadsym.omega_d.backward): dOmega_d
#: held at 0 until two differences exist (the default), or taken from a zero previous
#: Omega_d as soon as one difference exists.
BACKWARD_STARTS = ("hold", "zero_prev")
#: Largest filter_wn * h (rad) for which the discrete command filter is accurate.
FILTER_WN_H_MAX = 0.2


def _field(default, unit, doc):
    """A dataclass field whose unit and meaning :func:`describe` gives to the CLI help."""
    return dataclasses.field(default=default, metadata={"unit": unit, "doc": doc})


def describe(cls, name):
    """``(default, unit, doc)`` of field ``name`` of the parameter dataclass ``cls``.

    Parameters
    ----------
    cls : type
        A parameter dataclass (:class:`Vehicle`, :class:`Gains`, :class:`ControllerConfig`,
        :class:`Scenario`).
    name : str
        The name of one of its fields.

    Returns
    -------
    default : object
        The field's default value (SI units).
    unit : str
        Its unit (``""`` if none, ``"1"`` if dimensionless).
    doc : str
        Its one-line meaning (the field name if it has none).

    Raises
    ------
    ParameterError
        If ``cls`` is not a dataclass or has no field ``name``.
    """
    if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
        raise ParameterError(f"describe: cls = {V.show(cls)} must be a parameter dataclass")
    f = {f.name: f for f in dataclasses.fields(cls)}.get(name)
    if f is None:
        raise ParameterError(f"{cls.__name__} has no field {name!r}")
    return f.default, f.metadata.get("unit", ""), f.metadata.get("doc", name)


def _pow(x, a):
    try:
        return math.pow(x, a)
    except OverflowError:
        return math.inf


def _validate(obj, checks):
    """Normalise each field ``name`` with ``check(owner, name, value)``; returns the raw values."""
    owner, raw = type(obj).__name__, {}
    for name, check in checks.items():
        raw[name] = getattr(obj, name)
        object.__setattr__(obj, name, check(owner, name, raw[name]))
    return raw


@dataclass(frozen=True)
class Vehicle:
    """Quadrotor of section 4 (values "as in [29]").

    The rotor-speed limits are not in the paper; ``omega_max`` = 400 rad/s (thrust to
    weight 4) does not bind on the paper's position manoeuvre.  ``rotor_limits="ideal"``
    removes them (the paper's reading of a negative omega_i^2 as a reversed rotor): the
    controller commands the signed speed ``sign(w^2) sqrt(abs(w^2))`` of the unclipped
    inverse of (10) and the rotor makes ``b w abs(w)`` and ``kappa w abs(w)``;
    ``omega_min``/``omega_max`` are
    then not used.  The option is structural (it changes the controller's expression).
    """

    m: float = _field(0.468, "kg", "mass")
    g: float = _field(9.81, "m/s^2", "gravity (NED: +z is down)")
    J: tuple = _field(((0.0049, 0.0, 0.0), (0.0, 0.0049, 0.0), (0.0, 0.0, 0.0088)), "kg m^2",
                      "inertia matrix (symmetric, positive definite)")
    b: float = _field(2.9e-5, "N/(rad/s)^2", "rotor lift coefficient, f_i = b w_i^2 (10)")
    kappa: float = _field(1.1e-6, "N m/(rad/s)^2", "rotor drag torque coefficient, Q_i = kappa w_i^2")
    d: float = _field(0.225, "m", "rotor arm")
    omega_min: float = _field(0.0, "rad/s", "lowest rotor speed (negative w^2 is clipped here)")
    omega_max: float = _field(400.0, "rad/s", "highest rotor speed (not in the paper)")
    rotor_limits: str = _field("clipped", "", "'clipped' = rotor speeds clipped to [omega_min, "
                                              "omega_max]; 'ideal' = no limits, signed speeds "
                                              "(thrust b w abs(w)), the mixer (10) used as is")
    frame: str = _field("plus", "", "'plus' = rotor 1 on the body x axis (the paper's (10)); "
                                    "'x' = rotor 1 front right, the rotors 45 degrees off "
                                    "the axes (docs/vehicles.md)")
    motor_tau: float = _field(0.0, "s", "first-order rotor-speed lag d w/dt = (w_cmd - w)/motor_tau; "
                                        "0 = the paper's instantaneous rotors")

    def __post_init__(self):
        c = "Vehicle"
        raw = _validate(self, dict(m=V.positive, g=V.positive, J=V.matrix3, b=V.positive,
                                   kappa=V.positive, d=V.positive, omega_min=V.real,
                                   omega_max=V.positive, motor_tau=V.real))
        m, g, b, kappa, d = self.m, self.g, self.b, self.kappa, self.d
        object.__setattr__(self, "rotor_limits",
                           V.choice(c, "rotor_limits", self.rotor_limits, ROTOR_LIMITS))
        object.__setattr__(self, "frame", V.choice(c, "frame", self.frame, FRAMES))
        if self.motor_tau < 0:
            V.fail(c, "motor_tau", raw["motor_tau"], "s must be >= 0 (0 = no motor lag)")
        lo, hi = self.omega_min, self.omega_max
        show = lambda name: V.show(raw[name])        # noqa: E731 - for messages only
        if lo < 0:
            V.fail(c, "omega_min", raw["omega_min"], "must be >= 0")
        object.__setattr__(self, "omega_min", lo + 0.0)      # -0.0 -> +0.0 (the safe output)
        if lo >= hi:
            V.fail(c, "omega_min", raw["omega_min"], f"must be < omega_max = {show('omega_max')}")

        def values(*names):
            return ", ".join(f"{n} = {show(n)}" for n in names)

        weight, w2_max = m * g, hi * hi
        for names, what, value in (
                (("m", "g"), "the weight m g", weight),
                (("omega_max",), "omega_max^2", w2_max),
                (("b", "omega_max"), "the largest rotor lift 4 b omega_max^2", 4 * b * w2_max),
                (("kappa", "omega_max"), "the largest rotor drag torque 4 kappa omega_max^2",
                 4 * kappa * w2_max),
                (("b",), "1/(4 b) in the mixer inverse", 1 / (4 * b)),
                (("b", "d"), "1/(2 d b) in the mixer inverse", 1 / (2 * d * b) if d * b else math.inf),
                (("kappa",), "1/(4 kappa) in the mixer inverse", 1 / (4 * kappa)),
                (("m", "b", "omega_max"), "the largest acceleration 4 b omega_max^2 / m",
                 4 * b * w2_max / m),
                (("m", "g", "b"), "the hover speed^2 m g / 4 b", weight / (4 * b))):
            V.finite_result(c, lambda names=names, what=what: f"{values(*names)}: {what}", value,
                            nonzero=True)
        if not 4 * b * w2_max > weight:
            V.fail(c, "omega_max", raw["omega_max"],
                   f"rad/s must exceed the hover speed sqrt(m g / 4 b) = "
                   f"{math.sqrt(weight / (4 * b)):.6g} rad/s (4 rotors must lift m g; "
                   f"{values('m', 'g', 'b')})")
        if not 4 * b * lo * lo < weight:
            V.fail(c, "omega_min", raw["omega_min"],
                   f"rad/s must be below the hover speed {math.sqrt(weight / (4 * b)):.6g} rad/s "
                   f"(the idle thrust would exceed m g; {values('m', 'g', 'b')})")
        with np.errstate(all="ignore"):
            J = np.array(self.J)
            scale = float(np.abs(J).max())
            # np.allclose(J, J.T, rtol=0, atol=...)'s rule for a finite J (V.matrix3), without
            # its machinery (a quarter of a campaign draw's validation)
            if not float(np.abs(J - J.T).max()) <= 1e-12 * max(1.0, scale):
                V.fail(c, "J", raw["J"], "must be symmetric")
            eig = np.linalg.eigvalsh(J / scale) * scale if scale > 0 else np.zeros(3)
            if not (np.all(np.isfinite(eig)) and eig.min() > 0):
                V.fail(c, "J", raw["J"], f"must be positive definite (smallest eigenvalue "
                                         f"{eig.min():.3g})")
            J_inv = np.linalg.inv(J)
            torque = 2 * (d * b + kappa) * w2_max      # >= the largest |tau_i| of (10)
            V.finite_result(c, lambda: f"{values('J')}: J^-1", J_inv)
            V.finite_result(c, lambda: f"{values('J', 'b', 'kappa', 'd', 'omega_max')}: the "
                                       "largest angular acceleration |J^-1| tau_max",
                            float(np.abs(J_inv).sum() * torque))
        for name in ("m", "g", "b", "kappa", "d", "omega_min", "omega_max"):
            plausible.check(c, name, getattr(self, name), raw[name])
        for (i, j), name in zip(((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)),
                                ("Jxx", "Jxy", "Jxz", "Jyy", "Jyz", "Jzz")):
            plausible.check(c, "J", self.J[i][j], raw["J"], name)

    @property
    def J_matrix(self):
        return np.array(self.J)

    @property
    def arm(self):
        """(cos, sin) of rotor 1's arm angle from the body x axis (:data:`FRAME_ARM`)."""
        return FRAME_ARM[self.frame]

    def rotor_table(self):
        """Which rotor is which: one row per rotor, in quadsym's order 1-4.

        Returns
        -------
        list of dict
            ``index`` (1-4), ``x``, ``y`` (m, body frame: x forward, y right), ``position``
            (``"front"``, ``"front right"``, ...), ``spin`` (``"CCW"`` or ``"CW"`` seen from
            above) of each rotor, for this vehicle's frame and arm ``d``.
        """
        c, s = self.arm
        rows = []
        for i in range(4):
            # rotor i+1 at angle a1 - i * 90 deg: (cos, sin) turned by -90 deg i times
            ci, si = [(c, s), (s, -c), (-c, -s), (-s, c)][i]
            x, y = self.d * ci, self.d * si
            name = " ".join(w for w, v in (("front", ci > 1e-9), ("back", ci < -1e-9),
                                           ("right", si > 1e-9), ("left", si < -1e-9)) if v)
            rows.append(dict(index=i + 1, x=x, y=y, position=name,
                             spin="CCW" if ROTOR_SPIN[i] > 0 else "CW"))
        return rows

    @property
    def hover_rotor_speed(self):
        """Rotor speed (rad/s) at which four rotors carry the weight: sqrt(m g / 4 b)."""
        return math.sqrt(self.m * self.g / (4 * self.b))


@dataclass(frozen=True)
class Gains:
    """Gains of the position controller (16) and attitude controller (32), section 4.

    ``alpha_1`` in (0, 1) and ``r`` in (-1/2, 0) give the finite-time controller;
    ``alpha_1 = alpha_2 = 1`` and ``r = 0`` give the PD baseline of Remark 3
    (use :meth:`pd`).  ``alpha_2`` left at None is Theorem 1's
    :meth:`theorem1_alpha_2` of ``alpha_1``; a given ``alpha_2`` must equal it unless
    ``free_alpha_2`` is set.
    """

    K_p: tuple = _field((4.2, 4.5, 4.5), "m/s^2", "position gains K_px, K_py, K_pz of (16) (saturated)")
    K_d: tuple = _field((3.8, 3.8, 3.8), "m/s^2", "velocity gains K_dx, K_dy, K_dz of (16) (saturated)")
    alpha_1: float = _field(3 / 4, "1", "exponent alpha_1 of (16), in (0, 1); 1 is the PD")
    alpha_2: float = _field(None, "1", "exponent alpha_2 of (16); None: 2 alpha_1/(1 + alpha_1) "
                                       "(Theorem 1)")
    beta_1: float = _field(6.0, "1/s for r = 0", "attitude gain beta_1 of (32)")
    beta_2: float = _field(5.0, "1/s for r = 0", "attitude gain beta_2 of (32)")
    r: float = _field(-2 / 7, "1", "exponent r of (32) in (-1/2, 0]: r_2 = 1 + r, r_3 = 1 + 2 r")
    psi_d: float = _field(0.0, "rad", "desired yaw (section 3.2 chooses 0)")
    free_alpha_2: bool = _field(False, "", "allow an alpha_2 other than Theorem 1's")

    @staticmethod
    def theorem1_alpha_2(alpha_1):
        """Theorem 1's ``alpha_2 = 2 alpha_1 / (1 + alpha_1)`` (1 for the PD's alpha_1 = 1).

        Parameters
        ----------
        alpha_1 : float
            The exponent alpha_1 of eq. (16), in (0, 1), or exactly 1 (dimensionless).

        Returns
        -------
        float
            alpha_2 (dimensionless), in (0, 1].

        Raises
        ------
        ParameterError
            If ``alpha_1`` is not a real number in (0, 1].
        """
        a1 = V.real("Gains", "alpha_1", alpha_1)
        if not 0.0 < a1 <= 1.0:
            V.fail("Gains", "alpha_1", alpha_1, "must be in (0, 1) (Theorem 1), "
                   "or exactly 1 for the PD baseline (Remark 3)")
        return 2 * a1 / (1 + a1)

    def __post_init__(self):
        c = "Gains"
        if self.alpha_2 is None:
            object.__setattr__(self, "alpha_2", self.theorem1_alpha_2(self.alpha_1))
        raw = _validate(self, dict(K_p=V.positive_vector, K_d=V.positive_vector,
                                   alpha_1=V.real, alpha_2=V.real, beta_1=V.positive,
                                   beta_2=V.positive, r=V.real, psi_d=V.real,
                                   free_alpha_2=V.flag))
        for ax, kp, kd in zip("xyz", self.K_p, self.K_d):
            V.finite_result(c, f"K_p = {V.show(raw['K_p'])}, K_d = {V.show(raw['K_d'])}: "
                               f"the bound K_p{ax} + K_d{ax} on |mu_{ax}| of (16)", kp + kd)
        if not (0.0 < self.alpha_1 <= 1.0):
            V.fail(c, "alpha_1", raw["alpha_1"], "must be in (0, 1) (Theorem 1), "
                   "or exactly 1 for the PD baseline (Remark 3)")
        if not (0.0 < self.alpha_2 <= 1.0):
            V.fail(c, "alpha_2", raw["alpha_2"], "must be in (0, 1]")
        a2 = self.theorem1_alpha_2(self.alpha_1)
        if not self.free_alpha_2 and abs(self.alpha_2 - a2) > 1e-9:
            V.fail(c, "alpha_2", raw["alpha_2"], f"must equal 2 alpha_1/(1 + alpha_1) = {a2!r} "
                   "(Theorem 1); set free_alpha_2=True to allow another value")
        if not (-0.5 < self.r <= 0.0):
            V.fail(c, "r", raw["r"], "must be in (-1/2, 0] (Theorem 2; r = 0 is the PD of Remark 3)")
        V.finite_result(c, f"beta_1 = {V.show(raw['beta_1'])} (r = {V.show(raw['r'])}): "
                           "beta_1^(1/r_2) of (32)", _pow(self.beta_1, 1 / self.r_2), nonzero=True)
        if abs(self.psi_d) >= math.pi / 2:
            V.fail(c, "psi_d", raw["psi_d"], "must satisfy |psi_d| < pi/2 (Assumption 1)")
        for field in ("K_p", "K_d"):
            for i, ax in enumerate("xyz"):
                plausible.check(c, field, getattr(self, field)[i], raw[field], f"{field}{ax}")
        for name in ("beta_1", "beta_2"):
            plausible.check(c, name, getattr(self, name), raw[name])

    @classmethod
    def pd(cls, **overrides):
        """The PD baseline of Remark 3: the same gains with alpha_1 = alpha_2 = 1, r = 0.

        Parameters
        ----------
        **overrides : object
            Fields of :class:`Gains` to set (e.g. ``K_p``, m/s^2; ``beta_1``); they may
            also override the exponents.

        Returns
        -------
        Gains
            The PD gains.
        """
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
        """The structural exponents (alpha_1, alpha_2, r_2, r_3).

        Returns
        -------
        tuple of float
            alpha_1, alpha_2 of eq. (16) and r_2 = 1 + r, r_3 = 1 + 2 r of eq. (32)
            (dimensionless).
        """
        return (float(self.alpha_1), float(self.alpha_2), self.r_2, self.r_3)


@dataclass(frozen=True)
class ControllerConfig:
    """How the controller runs: sample rate, how Omega_d is obtained (see omega_d.py)."""

    rate_hz: float = _field(1000.0, "Hz", "controller sample rate (zero-order hold)")
    omega_d: str = _field("filter", "", "how Omega_d and its derivative are obtained")
    filter_wn: float = _field(15.0, "rad/s", "natural frequency of the attitude command filter "
                                             "(chosen by the scan of `quadsym reproduce`)")
    filter_zeta: float = _field(1.0, "1", "damping ratio of the attitude command filter")
    exact_floor: float = _field(1e-4, "m, m/s", "|x| floor inside sig^a where its derivative is "
                                                "taken (Omega_d modes exact, plant)")
    attitude_law: str = _field("paper", "", "quaternion error fed to (32): 'paper' = (29) as "
                                            "printed, 'hybrid' = invariant to the sign of the "
                                            "measured quaternion (docs/attitude_law.md)")
    hysteresis_band: float = _field(0.1, "1", "band delta on e0 of the hybrid law, in (0, 1)")
    backward_start: str = _field("hold", "", "first samples of the backward-difference Omega_d: "
                                             "'hold' = dOmega_d = 0 until two differences "
                                             "exist, 'zero_prev' = from a zero previous Omega_d "
                                             "at the first difference")

    def __post_init__(self):
        c = "ControllerConfig"
        raw = _validate(self, dict(rate_hz=V.positive, filter_wn=V.positive,
                                   filter_zeta=V.positive, exact_floor=V.positive,
                                   hysteresis_band=V.real))
        object.__setattr__(self, "omega_d", V.choice(c, "omega_d", self.omega_d, OMEGA_D_MODES))
        object.__setattr__(self, "attitude_law",
                           V.choice(c, "attitude_law", self.attitude_law, ATTITUDE_LAWS))
        object.__setattr__(self, "backward_start",
                           V.choice(c, "backward_start", self.backward_start, BACKWARD_STARTS))
        V.finite_result(c, f"rate_hz = {V.show(raw['rate_hz'])}: the period h = 1/rate_hz",
                        1 / self.rate_hz)
        # each value in its own range first, then the rules that combine them
        plausible.check_rate(c, "rate_hz", self.rate_hz, raw["rate_hz"])
        plausible.check(c, "filter_wn", self.filter_wn, raw["filter_wn"])
        plausible.check(c, "filter_zeta", self.filter_zeta, raw["filter_zeta"])
        if not self.filter_wn / self.rate_hz <= FILTER_WN_H_MAX:
            V.fail(c, "filter_wn", raw["filter_wn"],
                   f"rad/s must be <= {FILTER_WN_H_MAX} rate_hz = {FILTER_WN_H_MAX * self.rate_hz!r} "
                   f"(rate_hz = {V.show(raw['rate_hz'])}) for the discrete command filter to be "
                   "accurate")
        wn, zeta = self.filter_wn, self.filter_zeta
        V.finite_result(c, f"filter_wn = {V.show(raw['filter_wn'])}: filter_wn^2", wn * wn,
                        nonzero=True)
        V.finite_result(c, f"filter_zeta = {V.show(raw['filter_zeta'])}, filter_wn = "
                           f"{V.show(raw['filter_wn'])}: "
                           "2 filter_zeta filter_wn", 2 * zeta * wn)
        if not plausible.filter_is_stable(wn, zeta, self.h):
            V.fail(c, "filter_zeta", raw["filter_zeta"],
                   f"must satisfy 4 filter_zeta filter_wn h + (filter_wn h)^2 < 4 for the "
                   f"discrete command filter to be stable (filter_wn = {V.show(raw['filter_wn'])}"
                   f" rad/s, h = {self.h!r} s; Jury's test, quadsym.plausible)")
        if not 0.0 < self.hysteresis_band < 1.0:
            V.fail(c, "hysteresis_band", raw["hysteresis_band"],
                   "must be in (0, 1) (the hybrid law's band delta on e0; Mayhew, Sanfelice & "
                   "Teel 2011)")

    @property
    def h(self):
        return 1.0 / self.rate_hz


def _references(owner, name, value):
    """``((t_start, (xd, yd, zd)), ...)`` with strictly increasing starts."""
    if not isinstance(value, (tuple, list)) or len(value) < 1:
        V.fail(owner, name, value, "must be a non-empty tuple of (t_start, (xd, yd, zd))")
    clean, last = [], -math.inf
    for i, entry in enumerate(value):
        if not (isinstance(entry, (tuple, list)) and len(entry) == 2):
            V.fail(owner, f"{name}[{i}]", entry, "must be a pair (t_start, (xd, yd, zd))")
        t0 = V.real(owner, f"{name}[{i}].t_start", entry[0])
        if t0 <= last:
            V.fail(owner, f"{name}[{i}].t_start", entry[0], f"must be > the previous start {last!r}")
        last = t0
        clean.append((t0, V.vector(owner, f"{name}[{i}].position", entry[1])))
    return tuple(clean)


@dataclass(frozen=True)
class Scenario:
    """Section 4: initial state, reference (53), the disturbance of section 4.2, duration.

    ``references`` is a sequence of ``(t_start, (xd, yd, zd))``; the reference holds
    from ``t_start`` (exclusive, except for the first) to the next entry's start, as
    (53) does at t = 20 s.  ``q0`` is normalised if its norm is within
    ``quaternion_tolerance`` of 1 (the paper's 0.8832, 0.3, -0.2, -0.3 has norm
    1.0000211) and rejected otherwise.
    """

    p0: tuple = _field((0.0, 0.0, 0.0), "m", "initial position (NED)")
    v0: tuple = _field((0.0, 0.0, 0.0), "m/s", "initial velocity")
    q0: tuple = _field((0.8832, 0.3, -0.2, -0.3), "1", "initial attitude quaternion, scalar first")
    omega0: tuple = _field((0.0, 0.0, 0.0), "rad/s", "initial body rate")
    references: tuple = _field(((0.0, (2.0, 2.0, -3.0)), (20.0, (3.0, 1.0, 1.0))), "s, m",
                               "reference (53): (t_start, (xd, yd, zd)) entries")
    disturbance: str = _field("none", "", "section 4.2's d(t): none, a torque (N m) or an "
                                          "angular acceleration (rad/s^2)")
    disturbance_amplitude: tuple = _field((0.8, 0.5, 0.2), "N m or rad/s^2", "amplitudes of d(t)")
    disturbance_frequency: tuple = _field((1.5, 2.0, 2.0), "rad/s", "angular frequencies of d(t)")
    quaternion_tolerance: float = _field(1e-3, "1", "largest accepted | |q0| - 1 |")
    duration: float = _field(40.0, "s", "simulated time")

    def __post_init__(self):
        c = "Scenario"
        raw = _validate(self, dict(
            p0=V.vector, v0=V.vector, omega0=V.vector, disturbance_amplitude=V.vector,
            disturbance_frequency=V.vector, quaternion_tolerance=V.positive,
            duration=V.positive, references=_references))
        object.__setattr__(self, "disturbance",
                           V.choice(c, "disturbance", self.disturbance, DISTURBANCE_MODES))
        if not self.quaternion_tolerance < 1:
            V.fail(c, "quaternion_tolerance", raw["quaternion_tolerance"], "must be < 1")
        raw_q = self.q0
        q = V.vector(c, "q0", raw_q, 4, "scalar first")
        with np.errstate(all="ignore"):     # the same rounding as before validation was added
            q = np.array(q)
            n = float(np.linalg.norm(q))
        if not n > 0:
            V.fail(c, "q0", raw_q, "has norm 0; it must be a unit quaternion")
        if not abs(n - 1.0) <= self.quaternion_tolerance:
            V.fail(c, "q0", raw_q, f"has norm {n:.6g}; it must be within quaternion_tolerance = "
                                   f"{V.show(raw['quaternion_tolerance'])} of 1 (it is then "
                                   "normalised)")
        object.__setattr__(self, "q0", tuple(float(x) for x in q / n))
        for i, (_, pos) in enumerate(self.references):
            V.finite_result(c, lambda i=i: f"p0 = {V.show(raw['p0'])}, references[{i}].position "
                                           f"= {V.show(raw['references'][i][1])}: the position "
                                           "error p_d - p0",
                            [a - b for a, b in zip(pos, self.p0)])

    def reference_at(self, t):
        """Desired position (N, 3) at times ``t`` (s): eq. (53) by default.

        Parameters
        ----------
        t : float or array_like
            Time or times (s), N of them.

        Returns
        -------
        numpy.ndarray
            The set-point p_d (N, 3) (m, NED), the entry of ``references`` that holds at
            each time.
        """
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
        """The initial state x(0) = (p0, v0, q0, omega0).

        Returns
        -------
        numpy.ndarray
            The state (13,): position (m), velocity (m/s), unit quaternion, body rate (rad/s).
        """
        return np.concatenate([self.p0, self.v0, self.q0, self.omega0])


@dataclass(frozen=True)
class Params:
    """Everything a run needs: vehicle, gains, controller configuration and scenario.

    Checks across its parts: Remark 2 (K_pz + K_dz < g keeps g - mu_z > 0 in (26)) and
    that the largest thrust (26) can ask for, m sqrt(sum (K_pi + K_di)^2 + ...), is finite.

    Parameters
    ----------
    vehicle : Vehicle, optional
        The quadrotor (mass kg, inertia kg m^2, rotor coefficients); None: the paper's.
    gains : Gains, optional
        The gains of eqs. (16) and (32); None: the paper's.
    config : ControllerConfig, optional
        Controller rate (Hz) and Omega_d mode; None: the defaults.
    scenario : Scenario, optional
        Initial state, reference (53) (m), disturbance and duration (s); None: the paper's.

    Raises
    ------
    ParameterError
        If a part has the wrong class, K_pz + K_dz >= g (Remark 2), or a derived bound
        overflows.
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
                V.fail("Params", name, val, f"must be a quadsym.{cls.__name__} (or None for the "
                                            "paper's values)")
        g, v = self.gains, self.vehicle
        s = g.K_p[2] + g.K_d[2]
        if not s < v.g:
            raise ParameterError(
                f"Params: K_pz + K_dz = {s:.6g} must be < g = {v.g:.6g} (Remark 2): gains.K_p = "
                f"{g.K_p!r}, gains.K_d = {g.K_d!r}, vehicle.g = {v.g!r}")
        bound = [kp + kd for kp, kd in zip(g.K_p, g.K_d)]
        T_max = v.m * math.hypot(bound[0], bound[1], v.g + bound[2])
        V.finite_result("Params", f"gains.K_p = {g.K_p!r}, K_d = {g.K_d!r} with vehicle.m = {v.m!r}: "
                                  "the largest thrust m |(mu_x, mu_y, g - mu_z)| of (26)", T_max)
        floor = self.config.exact_floor
        for name in ("alpha_1", "alpha_2"):
            a = getattr(g, name)
            if a != 1.0:    # the derivative bound of sig_floored: |a - 1| floor^(a - 2)
                V.finite_result("Params", f"config.exact_floor = {floor!r} with gains.{name} = {a!r}: "
                                          f"the derivative bound exact_floor^({name} - 2) of the "
                                          "floored sig^a", _pow(floor, a - 2))

    @classmethod
    def from_toml(cls, path):
        """Read a parameter file (:mod:`quadsym.params_file`).

        Parameters
        ----------
        path : str or os.PathLike
            A TOML file with the tables ``[vehicle]``, ``[gains]``, ``[config]``,
            ``[scenario]`` (SI units; a missing key takes the default).

        Returns
        -------
        Params
            The validated parameters.

        Raises
        ------
        ParameterError
            One line naming the file, the table, the key, the value and the rule.
        """
        from .params_file import load
        return load(path)[0]

    def to_toml(self, path):
        """Write these parameters as a complete, commented TOML file.

        Parameters
        ----------
        path : str or os.PathLike
            The file to write (atomically); :meth:`from_toml` reads it back unchanged.

        Returns
        -------
        pathlib.Path
            The file written.
        """
        from .params_file import write
        return write(self, path)

    def gains_for(self, controller):
        """The finite-time gains (``"ft"``) or the PD baseline of Remark 3 (``"pd"``).

        Parameters
        ----------
        controller : str
            One of :data:`CONTROLLERS`: ``"ft"`` (eqs. 16, 32) or ``"pd"`` (Remark 3).

        Returns
        -------
        Gains
            ``self.gains`` for ``"ft"``; for ``"pd"`` the same K_p, K_d (m/s^2), beta_1,
            beta_2 and psi_d (rad) with the PD exponents.

        Raises
        ------
        ParameterError
            If ``controller`` is unknown, or is ``"ft"`` while the gains are the PD's.
        """
        if not (isinstance(controller, str) and controller in CONTROLLERS):
            raise ParameterError(f"controller = {V.show(controller)} must be one of {CONTROLLERS}")
        if controller == "ft":
            if self.gains.is_pd:
                raise ParameterError("Params.gains are the PD exponents; controller='ft' needs "
                                     "alpha_1 < 1 and r < 0")
            return self.gains
        g = self.gains
        return Gains.pd(K_p=g.K_p, K_d=g.K_d, beta_1=g.beta_1, beta_2=g.beta_2, psi_d=g.psi_d)


__all__ = [
    "ParameterError", "Vehicle", "Gains", "ControllerConfig", "Scenario", "Params",
    "CONTROLLERS", "DEFAULT_CONTROLLER", "OMEGA_D_MODES", "ATTITUDE_LAWS", "DISTURBANCE_MODES",
    "ROTOR_LIMITS", "BACKWARD_STARTS",
    "FILTER_WN_H_MAX", "describe",
]
