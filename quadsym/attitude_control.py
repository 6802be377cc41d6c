"""Finite-time attitude controller, eq. (32), and the error dynamics (30) (Theorem 2)."""
import casadi as ca

from .powers import sig
from .quaternion import E, error_rotation, skew


def angular_velocity_error(e, Omega, Omega_d):
    """Omega_e = Omega - C Omega_d of eq. (30) (rad/s), with C = R(e)^T.

    Parameters
    ----------
    e : casadi.SX
        (4,) quaternion error of eq. (29), scalar first.
    Omega : casadi.SX
        (3,) body angular velocity, rad/s.
    Omega_d : casadi.SX
        (3,) desired angular velocity of eq. (28), rad/s.

    Returns
    -------
    casadi.SX
        (3,) angular velocity error Omega_e, rad/s.
    """
    return Omega - error_rotation(e) @ Omega_d


def attitude_xi(Omega_e, e_v, beta_1_power, r_2, signed_power=sig):
    """xi = sig^(1/r_2)(Omega_e) + beta_1^(1/r_2) e_v, the argument of sig^(r_3) in eq. (32).

    The same xi is that of the proof, eq. (38): sig^(1/r_2)(f) - sig^(1/r_2)(f*) with
    f = Omega_e and f* = -beta_1 sig^(r_2)(e_v).  The one builder of it: the controller
    (:func:`attitude_control`), the Lyapunov checks and the SIL divergence analysis call it.

    Parameters
    ----------
    Omega_e : casadi.SX
        (3,) angular velocity error of eq. (30), rad/s.
    e_v : casadi.SX
        (3,) vector part of the quaternion error of eq. (29), dimensionless.
    beta_1_power : float or casadi.SX
        beta_1^(1/r_2) of the gain beta_1 > 0 ((1/s)^(1/r_2)), computed by the caller: the
        controller takes ``signed_power(beta_1, 1 / r_2)``, the Lyapunov checks a plain
        power of their parameter (the two agree to a few ulp; each keeps its own rounding).
    r_2 : float
        Exponent r_2 = 1 + r of eq. (36), dimensionless (structural).
    signed_power : callable
        ``signed_power(x, a)``, the elementwise sig^a of eq. (11) (default
        :func:`quadsym.powers.sig`).

    Returns
    -------
    casadi.SX
        (3,) xi, (rad/s)^(1/r_2).
    """
    return signed_power(Omega_e, 1.0 / r_2) + beta_1_power * e_v


def attitude_control(e, Omega, Omega_d, dOmega_d, J, beta_1, beta_2, r_2, r_3, signed_power=sig):
    """Control torque tau (N m) of eq. (32).

    ::

        tau = -beta_2 J (Omega_e^(1/r_2) + beta_1^(1/r_2) e_v)^(r_3)
              + Omega x J Omega - J (Omega_e^x C Omega_d - C dOmega_d/dt),

    with the fractional powers taken elementwise as sig^a (Definition 1): for
    r = -2/7 they are ratios of odd integers (7/5, 3/7), where sig^a(x) = x^a.
    r_2 = r_3 = 1 is the PD of Remark 3: tau = -beta_2 J (Omega_e + beta_1 e_v) + ...

    Parameters
    ----------
    e : casadi.SX
        (4,) quaternion error of eq. (29), scalar first.
    Omega : casadi.SX
        (3,) body angular velocity, rad/s.
    Omega_d : casadi.SX
        (3,) desired angular velocity of eq. (28), rad/s.
    dOmega_d : casadi.SX
        (3,) its time derivative dOmega_d/dt, rad/s^2.
    J : casadi.SX or casadi.DM
        (3, 3) inertia matrix, kg m^2.
    beta_1 : float or casadi.SX
        Attitude gain beta_1 > 0 of eqs. (32), (36) (1/s for r = 0).
    beta_2 : float or casadi.SX
        Attitude gain beta_2 of eqs. (32), (47) (1/s for r = 0).
    r_2 : float
        Exponent r_2 = 1 + r of eq. (36), dimensionless (structural).
    r_3 : float
        Exponent r_3 = 1 + 2 r of eq. (47), dimensionless (structural).
    signed_power : callable
        ``signed_power(x, a)``, the elementwise sig^a of eq. (11) (default
        :func:`quadsym.powers.sig`; a floored variant where derivatives are needed).

    Returns
    -------
    casadi.SX
        (3,) control torque tau, N m.
    """
    C = error_rotation(e)
    Omega_e = Omega - C @ Omega_d
    xi = attitude_xi(Omega_e, e[1:4], signed_power(beta_1, 1.0 / r_2), r_2, signed_power)  # beta_1 > 0
    feedforward = ca.cross(Omega, J @ Omega) - J @ (skew(Omega_e) @ (C @ Omega_d) - C @ dOmega_d)
    return -beta_2 * (J @ signed_power(xi, r_3)) + feedforward


def error_dynamics(e, Omega_e, Omega_d, dOmega_d, J, tau, disturbance=0):
    """Eq. (30): (de/dt, dOmega_e/dt) for a torque tau (N m) and an optional torque disturbance.

    J dOmega_e/dt = -Omega x J Omega + J (Omega_e^x C Omega_d - C dOmega_d) + tau,
    de/dt = 1/2 E(e) Omega_e, with Omega = Omega_e + C Omega_d.

    Parameters
    ----------
    e : casadi.SX
        (4,) quaternion error of eq. (29), scalar first.
    Omega_e : casadi.SX
        (3,) angular velocity error, rad/s.
    Omega_d : casadi.SX
        (3,) desired angular velocity, rad/s.
    dOmega_d : casadi.SX
        (3,) its time derivative, rad/s^2.
    J : casadi.SX or casadi.DM
        (3, 3) inertia matrix, kg m^2.
    tau : casadi.SX
        (3,) control torque, N m.
    disturbance : float or casadi.SX
        (3,) torque disturbance added to tau, N m (default 0).

    Returns
    -------
    de : casadi.SX
        (4,) quaternion error rate de/dt, 1/s.
    dOmega_e : casadi.SX
        (3,) angular velocity error rate dOmega_e/dt, rad/s^2.
    """
    C = error_rotation(e)
    Omega = Omega_e + C @ Omega_d
    rhs = -ca.cross(Omega, J @ Omega) + J @ (skew(Omega_e) @ (C @ Omega_d) - C @ dOmega_d) + tau + disturbance
    return 0.5 * E(e) @ Omega_e, ca.solve(J, rhs)
