"""Plant integration over one controller period (zero-order hold on the rotor speeds).

``"rk4"`` (default): fixed-step classical Runge-Kutta, ``substeps`` per period.
``"cvodes"``: SUNDIALS CVODES through ``casadi.integrator``.  The controller is never
inside the integrator's right-hand side (it is sampled, eq. 32 is not Lipschitz), so
the right-hand side is smooth; a CVODES failure raises rather than returning a wrong
trajectory (see ``simulation.SimulationError``).

Quaternion policy: after every period q is re-normalised (projection onto |q| = 1).
"""
import casadi as ca

from . import layout
from .model import plant_rhs
from .params import PLANT_THETA_NAMES, ParameterError, Theta

INTEGRATORS = ("rk4", "cvodes")


def _renormalise(x):
    return ca.vertcat(x[0:6], x[layout.Q] / ca.norm_2(x[layout.Q]), x[layout.OMEGA])


def plant_step_function(integrator="rk4", substeps=1, h=None, disturbance=True, reversible=False):
    """``plant_step(x[13], w[4], t, h, theta_p) -> x_next``: one ZOH period of length h (s).

    For ``"cvodes"`` the period is fixed at build time (``h`` must be given) and the
    ``h`` input must equal it.  ``disturbance=False`` builds the plant without the
    section 4.2 disturbance terms (their parameters are then ignored).
    ``reversible=True``: signed rotor speeds, thrust ``b w abs(w)`` (ideal actuators,
    :func:`quadsym.model.plant_rhs`).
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
        dt = hs / substeps
        xk = x
        for i in range(substeps):
            tk = t + i * dt
            k1 = plant_rhs(xk, w, tk, th, disturbance, reversible)
            k2 = plant_rhs(xk + dt / 2 * k1, w, tk + dt / 2, th, disturbance, reversible)
            k3 = plant_rhs(xk + dt / 2 * k2, w, tk + dt / 2, th, disturbance, reversible)
            k4 = plant_rhs(xk + dt * k3, w, tk + dt, th, disturbance, reversible)
            xk = xk + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return ca.Function("plant_step", [x, w, t, hs, thp], [_renormalise(xk)],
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
    xf = I(x0=xm, p=ca.vertcat(wm, tm, pm))["xf"]
    xf = ca.vertcat(xf[0:6], xf[6:10] / ca.norm_2(xf[6:10]), xf[10:13])
    return ca.Function("plant_step", [xm, wm, tm, hm, pm], [xf],
                       ["x", "w", "t", "h", "theta_p"], ["x_next"])
