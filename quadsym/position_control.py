"""Saturated finite-time position controller, eq. (16) (Theorem 1)."""
from .powers import sat, sig


def position_control(p, v, p_d, K_p, K_d, alpha_1, alpha_2, signed_power=sig):
    """Virtual inputs mu (m/s^2) of eq. (16).

    mu_i = K_pi sat_alpha1(p_di - p_i) + K_di sat_alpha2(-v_i), i = x, y, z.
    Each component is bounded by K_pi + K_di, so K_pz + K_dz < g keeps g - mu_z > 0
    (Remark 2).  ``signed_power`` selects sig (the controller) or a floored variant for
    differentiation (see :func:`quadsym.powers.sig_floored`).
    """
    return (K_p * sat(p_d - p, alpha_1, signed_power)
            + K_d * sat(-v, alpha_2, signed_power))
