"""Physical plausibility ranges of the run-time controller parameters, and of its memory.

One home for two checks that must agree: Python's validation of the parameter
dataclasses (:mod:`quadsym.params`) and the parameter check of the exported C controller
(``<prefix>_ctrl_params_in_range``, generated from :data:`RANGES` and :data:`RULES` by
``quadsym export-c``).  A value outside its range is not a vehicle or a gain anyone
flies: a 2.56e280 damping ratio or a 1e-157 rad/s rotor limit is a corrupted parameter
write, and accepting it would let one step drive the controller's memory to 1e279 and
latch every later step off (docs/codegen.md, "Recovery").  The ranges are wide on
purpose: from a 1 g micro quadrotor to a 1 t heavy-lift multirotor, 1 Hz to 1 MHz
control rates.

:data:`MEMORY_BOUNDS` are the bounds every memory value of a correct step stays within
(unit quaternions, a flag, rates below 8/h); the exported C step re-initialises a memory
that leaves them instead of carrying it on.
"""
import math
from dataclasses import dataclass

from . import validation as V


@dataclass(frozen=True)
class Range:
    """``lo <= value <= hi`` (``<`` at an open end), in ``unit``.

    Parameters
    ----------
    lo, hi : float
        The ends (in ``unit``).
    unit : str
        The unit, for messages.
    open_lo, open_hi : bool
        Whether an end is excluded.
    """

    lo: float
    hi: float
    unit: str
    open_lo: bool = False
    open_hi: bool = False

    def holds(self, value):
        """Whether ``value`` is in the range.

        Parameters
        ----------
        value : float
            The value (in ``unit``).

        Returns
        -------
        bool
            True inside the range.
        """
        return ((value > self.lo) if self.open_lo else (value >= self.lo)) and \
               ((value < self.hi) if self.open_hi else (value <= self.hi))

    def text(self):
        """The range in interval notation, e.g. ``"[0.001, 1000]"``.

        Returns
        -------
        str
            ``lo`` and ``hi`` (in ``unit``, ``%.6g``) between ``[``/``(`` and ``]``/``)``
            (a parenthesis at an open end).
        """
        return (f"{'(' if self.open_lo else '['}{self.lo:.6g}, {self.hi:.6g}"
                f"{')' if self.open_hi else ']'}")


_INERTIA, _PRODUCT = Range(1e-9, 1e4, "kg m^2"), Range(-1e4, 1e4, "kg m^2")
_GAIN, _ATT = Range(1e-6, 1e3, "m/s^2"), Range(1e-6, 1e4, "1/s for r = 0")

#: Controller theta name (quadsym.theta.CONTROLLER_THETA_NAMES) -> its plausible range.
RANGES = {
    "m": Range(1e-3, 1e3, "kg"),
    "g": Range(0.1, 100.0, "m/s^2"),
    "Jxx": _INERTIA, "Jxy": _PRODUCT, "Jxz": _PRODUCT,
    "Jyy": _INERTIA, "Jyz": _PRODUCT, "Jzz": _INERTIA,
    "b": Range(1e-12, 1.0, "N/(rad/s)^2"),
    "kappa": Range(1e-14, 1.0, "N m/(rad/s)^2"),
    "d": Range(1e-3, 10.0, "m"),
    "omega_min": Range(0.0, 1e5, "rad/s"),
    "omega_max": Range(1.0, 1e5, "rad/s"),
    "K_px": _GAIN, "K_py": _GAIN, "K_pz": _GAIN,
    "K_dx": _GAIN, "K_dy": _GAIN, "K_dz": _GAIN,
    "beta_1": _ATT, "beta_2": _ATT,
    "psi_d": Range(-math.pi / 2, math.pi / 2, "rad", open_lo=True, open_hi=True),
    "h": Range(1e-6, 1.0, "s"),
    "filter_wn": Range(1e-3, 1e5, "rad/s"),
    "filter_zeta": Range(1e-3, 100.0, "1"),
    "arm_cos": Range(-1.0, 1.0, "1"),
    "arm_sin": Range(-1.0, 1.0, "1"),
}

#: Tolerance on arm_cos^2 + arm_sin^2 = 1 (the arm direction is a unit vector).
ARM_NORM_TOLERANCE = 1e-6

#: Rules across parameters, as (C expression, what it says).  The C expressions use
#: ``p->name``, ``a`` = filter_wn h, ``arm2`` = arm_cos^2 + arm_sin^2, ``det`` = det J, and
#: ``{zero}``, ``{one}``, ``{four}``, ``{wn_h_max}``, ``{arm_tol}`` for literals of the
#: export's precision.  Python enforces each where the fields meet (Vehicle,
#: ControllerConfig, Params; the arm comes from quadsym.params.FRAME_ARM).
RULES = (
    ("!signbit(p->omega_min)", "omega_min is not -0 (the safe output would be -0)"),
    ("p->omega_min < p->omega_max", "omega_min < omega_max"),
    ("p->K_pz + p->K_dz < p->g", "K_pz + K_dz < g (Remark 2)"),
    ("a <= {wn_h_max}", "filter_wn h <= 0.2 (the discrete command filter is accurate)"),
    ("{four} * p->filter_zeta * a + a * a < {four}",
     "4 filter_zeta filter_wn h + (filter_wn h)^2 < 4 (the discrete command filter is "
     "stable, Jury's test)"),
    ("arm2 >= {one} - {arm_tol} && arm2 <= {one} + {arm_tol}",
     "arm_cos^2 + arm_sin^2 = 1 (to 1e-6)"),
    ("p->Jxx > {zero} && p->Jxx * p->Jyy - p->Jxy * p->Jxy > {zero} && det > {zero}",
     "J positive definite (leading minors > 0)"),
)

#: Memory name (quadsym.layout.MEM_NAMES) prefix -> the bound of ``abs(value)``: ("abs", B)
#: for ``abs(value) <= B``, ("per_h", B) for ``abs(value) <= B / h``.  init is the sample flag 0, 1, 2; mq
#: is a unit quaternion (q_d or the filter's q_f); mw is a rate (backward differences stay
#: below 2/h, the stable command filter below about 2 pi wn <= 1.3/h); zq is +-q (unit).
MEMORY_BOUNDS = {"init": ("abs", 2.0), "mq": ("abs", 2.0), "mw": ("per_h", 8.0),
                 "zq": ("abs", 2.0)}


def memory_bound(name):
    """The bound of ``abs(mem[name])``: its entry of :data:`MEMORY_BOUNDS`.

    Parameters
    ----------
    name : str
        A memory name of :data:`quadsym.layout.MEM_NAMES` (e.g. ``"mw2"``: group ``mw``).

    Returns
    -------
    (str, float)
        ``("abs", B)`` for ``abs(value) <= B``, ``("per_h", B)`` for ``abs(value) <= B / h``.
    """
    return MEMORY_BOUNDS[name.rstrip("0123456789")]


def check(owner, name, value, raw=None, theta_name=None):
    """Raise :class:`quadsym.ParameterError` unless ``value`` is in its plausible range.

    Parameters
    ----------
    owner : str
        The class named in the message (e.g. ``"Vehicle"``).
    name : str
        The field named in the message (e.g. ``"m"``, ``"K_p"``).
    value : float
        The validated, finite value.
    raw : object, optional
        The field's value as given (shown in the message; default ``value``).
    theta_name : str, optional
        Its name in :data:`RANGES` when it is one element of the field (e.g. ``"K_pz"``
        of ``K_p``); the message then names the element too.

    Returns
    -------
    float
        ``value``.

    Raises
    ------
    quadsym.ParameterError
        Naming ``owner.name``, the value and the range.
    """
    rng = RANGES[theta_name or name]
    if not rng.holds(value):
        element = f"has {theta_name} = {value!r} {rng.unit}, which" if theta_name else rng.unit
        V.fail(owner, name, value if raw is None else raw,
               f"{element} must be in {rng.text()} (the plausible range shared with "
               "the exported C controller's parameter check, quadsym.plausible)")
    return value


def check_rate(owner, name, rate_hz, raw=None):
    """:func:`check` of the period h = 1/rate_hz, said as a rate.

    Parameters
    ----------
    owner : str
        The class named in the message.
    name : str
        The field named in the message (``"rate_hz"``).
    rate_hz : float
        The validated rate (Hz).
    raw : object, optional
        The value as given (shown in the message).

    Returns
    -------
    float
        ``rate_hz``.

    Raises
    ------
    quadsym.ParameterError
        If 1/rate_hz is outside the plausible range of h.
    """
    rng = RANGES["h"]
    if not rng.holds(1.0 / rate_hz):
        V.fail(owner, name, rate_hz if raw is None else raw, f"Hz must be in [{1 / rng.hi:.6g}, {1 / rng.lo:.6g}] "
               "(the period h = 1/rate_hz in the plausible range shared with the exported C "
               "controller's parameter check, quadsym.plausible)")
    return rate_hz


def filter_is_stable(wn, zeta, h):
    """True when the semi-implicit Euler command filter (quadsym.omega_d.command_filter)
    is stable at period ``h``.

    With a = wn h its characteristic polynomial is z^2 - (2 - 2 zeta a - a^2) z +
    (1 - 2 zeta a), and Jury's test gives 0 < zeta a < 1 and 4 zeta a + a^2 < 4 (the
    second implies the first).

    Parameters
    ----------
    wn : float
        The filter's natural frequency (rad/s).
    zeta : float
        Its damping ratio.
    h : float
        The period (s).

    Returns
    -------
    bool
        Whether the discrete filter is stable.
    """
    a = wn * h
    return 4 * zeta * a + a * a < 4
