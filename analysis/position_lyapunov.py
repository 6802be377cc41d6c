"""Lyapunov function of Theorem 1 (position loop, one axis): V of (18) and dV/dt of (20) along (17).

The closed loop (17) is built from the simulator's own controller
:func:`quadsym.position_control.position_control` (16): with e = x_d - x and
de/dt = -v, d^2e/dt^2 = -mu.  V (18) = K_p int_0^e sat_alpha1(s) ds + de^2/2, with the
integral in closed form: ``|e|^(1+a)/(1+a)`` for ``|e| <= 1``, ``1/(1+a) + |e| - 1`` beyond.  dV/dt is
CasADi AD (``jtimes``) of V along (17); it is compared with the right-hand side of (20),
-K_d sat_alpha2(de) de.

State ``X = (e, de)`` (m, m/s); parameters ``P = (K_p, K_d)`` (m/s^2 per unit of sat).
"""
from functools import lru_cache

import casadi as ca
import numpy as np

from quadsym.position_control import position_control
from quadsym.powers import sat

STATE_NAMES = ("e", "de")
PARAM_NAMES = ("K_p", "K_d")
CHECK_NAMES = ("eq18", "eq20", "eq20_identity")
OUTPUT_NAMES = ("V", "dV") + CHECK_NAMES


def sat_integral(e, alpha_1):
    """int_0^e sat_alpha1(s) ds in closed form (m^(1+alpha_1) inside, m beyond ``|e| = 1``).

    Parameters
    ----------
    e : casadi.SX or float
        Position error e = x_d - x of one axis (m).
    alpha_1 : float
        Exponent alpha_1 of the saturation sat_alpha1 in (16), in (0, 1) (dimensionless).

    Returns
    -------
    casadi.SX
        The integral of (18), int_0^e sat_alpha1(s) ds.
    """
    a = float(alpha_1)
    ae = ca.fabs(e)
    return ca.if_else(ae <= 1.0, ae ** (1.0 + a) / (1.0 + a), 1.0 / (1.0 + a) + ae - 1.0)


def closed_loop_field(X, P, alpha_1, alpha_2):
    """(de/dt, d^2e/dt^2) of (17) from the controller (16) with x = x_d - e, v = -de.

    Parameters
    ----------
    X : casadi.SX
        State (e, de): position error (m) and its rate (m/s).
    P : casadi.SX
        Gains (K_p, K_d) of (16) (m/s^2 per unit of sat).
    alpha_1, alpha_2 : float
        Exponents of the saturations in (16), alpha_2 = 2 alpha_1 / (1 + alpha_1)
        (dimensionless).

    Returns
    -------
    casadi.SX
        (de/dt, d^2e/dt^2) of (17) (m/s, m/s^2).
    """
    e, de = X[0], X[1]
    x_d = 0.0
    mu = position_control(x_d - e, -de, x_d, P[0], P[1], alpha_1, alpha_2)
    return ca.vertcat(de, -mu)


def check_expressions(X, P, alpha_1, alpha_2):
    """V (18), dV/dt by AD, and residuals (<= 0 holds): ``eq18`` = -V (V > 0 off 0),
    ``eq20`` = dV/dt (eq. 22: dV/dt <= 0), ``eq20_identity`` = ``|dV/dt - rhs(20)|``
    (should be 0 up to rounding).

    Parameters
    ----------
    X : casadi.SX
        State (e, de): position error (m) and its rate (m/s).
    P : casadi.SX
        Gains (K_p, K_d) of (16) (m/s^2 per unit of sat).
    alpha_1, alpha_2 : float
        Exponents of the saturations in (16) (dimensionless).

    Returns
    -------
    dict
        CasADi expressions ``V`` (18), ``dV`` (its AD time derivative along (17)),
        ``field`` (the closed loop (17)) and the residuals ``eq18``, ``eq20``,
        ``eq20_identity``.
    """
    V = P[0] * sat_integral(X[0], alpha_1) + 0.5 * X[1] ** 2
    F = closed_loop_field(X, P, alpha_1, alpha_2)
    dV = ca.jtimes(V, X, F)
    rhs20 = -P[1] * sat(X[1], alpha_2) * X[1]
    return dict(V=V, dV=dV, field=F, eq18=-V, eq20=dV, eq20_identity=ca.fabs(dV - rhs20))


@lru_cache(maxsize=None)
def check_function(alpha_1, alpha_2):
    """``position_checks(X[2], P[2]) -> (V, dV, eq18, eq20, eq20_identity)``.

    Parameters
    ----------
    alpha_1, alpha_2 : float
        Exponents of the saturations in (16) (dimensionless).

    Returns
    -------
    casadi.Function
        ``position_checks`` with inputs ``X`` (2), ``P`` (2) and the outputs
        :data:`OUTPUT_NAMES`.
    """
    X = ca.SX.sym("X", 2)
    P = ca.SX.sym("P", 2)
    ex = check_expressions(X, P, alpha_1, alpha_2)
    return ca.Function("position_checks", [X, P], [ex[k] for k in OUTPUT_NAMES],
                       ["X", "P"], list(OUTPUT_NAMES))


def v_numpy(e, de, K_p, alpha_1):
    """V of (18) with the integral in closed form, in numpy (test oracle).

    Parameters
    ----------
    e : array_like
        Position error e = x_d - x of one axis (m).
    de : array_like
        Its time derivative (m/s).
    K_p : float
        Proportional gain K_p of (16) (m/s^2 per unit of sat).
    alpha_1 : float
        Exponent alpha_1 of (16), in (0, 1) (dimensionless).

    Returns
    -------
    numpy.ndarray
        V of (18), elementwise (m^2/s^2, sat taken as dimensionless).
    """
    e, de = np.asarray(e, float), np.asarray(de, float)
    a = float(alpha_1)
    ae = np.abs(e)
    I = np.where(ae <= 1, ae ** (1 + a) / (1 + a), 1 / (1 + a) + ae - 1)
    return K_p * I + 0.5 * de ** 2
