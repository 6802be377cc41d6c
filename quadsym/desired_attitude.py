"""Desired thrust and attitude from the virtual inputs, eqs. (25)-(27)."""
import casadi as ca

from .quaternion import euler_to_quaternion


def desired_thrust_attitude(mu, m, g, psi_d):
    """Eq. (26): T_d (N), phi_d and theta_d (rad) that realise mu through eq. (25).

    T_d = m sqrt(mu_x^2 + mu_y^2 + (g - mu_z)^2),
    phi_d = arcsin(-m (mu_x sin psi_d - mu_y cos psi_d) / T_d),
    theta_d = arctan(-(mu_x cos psi_d + mu_y sin psi_d) / (g - mu_z)).
    The arcsin argument is clipped to [-1, 1] against rounding (it is within it
    exactly) and the arctan is taken as atan2(., g - mu_z), equal to it while
    g - mu_z > 0, which Remark 2 guarantees.
    """
    mux, muy, muz = mu[0], mu[1], mu[2]
    # cos/sin of psi_d from the half angle that (27) needs anyway (one trig pair, not two)
    ch, sh = ca.cos(psi_d / 2), ca.sin(psi_d / 2)
    cp, sp = 1 - 2 * sh ** 2, 2 * sh * ch
    T_d = m * ca.sqrt(mux ** 2 + muy ** 2 + (g - muz) ** 2)
    s = -m * (mux * sp - muy * cp) / T_d
    phi_d = ca.asin(ca.fmin(ca.fmax(s, -1.0), 1.0))
    theta_d = ca.atan2(-(mux * cp + muy * sp), g - muz)
    return T_d, phi_d, theta_d


def desired_quaternion(mu, m, g, psi_d):
    """Eq. (27): q_d from (phi_d, theta_d, psi_d) with the Z-Y-X convention of quaternion.py."""
    T_d, phi_d, theta_d = desired_thrust_attitude(mu, m, g, psi_d)
    return T_d, phi_d, theta_d, euler_to_quaternion(phi_d, theta_d, psi_d)
