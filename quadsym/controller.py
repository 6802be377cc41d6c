"""One sample of the complete controller of section 3, as a CasADi function and in Python.

position (16) -> desired thrust and attitude (26)-(27) -> Omega_d (omega_d.py) ->
quaternion error (29) (or the sign-invariant hybrid error, quadsym.attitude_law) ->
attitude torque (32) -> rotor speeds from (10), clipped (or, with ideal actuators,
``Vehicle.rotor_limits == "ideal"``, the signed speeds of the unclipped inverse of (10)).

The function ``quadsym_ctrl_step(x[13], ref[3], mem[12], theta[25]) -> (w[4], mem[12],
aux[30])`` is what the simulator, the C export and the analysis all call; orders are in
:mod:`quadsym.layout` and :data:`quadsym.theta.CONTROLLER_THETA_NAMES`.  It is built in
two halves (:func:`controller_split`): the parameter-only terms ``phi = params_fn(theta)``
and the per-sample rest ``step_fn(x, ref, mem, phi)``, which the C export and the
simulator evaluate separately (once per parameter change / every sample).
"""
from dataclasses import replace
from functools import lru_cache

import casadi as ca
import numpy as np

from . import layout, omega_d as omd
from .attitude_control import attitude_control
from .attitude_law import attitude_error
from .desired_attitude import desired_quaternion
from .model import mixer, mixer_inverse, position_dynamics, quaternion_kinematics
from .params import (DEFAULT_CONTROLLER, OMEGA_D_MODES, ROTOR_LIMITS, ControllerConfig,
                     ParameterError, Params, Vehicle)
from .structure import LoopStructure, as_structure
from .theta import CONTROLLER_THETA_NAMES, Theta, controller_theta
from .position_control import position_control
from .powers import sig_floored
from .quaternion import normalize

#: A state quaternion whose norm differs from 1 by more than this is rejected as bad input;
#: a smaller deviation is normalised.
QUATERNION_NORM_TOLERANCE = 0.1

INPUT_NAMES = ("x", "ref", "mem", "theta")
OUTPUT_NAMES = ("w", "mem_next", "aux")


#: The rotors when none are given (params' default).
DEFAULT_ROTOR_LIMITS = Vehicle.rotor_limits


def rotor_command(w_sq, th, rotor_limits=DEFAULT_ROTOR_LIMITS):
    """Rotor speeds (rad/s) for the squared speeds ``w_sq`` of the inverse of (10).

    Returns ``(w, w_sq_applied, n_clipped)``.  ``"clipped"``: w^2 clipped to
    [omega_min^2, omega_max^2], w = sqrt(w^2), and the number of clipped rotors;
    ``"ideal"``: no limits, the signed speed ``w = sign(w^2) sqrt(abs(w^2))`` (a negative
    w^2 is a reversed rotor, whose thrust ``b w abs(w)`` is negative), w^2 used as is, 0
    clipped.

    Parameters
    ----------
    w_sq : casadi.SX
        (4,) squared rotor speeds from the inverse of eq. (10), rad^2/s^2.
    th : quadsym.theta.Theta
        Controller parameters over CONTROLLER_THETA_NAMES (``omega_min``, ``omega_max``
        in rad/s).
    rotor_limits : {"clipped", "ideal"}
        Clipped rotors or ideal (signed, unlimited) actuators.

    Returns
    -------
    w : casadi.SX
        (4,) rotor speed commands, rad/s.
    w_sq_applied : casadi.SX
        (4,) squared speeds actually applied, rad^2/s^2.
    n_clipped : casadi.SX
        Number of rotors whose squared speed was clipped.

    Raises
    ------
    quadsym.params.ParameterError
        For an unknown ``rotor_limits``.
    """
    if rotor_limits == "clipped":
        lo, hi = th.omega_min ** 2, th.omega_max ** 2
        w_sq_c = ca.fmin(ca.fmax(w_sq, lo), hi)
        n_clipped = ca.sum1((w_sq < lo) + (w_sq > hi))
        return ca.sqrt(w_sq_c), w_sq_c, n_clipped
    if rotor_limits == "ideal":
        return ca.sign(w_sq) * ca.sqrt(ca.fabs(w_sq)), w_sq, ca.DM(0.0)
    raise ParameterError(f"rotor_limits = {rotor_limits!r} must be one of {ROTOR_LIMITS}")


def controller_expressions(x, ref, mem, th, structure):
    """Symbolic controller step; returns ``(w, mem_next, aux)`` expressions.

    ``th`` is a :class:`Theta` over CONTROLLER_THETA_NAMES; ``structure`` the
    :class:`quadsym.structure.LoopStructure` (exponents, Omega_d mode, attitude law and
    band, rotor limits, backward start; its plant fields are not used).

    Parameters
    ----------
    x : casadi.SX
        (13,) measured state (layout.STATE_NAMES: m, m/s, quaternion, rad/s).
    ref : casadi.SX
        (3,) desired position, m.
    mem : casadi.SX
        (NMEM,) controller memory (layout.MEM_NAMES).
    th : quadsym.theta.Theta
        Controller parameters over CONTROLLER_THETA_NAMES (SI units).
    structure : quadsym.structure.LoopStructure
        The structural settings.

    Returns
    -------
    w : casadi.SX
        (4,) rotor speed commands, rad/s.
    mem_next : casadi.SX
        (NMEM,) next controller memory.
    aux : casadi.SX
        (NAUX,) diagnostics in the order of layout.AUX_NAMES.

    Raises
    ------
    quadsym.params.ParameterError
        For an unknown Omega_d mode, attitude law or rotor model.
    """
    st = structure
    omega_d_mode, exact_floor = st.omega_d, st.exact_floor
    mem_zeta = mem[layout.MEM_NAMES.index("zq0"):layout.MEM_NAMES.index("zq3") + 1]
    mem = mem[0:layout.MEM_NAMES.index("zq0")]
    a1, a2, r2, r3 = st.exponents
    p, v, Om = x[layout.P], x[layout.V], x[layout.OMEGA]
    q = normalize(x[layout.Q])
    mu = position_control(p, v, ref, th.K_p, th.K_d, a1, a2)
    T_d, q_d = desired_quaternion(mu, th.m, th.g, th.psi_d)

    if omega_d_mode == "backward":
        q_trk, W_d, dW_d, mem_next = omd.backward(q_d, mem, th.h, st.backward_start)
    elif omega_d_mode == "filter":
        q_trk, W_d, dW_d, mem_next = omd.command_filter(q_d, mem, th.h, th.filter_wn, th.filter_zeta)
    elif omega_d_mode == "zero":
        q_trk, W_d, dW_d, mem_next = omd.zero(q_d)
    elif omega_d_mode in ("exact", "plant"):
        def floored(y, a):
            return sig_floored(y, a, exact_floor)
        mu_f = position_control(p, v, ref, th.K_p, th.K_d, a1, a2, signed_power=floored)
        T_f, q_df = desired_quaternion(mu_f, th.m, th.g, th.psi_d)
        if omega_d_mode == "exact":      # along the designed position loop p'' = mu (15)
            z, field = x[0:6], ca.vertcat(v, mu_f)
        else:                            # along the plant (3), (7) with the measured q, Omega
            z = x[0:10]
            field = ca.vertcat(v, position_dynamics(T_f, th.m, th.g, q), quaternion_kinematics(q, Om))
        W_d, dW_d = omd.exact(q_df, z, field)
        q_trk, mem_next = q_d, ca.vertcat(1.0, q_d, W_d)
    else:
        raise ParameterError(f"omega_d = {omega_d_mode!r} must be one of {OMEGA_D_MODES} "
                             f"({omd.__name__})")

    e, zeta_next = attitude_error(st.attitude_law, q_trk, q, mem_zeta, st.hysteresis_band)
    mem_next = ca.vertcat(mem_next, zeta_next)
    tau = attitude_control(e, Om, W_d, dW_d, th.J, th.beta_1, th.beta_2, r2, r3)
    w_sq = mixer_inverse(T_d, tau, th.b, th.kappa, th.d, (th.arm_cos, th.arm_sin))
    w, w_sq_c, n_clipped = rotor_command(w_sq, th, st.rotor_limits)
    produced = mixer(w_sq_c, th.b, th.kappa, th.d, (th.arm_cos, th.arm_sin))
    aux = ca.vertcat(mu, T_d, q_d, q_trk, W_d, dW_d, e, tau, produced, n_clipped)
    return w, mem_next, aux


def hoist_parameters(outputs, theta, phi_name="phi"):
    """Split expressions of some symbols and ``theta`` into a parameter-only part and the rest.

    CasADi's ``extract_parametric`` collects every subexpression of ``outputs`` that
    depends on ``theta`` alone (cos(psi_d/2), beta_1^(1/r_2), the mixer's 4 b, ... and,
    with ``extract_trivial``, the plain parameters) into ``phi``.  Returns
    ``(phi_sym, phi_expr, outputs_of_phi)``: ``outputs == substitute(outputs_of_phi,
    phi_sym, phi_expr)`` operation for operation, so evaluating ``phi_expr`` once per
    parameter change and ``outputs_of_phi`` every sample gives bit-identical results.

    Parameters
    ----------
    outputs : sequence of casadi.SX
        Expressions in the step's symbols and ``theta``.
    theta : casadi.SX
        The parameter symbols (CONTROLLER_THETA_NAMES).
    phi_name : str
        Name prefix of the hoisted parameter-only symbols.

    Returns
    -------
    phi_sym : casadi.SX
        Symbols standing for the parameter-only subexpressions.
    phi_expr : casadi.SX
        Those subexpressions as functions of ``theta``.
    outputs_of_phi : list of casadi.SX
        ``outputs`` written in ``phi_sym`` instead of ``theta``.

    Raises
    ------
    RuntimeError
        If an output still depends on ``theta`` after the extraction.
    """
    outs = ca.cse(list(outputs))
    ret, syms, par = ca.extract_parametric(outs, theta, {"extract_trivial": True,
                                                         "prefix": f"{phi_name}_"})
    deps = [i for i, o in enumerate(ret) if ca.depends_on(o, theta)]
    if deps:
        raise RuntimeError(f"outputs {deps} still depend on theta after extract_parametric")
    return ca.vertcat(*syms), ca.vertcat(*par), ret


def _step_symbols():
    """Fresh SX symbols x[13], ref[3], mem[8], theta[25] of the step's inputs."""
    return (ca.SX.sym("x", layout.NX), ca.SX.sym("ref", layout.NREF),
            ca.SX.sym("mem", layout.NMEM), ca.SX.sym("theta", len(CONTROLLER_THETA_NAMES)))


def controller_split(structure, name="quadsym_ctrl_step"):
    """The step as ``(params_fn, step_fn)`` (cached per structure).

    ``params_fn(theta[27]) -> phi[P]``: the parameter-only subexpressions of the step
    (:func:`hoist_parameters`), evaluated when the parameters change;
    ``step_fn(x, ref, mem, phi) -> (w, mem_next, aux)``: the rest, evaluated every
    sample.  :func:`controller_function` is ``step_fn(x, ref, mem, params_fn(theta))``.
    Names: ``name`` and ``name + "_params"``.

    Parameters
    ----------
    structure : quadsym.structure.LoopStructure
        The structural settings (only the controller's part is used).
    name : str
        Name of the CasADi function (the C symbol of the export).

    Returns
    -------
    params_fn : casadi.Function
        ``theta -> phi``, the parameter-only subexpressions.
    step_fn : casadi.Function
        ``(x, ref, mem, phi) -> (w, mem_next, aux)``, rotor speeds in rad/s.
    """
    return _controller_split(as_structure(structure).controller(), name)


@lru_cache(maxsize=None)
def _controller_split(structure, name):
    x, ref, mem, theta = _step_symbols()
    outs = controller_expressions(x, ref, mem, Theta(theta, CONTROLLER_THETA_NAMES), structure)
    phi, phi_expr, outs_phi = hoist_parameters(outs, theta)
    params_fn = ca.Function(name + "_params", [theta], [phi_expr], ["theta"], ["phi"])
    step_fn = ca.Function(name, [x, ref, mem, phi], outs_phi,
                          ["x", "ref", "mem", "phi"], list(OUTPUT_NAMES))
    return params_fn, step_fn


def controller_function(structure, name="quadsym_ctrl_step"):
    """The CasADi ``Function`` of one controller step (cached per structure).

    ``(x[13], ref[3], mem[NMEM], theta) -> (w[4], mem_next[NMEM], aux[NAUX])``: the
    composition ``step_fn(x, ref, mem, params_fn(theta))`` of :func:`controller_split`
    (one graph, so the C export and this function compute the same operations).

    Parameters
    ----------
    structure : quadsym.structure.LoopStructure
        The structural settings (only the controller's part is used).
    name : str
        Name of the CasADi function (the C symbol of the export).

    Returns
    -------
    casadi.Function
        ``(x, ref, mem, theta) -> (w, mem_next, aux)``, rotor speeds in rad/s.
    """
    return _controller_function(as_structure(structure).controller(), name)


@lru_cache(maxsize=None)
def _controller_function(structure, name):
    params_fn, step_fn = _controller_split(structure, name)
    x, ref, mem, theta = _step_symbols()
    return ca.Function(name, [x, ref, mem, theta], step_fn(x, ref, mem, params_fn(theta)),
                       list(INPUT_NAMES), list(OUTPUT_NAMES))


def check_vector(name, value, size):
    """``value`` as a float vector of ``size``; raises :class:`ParameterError` (a
    ValueError) naming it if it is not ``size`` finite real numbers.

    Parameters
    ----------
    name : str
        Name used in the error message.
    value : array_like
        The values to check.
    size : int
        Expected number of elements.

    Returns
    -------
    numpy.ndarray
        ``value`` flattened to a float vector of ``size``.

    Raises
    ------
    ParameterError
        If the size is wrong, an element is not a real number or is not finite.
    """
    from .validation import show
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} = {show(value)} must be {size} real numbers") from None
    if arr.size != size:
        raise ParameterError(f"{name} has {arr.size} elements, expected {size}")
    bad = ~np.isfinite(arr)
    if bad.any():
        raise ParameterError(f"{name}[{int(np.argmax(bad))}] = {float(arr[bad][0])!r} must be finite")
    return arr


def check_state(state):
    """``state`` as a finite float 13-vector whose quaternion has norm within
    ``QUATERNION_NORM_TOLERANCE`` of 1; raises ValueError naming what is wrong.

    Parameters
    ----------
    state : array_like
        (13,) state (layout.STATE_NAMES: m, m/s, quaternion, rad/s).

    Returns
    -------
    numpy.ndarray
        The state as a float 13-vector.

    Raises
    ------
    ParameterError
        If the state is wrongly sized, not finite, or its quaternion is not unit (a
        ValueError, like every bad input of quadsym).
    """
    x = check_vector("state", state, layout.NX)
    n = float(np.linalg.norm(x[layout.Q]))
    if abs(n - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise ParameterError(f"state quaternion norm = {n:.6g} must be within "
                         f"{QUATERNION_NORM_TOLERANCE} of 1")
    return x


class Controller:
    """The controller of section 3 with its memory, one sample per :meth:`step`.

    ``controller`` is ``"ft"`` (finite-time, eqs. 16 and 32) or ``"pd"`` (Remark 3);
    ``omega_d`` overrides ``params.config.omega_d``; the attitude law is
    ``params.config.attitude_law`` (quadsym.attitude_law), the rotors
    ``params.vehicle.rotor_limits`` and the backward-difference start-up
    ``params.config.backward_start``.  ``step(state, ref)`` takes the
    13-state (layout.STATE_NAMES, SI units, NED) and the desired position (m) and returns
    the 4 rotor speeds (rad/s), after clipping to the vehicle's limits (signed and
    unclipped with ideal actuators).  ``aux`` holds the
    last step's diagnostics (layout.AUX_NAMES).

    Parameters
    ----------
    controller : {"ft", "pd"}
        Finite-time controller (16), (32) or the PD baseline of Remark 3.
    omega_d : str, optional
        Omega_d mode (``OMEGA_D_MODES``); default ``params.config.omega_d``.
    params : quadsym.Params, optional
        Vehicle, gains and configuration; default the paper's.

    Raises
    ------
    quadsym.params.ParameterError
        If ``params`` is not a :class:`quadsym.Params`.
    """

    def __init__(self, controller=DEFAULT_CONTROLLER, omega_d=None, params=None):
        params = Params() if params is None else params
        if not isinstance(params, Params):
            raise ParameterError(f"params = {params!r} must be a quadsym.Params")
        self.params = params
        self.kind = controller
        self.gains = params.gains_for(controller)
        self.config = params.config if omega_d is None else replace(params.config, omega_d=omega_d)
        self.structure = LoopStructure.of(replace(params, config=self.config), controller)
        self.function = controller_function(self.structure)
        self.theta = controller_theta(params.vehicle, self.gains, self.config)
        self.reset()

    def reset(self):
        """Clear the memory (previous q_d, Omega_d, filter state, the hybrid law's zeta)."""
        self.mem = np.zeros(layout.NMEM)
        self.aux = np.full(layout.NAUX, np.nan)

    def step(self, state, ref):
        """One controller sample: rotor speeds (4,), rad/s, for ``state`` (13,) and ``ref`` (3,), m.

        Updates the memory and :attr:`aux`; raises :class:`quadsym.ParameterError` naming a
        non-finite or wrongly sized input or a quaternion that is not unit.

        Parameters
        ----------
        state : array_like
            (13,) measured state (layout.STATE_NAMES: m, m/s, quaternion, rad/s; NED).
        ref : array_like
            (3,) desired position, m.

        Returns
        -------
        numpy.ndarray
            (4,) rotor speed commands, rad/s.

        Raises
        ------
        quadsym.ParameterError
            For a non-finite or wrongly sized input or a quaternion that is not unit (a
            ValueError).
        """
        x = check_state(state)
        r = check_vector("ref", ref, layout.NREF)
        w, mem, aux = self.function(x, r, self.mem, self.theta)
        self.mem = np.array(mem).reshape(-1)
        self.aux = np.array(aux).reshape(-1)
        return np.array(w).reshape(-1)
