"""The structure of a loop: every setting that changes the compiled code, as one object.

The numeric parameters of a run (masses, gains, rate, rotor geometry, motor time
constant) travel in the theta vectors (:mod:`quadsym.theta`); one compiled controller or
closed loop serves all of them.  What changes the expression itself -- the exponents of
(16) and (32), the Omega_d mode, the attitude law and its band, clipped or ideal rotors,
the backward-difference start, the plant integrator and its substeps, whether the
disturbance and the motor lag are in the plant -- is one :class:`LoopStructure`, built
from a :class:`quadsym.Params` by :meth:`LoopStructure.of` and taken whole by every
builder (:func:`quadsym.controller.controller_function`,
:func:`quadsym.horizon.closed_loop_step`, the horizon's cache key and build job, the
campaign's loop spec, the flip harness, the C export).  Its defaults are the fields'
homes in :mod:`quadsym.params`.
"""
from dataclasses import asdict, dataclass, fields, replace

from . import validation as V
from .params import (ATTITUDE_LAWS, BACKWARD_STARTS, DEFAULT_CONTROLLER, OMEGA_D_MODES,
                     ROTOR_LIMITS, ControllerConfig, NO_DISTURBANCE, ParameterError, Vehicle)

#: Sign patterns s_k of the measured quaternion fed to the controller (q and -q are one
#: attitude, so an estimator may output either), by name: the one list that the campaign's
#: ``--flip`` (quadsym.campaign.spec.FLIPS) and the flip study
#: (analysis/attitude_law_flips.PATTERNS) take theirs from, so one name means one pattern.
SIGN_PATTERNS = {
    "none": "as measured (s = +1)",
    "alternate": "-q on odd samples, (-1)^k (the worst case flight-stack tests use)",
    "reset": "-q from one random time t_flip of the flight on (one estimator reset)",
    "resets": "the sign toggled at several random times of a flight (repeated resets)",
    "random": "an independent fair sign at every sample",
    "canonical": "the representative with q0 >= 0 (+1 at q0 = 0), as many estimators output",
}

#: The plant integrators: RK4 over each period (the default) or CVODES
#: (:mod:`quadsym.integrators`).
INTEGRATORS = ("rk4", "cvodes")


@dataclass(frozen=True)
class LoopStructure:
    """The structural settings of a controller and of its closed loop (hashable).

    Parameters
    ----------
    exponents : tuple of float
        ``(alpha_1, alpha_2, r_2, r_3)`` of (16) and (32) (dimensionless; all 1 for the PD
        of Remark 3), from :meth:`quadsym.Gains.exponents`.
    omega_d : str
        How the controller obtains Omega_d (:data:`quadsym.params.OMEGA_D_MODES`).
    exact_floor : float
        Floor on ``abs(x)`` inside sig^a where its derivative is taken (m, m/s; modes exact, plant).
    attitude_law : str
        Quaternion error fed to (32) (:data:`quadsym.params.ATTITUDE_LAWS`).
    hysteresis_band : float
        Band delta on e0 of the hybrid law, in (0, 1).
    rotor_limits : str
        ``"clipped"`` or ``"ideal"`` rotors (:data:`quadsym.params.ROTOR_LIMITS`).
    backward_start : str
        First samples of the backward-difference Omega_d
        (:data:`quadsym.params.BACKWARD_STARTS`).
    integrator : str
        Plant integrator over a period, ``"rk4"`` or ``"cvodes"`` (closed loops only).
    substeps : int
        RK4 steps per controller period, >= 1 (closed loops only).
    disturbance : bool
        Section 4.2's d(t) is in the plant's expression (closed loops only).
    motor_lag : bool
        The first-order motor lag of ``Vehicle.motor_tau`` is in the plant: 4 more states
        (closed loops only; rk4).

    Raises
    ------
    quadsym.params.ParameterError
        A field breaks its rule (the message names it).
    """

    exponents: tuple
    omega_d: str = ControllerConfig.omega_d
    exact_floor: float = ControllerConfig.exact_floor
    attitude_law: str = ControllerConfig.attitude_law
    hysteresis_band: float = ControllerConfig.hysteresis_band
    rotor_limits: str = Vehicle.rotor_limits
    backward_start: str = ControllerConfig.backward_start
    integrator: str = INTEGRATORS[0]
    substeps: int = 1
    disturbance: bool = True
    motor_lag: bool = False

    def __post_init__(self):
        c = "LoopStructure"
        ex = tuple(float(e) for e in self.exponents)
        if len(ex) != 4:
            V.fail(c, "exponents", self.exponents, "must be 4 numbers (alpha_1, alpha_2, r_2, r_3)")
        object.__setattr__(self, "exponents", ex)
        for name, choices in (("omega_d", OMEGA_D_MODES), ("attitude_law", ATTITUDE_LAWS),
                              ("rotor_limits", ROTOR_LIMITS), ("backward_start", BACKWARD_STARTS),
                              ("integrator", INTEGRATORS)):
            object.__setattr__(self, name, V.choice(c, name, getattr(self, name), choices))
        object.__setattr__(self, "exact_floor", float(self.exact_floor))
        object.__setattr__(self, "hysteresis_band", float(self.hysteresis_band))
        if not (isinstance(self.substeps, int) and not isinstance(self.substeps, bool)
                and self.substeps >= 1):
            V.fail(c, "substeps", self.substeps, "must be an integer >= 1")
        for name in ("disturbance", "motor_lag"):
            if not isinstance(getattr(self, name), bool):
                V.fail(c, name, getattr(self, name), "must be True or False")
        if self.motor_lag and self.integrator != "rk4":
            raise ParameterError(f"LoopStructure.integrator = {self.integrator!r}: the motor "
                                 "lag (motor_lag = True) is flown with 'rk4' only")

    @classmethod
    def of(cls, params, controller=DEFAULT_CONTROLLER, **overrides):
        """The structure a run of ``params`` flies with ``controller``.

        Parameters
        ----------
        params : quadsym.Params
            Gains (their exponents), configuration, vehicle (rotor limits, motor lag) and
            scenario (disturbance or not).
        controller : str
            ``"ft"`` or ``"pd"`` (:meth:`quadsym.Params.gains_for`).
        **overrides : dict
            Fields to set otherwise (e.g. ``integrator="cvodes"``, ``omega_d="exact"``).

        Returns
        -------
        LoopStructure
            The structure.
        """
        cfg, veh = params.config, params.vehicle
        base = cls(exponents=params.gains_for(controller).exponents(), omega_d=cfg.omega_d,
                   exact_floor=cfg.exact_floor, attitude_law=cfg.attitude_law,
                   hysteresis_band=cfg.hysteresis_band, rotor_limits=veh.rotor_limits,
                   backward_start=cfg.backward_start,
                   disturbance=params.scenario.disturbance != NO_DISTURBANCE,
                   motor_lag=veh.motor_tau > 0)
        return replace(base, **overrides) if overrides else base

    def controller(self):
        """The same structure with the plant-only fields at their defaults: what shapes the
        controller alone (the cache key of :func:`quadsym.controller.controller_function`).

        Returns
        -------
        LoopStructure
            The controller's part.
        """
        return replace(self, **{f.name: f.default for f in fields(self) if f.name in PLANT_FIELDS})

    def to_dict(self):
        """The fields as JSON data (a cache key, a build job's arguments).

        Returns
        -------
        dict
            ``{field: value}`` with the exponents as a list.
        """
        d = asdict(self)
        d["exponents"] = list(self.exponents)
        return d


#: The fields that shape only the plant side of a closed loop.
PLANT_FIELDS = ("integrator", "substeps", "disturbance", "motor_lag")


def as_structure(value):
    """A :class:`LoopStructure` from itself or from its :meth:`LoopStructure.to_dict`.

    Parameters
    ----------
    value : LoopStructure or dict
        The structure, or its fields (a build job read back from JSON).

    Returns
    -------
    LoopStructure
        The structure.

    Raises
    ------
    quadsym.params.ParameterError
        ``value`` is neither.
    """
    if isinstance(value, LoopStructure):
        return value
    if isinstance(value, dict):
        return LoopStructure(**value)
    raise ParameterError(f"structure = {V.show(value)} must be a quadsym.LoopStructure")


#: The modules whose code shapes a compiled loop: their source is part of the cache key of
#: the closed loop (:mod:`quadsym.horizon`) and of the campaign's kernels, so an edit of any
#: of them rebuilds, and an edit elsewhere (a report, simulate()) does not.
#: tests/test_native_cache.py checks that building the loop loads no other quadsym module.
#: Named here, not imported: :func:`quadsym.toolchain.source_version` locates their files, so a
#: cached object is loaded without importing its builders (nor CasADi).
BUILDER_MODULES = ("quadsym.layout", "quadsym.errors", "quadsym.params", "quadsym.plausible",
                   "quadsym.theta",
                   "quadsym.validation", "quadsym.lazy",
                   "quadsym.structure",
                   "quadsym.powers", "quadsym.quaternion", "quadsym.model",
                   "quadsym.position_control", "quadsym.desired_attitude",
                   "quadsym.attitude_control", "quadsym.attitude_law", "quadsym.omega_d",
                   "quadsym.controller", "quadsym.integrators", "quadsym.closed_loop",
                   "quadsym.horizon", "quadsym.toolchain", "quadsym.native", "quadsym.native_function",
                   "quadsym.native_loop")


__all__ = ["BUILDER_MODULES", "LoopStructure", "PLANT_FIELDS", "as_structure"]
