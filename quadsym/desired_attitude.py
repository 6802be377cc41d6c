"""Desired thrust and attitude from the virtual inputs, eqs. (25)-(27)."""
import casadi as ca

from .quaternion import euler_to_quaternion


def _psi_half(psi_d):
    """cos/sin of psi_d/2 and of psi_d (one trig pair; parameter-only, so hoisted)."""
    ch, sh = ca.cos(psi_d / 2), ca.sin(psi_d / 2)
    return ch, sh, 1 - 2 * sh ** 2, 2 * sh * ch


def desired_thrust_attitude(mu, m, g, psi_d):
    """Eq. (26) as printed: T_d (N), phi_d and theta_d (rad) that realise mu through (25).

    T_d = m sqrt(mu_x^2 + mu_y^2 + (g - mu_z)^2),
    phi_d = arcsin(-m (mu_x sin psi_d - mu_y cos psi_d) / T_d),
    theta_d = arctan(-(mu_x cos psi_d + mu_y sin psi_d) / (g - mu_z)).
    The arcsin argument is clipped to [-1, 1] against rounding (it is within it
    exactly) and the arctan is taken as atan2(., g - mu_z), equal to it while
    g - mu_z > 0, which Remark 2 guarantees.  The controller uses
    :func:`desired_quaternion`, which needs no angles; this is its oracle.

    Parameters
    ----------
    mu : casadi.SX
        (3,) virtual inputs (mu_x, mu_y, mu_z) of eq. (16), m/s^2.
    m : float or casadi.SX
        Mass, kg.
    g : float or casadi.SX
        Gravitational acceleration, m/s^2.
    psi_d : float or casadi.SX
        Desired yaw angle, rad.

    Returns
    -------
    T_d : casadi.SX
        Desired thrust, N.
    phi_d : casadi.SX
        Desired roll angle, rad.
    theta_d : casadi.SX
        Desired pitch angle, rad.
    """
    mux, muy, muz = mu[0], mu[1], mu[2]
    _, _, cp, sp = _psi_half(psi_d)
    T_d = m * ca.sqrt(mux ** 2 + muy ** 2 + (g - muz) ** 2)
    s = -m * (mux * sp - muy * cp) / T_d
    phi_d = ca.asin(ca.fmin(ca.fmax(s, -1.0), 1.0))
    theta_d = ca.atan2(-(mux * cp + muy * sp), g - muz)
    return T_d, phi_d, theta_d


def desired_quaternion(mu, m, g, psi_d):
    """Eqs. (26)-(27) without inverse trigonometry: ``(T_d, q_d)``.

    With b = g - mu_z (> 0 by Remark 2), a = -(mu_x cos psi_d + mu_y sin psi_d) and
    c = mu_x sin psi_d - mu_y cos psi_d, (26) says tan theta_d = a / b and
    sin phi_d = -c / n with n = sqrt(a^2 + b^2 + c^2) = T_d / m.  So, with
    rho = sqrt(a^2 + b^2), cos theta_d = b / rho and cos phi_d = rho / n (both > 0:
    ``|phi_d|, |theta_d| < pi/2``), and the half angles that (27) needs follow from
    cos(x/2) = sqrt((1 + cos x) / 2) >= sqrt(1/2) and sin(x/2) = sin x cos(x/2) / (1 + cos x).
    Equal to euler_to_quaternion(phi_d, theta_d, psi_d) of :func:`desired_thrust_attitude`
    (tested to rounding); four square roots and divisions instead of asin, atan2 and
    two sin/cos pairs, with derivatives bounded everywhere (b > 0), so AD through it
    (the exact Omega_d modes) is safe.

    Parameters
    ----------
    mu : casadi.SX
        (3,) virtual inputs (mu_x, mu_y, mu_z) of eq. (16), m/s^2.
    m : float or casadi.SX
        Mass, kg.
    g : float or casadi.SX
        Gravitational acceleration, m/s^2.
    psi_d : float or casadi.SX
        Desired yaw angle, rad.

    Returns
    -------
    T_d : casadi.SX
        Desired thrust, N.
    q_d : casadi.SX
        (4,) desired attitude quaternion of eq. (27), scalar first.
    """
    mux, muy, muz = mu[0], mu[1], mu[2]
    ch, sh, cp, sp = _psi_half(psi_d)
    a = -(mux * cp + muy * sp)
    b = g - muz
    c = mux * sp - muy * cp
    rho2 = a ** 2 + b ** 2
    rho = ca.sqrt(rho2)
    n = ca.sqrt(rho2 + c ** 2)          # >= rho also after rounding
    # sin(x/2) = sin x / (2 cos(x/2)) = sin x cos(x/2) / (1 + cos x): the division then
    # runs beside the square root instead of after it (shorter dependency chain)
    cf = ca.sqrt((n + rho) / (2 * n))    # cos(phi_d / 2)
    sf = (-c / (n + rho)) * cf           # sin(phi_d / 2)
    ct = ca.sqrt((rho + b) / (2 * rho))  # cos(theta_d / 2)
    st = (a / (rho + b)) * ct            # sin(theta_d / 2)
    q_d = ca.vertcat(
        cf * ct * ch + sf * st * sh,
        sf * ct * ch - cf * st * sh,
        cf * st * ch + sf * ct * sh,
        cf * ct * sh - sf * st * ch)
    return m * n, q_d


def desired_quaternion_from_angles(mu, m, g, psi_d):
    """(26) then (27) literally: ``(T_d, q_d)`` via the angles (the test oracle).

    Parameters
    ----------
    mu : casadi.SX
        (3,) virtual inputs (mu_x, mu_y, mu_z) of eq. (16), m/s^2.
    m : float or casadi.SX
        Mass, kg.
    g : float or casadi.SX
        Gravitational acceleration, m/s^2.
    psi_d : float or casadi.SX
        Desired yaw angle, rad.

    Returns
    -------
    T_d : casadi.SX
        Desired thrust, N.
    q_d : casadi.SX
        (4,) desired attitude quaternion of eq. (27), scalar first.
    """
    T_d, phi_d, theta_d = desired_thrust_attitude(mu, m, g, psi_d)
    return T_d, euler_to_quaternion(phi_d, theta_d, psi_d)
