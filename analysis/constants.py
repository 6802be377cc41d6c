"""The constants of the proof of Theorem 2: rho (51), c_1 (41), c_2 (45), and beta_2 >= 1 + c_1 + c_2 (47).

The paper says only "for a positive constant c_1 (c_2)", obtained from Lemmas 3 and 4.
Here they are computed by following the printed chain of inequalities with the
Lemma 4 weight gamma chosen so that the ``|e_j|^(1+r_2)`` coefficient is exactly 1/2 (as
(41) and (45) require); that choice fixes c_1 and c_2.

* (41): ``2^(1-r_2) |e||xi|^r_2 <= 1/2 |e|^(1+r_2) + c_1 |xi|^(1+r_2)``, Lemma 4 with
  (c, d) = (1, r_2): gamma_1 = (1 + r_2) / (2 * 2^(1-r_2)),
  c_1 = 2^(1-r_2) r_2/(1 + r_2) gamma_1^(-1/r_2).
* (45): with K = k beta_1^(1/r_2)/2 * 2^(1-r_2) the product of (43) and (44) is
  ``K sum_j sum_k (|xi_k|^r_2 + beta_1 |e_k|^r_2) |xi_j|``; Lemma 4 on each of the 9 + 9
  cross terms gives c_2 = 3 K + 3 K beta_1 gamma_2^(-r_2)/(1 + r_2), with
  gamma_2 = (1 + r_2) / (6 r_2 K beta_1).  ``k`` = 1 as printed in (40); the derivative
  of the integral in (39) with respect to its parameter carries a factor (2 - r_2)
  that (40) omits, so ``corrected=True`` uses k = 2 - r_2.
"""
from .attitude_lyapunov import exponents, rho


def c1(r):
    """c_1 of (41) (dimensionless).

    Parameters
    ----------
    r : float
        Exponent r of Theorem 2, in (-1/2, 0] (dimensionless; r_2 = 1 + r).

    Returns
    -------
    float
        The constant c_1 of eq. (41) (dimensionless).
    """
    r2, _ = exponents(r)
    k = 2.0 ** (1.0 - r2)
    gamma = (1.0 + r2) / (2.0 * k)
    return k * r2 / (1.0 + r2) * gamma ** (-1.0 / r2)


def c2(beta_1, r, corrected=True):
    """c_2 of (45) for gain beta_1 (dimensionless); see the module docstring.

    Parameters
    ----------
    beta_1 : float
        Attitude gain beta_1 of eqs. (32), (36) (1/s).
    r : float
        Exponent r of Theorem 2, in (-1/2, 0] (dimensionless).
    corrected : bool
        Whether to include the factor (2 - r_2) that (40) omits (k = 2 - r_2); False
        follows (40) as printed (k = 1).

    Returns
    -------
    float
        The constant c_2 of eq. (45) (dimensionless).
    """
    r2, _ = exponents(r)
    k = (2.0 - r2) if corrected else 1.0
    K = k * beta_1 ** (1.0 / r2) / 2.0 * 2.0 ** (1.0 - r2)
    gamma = (1.0 + r2) / (6.0 * r2 * K * beta_1)
    return 3.0 * K + 3.0 * K * beta_1 * gamma ** (-r2) / (1.0 + r2)


def ev_zero_coefficient(beta_1, r):
    """k with ``dV2/dt = (k - beta_2) sum_j |Omega_e,j|^(1 + 1/r_2)`` on the set e_v = 0 (e0 = 1).

    There f* = 0, ``M_j = int_0^f |s|^((1-r_2)/r_2) ds = r_2 sig^(1/r_2)(f_j)`` and
    de_j/dt = Omega_e,j / 2, so the chain rule of (39) gives k = (2 - r_2) r_2 beta_1^(1/r_2) / 2.
    V2 increases on e_v = 0 whenever beta_2 < k, and (48) needs beta_2 >= k + 1 there.

    Parameters
    ----------
    beta_1 : float
        Attitude gain beta_1 of eqs. (32), (36) (1/s).
    r : float
        Exponent r of Theorem 2, in (-1/2, 0] (dimensionless).

    Returns
    -------
    float
        The coefficient k = (2 - r_2) r_2 beta_1^(1/r_2) / 2 of ``sum_j |Omega_e,j|^(1 + 1/r_2)``.
    """
    r2, _ = exponents(r)
    return (2.0 - r2) * r2 * beta_1 ** (1.0 / r2) / 2.0


def proof_constants(beta_1, beta_2, r):
    """Dict of rho, c_1, c_2 (printed and corrected), the bound on beta_2 and whether the
    gains meet the proof's conditions beta_1 >= 2 (46-48) and beta_2 >= 1 + c_1 + c_2 (47).

    Parameters
    ----------
    beta_1 : float
        Attitude gain beta_1 of eqs. (32), (36) (1/s).
    beta_2 : float
        Attitude gain beta_2 of eqs. (32), (47) (1/s for r = 0).
    r : float
        Exponent r of Theorem 2, in (-1/2, 0] (dimensionless).

    Returns
    -------
    dict
        ``rho`` (51), ``c1`` (41), ``c2_as_printed`` and ``c2_corrected`` (45), the lower
        bounds ``beta_2_min_as_printed`` / ``beta_2_min_corrected`` of (47), the gains, the
        flags ``meets_beta_1_condition`` and ``meets_beta_2_condition``, the e_v = 0
        coefficient ``ev_zero_k`` and the bounds it implies, and a ``method`` note.
    """
    a, b = c1(r), c2(beta_1, r, corrected=False)
    bc = c2(beta_1, r, corrected=True)
    return dict(
        rho=rho(r), c1=a, c2_as_printed=b, c2_corrected=bc,
        beta_2_min_as_printed=1.0 + a + b, beta_2_min_corrected=1.0 + a + bc,
        beta_1=float(beta_1), beta_2=float(beta_2), r=float(r),
        meets_beta_1_condition=bool(beta_1 >= 2.0),
        meets_beta_2_condition=bool(beta_2 >= 1.0 + a + bc),
        ev_zero_k=ev_zero_coefficient(beta_1, r),
        beta_2_min_for_dV2_negative_on_ev_zero=ev_zero_coefficient(beta_1, r),
        beta_2_min_for_eq48_on_ev_zero=1.0 + ev_zero_coefficient(beta_1, r),
        method=("Lemma 4 weights chosen so that the |e_j|^(1+r_2) coefficients in (41) and "
                "(45) are exactly 1/2; (45) bounds each of the 18 cross terms of (43)x(44) "
                "separately; 'corrected' includes the factor (2 - r_2) missing in (40)"),
    )
