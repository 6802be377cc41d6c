"""Saturated finite-time position controller, eq. (16) (Theorem 1)."""
from .powers import sat, sig


def position_control(p, v, p_d, K_p, K_d, alpha_1, alpha_2, signed_power=sig):
    """Virtual inputs mu (m/s^2) of eq. (16).

    mu_i = K_pi sat_alpha1(p_di - p_i) + K_di sat_alpha2(-v_i), i = x, y, z.
    Each component is bounded by K_pi + K_di, so K_pz + K_dz < g keeps g - mu_z > 0
    (Remark 2).  ``signed_power`` selects sig (the controller) or a floored variant for
    differentiation (see :func:`quadsym.powers.sig_floored`).

    Parameters
    ----------
    p : casadi.SX or casadi.MX
        Position (3,) in the inertial NED frame (m).
    v : casadi.SX or casadi.MX
        Velocity (3,) in the inertial NED frame (m/s).
    p_d : casadi.SX or casadi.MX
        Desired (set-point) position (3,) (m).
    K_p : casadi.SX or casadi.MX or float
        Position gains K_px, K_py, K_pz (3,) or a scalar (m/s^2, as sat is dimensionless).
    K_d : casadi.SX or casadi.MX or float
        Velocity gains K_dx, K_dy, K_dz (3,) or a scalar (m/s^2).
    alpha_1 : float
        Exponent of the position saturation, in (0, 1) (Theorem 1; dimensionless).
    alpha_2 : float
        Exponent of the velocity saturation, in [0, 1] (Theorem 1: 2 alpha_1 / (1 + alpha_1)).
    signed_power : callable
        ``(x, a) -> sig^a(x)`` used inside :func:`quadsym.powers.sat` (default
        :func:`quadsym.powers.sig`).

    Returns
    -------
    casadi.SX or casadi.MX
        The virtual inputs mu = (mu_x, mu_y, mu_z) (3,) of eq. (16) (m/s^2).
    """
    return (K_p * sat(p_d - p, alpha_1, signed_power)
            + K_d * sat(-v, alpha_2, signed_power))
