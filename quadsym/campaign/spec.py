"""A campaign's definition: the uncertainty and fault knobs, the criteria runs are judged
by, and :class:`CampaignSpec` (N, seed, horizon, knobs, controllers, kernel).

Every knob is 0 by default (the paper's section 4 scenario); see :data:`KNOBS` for units
and what each one draws.
"""
import math
from dataclasses import asdict, dataclass, field, replace

from ..defaults import MAX_SAMPLES, SEED, STUDY_DURATION_S
from ..errors import QuadsymError
from ..lazy import lazy_module
from ..params import (ATTITUDE_LAWS, CONTROLLERS, DISTURBANCE_MODES, OMEGA_D_MODES, ControllerConfig,
                      Gains, ParameterError, Params, Scenario, Vehicle)
from ..settings import breaking, setting
from ..structure import SIGN_PATTERNS, LoopStructure

np = lazy_module("numpy", __name__)

#: Kernels: ``scalar`` is CasADi's generated C (a ``map`` of a ``mapaccum``, compiled as
#: the simulator is); ``avx2`` / ``avx512`` are this module's SIMD kernel for x86-64-v3
#: (4 runs per instruction) / x86-64-v4 (8); ``auto`` picks the widest this machine has.
KERNELS = ("auto", "avx512", "avx2", "scalar")

#: The sign patterns of the measured quaternion a campaign flies (``--flip``), named and
#: described in :data:`quadsym.structure.SIGN_PATTERNS`.
FLIPS = tuple(k for k in SIGN_PATTERNS if k in ("none", "alternate", "reset", "canonical"))

#: Runs per native call, and samples per native call, of a campaign loop (its defaults'
#: one home: :class:`CampaignSpec` and :class:`quadsym.campaign.loop_spec.LoopSpec`).
BATCH = 16
SEGMENT = 1000


#: name -> (unit, upper bound (exclusive if the name is in OPEN_BOUND_KNOBS), meaning).  Every knob is
#: 0 by default (the paper's scenario); u ~ U(-1, 1) and v ~ U(0, 1) are per-run draws.
KNOBS = {
    "mass": ("relative", 1.0, "true m = m (1 + s u)"),
    "inertia": ("relative", 1.0, "each principal moment Jii (1 + s u_i), independently"),
    "b": ("relative", 1.0, "true rotor lift coefficient b (1 + s u)"),
    "kappa": ("relative", 1.0, "true rotor drag coefficient kappa (1 + s u)"),
    "attitude": ("deg", 180.0, "q0 = r (x) q0_paper, r uniform over rotations of angle <= s, "
                 "sign of q0 random when s > 0 (s = 180: uniform over all attitudes)"),
    "position": ("m", math.inf, "p0 = p0_paper + s u (per axis)"),
    "velocity": ("m/s", math.inf, "v0 = s u (per axis)"),
    "target": ("m", math.inf, "set-point p_d = (2, 2, -3) + s u (per axis)"),
    "dist_amp": ("relative", 1.0, "disturbance amplitudes A_i (1 + s u_i) (needs --disturbance)"),
    "dist_freq": ("relative", 1.0, "disturbance frequencies w_i (1 + s u_i) (needs --disturbance)"),
    "motor_lag": ("s", math.inf, "first-order motor time constant tau_m = Vehicle.motor_tau + s v"),
    "loe": ("fraction", 1.0, "one rotor (uniform among 4) loses s v of its effectiveness"),
    "omega_max": ("relative", 1.0, "true top rotor speed omega_max (1 - s v)"),
    "omega_min": ("rad/s", math.inf, "true idle rotor speed s v (>= the nominal omega_min)"),
    "noise_pos": ("m", math.inf, "position noise, standard deviation s v"),
    "noise_vel": ("m/s", math.inf, "velocity noise, standard deviation s v"),
    "noise_att": ("rad", math.inf, "attitude noise (small rotation per axis), std s v"),
    "noise_rate": ("rad/s", math.inf, "body-rate noise, standard deviation s v"),
    "delay": ("probability", 1.0, "one-sample actuation delay with probability s"),
}
#: The knobs whose upper bound is exclusive (a relative spread of 1 would reach 0).
OPEN_BOUND_KNOBS = {"mass", "inertia", "b", "kappa", "dist_amp", "dist_freq", "omega_max"}


class CampaignError(QuadsymError, ValueError):
    """Bad campaign input (the command exits with code 2 before any work)."""


def parse_knobs(items):
    """``["mass=0.1", "attitude=180,loe=0.5"]`` -> {"mass": 0.1, ...}; checks names and ranges.

    Parameters
    ----------
    items : iterable of str, optional
        ``NAME=VALUE`` items, each possibly comma-separated; values in the knob's unit
        (:data:`KNOBS`).  None: no knobs.

    Returns
    -------
    dict of str to float
        Knob name -> value.

    Raises
    ------
    CampaignError
        An item is not ``NAME=VALUE``, a value is not a number, or :func:`check_knobs`
        rejects a knob.
    """
    out = {}
    for item in items or ():
        for part in str(item).split(","):
            part = part.strip()
            if not part:
                continue
            name, sep, val = part.partition("=")
            name = name.strip()
            if not sep:
                raise CampaignError(f"knob {part!r} must be NAME=VALUE")
            try:
                out[name] = float(val)
            except ValueError:
                raise CampaignError(f"knob {name} = {val!r} is not a number") from None
    check_knobs(out)
    return out


def check_knobs(knobs):
    """Check knob names and values against :data:`KNOBS`.

    Parameters
    ----------
    knobs : dict of str to float
        Knob name -> spread or fault maximum, in the knob's unit (relative, deg, m, m/s,
        s, fraction, rad/s, rad or probability; :data:`KNOBS`).

    Raises
    ------
    CampaignError
        An unknown name, or a value that is not finite, negative or above the knob's
        bound.
    """
    for name, s in knobs.items():
        if name not in KNOBS:
            raise CampaignError(f"unknown knob {name!r}; known: {', '.join(KNOBS)}")
        unit, hi, _ = KNOBS[name]
        if not math.isfinite(s):
            raise CampaignError(f"knob {name} = {s!r} must be finite")
        if s < 0:
            raise CampaignError(f"knob {name} = {s!r} must be >= 0 (a spread or a maximum)")
        if (name in OPEN_BOUND_KNOBS and s >= hi) or s > hi:
            rel = "<" if name in OPEN_BOUND_KNOBS else "<="
            raise CampaignError(f"knob {name} = {s!r} must be {rel} {hi:g} ({unit})")


@dataclass(frozen=True)
class Criteria:
    """How runs are judged (see the module docstring).

    Parameters
    ----------
    band : float
        Convergence band on each axis error (m).
    hold : float
        A converged run stays in the band for at least this long at the end (s).
    div_pos : float
        ``|p - p_d|_inf`` beyond this (m) is "diverged".
    div_rate : float
        ``|Omega|_inf`` beyond this (rad/s) is "diverged".
    sat_frac : float
        Fraction of samples with a clipped rotor command that makes a run "saturated".
    window : float
        The last ``window`` seconds give the residual error band and the final-attitude check.
    """

    band: float = setting(0.05, "convergence band on each axis error", "m", "> 0")
    hold: float = setting(2.0, "time in the band at the end", "s", "> 0")
    div_pos: float = setting(50.0, "|p - p_d|_inf beyond this is 'diverged'", "m", "> 0", cli=False)
    div_rate: float = setting(100.0, "|Omega|_inf beyond this is 'diverged'", "rad/s", "> 0",
                              cli=False)
    sat_frac: float = setting(0.5, "fraction of samples with a clipped rotor for 'saturated'",
                              rule="> 0", cli=False)
    window: float = setting(5.0, "residual error band: max error over the last window", "s",
                            "> 0", cli=False)

    def __post_init__(self):
        bad = breaking(self)
        if bad is not None:
            name, value, what = bad
            raise CampaignError(f"Criteria.{name} = {value!r} must be {what}")
        if self.sat_frac > 1:
            raise CampaignError(f"Criteria.sat_frac = {self.sat_frac!r} must be <= 1")


@dataclass(frozen=True)
class CampaignSpec:
    """A campaign: N draws flown by each controller in ``controllers``.

    Parameters
    ----------
    n : int
        Number of draws (>= 1); each is flown by every controller (paired).
    seed : int
        Seed (>= 0); draw i comes from ``SeedSequence([seed, i])``.
    duration : float
        Seconds per run.
    rate_hz : float
        Controller rate (Hz); the plant is integrated over each period (RK4, ZOH).
    knobs : dict or tuple of (name, value)
        Spreads and fault maxima, see :data:`KNOBS`; all 0 is the paper's scenario.
    disturbance : "none", "torque" or "accel"
        Section 4.2's d(t) in the plant (as in :func:`quadsym.simulate`).
    omega_d : str
        How the controller obtains Omega_d (:data:`quadsym.params.OMEGA_D_MODES`).
    controllers : tuple of "ft", "pd"
        The controllers that fly every draw.
    criteria : Criteria
        Convergence band, hold, divergence bounds, saturation fraction, residual window.
    batch : int
        Runs per native call.
    segment : int
        Samples per native call.
    kernel : "auto", "avx512", "avx2" or "scalar"
        The compiled loop (:data:`KERNELS`, :mod:`quadsym.campaign.kernel`).
    attitude_law : str
        The controller's attitude law (:data:`quadsym.params.ATTITUDE_LAWS`:
        ``"paper"``, (29) + (32) as printed, or the sign-invariant ``"hybrid"``).
    flip : "none", "alternate", "reset" or "canonical"
        Sign pattern of the measured quaternion fed to the controller
        (:data:`FLIPS`): as measured, -q on odd samples, -q from a
        per-run time t_flip ~ U(0, duration) on (draw ``t_flip``), or the q0 >= 0
        representative.
    gains : quadsym.Gains, optional
        The finite-time gains of (16) and (32) the controllers fly: ``"ft"`` flies them,
        ``"pd"`` the PD of Remark 3 with the same K_p, K_d, beta_1, beta_2 and psi_d
        (:meth:`quadsym.Params.gains_for`).  They enter each controller's theta_c
        (:func:`quadsym.theta.controller_theta`); their exponents are structural (the
        compiled loop).  None (default): the paper's section 4 gains, ``Gains()``.
    vehicle : quadsym.Vehicle, optional
        The nominal vehicle the knobs perturb and the controllers are tuned for (mass kg,
        inertia kg m^2, rotor coefficients and limits); None (default): the paper's.
    """

    n: int = setting(100, "number of draws, each flown by every controller", rule="integer >= 1",
                     flag="--n", short="-n", required=True)
    seed: int = setting(SEED, "draw i comes from SeedSequence([seed, i])", rule="integer >= 0")
    duration: float = setting(STUDY_DURATION_S, "flight time per run", "s", "> 0")
    rate_hz: float = setting(ControllerConfig.rate_hz, "controller rate", "Hz", "> 0",
                             cli=False)      # the typed --rate of the parameter flags
    knobs: tuple = ()               # ((name, value), ...); see KNOBS
    disturbance: str = setting(Scenario.disturbance, "section 4.2's d(t) in the plant",
                               choices=DISTURBANCE_MODES)
    omega_d: str = setting(ControllerConfig.omega_d, "how the controller obtains Omega_d",
                           choices=OMEGA_D_MODES, cli=False)   # the typed --omega-d
    controllers: tuple = CONTROLLERS
    criteria: Criteria = field(default_factory=Criteria)
    batch: int = setting(BATCH, "runs per native call", rule="integer >= 1")
    segment: int = setting(SEGMENT, "samples per native call", rule="integer >= 1", cli=False)
    kernel: str = setting(KERNELS[0], "compiled loop: SIMD over runs (avx512/avx2) or CasADi's "
                          "scalar C", choices=KERNELS)
    attitude_law: str = setting(ControllerConfig.attitude_law, "quaternion error fed to (32)",
                                choices=ATTITUDE_LAWS, cli=False)   # the typed --attitude-law
    flip: str = setting(FLIPS[0], "sign of the measured quaternion fed to the controller: as "
                        "measured, -q on odd samples, -q from a random time t_flip ~ U(0, "
                        "duration) on, or the q0 >= 0 representative", choices=FLIPS)
    gains: Gains = None             # None: Gains(), the paper's; "pd" flies Params.gains_for("pd")
    vehicle: Vehicle = None         # None: Vehicle(), the paper's

    def __post_init__(self):
        if self.vehicle is None:
            object.__setattr__(self, "vehicle", Vehicle())
        elif not isinstance(self.vehicle, Vehicle):
            raise CampaignError(f"vehicle = {self.vehicle!r} must be a quadsym.Vehicle (or None for "
                                "the paper's)")
        if self.gains is None:
            object.__setattr__(self, "gains", Gains())
        elif not isinstance(self.gains, Gains):
            raise CampaignError(f"gains = {self.gains!r} must be a quadsym.Gains (or None for the "
                                "paper's section 4 gains)")
        if isinstance(self.knobs, dict):
            object.__setattr__(self, "knobs", tuple(sorted(self.knobs.items())))
        check_knobs(dict(self.knobs))
        bad = breaking(self)              # the fields' rules and choices (their one home)
        if bad is not None:
            name, value, what = bad
            raise CampaignError(f"{'N' if name == 'n' else name} = {value!r} must be {what}")
        if not self.controllers or any(c not in CONTROLLERS for c in self.controllers):
            raise CampaignError(f"controllers = {self.controllers!r} must be from {CONTROLLERS}")
        samples = self.duration * self.rate_hz
        if not (math.isfinite(samples) and int(round(samples)) <= MAX_SAMPLES):
            raise CampaignError(f"duration * rate = {samples:.6g} samples per run must be <= "
                                f"{MAX_SAMPLES:,} (as quadsym.simulate; a run would not end)")
        if self.n_samples < 1:
            raise CampaignError(f"duration * rate = {samples!r} must be >= 1 sample")
        if self.criteria.hold >= self.duration:
            raise CampaignError(f"hold = {self.criteria.hold!r} s must be < duration = {self.duration!r} s")
        d = dict(self.knobs)
        if self.disturbance == "none" and (d.get("dist_amp", 0) or d.get("dist_freq", 0)):
            raise CampaignError("knobs dist_amp/dist_freq need --disturbance torque or accel")
        try:
            p = self.params()   # the controller's configuration is valid (Remark 2 on the gains)
            for c in self.controllers:
                p.gains_for(c)
        except ParameterError as exc:
            raise CampaignError(f"gains: {exc}") from None

    @property
    def n_samples(self):
        return int(round(self.duration * self.rate_hz))

    @property
    def h(self):
        return 1.0 / self.rate_hz

    def knob(self, name):
        """The value of knob ``name`` (0.0 when not given).

        Parameters
        ----------
        name : str
            A knob of :data:`KNOBS`.

        Returns
        -------
        float
            Its spread or maximum, in the knob's unit (:data:`KNOBS`).
        """
        return dict(self.knobs).get(name, 0.0)

    def params(self):
        """The nominal :class:`quadsym.Params`: the gains, rate, Omega_d mode and attitude law of this campaign.

        Returns
        -------
        quadsym.Params
            The default parameters with this campaign's gains and vehicle, and its
            ``rate_hz`` (Hz), ``omega_d`` and ``attitude_law`` in ``config``.
        """
        p = Params(gains=self.gains, vehicle=self.vehicle)
        return replace(p, config=replace(p.config, rate_hz=float(self.rate_hz), omega_d=self.omega_d,
                                         attitude_law=self.attitude_law))

    def theta_c(self, controller):
        """The run-time controller parameters ``controller`` flies in every run
        (:data:`quadsym.theta.CONTROLLER_THETA_NAMES`): the nominal vehicle, its gains
        (``gains``, or Remark 3's PD of them) and the configuration.

        Parameters
        ----------
        controller : "ft" or "pd"
            The controller.

        Returns
        -------
        numpy.ndarray, shape (len(CONTROLLER_THETA_NAMES),)
            theta_c, each entry in its SI unit (kg, m/s^2, kg m^2, rad/s, s, ...).
        """
        from ..theta import controller_theta
        p = self.params()
        return controller_theta(p.vehicle, p.gains_for(controller), p.config)

    def loop_spec(self, controller, draws=None):
        """The loop structure for ``controller``; noise and lag terms are built in when a
        knob asks for them or (constructed ``draws``) a draw has them.

        Parameters
        ----------
        controller : "ft" or "pd"
            The controller (its exponents are structural).
        draws : dict, optional
            Constructed draws (arrays keyed by draw name); a nonzero noise or ``tau_m``
            draw builds that term in.

        Returns
        -------
        quadsym.campaign.loop_spec.LoopSpec
            The loop structure, with the kernel resolved.
        """
        from . import kernel
        from .loop_spec import LoopSpec
        p = self.params()
        k = self.knob
        noise = ("noise_pos", "noise_vel", "noise_att", "noise_rate")
        drawn = lambda n: _drawn(draws, n)  # noqa: E731
        structure = LoopStructure.of(p, controller, disturbance=self.disturbance != "none",
                                     motor_lag=False)
        return LoopSpec(
            structure, with_noise=any(k(n) > 0 or drawn(n) for n in noise),
            with_lag=k("motor_lag") > 0 or p.vehicle.motor_tau > 0 or drawn("tau_m"),
            flip=self.flip, segment=min(self.segment, self.n_samples), batch=self.batch,
            kernel=kernel.resolve_kernel(self.kernel), fixed=self.fixed_entries(controller, draws))

    def fixed_entries(self, controller, draws=None):
        """The loop inputs that every run of this campaign has at exactly 0.0 or 1.0
        (:attr:`quadsym.campaign.loop_spec.LoopSpec.fixed`): theta_c's zeros and ones (it is
        the same for every run), the products of inertia and their inverse's when the
        vehicle's are zero (no knob or draw sets them), the arm of the frame, and the
        rotors' effectiveness when no knob or constructed draw takes any away.

        Parameters
        ----------
        controller : "ft" or "pd"
            The controller.
        draws : dict, optional
            Constructed draws (arrays keyed by draw name); a nonzero ``loe`` draw keeps the
            effectiveness free.

        Returns
        -------
        tuple of (str, str, float)
            ``(input, name, value)`` entries, input ``"run"`` or ``"theta_c"``.
        """
        from ..theta import CONTROLLER_THETA_NAMES
        fixed = [("theta_c", n, float(v)) for n, v in zip(CONTROLLER_THETA_NAMES, self.theta_c(controller))
                 if v in (0.0, 1.0)]
        J = np.array(self.vehicle.J, dtype=float)
        if not (J[0, 1] or J[0, 2] or J[1, 2]):
            fixed += [("run", n, 0.0) for n in ("Jxy", "Jxz", "Jyz", "Jixy", "Jixz", "Jiyz")]
        fixed += [("run", n, float(v)) for n, v in zip(("arm_cos", "arm_sin"), self.vehicle.arm)
                  if v in (0.0, 1.0)]
        if self.knob("loe") == 0 and not _drawn(draws, "loe"):
            fixed += [("run", f"eff_{i}", 1.0) for i in range(1, 5)]
        return tuple(fixed)



def _drawn(draws, name):
    """True when constructed ``draws`` (None: sampled) have a nonzero ``name``."""
    return draws is not None and bool(np.any(np.asarray(draws[name]) != 0))


def spec_json(spec):
    """``spec`` as a JSON-ready dict (knobs as a mapping, plus ``n_samples``).

    Parameters
    ----------
    spec : CampaignSpec
        The campaign.

    Returns
    -------
    dict
        Its fields (duration in s, rate_hz in Hz, criteria in m, s, rad/s), ``knobs`` a
        dict, ``controllers`` a list, and ``n_samples``; ``vehicle`` only when it is not
        the paper's.
    """
    d = asdict(spec)
    if spec.vehicle == Vehicle():
        del d["vehicle"]        # the paper's: today's summaries unchanged (theta_c lists it)
    d["knobs"] = dict(spec.knobs)
    d["controllers"] = list(spec.controllers)
    d["n_samples"] = spec.n_samples
    return d


def theta_c_json(spec):
    """Each controller's theta_c (:meth:`CampaignSpec.theta_c`) as {controller: {name: value}}.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign.

    Returns
    -------
    dict of str to dict of str to float
        Controller -> parameter name -> value (SI units, CONTROLLER_THETA_NAMES).
    """
    from ..theta import CONTROLLER_THETA_NAMES
    return {c: dict(zip(CONTROLLER_THETA_NAMES, map(float, spec.theta_c(c)))) for c in spec.controllers}
