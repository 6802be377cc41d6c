"""Finite-time attitude controller, eq. (32), and the error dynamics (30) (Theorem 2)."""
import casadi as ca

from .powers import sig
from .quaternion import E, error_rotation, skew


def angular_velocity_error(e, Omega, Omega_d):
    """Omega_e = Omega - C Omega_d of eq. (30) (rad/s), with C = R(e)^T."""
    return Omega - error_rotation(e) @ Omega_d


def attitude_control(e, Omega, Omega_d, dOmega_d, J, beta_1, beta_2, r_2, r_3, signed_power=sig):
    """Control torque tau (N m) of eq. (32).

    ::

        tau = -beta_2 J (Omega_e^(1/r_2) + beta_1^(1/r_2) e_v)^(r_3)
              + Omega x J Omega - J (Omega_e^x C Omega_d - C dOmega_d/dt),

    with the fractional powers taken elementwise as sig^a (Definition 1): for
    r = -2/7 they are ratios of odd integers (7/5, 3/7), where sig^a(x) = x^a.
    r_2 = r_3 = 1 is the PD of Remark 3: tau = -beta_2 J (Omega_e + beta_1 e_v) + ...
    """
    C = error_rotation(e)
    Omega_e = Omega - C @ Omega_d
    xi = signed_power(Omega_e, 1.0 / r_2) + signed_power(beta_1, 1.0 / r_2) * e[1:4]  # beta_1 > 0
    feedforward = ca.cross(Omega, J @ Omega) - J @ (skew(Omega_e) @ (C @ Omega_d) - C @ dOmega_d)
    return -beta_2 * (J @ signed_power(xi, r_3)) + feedforward


def error_dynamics(e, Omega_e, Omega_d, dOmega_d, J, tau, disturbance=0):
    """Eq. (30): (de/dt, dOmega_e/dt) for a torque tau (N m) and an optional torque disturbance.

    J dOmega_e/dt = -Omega x J Omega + J (Omega_e^x C Omega_d - C dOmega_d) + tau,
    de/dt = 1/2 E(e) Omega_e, with Omega = Omega_e + C Omega_d.
    """
    C = error_rotation(e)
    Omega = Omega_e + C @ Omega_d
    rhs = -ca.cross(Omega, J @ Omega) + J @ (skew(Omega_e) @ (C @ Omega_d) - C @ dOmega_d) + tau + disturbance
    return 0.5 * E(e) @ Omega_e, ca.solve(J, rhs)
