"""Lyapunov functions of Theorem 2 (attitude loop): V1 (34), V2 (39) and eqs. (37), (48), (51), (52).

Everything is built on the simulator's own expressions: the closed-loop field is
:func:`quadsym.attitude_control.error_dynamics` (30) driven by the torque of
:func:`quadsym.attitude_control.attitude_control` (32).  Time derivatives are CasADi AD
(``jtimes``) of the Lyapunov functions along that field.

Reading of the paper's powers (r = -2/7: r_2 = 5/7, 1/r_2 = 7/5, r_3 = 3/7).  Powers
whose exponent is a ratio of odd integers are sign-preserving (``sig``); the exponents
1 + r_2 = 12/7 and 1 - r_2 = 2/7 have an even numerator, so ``x^(12/7) = |x|^(12/7)``.
Notation: f = Omega_e, f* = -beta_1 sig^(r_2)(e_v) (36),
xi = sig^(1/r_2)(f) - sig^(1/r_2)(f*) = sig^(1/r_2)(Omega_e) + beta_1^(1/r_2) e_v (38).

The integral of (39),
W(f, f*) = int_{f*}^{f} sig^(2-r_2)(sig^(1/r_2)(s) - sig^(1/r_2)(f*)) ds,
is given three ways: in closed form with the Gauss hypergeometric and incomplete beta
functions (:func:`w_closed_form`, numpy/scipy), by adaptive quadrature
(:func:`w_quadrature`, scipy.integrate.quad) and, inside the CasADi expression that is
differentiated, by Gauss-Jacobi/Gauss-Legendre quadrature split at s = 0
(:func:`w_gauss_legendre`).

The state of the checks is ``X = (e0, e1, e2, e3, Omega_e1, Omega_e2, Omega_e3)`` (error
quaternion, unit, and angular-velocity error in rad/s); the parameters are
``P = (beta_1, beta_2, Omega_d (3), dOmega_d (3))``.  Under (32) the closed loop (30) does
not depend on Omega_d, dOmega_d or J (the feed-forward cancels them); they are
parameters so that a test can show it.
"""
from functools import lru_cache

import casadi as ca
import numpy as np
from scipy import integrate, special

from quadsym.attitude_control import attitude_control, attitude_xi, error_dynamics
from quadsym.params import Vehicle
from quadsym.powers import sig, sig_floored

#: Names of the state of the attitude checks, in order.
STATE_NAMES = ("e0", "e1", "e2", "e3", "We1", "We2", "We3")
#: Names of the parameters of the attitude checks, in order.
PARAM_NAMES = ("beta_1", "beta_2", "Wd1", "Wd2", "Wd3", "dWd1", "dWd2", "dWd3")
#: ``|x|`` floor of the powers at the quadrature nodes (exponents > 1): CasADi differentiates
#: ``sign(x)|x|^a`` as ``a |x|^a / x``, which is 0/0 at x = 0; ``x max(|x|, floor)^(a-1)`` is not.
NODE_FLOOR = 1e-150
#: Gauss-Legendre nodes per half-interval in :func:`w_gauss_legendre`.
GL_NODES = 8


def exponents(r):
    """(r_2, r_3) = (1 + r, 1 + 2 r) of Theorem 2, with r in (-1/2, 0].

    Parameters
    ----------
    r : float
        Exponent r of Theorem 2, in (-1/2, 0] (dimensionless; r = 0 is the PD of Remark 3).

    Returns
    -------
    tuple of float
        (r_2, r_3) = (1 + r, 1 + 2 r) (dimensionless).

    Raises
    ------
    ValueError
        If r is outside (-1/2, 0].
    """
    r = float(r)
    if not -0.5 < r <= 0.0:
        raise ValueError(f"r = {r!r} must be in (-1/2, 0] (Theorem 2; r = 0 is the PD of Remark 3)")
    return 1.0 + r, 1.0 + 2.0 * r


def rho(r):
    """rho = max{2, 2^(1 - r_2)} of eq. (51) (dimensionless); 2 for every r in (-1/2, 0].

    Parameters
    ----------
    r : float
        Exponent r of Theorem 2, in (-1/2, 0] (dimensionless).

    Returns
    -------
    float
        rho of eq. (51) (dimensionless).
    """
    r2, _ = exponents(r)
    return max(2.0, 2.0 ** (1.0 - r2))


# ---- the integral of (39) -----------------------------------------------------------

def w_closed_form(f, f_star, r):
    """W(f, f*) of eq. (39) in closed form (numpy arrays or scalars; result in rad^2/s^2 units of V).

    With u = sig^(1/r_2)(s), ``W = r_2 int_a^b sig^p(u - a) |u|^q du``, a = sig^(1/r_2)(f*),
    b = sig^(1/r_2)(f), p = 2 - r_2, q = r_2 - 1 (p + q = 1).  By symmetry take b >= a;
    then, with L = b - a and B the (complete / incomplete, unregularised) beta function:

    * a > 0:         r_2 a^q L^(p+1)/(p+1) 2F1(-q, p+1; p+2; -L/a)
    * a = 0:         r_2 b^2 / 2
    * a < 0, b <= 0: ``r_2 |a|^2 B(L/|a|; p+1, q+1)``
    * a < 0 < b:     ``r_2 (|a|^2 B(p+1, q+1) + |a|^p b^(q+1)/(q+1) 2F1(-p, q+1; q+2; -b/|a|))``

    Parameters
    ----------
    f : array_like
        Upper limit f = Omega_e,j of the integral (rad/s).
    f_star : array_like
        Lower limit f*_j = -beta_1 sig^(r_2)(e_j) of eq. (36) (rad/s).
    r : float
        Exponent r of Theorem 2, in (-1/2, 0] (dimensionless).

    Returns
    -------
    numpy.ndarray
        W(f, f*), broadcast over ``f`` and ``f_star``.
    """
    r2, _ = exponents(r)
    p, q = 2.0 - r2, r2 - 1.0
    f, f_star = np.broadcast_arrays(np.asarray(f, float), np.asarray(f_star, float))
    a = np.sign(f_star) * np.abs(f_star) ** (1.0 / r2)
    b = np.sign(f) * np.abs(f) ** (1.0 / r2)
    flip = b < a
    a, b = np.where(flip, -a, a), np.where(flip, -b, b)
    L = b - a
    out = np.zeros(np.shape(a))
    if r2 == 1.0:
        return 0.5 * L ** 2
    A = np.abs(a)
    with np.errstate(divide="ignore", invalid="ignore"):
        pos = a > 0
        out = np.where(pos, r2 * A ** q * L ** (p + 1) / (p + 1)
                       * special.hyp2f1(-q, p + 1, p + 2, -L / np.where(pos, a, 1.0)), out)
        zero = a == 0
        out = np.where(zero, r2 * b ** 2 / 2, out)
        neg = a < 0
        Bfull = special.beta(p + 1, q + 1)
        x = np.clip(L / np.where(neg, A, 1.0), 0.0, 1.0)
        both_neg = neg & (b <= 0)
        out = np.where(both_neg, r2 * A ** 2 * special.betainc(p + 1, q + 1, x) * Bfull, out)
        cross = neg & (b > 0)
        out = np.where(cross, r2 * (A ** 2 * Bfull + A ** p * np.abs(b) ** (q + 1) / (q + 1)
                                    * special.hyp2f1(-p, q + 1, q + 2, -np.abs(b) / np.where(neg, A, 1.0))),
                       out)
    return out


def w_quadrature(f, f_star, r, epsrel=1e-12):
    """W(f, f*) of eq. (39) by adaptive quadrature of the integrand as printed (scalars).

    Parameters
    ----------
    f : float
        Upper limit f = Omega_e,j of the integral (rad/s).
    f_star : float
        Lower limit f*_j of eq. (36) (rad/s).
    r : float
        Exponent r of Theorem 2, in (-1/2, 0] (dimensionless).
    epsrel : float
        Relative tolerance of ``scipy.integrate.quad`` (dimensionless).

    Returns
    -------
    float
        W(f, f*).
    """
    r2, _ = exponents(r)
    a = np.sign(f_star) * abs(f_star) ** (1.0 / r2)

    def g(s):
        d = np.sign(s) * abs(s) ** (1.0 / r2) - a
        return np.sign(d) * abs(d) ** (2.0 - r2)

    pts = [0.0] if min(f, f_star) < 0.0 < max(f, f_star) else None
    return integrate.quad(g, f_star, f, points=pts, epsabs=0.0, epsrel=epsrel, limit=200)[0]


def _gl_pieces(f, f_star, nodes, r):
    """Nodes and weights of the split quadrature rule on [f*, f] (``nodes`` per piece).

    Pieces [f*, m] and [m, f] with m = 0 if 0 lies strictly between f* and f, else the
    midpoint.  Near s = f* both integrands of this module behave like ``|s - f*|^(1 - r_2)``
    times a smooth factor, so the first piece uses Gauss-Jacobi nodes for the weight
    t^(1 - r_2) (t = (s - f*)/(m - f*)), with the weight divided back out of the constant
    node weights; the second piece is Gauss-Legendre.  ``nodes`` is an int or a pair.
    Yields (s, weight) pairs whose weights include the interval lengths.
    """
    r2, _ = exponents(r)
    n1, n2 = (nodes, nodes) if np.isscalar(nodes) else nodes
    beta = 1.0 - r2
    x, w = special.roots_jacobi(int(n1), 0.0, beta)     # weight (1 + x)^beta on [-1, 1]
    t = 0.5 * (1.0 + x)
    wt = w * 0.5 ** (1.0 + beta) / t ** beta             # int_0^1 g(t) dt ~ sum wt g(t)
    crossing = (f * f_star) < 0
    m = ca.if_else(crossing, 0.0, 0.5 * (f + f_star))
    for tk, wk in zip(t, wt):
        yield f_star + (m - f_star) * tk, (m - f_star) * wk
    x, w = np.polynomial.legendre.leggauss(int(n2))
    for tk, wk in zip(0.5 * (1.0 + x), 0.5 * w):
        yield m + (f - m) * tk, (f - m) * wk


def w_gauss_legendre(f, f_star, r, a=None, nodes=GL_NODES):
    """W(f, f*) of eq. (39) as a CasADi expression on the rule of :func:`_gl_pieces`.

    ``a`` = sig^(1/r_2)(f*) may be passed as an expression of its own (it is smooth in
    e_v).  With the default 8 + 8 nodes the relative error against :func:`w_closed_form`
    is below 1e-5 over seven decades of (f, f*) (tested).

    Parameters
    ----------
    f : casadi.SX
        Upper limit f = Omega_e,j of the integral (rad/s).
    f_star : casadi.SX
        Lower limit f*_j of eq. (36) (rad/s).
    r : float
        Exponent r of Theorem 2, in (-1/2, 0] (dimensionless).
    a : casadi.SX or None
        sig^(1/r_2)(f*) ((rad/s)^(1/r_2)); None computes it from ``f_star``.
    nodes : int or tuple of int
        Quadrature nodes per piece (Gauss-Jacobi, Gauss-Legendre); one int for both.

    Returns
    -------
    casadi.SX
        W(f, f*) by the split quadrature rule.
    """
    r2, _ = exponents(r)
    if a is None:
        a = sig(f_star, 1.0 / r2)

    def pw(x, e):   # sig^e with e >= 1: exact for |x| >= 1e-150, AD finite at x = 0
        return sig_floored(x, e, NODE_FLOOR)

    total = 0
    for s, wk in _gl_pieces(f, f_star, nodes, r):
        total = total + wk * pw(pw(s, 1.0 / r2) - a, 2.0 - r2)
    return total


# ---- the closed loop and the Lyapunov functions --------------------------------------

def closed_loop_field(X, P, r, J=None):
    """d X/dt of (30) under (32): (de/dt, dOmega_e/dt) in (1/s, rad/s^2).

    Parameters
    ----------
    X : casadi.SX
        State (e0, e1, e2, e3, Omega_e1, Omega_e2, Omega_e3): unit error quaternion (29)
        and angular-velocity error (rad/s).
    P : casadi.SX
        Parameters (beta_1, beta_2, Omega_d (3), dOmega_d (3)): gains of (32), desired
        angular velocity (rad/s) and its derivative (rad/s^2).
    r : float
        Exponent r of Theorem 2, in (-1/2, 0] (dimensionless).
    J : array_like or None
        Inertia matrix (3, 3) (kg m^2); None uses :class:`quadsym.params.Vehicle`'s.

    Returns
    -------
    casadi.SX
        The 7-vector (de/dt, dOmega_e/dt).
    """
    r2, r3 = exponents(r)
    J = ca.DM(Vehicle().J_matrix if J is None else J)
    e, We = X[0:4], X[4:7]
    b1, b2, Wd, dWd = P[0], P[1], P[2:5], P[5:8]
    from quadsym.quaternion import error_rotation
    Omega = We + error_rotation(e) @ Wd
    tau = attitude_control(e, Omega, Wd, dWd, J, b1, b2, r2, r3)
    de, dWe = error_dynamics(e, We, Wd, dWd, J, tau)
    return ca.vertcat(de, dWe)


def v1_expression(X):
    """V1 = (e0 - 1)^2 + e_v.e_v of eq. (34) (= 2 - 2 e0 on the unit sphere).

    Parameters
    ----------
    X : casadi.SX
        State (e0, e_v (3), Omega_e (3)): error quaternion and angular-velocity error (rad/s).

    Returns
    -------
    casadi.SX
        V1 of eq. (34) (dimensionless).
    """
    return (X[0] - 1.0) ** 2 + ca.dot(X[1:4], X[1:4])


def xi_expression(X, P, r):
    """xi = sig^(1/r_2)(Omega_e) + beta_1^(1/r_2) e_v of eq. (38) ((rad/s)^(1/r_2)).

    Parameters
    ----------
    X : casadi.SX
        State (e0, e_v (3), Omega_e (3)): error quaternion and angular-velocity error (rad/s).
    P : casadi.SX
        Parameters (beta_1, beta_2, Omega_d, dOmega_d); only beta_1 (1/s) is used.
    r : float
        Exponent r of Theorem 2, in (-1/2, 0] (dimensionless).

    Returns
    -------
    casadi.SX
        The 3-vector xi of eq. (38).
    """
    r2, _ = exponents(r)
    return attitude_xi(X[4:7], X[1:4], P[0] ** (1.0 / r2), r2)


def v2_expression(X, P, r, f_star=None):
    """V2 of eq. (39) as a CasADi expression (integral by :func:`w_gauss_legendre`).

    ``f_star`` (3-vector) may be given as an expression of its own; by default it is
    f* = -beta_1 sig^(r_2)(e_v).  :func:`check_expressions` passes a free symbol and
    substitutes f*(e_v) after differentiating, i.e. the AD derivative treats the lower
    limit of the integral as fixed.  That is exact, not an approximation: the integrand
    vanishes at s = f*, so dW/df* = 0 (fundamental theorem of calculus); it also keeps
    the unbounded derivative of sig^(r_2) at e_j = 0 out of the AD graph.  The parameter
    a = sig^(1/r_2)(f*) = -beta_1^(1/r_2) e_j is used in this smooth form.

    Parameters
    ----------
    X : casadi.SX
        State (e0, e_v (3), Omega_e (3)): error quaternion and angular-velocity error (rad/s).
    P : casadi.SX
        Parameters (beta_1, beta_2, Omega_d, dOmega_d); only beta_1 (1/s) is used.
    r : float
        Exponent r of Theorem 2, in (-1/2, 0] (dimensionless).
    f_star : casadi.SX or None
        The lower limits f* of eq. (36), 3-vector (rad/s); None computes them from e_v.

    Returns
    -------
    casadi.SX
        V2 of eq. (39).
    """
    r2, _ = exponents(r)
    b1 = P[0]
    ev, We = X[1:4], X[4:7]
    if f_star is None:
        f_star = -b1 * sig(ev, r2)
    total = v1_expression(X)
    for j in range(3):
        a = -b1 ** (1.0 / r2) * ev[j]                      # sig^(1/r2)(f*_j), smooth in e
        total = total + w_gauss_legendre(We[j], f_star[j], r, a=a)
    return total


def check_expressions(X, P, r, J=None):
    """Symbolic V1, V2, their AD derivatives and the residuals of (37), (48), (51), (52).

    Returns a dict of CasADi expressions; a residual <= 0 means the inequality holds:

    * ``eq37`` = dV1/dt + beta_1 sum|e_j|^(1+r_2) - e_v.(f - f*)
    * ``eq48`` = dV2/dt + sum|e_j|^(1+r_2) + sum|xi_j|^(1+r_2)
    * ``eq51`` = V2 - rho (sum e_j^2 + sum xi_j^2)
    * ``eq52`` = dV2/dt + rho^(-(1+r_2)/2) V2^((1+r_2)/2)   (the paper's "2 + tau" is 1 + r_2)

    Parameters
    ----------
    X : casadi.SX
        State (e0, e_v (3), Omega_e (3)): error quaternion and angular-velocity error (rad/s).
    P : casadi.SX
        Parameters (beta_1, beta_2, Omega_d (3) in rad/s, dOmega_d (3) in rad/s^2).
    r : float
        Exponent r of Theorem 2, in (-1/2, 0] (dimensionless).
    J : array_like or None
        Inertia matrix (3, 3) (kg m^2); None uses the default vehicle's.

    Returns
    -------
    dict
        CasADi expressions ``V1``, ``V2``, ``dV1``, ``dV2``, ``field`` and the residuals
        ``eq37``, ``eq48``, ``eq51``, ``eq52``.
    """
    r2, _ = exponents(r)
    F = closed_loop_field(X, P, r, J)
    V1 = v1_expression(X)
    ev, We = X[1:4], X[4:7]
    f_star = -P[0] * sig(ev, r2)
    FS = ca.SX.sym("f_star", 3)          # the lower limits, held fixed under AD (see v2_expression)
    V2s = v2_expression(X, P, r, FS)
    dV1 = ca.jtimes(V1, X, F)
    V2, dV2 = ca.substitute([V2s, ca.jtimes(V2s, X, F)], [FS], [f_star])
    xi = xi_expression(X, P, r)
    pe = ca.sum1(ca.fabs(ev) ** (1.0 + r2))
    px = ca.sum1(ca.fabs(xi) ** (1.0 + r2))
    rh = rho(r)
    k = (1.0 + r2) / 2.0
    return dict(
        V1=V1, V2=V2, dV1=dV1, dV2=dV2, field=F,
        eq37=dV1 + P[0] * pe - ca.dot(ev, We - f_star),
        eq48=dV2 + pe + px,
        eq51=V2 - rh * (ca.dot(ev, ev) + ca.dot(xi, xi)),
        eq52=dV2 + rh ** (-k) * ca.fmax(V2, 0.0) ** k,
    )


CHECK_NAMES = ("eq37", "eq48", "eq51", "eq52")
OUTPUT_NAMES = ("V1", "V2", "dV1", "dV2") + CHECK_NAMES


@lru_cache(maxsize=None)
def check_function(r, J=None):
    """CasADi Function ``attitude_checks(X[7], P[8]) -> (V1, V2, dV1, dV2, eq37, eq48, eq51, eq52)``.

    Parameters
    ----------
    r : float
        Exponent r of Theorem 2, in (-1/2, 0] (dimensionless).
    J : tuple or None
        Inertia matrix (3, 3) as a hashable nested tuple (kg m^2); None uses the default
        vehicle's.

    Returns
    -------
    casadi.Function
        ``attitude_checks`` with inputs ``X`` (7), ``P`` (8) and the outputs
        :data:`OUTPUT_NAMES`.
    """
    X = ca.SX.sym("X", 7)
    P = ca.SX.sym("P", 8)
    ex = check_expressions(X, P, r, None if J is None else np.array(J))
    return ca.Function("attitude_checks", [X, P], ca.cse([ex[k] for k in OUTPUT_NAMES]),
                       ["X", "P"], list(OUTPUT_NAMES))


def params_vector(beta_1, beta_2, Omega_d=(0.0, 0.0, 0.0), dOmega_d=(0.0, 0.0, 0.0)):
    """P in the order of :data:`PARAM_NAMES`.

    Parameters
    ----------
    beta_1 : float
        Attitude gain beta_1 of eqs. (32), (36) (1/s).
    beta_2 : float
        Attitude gain beta_2 of eqs. (32), (47) (1/s for r = 0).
    Omega_d : array_like
        Desired angular velocity, 3-vector (rad/s).
    dOmega_d : array_like
        Its time derivative, 3-vector (rad/s^2).

    Returns
    -------
    numpy.ndarray
        The 8-vector P.
    """
    return np.concatenate([[float(beta_1), float(beta_2)], np.asarray(Omega_d, float),
                           np.asarray(dOmega_d, float)])


def xi_numpy(ev, We, beta_1, r):
    """xi of (38) for arrays of states: numpy's :func:`xi_expression` (same formula, plain powers).

    Parameters
    ----------
    ev : numpy.ndarray
        (N, 3) vector parts e_v of the error quaternion (dimensionless).
    We : numpy.ndarray
        (N, 3) angular-velocity errors Omega_e (rad/s).
    beta_1 : float
        Attitude gain beta_1 > 0 of eqs. (32), (36) (1/s).
    r : float
        Exponent r of Theorem 2, in (-1/2, 0] (dimensionless).

    Returns
    -------
    numpy.ndarray
        (N, 3) xi, (rad/s)^(1/r_2).
    """
    r2, _ = exponents(r)
    return np.sign(We) * np.abs(We) ** (1 / r2) + beta_1 ** (1 / r2) * ev


def v2_numpy(X, beta_1, r):
    """V2 (39) of states X (N, 7) with the integral in closed form (:func:`w_closed_form`).

    Parameters
    ----------
    X : array_like
        States (N, 7): error quaternion (e0, e_v) and angular-velocity error (rad/s).
    beta_1 : float
        Attitude gain beta_1 of eqs. (32), (36) (1/s).
    r : float
        Exponent r of Theorem 2, in (-1/2, 0] (dimensionless).

    Returns
    -------
    numpy.ndarray
        V2 of each state, shape (N,).
    """
    X = np.atleast_2d(np.asarray(X, float))
    r2, _ = exponents(r)
    ev, We = X[:, 1:4], X[:, 4:7]
    f_star = -beta_1 * np.sign(ev) * np.abs(ev) ** r2
    return (X[:, 0] - 1) ** 2 + np.sum(ev ** 2, 1) + np.sum(w_closed_form(We, f_star, r), 1)


# ---- fast path: the same quadrature, dV2/dt by the chain rule instead of AD -------------

def fast_check_expressions(X, P, r, J=None, nodes=GL_NODES):
    """The residuals of :func:`check_expressions` with dV2/dt by the chain rule.

    dW_j/dt = sig^(2-r_2)(xi_j) dOmega_ej/dt - (2 - r_2) M_j da_j/dt, with
    a_j = -beta_1^(1/r_2) e_j and ``M_j = int_{f*}^{f} |sig^(1/r_2)(s) - a_j|^(1-r_2) ds`` on the
    same Gauss-Legendre nodes as W_j, so every node costs two powers, sig^(1/r_2)(s) and
    ``|d|^(1-r_2)``, with ``sig^(2-r_2)(d) = d |d|^(1-r_2)`` (no AD of the quadrature).  Agrees with the AD reference to the quadrature accuracy (tested); it is
    what the throughput benchmark times.

    Parameters
    ----------
    X : casadi.SX
        State (e0, e_v (3), Omega_e (3)): error quaternion and angular-velocity error (rad/s).
    P : casadi.SX
        Parameters (beta_1, beta_2, Omega_d (3) in rad/s, dOmega_d (3) in rad/s^2).
    r : float
        Exponent r of Theorem 2, in (-1/2, 0] (dimensionless).
    J : array_like or None
        Inertia matrix (3, 3) (kg m^2); None uses the default vehicle's.
    nodes : int or tuple of int
        Quadrature nodes per piece of the rule of :func:`w_gauss_legendre`.

    Returns
    -------
    dict
        CasADi expressions ``V1``, ``V2``, ``dV1``, ``dV2`` and the residuals ``eq37``,
        ``eq48``, ``eq51``, ``eq52``.
    """
    r2, _ = exponents(r)
    p = 2.0 - r2
    F = closed_loop_field(X, P, r, J)
    e0, ev, We = X[0], X[1:4], X[4:7]
    b1 = P[0]
    V1 = (e0 - 1.0) ** 2 + ca.dot(ev, ev)
    dV1 = 2.0 * (e0 - 1.0) * F[0] + 2.0 * ca.dot(ev, F[1:4])
    V2, dV2 = V1, dV1
    xi = xi_expression(X, P, r)
    c = b1 ** (1.0 / r2)
    for j in range(3):
        a = -c * ev[j]
        f_star = -b1 * sig(ev[j], r2)
        W, M = 0, 0
        for s, wk in _gl_pieces(We[j], f_star, nodes, r):
            d = sig(s, 1.0 / r2) - a
            adq = ca.fabs(d) ** (p - 1.0)                                 # |d|^(p-1)
            W = W + wk * d * adq                                          # sig^p(d)
            M = M + wk * adq
        V2 = V2 + W
        dV2 = dV2 + sig(xi[j], p) * F[4 + j] - p * M * (-c * F[1 + j])
    pe = ca.sum1(ca.fabs(ev) ** (1.0 + r2))
    px = ca.sum1(ca.fabs(xi) ** (1.0 + r2))
    rh, k = rho(r), (1.0 + r2) / 2.0
    fs = -b1 * sig(ev, r2)
    return dict(V1=V1, V2=V2, dV1=dV1, dV2=dV2,
                eq37=dV1 + b1 * pe - ca.dot(ev, We - fs),
                eq48=dV2 + pe + px,
                eq51=V2 - rh * (ca.dot(ev, ev) + ca.dot(xi, xi)),
                eq52=dV2 + rh ** (-k) * ca.fmax(V2, 0.0) ** k)


@lru_cache(maxsize=None)
def fast_check_function(r, J=None, nodes=GL_NODES, omega_d_zero=False):
    """Like :func:`check_function` (same outputs) with the chain-rule dV2/dt.

    ``omega_d_zero`` builds the expression with Omega_d = dOmega_d = 0 (the entries
    P[2:8] are then ignored): the closed loop does not depend on them (tested), and the
    constant zeros let CasADi drop the feed-forward terms (416 -> 116 operations in the
    field), which is what the throughput benchmark uses.

    Parameters
    ----------
    r : float
        Exponent r of Theorem 2, in (-1/2, 0] (dimensionless).
    J : tuple or None
        Inertia matrix (3, 3) as a hashable nested tuple (kg m^2); None uses the default
        vehicle's.
    nodes : int or tuple of int
        Quadrature nodes per piece of the rule of :func:`w_gauss_legendre`.
    omega_d_zero : bool
        Build with Omega_d = dOmega_d = 0 (P[2:8] ignored).

    Returns
    -------
    casadi.Function
        ``attitude_checks_fast`` with inputs ``X`` (7), ``P`` (8) and the outputs
        :data:`OUTPUT_NAMES`.
    """
    X = ca.SX.sym("X", 7)
    P = ca.SX.sym("P", 8)
    Pb = ca.vertcat(P[0], P[1], ca.SX.zeros(6)) if omega_d_zero else P
    ex = fast_check_expressions(X, Pb, r, None if J is None else np.array(J), nodes=nodes)
    return ca.Function("attitude_checks_fast", [X, P], ca.cse([ex[k] for k in OUTPUT_NAMES]),
                       ["X", "P"], list(OUTPUT_NAMES))
