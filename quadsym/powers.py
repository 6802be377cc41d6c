"""Signed powers and saturations of Definitions 1 and 2 (eqs. 11-12), as CasADi expressions.

The exponent is a Python number fixed when the expression is built (it is structural):
an exponent of exactly 1 gives the plain linear expression, so that the PD baseline of
Remark 3 is linear and differentiates correctly at 0 (CasADi differentiates
``sign(x)*|x|`` to 0 at x = 0).
"""
import casadi as ca

from .validation import ParameterError


def _check_exponent(a, rule_low=0.0):
    a = float(a)
    if not (a >= rule_low) or a != a or a in (float("inf"),):
        raise ParameterError(f"exponent a = {a!r} must be a finite number >= {rule_low}")
    return a


def sig(x, a):
    """``sig^a(x) = sign(x) |x|^a``, elementwise (Definition 1, eq. 11).

    The value at 0 is 0 for every a >= 0 except a = 0, where it is sign(0) = 0.  For
    0 < a < 1 the derivative at 0 is unbounded (CasADi returns NaN there); use
    :func:`sig_floored` where a derivative is needed.

    Parameters
    ----------
    x : casadi.SX or casadi.MX
        The argument (scalar or vector, in the unit of the quantity it is applied to).
    a : float
        The exponent alpha >= 0 (dimensionless), fixed when the expression is built.

    Returns
    -------
    casadi.SX or casadi.MX
        ``sign(x) |x|^a``, elementwise, the shape of ``x`` (``x`` itself for a = 1).

    Raises
    ------
    ValueError
        If ``a`` is not a finite number >= 0.
    """
    a = _check_exponent(a)
    if a == 1.0:
        return x
    if a == 0.0:
        return ca.sign(x)
    # copysign(|x|^a, x): the same value as sign(x) |x|^a for every x (also +-0 and NaN),
    # one bit operation in C instead of a branchy sign() and a multiplication
    return ca.copysign(abs_power(ca.fabs(x), a), x)


def abs_power(y, a):
    """y^a for y >= 0 and a fixed a > 0, exactly 0 at y = 0, in the cheapest exact form.

    Quarter-integer exponents below 1 (1/4, 1/2, 3/4 -- the paper's alpha_1) by square
    roots: sqrt(sqrt(y)), sqrt(y), sqrt(y) sqrt(sqrt(y)) (within 2 ulp; a fraction of the
    cost of exp/log).  Any other exponent as exp(a log y): a third cheaper than pow() in
    the generated C, equal to it within a few ulp for the y <= ~1e3 that occur here, and
    exactly 0 at y = 0 (log 0 = -inf, exp(-inf) = 0).

    Parameters
    ----------
    y : casadi.SX or casadi.MX
        The base, >= 0 (elementwise; typically ``|x|`` of :func:`sig`).
    a : float
        The exponent > 0 (dimensionless), fixed when the expression is built.

    Returns
    -------
    casadi.SX or casadi.MX
        ``y^a``, elementwise, the shape of ``y``.
    """
    if a == 0.25:
        return ca.sqrt(ca.sqrt(y))
    if a == 0.5:
        return ca.sqrt(y)
    if a == 0.75:
        r = ca.sqrt(y)
        return r * ca.sqrt(r)   # not sqrt(y sqrt(y)): y^1.5 underflows for y < 1e-205
    return ca.exp(a * ca.log(y))


def sig_floored(x, a, floor):
    """sig^a with ``|x|`` floored at ``floor`` inside the power: ``x * max(|x|, floor)^(a-1)``.

    Equal to sig^a(x) for ``|x| >= floor``, linear (slope floor^(a-1)) inside; its
    derivatives are bounded (by ``a floor^(a-1)`` and ``|a-1| floor^(a-2)`` ...), so AD through
    it never yields NaN or Inf.  Used only where the paper's controller must be
    differentiated (exact Omega_d, analysis).

    Parameters
    ----------
    x : casadi.SX or casadi.MX
        The argument (scalar or vector, in the unit of the quantity it is applied to).
    a : float
        The exponent alpha >= 0 (dimensionless), fixed when the expression is built.
    floor : float
        The floor of ``|x|`` inside the power, > 0 (the unit of ``x``); unused for a = 1.

    Returns
    -------
    casadi.SX or casadi.MX
        ``x max(|x|, floor)^(a-1)``, elementwise, the shape of ``x``.

    Raises
    ------
    ValueError
        If ``a`` is not a finite number >= 0, or ``floor`` is not > 0.
    """
    a = _check_exponent(a)
    if a == 1.0:
        return x
    if not floor > 0:
        raise ParameterError(f"floor = {floor!r} must be > 0")
    return x * ca.fmax(ca.fabs(x), floor) ** (a - 1.0)


def sat(x, a, signed_power=sig):
    """``sat_a(x) = sign(x)`` for ``|x| > 1``, ``sig^a(x)`` for ``|x| <= 1`` (Definition 2, eq. 12).

    Written branch-free as sig^a(clip(x, -1, 1)), which is the same function.

    Parameters
    ----------
    x : casadi.SX or casadi.MX
        The argument (scalar or vector; e.g. a position error in m or a velocity in m/s).
    a : float
        The exponent alpha in [0, 1] (dimensionless), fixed when the expression is built.
    signed_power : callable
        ``(x, a) -> sig^a(x)`` applied to the clipped argument: :func:`sig` (the paper's
        function), or a floored variant such as ``lambda x, a: sig_floored(x, a, floor)``
        for differentiation.

    Returns
    -------
    casadi.SX or casadi.MX
        ``sat_a(x)``, elementwise, the shape of ``x``, within [-1, 1].

    Raises
    ------
    ValueError
        If ``a`` is not a finite number in [0, 1].
    """
    a = _check_exponent(a)
    if not a <= 1.0:
        raise ParameterError(f"exponent a = {a!r} of sat_a must be in [0, 1] (Definition 2)")
    return signed_power(ca.fmin(ca.fmax(x, -1.0), 1.0), a)
