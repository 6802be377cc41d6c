"""Omega_d and dOmega_d/dt for eq. (32); the paper does not say how they are obtained.

Eq. (28) relates them to the desired quaternion, dq_d/dt = 1/2 E(q_d) Omega_d, but q_d
comes out of the position loop through (16) and (26) and its derivatives are not given.
Each mode returns ``(q_track, Omega_d, dOmega_d, mem_next)`` where ``q_track`` is the
quaternion the attitude loop tracks; memory layout is ``quadsym.layout.MEM_NAMES``:

``"backward"``
    What an embedded controller does: Omega_d = (2/h) vec(conj(q_d,k-1) (x) q_d,k)
    (shortest arc), dOmega_d = (Omega_d,k - Omega_d,k-1)/h.  Omega_d is 0 at the first
    sample (no previous q_d).  The first samples of dOmega_d follow ``start``
    (``ControllerConfig.backward_start``): ``"hold"`` (the default) holds it at 0 until
    two differences exist (samples 0 and 1), ``"zero_prev"`` takes the previous Omega_d
    as 0 at the first difference, so dOmega_d,1 = Omega_d,1 / h; from sample 2 on both
    are the same formula.  A step of the reference makes q_d jump, and these
    differences then spike.
``"filter"``
    A second-order attitude command filter: a quaternion q_f with rate w_f driven towards
    q_d by dw_f/dt = wn^2 (2 vec(conj(q_f) (x) q_d)) - 2 zeta wn w_f (semi-implicit
    Euler at the controller rate).  The attitude loop tracks q_f, with Omega_d = w_f and
    dOmega_d = dw_f/dt, which are consistent with (28) and bounded (by about wn^2).
``"exact"``
    Derivatives of q_d by CasADi AD along the designed position loop p'' = mu (15):
    Omega_d = 2 E(q_d)^T dq_d/dt, dOmega_d its derivative along the same field.  sig^a is
    floored (``exact_floor``) inside the differentiated expression so the unbounded
    derivative of sig^a at 0 gives large but finite numbers, never NaN/Inf.
``"plant"``
    As ``"exact"``, but along the plant (3), (7) as measured: p'' = g e3 - (T_d/m) R(q) e3
    with the measured q and dq/dt = 1/2 E(q) Omega with the measured Omega (held for the
    second derivative, which would otherwise need the torque being computed).  Unlike
    ``"exact"`` it accounts for the attitude lag of the inner loop.
``"zero"``
    Omega_d = dOmega_d = 0 (regulation to a moving q_d without feedforward).
"""
import casadi as ca

from . import quaternion as quat
from .params import BACKWARD_STARTS, ControllerConfig, ParameterError


def _shortest(dq):
    return ca.if_else(dq[0] >= 0, 1.0, -1.0) * dq[1:4]


#: ``start`` of :func:`backward` -> the memory flag from which dOmega_d is differenced
#: (the flag is 0 at the first sample, 1 at the second, then 2).
_BACKWARD_FIRST_DIFFERENCE = {"hold": 2, "zero_prev": 1}


def backward(q_d, mem, h, start=ControllerConfig.backward_start):
    """The ``"backward"`` mode: finite differences of q_d at period ``h`` (s).

    ``start``: one of :data:`quadsym.params.BACKWARD_STARTS` (see the module docstring).

    Parameters
    ----------
    q_d : casadi.SX or casadi.MX
        Desired quaternion q_d,k (4,) of this sample (eq. 27).
    mem : casadi.SX or casadi.MX
        Controller memory, at least ``(init, mq0..mq3, mw1..mw3)`` (8,): the sample flag
        (0, 1, then 2), the previous q_d (4,) and the previous Omega_d (3,, rad/s).
    h : casadi.SX or casadi.MX or float
        Controller period (s).
    start : str
        How the first samples of dOmega_d start, ``"hold"`` or ``"zero_prev"``
        (``ControllerConfig.backward_start``).

    Returns
    -------
    q_track : casadi.SX or casadi.MX
        The quaternion (4,) the attitude loop tracks.
    Omega_d : casadi.SX or casadi.MX
        Desired angular velocity (3,) (rad/s), body frame of q_track (eq. 28).
    dOmega_d : casadi.SX or casadi.MX
        Its time derivative (3,) (rad/s^2).
    mem_next : casadi.SX or casadi.MX
        The next memory ``(init, mq0..mq3, mw1..mw3)`` (8,), the first 8 entries of
        :data:`quadsym.layout.MEM_NAMES`.

    Raises
    ------
    quadsym.params.ParameterError
        If ``start`` is not one of :data:`quadsym.params.BACKWARD_STARTS`.
    """
    if start not in _BACKWARD_FIRST_DIFFERENCE:
        raise ParameterError(f"backward_start = {start!r} must be one of {BACKWARD_STARTS}")
    init, q_prev, w_prev = mem[0], mem[1:5], mem[5:8]
    Omega_d = ca.if_else(init >= 1, (2.0 / h) * _shortest(quat.multiply(quat.conjugate(q_prev), q_d)),
                         ca.DM.zeros(3))
    dOmega_d = ca.if_else(init >= _BACKWARD_FIRST_DIFFERENCE[start], (Omega_d - w_prev) / h,
                          ca.DM.zeros(3))
    mem_next = ca.vertcat(ca.fmin(init + 1, 2), q_d, Omega_d)
    return q_d, Omega_d, dOmega_d, mem_next


def command_filter(q_d, mem, h, wn, zeta):
    """The ``"filter"`` mode: the attitude command filter (``wn`` rad/s, damping ``zeta``).

    Parameters
    ----------
    q_d : casadi.SX or casadi.MX
        Desired quaternion q_d (4,) of this sample (eq. 27).
    mem : casadi.SX or casadi.MX
        Controller memory, at least ``(init, mq0..mq3, mw1..mw3)`` (8,): the flag (0 at
        the first sample), the filter quaternion q_f (4,) and its rate w_f (3,, rad/s).
    h : casadi.SX or casadi.MX or float
        Controller period (s), the semi-implicit Euler step.
    wn : casadi.SX or casadi.MX or float
        Natural frequency of the filter (rad/s).
    zeta : casadi.SX or casadi.MX or float
        Damping ratio of the filter (dimensionless).

    Returns
    -------
    q_track : casadi.SX or casadi.MX
        The filter quaternion q_f (4,), which the attitude loop tracks.
    Omega_d : casadi.SX or casadi.MX
        The filter rate w_f (3,) (rad/s), consistent with eq. (28).
    dOmega_d : casadi.SX or casadi.MX
        Its time derivative (3,) (rad/s^2).
    mem_next : casadi.SX or casadi.MX
        The next memory ``(init, mq0..mq3, mw1..mw3)`` (8,), the first 8 entries of
        :data:`quadsym.layout.MEM_NAMES`.
    """
    init = mem[0]
    q_f = ca.if_else(init >= 1, mem[1:5], q_d)
    w_f = ca.if_else(init >= 1, mem[5:8], ca.DM.zeros(3))
    dw_f = wn ** 2 * 2.0 * _shortest(quat.multiply(quat.conjugate(q_f), q_d)) - 2.0 * zeta * wn * w_f
    w_next = w_f + h * dw_f
    q_next = quat.normalize(q_f + 0.5 * h * quat.E(q_f) @ w_next)
    return q_f, w_f, dw_f, ca.vertcat(1.0, q_next, w_next)


def exact(q_d, z, field):
    """``q_d`` an expression of the symbols ``z`` (p, v) built with floored powers; ``field`` dz/dt.

    The ``"exact"`` and ``"plant"`` modes: Omega_d = 2 E(q_d)^T dq_d/dt (eq. 28) and its
    derivative, by forward AD (``jtimes``) along ``field``.

    Parameters
    ----------
    q_d : casadi.SX or casadi.MX
        Desired quaternion (4,) as an expression of ``z`` (eqs. 16, 26, 27), built with
        floored powers (:func:`quadsym.powers.sig_floored`).
    z : casadi.SX or casadi.MX
        The state symbols q_d depends on: (p, v) (6,, m and m/s) for ``"exact"``, or
        (p, v, q) (10,) for ``"plant"``.
    field : casadi.SX or casadi.MX
        dz/dt, the shape of ``z``: (v, mu) (m/s, m/s^2) along eq. (15), or the plant's
        (v, dv/dt, dq/dt) of eqs. (3), (7).

    Returns
    -------
    Omega_d : casadi.SX or casadi.MX
        Desired angular velocity (3,) (rad/s).
    dOmega_d : casadi.SX or casadi.MX
        Its time derivative along ``field`` (3,) (rad/s^2).
    """
    dq_d = ca.jtimes(q_d, z, field)
    Omega_d = 2.0 * quat.E(q_d).T @ dq_d
    dOmega_d = ca.jtimes(Omega_d, z, field)
    return Omega_d, dOmega_d


def zero(q_d):
    """The ``"zero"`` mode: Omega_d = dOmega_d = 0, q_d tracked directly.

    Parameters
    ----------
    q_d : casadi.SX or casadi.MX
        Desired quaternion q_d (4,) of this sample (eq. 27).

    Returns
    -------
    q_track : casadi.SX or casadi.MX
        ``q_d`` itself (4,).
    Omega_d : casadi.SX or casadi.MX
        Zeros (3,) (rad/s).
    dOmega_d : casadi.SX or casadi.MX
        Zeros (3,) (rad/s^2).
    mem_next : casadi.SX or casadi.MX
        The next memory ``(init, mq0..mq3, mw1..mw3)`` (8,), the first 8 entries of
        :data:`quadsym.layout.MEM_NAMES`.
    """
    return q_d, ca.DM.zeros(3), ca.DM.zeros(3), ca.vertcat(1.0, q_d, ca.DM.zeros(3))
