"""Plant integration over one controller period (zero-order hold on the rotor speeds).

``"rk4"`` (default): fixed-step classical Runge-Kutta, ``substeps`` per period.
``"cvodes"``: SUNDIALS CVODES through ``casadi.integrator``.  The controller is never
inside the integrator's right-hand side (it is sampled, eq. 32 is not Lipschitz), so
the right-hand side is smooth; a CVODES failure raises rather than returning a wrong
trajectory (see ``simulation.SimulationError``).

Quaternion policy: after every period q is re-normalised (projection onto ``|q| = 1``), in
:func:`renormalise` alone.  The RK4 period (:func:`rk4_period`) takes the input as a
function of time, so the zero-order hold and the campaign's motor lag share it.
"""
import casadi as ca

from . import layout
from .model import plant_rhs
from .params import ParameterError
from .structure import INTEGRATORS  # noqa: F401  (its home: the loop's structure)
from .theta import PLANT_THETA_NAMES, Theta


def renormalise(x):
    """The state ``x`` with its quaternion projected onto ``|q| = 1`` (the one renormalisation,
    applied once at the end of every period).

    Parameters
    ----------
    x : casadi.SX or casadi.MX
        (13,) state in the order of :data:`quadsym.layout.STATE_NAMES`.

    Returns
    -------
    casadi.SX or casadi.MX
        (13,) the same state with a unit quaternion.
    """
    return ca.vertcat(x[0:6], x[layout.Q] / ca.norm_2(x[layout.Q]), x[layout.OMEGA])


def zero_order_hold(w):
    """The input of a period as a function of time: ``u(frac) = w`` (the rotor speeds held
    constant, rad/s); ``frac`` in [0, 1] is the fraction of the period elapsed.

    Parameters
    ----------
    w : casadi.SX
        (4,) rotor speeds held over the period, rad/s.

    Returns
    -------
    callable
        ``u(frac) -> w`` for ``frac`` in [0, 1].
    """
    return lambda frac: w


def rk4_period(x, u, t, h, th, substeps=1, disturbance=True, reversible=False):
    """One period of the plant (3), (7)-(10) by classical RK4, then :func:`renormalise`.

    ``x`` (13) the state at time ``t`` (s); ``u(frac)`` the rotor speeds (4, rad/s) at
    time t + frac h (``frac`` a Python float in [0, 1]: the input as a function of time,
    e.g. :func:`zero_order_hold` or the exact first-order motor response of
    :func:`quadsym.closed_loop.motor_lag_input`); ``h`` the period (s); ``th`` a
    :class:`quadsym.theta.Theta` over PLANT_THETA_NAMES; ``substeps`` RK4 steps of h /
    substeps, their stages at fractions (i + j/2) / substeps, j = 0, 1, 2.  Returns the
    renormalised state at t + h.  ``reversible``: signed rotor speeds, thrust ``b w |w|`` (ideal
    actuators, :func:`quadsym.model.plant_rhs`).

    Parameters
    ----------
    x : casadi.SX
        (13,) state at time ``t`` (m, m/s, quaternion, rad/s).
    u : callable
        ``u(frac)`` -> (4,) rotor speeds, rad/s, at time t + frac h.
    t : casadi.SX or float
        Start time of the period, s.
    h : casadi.SX or float
        Period length, s.
    th : quadsym.theta.Theta
        Plant parameters over PLANT_THETA_NAMES (SI units).
    substeps : int
        Number of RK4 steps per period (>= 1).
    disturbance : bool
        Include the section 4.2 disturbance terms.
    reversible : bool
        Signed rotor speeds (ideal actuators).

    Returns
    -------
    casadi.SX
        (13,) renormalised state at time t + h.
    """
    dt = h / substeps
    xk = x
    for i in range(substeps):
        tk = t + i * dt
        u0, um, u1 = (u((i + j / 2) / substeps) for j in (0, 1, 2))
        k1 = plant_rhs(xk, u0, tk, th, disturbance, reversible)
        k2 = plant_rhs(xk + dt / 2 * k1, um, tk + dt / 2, th, disturbance, reversible)
        k3 = plant_rhs(xk + dt / 2 * k2, um, tk + dt / 2, th, disturbance, reversible)
        k4 = plant_rhs(xk + dt * k3, u1, tk + dt, th, disturbance, reversible)
        xk = xk + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return renormalise(xk)


def plant_step_function(integrator="rk4", substeps=1, h=None, disturbance=True, reversible=False):
    """``plant_step(x[13], w[4], t, h, theta_p) -> x_next``: one ZOH period of length h (s).

    ``"rk4"``: :func:`rk4_period` with :func:`zero_order_hold` (the plant period of the
    closed loop, :mod:`quadsym.closed_loop`).  For ``"cvodes"`` the period is fixed at
    build time (``h`` must be given) and the ``h`` input must equal it.
    ``disturbance=False`` builds the plant without the section 4.2 disturbance terms
    (their parameters are then ignored).  ``reversible=True``: signed rotor speeds, thrust
    ``b w abs(w)`` (ideal actuators, :func:`quadsym.model.plant_rhs`).

    Parameters
    ----------
    integrator : {"rk4", "cvodes"}
        Integration method.
    substeps : int
        RK4 steps per period (>= 1; ignored by ``"cvodes"``).
    h : float, optional
        Period fixed at build time, s (required for ``"cvodes"``).
    disturbance : bool
        Include the section 4.2 disturbance terms.
    reversible : bool
        Signed rotor speeds (ideal actuators).

    Returns
    -------
    casadi.Function
        ``plant_step(x, w, t, h, theta_p) -> x_next`` (state 13, rotor speeds 4 in rad/s,
        time and period in s).

    Raises
    ------
    quadsym.params.ParameterError
        For an unknown integrator, a bad ``substeps``, or a missing ``h`` with ``"cvodes"``.
    """
    if integrator not in INTEGRATORS:
        raise ParameterError(f"integrator = {integrator!r} must be one of {INTEGRATORS}")
    if not (isinstance(substeps, int) and substeps >= 1):
        raise ParameterError(f"substeps = {substeps!r} must be an integer >= 1")
    x = ca.SX.sym("x", layout.NX)
    w = ca.SX.sym("w", layout.NU)
    t = ca.SX.sym("t")
    hs = ca.SX.sym("h")
    thp = ca.SX.sym("theta_p", len(PLANT_THETA_NAMES))
    th = Theta(thp, PLANT_THETA_NAMES)
    if integrator == "rk4":
        x_next = rk4_period(x, zero_order_hold(w), t, hs, th, substeps, disturbance, reversible)
        return ca.Function("plant_step", [x, w, t, hs, thp], [x_next],
                           ["x", "w", "t", "h", "theta_p"], ["x_next"])
    if h is None or not h > 0:
        raise ParameterError(f"h = {h!r} must be given (> 0) for the cvodes integrator")
    tau = ca.SX.sym("tau")
    t0 = ca.SX.sym("t0")
    pars = ca.vertcat(w, t0, thp)
    dae = {"x": x, "p": pars, "t": tau, "ode": plant_rhs(x, w, t0 + tau, th, disturbance, reversible)}
    I = ca.integrator("plant_cvodes", "cvodes", dae, 0.0, float(h),
                      {"abstol": 1e-10, "reltol": 1e-10, "error_on_fail": True})
    xm = ca.MX.sym("x", layout.NX)
    wm = ca.MX.sym("w", layout.NU)
    tm = ca.MX.sym("t")
    hm = ca.MX.sym("h")
    pm = ca.MX.sym("theta_p", len(PLANT_THETA_NAMES))
    xf = renormalise(I(x0=xm, p=ca.vertcat(wm, tm, pm))["xf"])
    return ca.Function("plant_step", [xm, wm, tm, hm, pm], [xf],
                       ["x", "w", "t", "h", "theta_p"], ["x_next"])
