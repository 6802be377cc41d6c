"""One period of the sampled-data closed loop of section 4: the controller wired to the plant.

At t_k = k h the controller of section 3 (:func:`quadsym.controller.controller_function`)
sees the measured state and commands rotor speeds; the plant (3), (7)-(10) is then
integrated over [t_k, t_k + h] by the one RK4 period (:func:`quadsym.integrators.
rk4_period`, the quaternion renormalised once at its end).  This is the loop of the
simulator (:func:`quadsym.horizon.closed_loop_step`), of the Monte Carlo campaign
(:func:`quadsym.campaign.loop.campaign_step`, which adds its metrics on top) and of the
SIL (its plant period is :func:`quadsym.integrators.plant_step_function`, the plant
period used here).

The plant-side fault terms are options, all off by default (the paper's loop):

* ``noise`` -- the controller sees ``x + noise`` (:func:`noisy_measurement`);
* ``q_sign`` / ``canonical`` -- the controller is fed ``s c q`` instead of the measured
  quaternion q (q and -q are one attitude: the quaternion sign ambiguity): ``s`` an
  expression in {-1, +1} (alternate samples, a reset at some time), ``c = sign(q0)``
  (+1 at 0) when ``canonical`` (an estimator's q0 >= 0 output);
* ``delay`` -- ``(on, w_prev)``: with ``on = 1`` the command of t_k reaches the motors at
  t_(k+1) (``w_prev`` is the previous command, rad/s);
* ``limits`` -- ``(lo, hi)``: the true rotor-speed limits (rad/s), possibly tighter than
  the controller's nominal ones;
* ``lag`` -- ``(on, a_half, a, w_motor)``: first-order motor lag d w/dt = (w_cmd - w)/tau_m,
  fed to the RK4 stages as its exact response (:func:`motor_lag_input`), with
  ``a_half = exp(-h/(2 tau_m))``, ``a = exp(-h/tau_m)`` and ``w_motor`` the motor
  speeds at t_k; without it the input is held (zero-order hold);
* loss of rotor effectiveness, the true vehicle and the disturbance are plant parameters
  (``theta_p``, :data:`quadsym.theta.PLANT_THETA_NAMES`).
"""
from collections import namedtuple

import casadi as ca

from . import layout
from .integrators import plant_step_function, rk4_period
from .theta import CONTROLLER_THETA_NAMES, PLANT_THETA_NAMES, Theta
from .quaternion import E
from .validation import ParameterError

#: What :func:`closed_loop_period` returns (expressions): the state the controller saw,
#: its command and memory, the command after the delay and after the true limits (what
#: the motors are asked for), the next state, the motor speeds at the period's end and
#: the controller's diagnostics (layout.AUX_NAMES).
Period = namedtuple("Period", "x_meas w_cmd mem_next aux w_delayed w_target x_next w_end")


def noisy_measurement(x, std_p, std_v, std_att, std_rate, nz):
    """The state as a noisy sensor gives it: position + std_p n[0:3] (m), velocity +
    std_v n[3:6] (m/s), the quaternion turned by a small rotation dq = 1/2 E(q) std_att
    n[6:9] (rad), body rate + std_rate n[9:12] (rad/s); ``nz`` (12) standard normal.

    Parameters
    ----------
    x : casadi.SX
        (13,) true state (layout.STATE_NAMES: m, m/s, quaternion, rad/s).
    std_p : float or casadi.SX
        Position noise standard deviation, m.
    std_v : float or casadi.SX
        Velocity noise standard deviation, m/s.
    std_att : float or casadi.SX
        Attitude noise standard deviation (small rotation angle), rad.
    std_rate : float or casadi.SX
        Body-rate noise standard deviation, rad/s.
    nz : casadi.SX
        (12,) standard normal samples, dimensionless.

    Returns
    -------
    casadi.SX
        (13,) measured state (its quaternion not renormalised).
    """
    q = x[layout.Q]
    return ca.vertcat(x[layout.P] + std_p * nz[0:3], x[layout.V] + std_v * nz[3:6],
                      q + 0.5 * E(q) @ (std_att * nz[6:9]),
                      x[layout.OMEGA] + std_rate * nz[9:12])


def signed_measurement(x, q_sign=None, canonical=False):
    """``x`` with its quaternion q replaced by ``s c q``: ``s = q_sign`` (an expression in
    {-1, +1}; None for +1) and, when ``canonical``, c = sign(q0) (+1 at q0 = 0), the
    representative with q0 >= 0 that many estimators output.  ``canonical`` is a bool
    (fixed in the expression) or an expression, a flag > 0.5 at run time.

    Parameters
    ----------
    x : casadi.SX
        (13,) state (layout.STATE_NAMES: m, m/s, quaternion, rad/s).
    q_sign : casadi.SX or float, optional
        Sign s in {-1, +1} applied to the quaternion; None for +1.
    canonical : bool or casadi.SX
        Also make q0 >= 0 (fixed as a bool, or a run-time flag > 0.5).

    Returns
    -------
    casadi.SX
        (13,) the state with its quaternion replaced by ``s c q``.
    """
    symbolic = isinstance(canonical, (ca.SX, ca.MX))
    if q_sign is None and not symbolic and not canonical:
        return x
    q = x[layout.Q]
    if symbolic:
        q = ca.if_else(ca.logic_and(canonical > 0.5, q[0] < 0), -1.0, 1.0) * q
    elif canonical:
        q = ca.if_else(q[0] < 0, -1.0, 1.0) * q
    if q_sign is not None:
        q = q_sign * q
    return ca.vertcat(x[0:6], q, x[layout.OMEGA])


def lag_factors(h, tau):
    """``(a_half, a) = (exp(-h/(2 tau)), exp(-h/tau))`` of :func:`motor_lag_input`.

    Parameters
    ----------
    h : float or casadi.SX
        Controller period, s.
    tau : float or casadi.SX
        Motor time constant, s (> 0).

    Returns
    -------
    tuple
        The lag's decay over half a period and over a period (dimensionless).
    """
    return ca.exp(-h / (2 * tau)), ca.exp(-h / tau)


def motor_lag_input(w_cmd, w_motor, on, a_half, a, substeps):
    """The exact first-order motor response over a period as an input function of time:
    ``u(frac) = w_cmd + (w_motor - w_cmd) c(frac)``, c = exp(-frac h/tau_m) (rad/s).

    c is ``on * a^frac``, except that with one RK4 step per period the stage points
    frac = 1/2 and 1 take the per-run ``a_half`` and ``a`` (no power evaluated).

    Parameters
    ----------
    w_cmd : casadi.SX
        (4,) rotor speed command over the period, rad/s.
    w_motor : casadi.SX
        (4,) motor speeds at the start of the period, rad/s.
    on : float or casadi.SX
        1 with the motor lag, 0 without (the command is then applied at once).
    a_half : float or casadi.SX
        exp(-h/(2 tau_m)), dimensionless.
    a : float or casadi.SX
        exp(-h/tau_m), dimensionless.
    substeps : int
        RK4 steps per period (with 1, the stage points use ``a_half`` and ``a``).

    Returns
    -------
    callable
        ``u(frac)`` -> (4,) rotor speeds, rad/s, at the fraction ``frac`` in [0, 1] of the
        period.
    """
    def u(frac):
        if substeps == 1 and frac == 0.5:
            c = a_half
        elif substeps == 1 and frac == 1.0:
            c = a
        else:
            c = on * a ** frac
        return w_cmd + (w_motor - w_cmd) * c
    return u


def closed_loop_period(controller, x, ref, mem, theta_c, theta_p, t, integrator="rk4", substeps=1,
                       h_cvodes=None, disturbance=True, noise=None, q_sign=None, canonical=False,
                       delay=None, limits=None, lag=None, reversible=False):
    """One closed-loop period as expressions (SX, or MX with ``integrator="cvodes"``).

    Parameters
    ----------
    controller : casadi.Function
        ``(x, ref, mem, theta_c) -> (w, mem_next, aux)``
        (:func:`quadsym.controller.controller_function`).
    x : casadi.SX or casadi.MX
        (13,) state at t_k (layout.STATE_NAMES: m, m/s, quaternion, rad/s).
    ref : casadi.SX or casadi.MX
        (3,) set-point, m.
    mem : casadi.SX or casadi.MX
        (NMEM,) controller memory (layout.MEM_NAMES).
    theta_c : casadi.SX or casadi.MX
        Controller parameters (CONTROLLER_THETA_NAMES, SI units); the period h (s) is
        ``theta_c``'s ``h``.
    theta_p : casadi.SX or casadi.MX
        Plant parameters (PLANT_THETA_NAMES, SI units).
    t : casadi.SX or casadi.MX
        Time t_k, s.
    integrator : {"rk4", "cvodes"}
        Plant integrator (:func:`quadsym.integrators.plant_step_function`).
    substeps : int
        RK4 steps per period (>= 1).
    h_cvodes : float, optional
        Period fixed in the CVODES integrator, s (``"cvodes"`` only).
    disturbance : bool
        Include the section 4.2 disturbance terms in the plant.
    noise : tuple, optional
        ``(std_p, std_v, std_att, std_rate, nz)`` of :func:`noisy_measurement`.
    q_sign : casadi.SX, optional
        Sign in {-1, +1} given to the measured quaternion (:func:`signed_measurement`),
        after the noise; None for +1.
    canonical : bool or casadi.SX
        Feed the controller the representative with q0 >= 0 (:func:`signed_measurement`).
    delay : tuple, optional
        ``(on, w_prev)``: one-sample actuation delay when ``on`` is 1 (``w_prev`` the
        previous command, rad/s).
    limits : tuple, optional
        ``(lo, hi)``: true rotor-speed limits (rad/s).
    lag : tuple, optional
        ``(on, a_half, a, w_motor)``: first-order motor lag (rk4 only; ``w_motor`` the
        motor speeds at t_k, rad/s).
    reversible : bool
        Ideal actuators: signed rotor speeds, thrust ``b w |w|`` (``Vehicle.rotor_limits``).

    Returns
    -------
    Period
        The period's expressions: measured state, command (rad/s), next memory,
        diagnostics, delayed and limited commands (rad/s), next state and the motor
        speeds at the period's end (rad/s).

    Raises
    ------
    ValueError
        If ``lag`` is given with an integrator other than ``"rk4"``.
    """
    x_meas = x if noise is None else noisy_measurement(x, *noise)
    x_meas = signed_measurement(x_meas, q_sign, canonical)
    w_cmd, mem_next, aux = controller(x_meas, ref, mem, theta_c)
    w_del = w_cmd if delay is None else w_cmd + delay[0] * (delay[1] - w_cmd)
    w_tgt = w_del if limits is None else ca.fmin(ca.fmax(w_del, limits[0]), limits[1])
    h = theta_c[CONTROLLER_THETA_NAMES.index("h")]
    if lag is None:
        plant = plant_step_function(integrator, substeps, h_cvodes, disturbance, reversible)
        x_next, w_end = plant(x, w_tgt, t, h, theta_p), w_tgt
    else:
        if integrator != "rk4":
            raise ParameterError(f"integrator = {integrator!r}: the motor lag needs 'rk4'")
        on, a_half, a, w_motor = lag
        u = motor_lag_input(w_tgt, w_motor, on, a_half, a, substeps)
        x_next = rk4_period(x, u, t, h, Theta(theta_p, PLANT_THETA_NAMES), substeps, disturbance,
                            reversible)
        w_end = w_tgt + (w_motor - w_tgt) * a    # the response at frac = 1, c = a
    return Period(x_meas, w_cmd, mem_next, aux, w_del, w_tgt, x_next, w_end)


def lagged_plant_step_function(disturbance=True, reversible=False):
    """One RK4 plant period driven through the first-order motor lag of ``Vehicle.motor_tau``.

    The plant period of :func:`closed_loop_period` with a lag, as a Function of its own (the
    SIL flies it around the C controller): the motors at ``w_motor`` respond to the held
    command ``w`` as ``w + (w_motor - w) exp(-s/motor_tau)`` over the period.

    Parameters
    ----------
    disturbance : bool
        Include the section 4.2 disturbance terms.
    reversible : bool
        Signed rotor speeds (ideal actuators).

    Returns
    -------
    casadi.Function
        ``lagged_plant_step(x, w_motor, w, t, h, theta_p) -> (x_next, w_end)`` (state 13,
        motor speeds and command 4 in rad/s, time and period in s; theta_p's ``motor_tau``
        > 0 in s).
    """
    x = ca.SX.sym("x", layout.NX)
    w_m = ca.SX.sym("w_motor", layout.NU)
    w = ca.SX.sym("w", layout.NU)
    t, h = ca.SX.sym("t"), ca.SX.sym("h")
    thp = ca.SX.sym("theta_p", len(PLANT_THETA_NAMES))
    th = Theta(thp, PLANT_THETA_NAMES)
    a_half, a = lag_factors(h, th.motor_tau)
    u = motor_lag_input(w, w_m, 1.0, a_half, a, 1)
    x_next = rk4_period(x, u, t, h, th, 1, disturbance, reversible)
    return ca.Function("lagged_plant_step", [x, w_m, w, t, h, thp], [x_next, w + (w_m - w) * a],
                       ["x", "w_motor", "w", "t", "h", "theta_p"], ["x_next", "w_end"])
