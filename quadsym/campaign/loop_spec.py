"""The structure of a campaign loop (:class:`LoopSpec`): everything that changes its compiled code.

Its own module, without CasADi: a campaign whose kernel is cached decides its loops, checks
its runs against them (:func:`fixed_mismatch`) and loads the compiled code without
importing CasADi or the expression builders (:mod:`quadsym.campaign.loop` builds the
expression of a :class:`LoopSpec`).
"""
from dataclasses import dataclass

import numpy as np

from ..structure import LoopStructure
from ..theta import CONTROLLER_THETA_NAMES
from .spec import BATCH, FLIPS, SEGMENT
from .vectors import RUN_PARAM_NAMES


@dataclass(frozen=True)
class LoopSpec:
    """Structure of a campaign loop (everything that changes the compiled code).

    ``structure`` is the loop's :class:`quadsym.structure.LoopStructure` (the controller's
    exponents, Omega_d mode, attitude law, rotors, backward start; the plant's substeps and
    whether section 4.2's disturbance is in it); the campaign's own terms come on top:
    ``with_noise``/``with_lag`` leave the sensor noise and the per-run motor lag out of the
    expression when a campaign does not use them (faster, and then the nominal loop is the
    simulator's expression exactly), ``flip`` is one of :data:`~quadsym.campaign.spec.FLIPS`.

    Parameters
    ----------
    structure : quadsym.structure.LoopStructure
        The structure of the controller and the plant (its ``motor_lag`` is False: the
        campaign flies each run's own lag, ``with_lag``).
    with_noise : bool
        Include the sensor-noise input (12 standard normals per sample).
    with_lag : bool
        Include the first-order motor lag (per run: ``lag_on``, ``lag_a``).
    flip : str
        Sign pattern of the measured quaternion, one of :data:`~quadsym.campaign.spec.FLIPS`.
    segment : int
        Samples per native call (L).
    batch : int
        Runs per native call (B).
    kernel : str
        ``"scalar"`` (CasADi's C) or a SIMD kernel, ``"avx2"`` / ``"avx512"``
        (:mod:`quadsym.campaign.kernel`; resolved, never ``"auto"``).
    fixed : tuple of (str, str, float)
        Entries that every run of the campaign has at exactly 0.0 or 1.0, as
        ``(input, name, value)`` with input ``"run"`` (:data:`RUN_PARAM_NAMES`) or
        ``"theta_c"`` (:data:`~quadsym.theta.CONTROLLER_THETA_NAMES`): built into the
        expression as constants, so that CasADi drops the terms they zero (an X-free
        inertia's products, a healthy rotor's effectiveness, the + frame's arm).  The
        inputs keep their layout; :func:`fixed_mismatch` checks that a run's inputs have
        these values.
    """

    structure: LoopStructure
    with_noise: bool = False
    with_lag: bool = False
    flip: str = FLIPS[0]
    segment: int = SEGMENT
    batch: int = BATCH
    kernel: str = "scalar"   # "scalar" (CasADi's C) or a SIMD kernel (quadsym.campaign.kernel)
    fixed: tuple = ()

    def __post_init__(self):
        if not isinstance(self.fixed, tuple):
            raise ValueError(f"LoopSpec.fixed = {self.fixed!r} must be a tuple of (input, name, value)")
        names = {"run": RUN_PARAM_NAMES, "theta_c": CONTROLLER_THETA_NAMES}
        for entry in self.fixed:
            if not (isinstance(entry, tuple) and len(entry) == 3 and entry[0] in names
                    and entry[1] in names[entry[0]] and entry[2] in (0.0, 1.0)):
                raise ValueError(f"LoopSpec.fixed entry {entry!r} must be (input, name, value) with "
                                 f"input 'run' or 'theta_c', one of its names and value 0.0 or 1.0")

    def key(self):
        """A 10-hex-digit hash of this structure, in the compiled functions' names.

        Returns
        -------
        str
            The first 10 hex digits of the SHA-1 of ``repr(self)``.
        """
        import hashlib
        return hashlib.sha1(repr(self).encode()).hexdigest()[:10]


def fixed_mismatch(spec, run, theta_c):
    """Why ``run``/``theta_c`` cannot be flown by ``spec``'s loop, or None.

    Parameters
    ----------
    spec : LoopSpec
        The loop structure (its :attr:`LoopSpec.fixed` entries).
    run : numpy.ndarray, shape (b, NRUN)
        Per-run parameters (:data:`RUN_PARAM_NAMES`).
    theta_c : numpy.ndarray, shape (len(CONTROLLER_THETA_NAMES),)
        The controller's parameters.

    Returns
    -------
    str or None
        A one-line message naming the first entry that differs from the value built
        into the loop, or None when every fixed entry has its value.
    """
    cols = {"run": (np.atleast_2d(run), RUN_PARAM_NAMES), "theta_c": (np.atleast_2d(theta_c), CONTROLLER_THETA_NAMES)}
    for which, name, value in spec.fixed:
        x, names = cols[which]
        col = x[:, names.index(name)]
        if not np.all(col == value):
            return (f"{which} {name} = {float(col[col != value][0])!r} but the compiled loop has it fixed at "
                    f"{value!r} (LoopSpec.fixed)")
    return None
