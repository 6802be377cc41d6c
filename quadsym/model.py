"""The quadrotor plant of section 2.2 as CasADi expressions: eqs. (3), (7)-(10).

Frames: inertial NED (z down, gravity +g along z); body frame with thrust along -b_z.
State order is :data:`quadsym.layout.STATE_NAMES`.
"""
import casadi as ca

from . import layout
from .quaternion import E, rotation_matrix


def position_dynamics_euler(T, m, g, phi, theta, psi):
    """Eq. (3) as printed: (x'', y'', z'') from thrust T (N) and Z-Y-X Euler angles (rad).

    Parameters
    ----------
    T : float or casadi.SX
        Total thrust, N.
    m : float or casadi.SX
        Mass, kg.
    g : float or casadi.SX
        Gravitational acceleration, m/s^2.
    phi, theta, psi : float or casadi.SX
        Roll, pitch and yaw angles (Z-Y-X Euler angles), rad.

    Returns
    -------
    casadi.SX
        (3,) acceleration (x'', y'', z'') in the inertial NED frame, m/s^2.
    """
    return ca.vertcat(
        -T / m * (ca.cos(phi) * ca.sin(theta) * ca.cos(psi) + ca.sin(phi) * ca.sin(psi)),
        -T / m * (ca.cos(phi) * ca.sin(theta) * ca.sin(psi) - ca.sin(phi) * ca.cos(psi)),
        -T / m * ca.cos(phi) * ca.cos(theta) + g)


def position_dynamics(T, m, g, q):
    """Eq. (3) written with the quaternion: p'' = g e3 - (T/m) R(q) e3 (m/s^2).

    Identical to :func:`position_dynamics_euler` with the Euler angles of eq. (6).

    Parameters
    ----------
    T : float or casadi.SX
        Total thrust, N.
    m : float or casadi.SX
        Mass, kg.
    g : float or casadi.SX
        Gravitational acceleration, m/s^2.
    q : casadi.SX
        (4,) unit attitude quaternion, scalar first, body -> inertial (eq. 4).

    Returns
    -------
    casadi.SX
        (3,) acceleration p'' in the inertial NED frame, m/s^2.
    """
    return ca.vertcat(0, 0, g) - (T / m) * rotation_matrix(q)[:, 2]


def attitude_dynamics(J, Omega, tau, J_inv=None):
    """Eq. (7), first line: dOmega/dt = J^-1 (-Omega x J Omega + tau) (rad/s^2).

    ``J_inv``, if given, is used instead of solving with J (the simulator passes it).

    Parameters
    ----------
    J : casadi.SX or casadi.DM
        (3, 3) inertia matrix, kg m^2.
    Omega : casadi.SX
        (3,) body angular velocity, rad/s.
    tau : casadi.SX
        (3,) torque acting on the body, N m.
    J_inv : casadi.SX or casadi.DM, optional
        (3, 3) inverse of ``J``, 1/(kg m^2); None solves with ``J``.

    Returns
    -------
    casadi.SX
        (3,) angular acceleration dOmega/dt, rad/s^2.
    """
    rhs = -ca.cross(Omega, J @ Omega) + tau
    return ca.solve(J, rhs) if J_inv is None else J_inv @ rhs


def quaternion_kinematics(q, Omega):
    """Eq. (7), second line: dq/dt = 1/2 E(q) Omega.

    Parameters
    ----------
    q : casadi.SX
        (4,) attitude quaternion, scalar first (eq. 4).
    Omega : casadi.SX
        (3,) body angular velocity, rad/s.

    Returns
    -------
    casadi.SX
        (4,) quaternion rate dq/dt, 1/s.
    """
    return 0.5 * E(q) @ Omega


#: Rotor 1's arm direction (cos, sin) on the paper's "+" frame (quadsym.params.FRAME_ARM).
PLUS_ARM = (1.0, 0.0)


def arm_coefficients(arm=PLUS_ARM):
    """Roll and pitch lever coefficients of rotors 1-4, in units of d: (cr, cp).

    Rotor i sits at d (cos a_i, sin a_i) in the body frame (x forward, y right), with
    a_1 the arm angle of ``arm = (cos a_1, sin a_1)`` and a_(i+1) = a_i - 90 deg.  Its
    lift b w_i^2 along -z makes the torque r x F = b w_i^2 (-y_i, x_i, 0), so
    cr_i = -sin a_i and cp_i = cos a_i: ``cr = (-s, c, s, -c)``, ``cp = (c, s, -c, -s)``.
    The "+" frame (c, s) = (1, 0) gives (10)'s rows (0, 1, 0, -1) and (1, 0, -1, 0); the
    "x" frame (c, s) = (1, 1)/sqrt(2).

    Parameters
    ----------
    arm : tuple of (float or casadi.SX)
        (cos a_1, sin a_1) of rotor 1's arm angle (dimensionless).

    Returns
    -------
    cr, cp : tuple of 4
        The roll and pitch coefficients of rotors 1-4 (dimensionless).
    """
    c, s = arm
    return (-s, c, s, -c), (c, s, -c, -s)


def mixer_matrix(b, kappa, d, arm=PLUS_ARM):
    """The 4x4 matrix of eq. (10): [T, tau1, tau2, tau3] = M [w1^2, w2^2, w3^2, w4^2].

    With the default ``arm`` it is (10) as printed ("+" frame); another arm direction
    turns the rotors about the body z axis (:func:`arm_coefficients`; the "x" frame).

    Parameters
    ----------
    b : float or casadi.SX
        Rotor lift coefficient, N s^2/rad^2.
    kappa : float or casadi.SX
        Rotor drag-torque coefficient, N m s^2/rad^2.
    d : float or casadi.SX
        Distance from each rotor to the centre of mass, m.
    arm : tuple of (float or casadi.SX)
        (cos, sin) of rotor 1's arm angle (:data:`quadsym.params.FRAME_ARM`).

    Returns
    -------
    casadi.SX
        (4, 4) mixer matrix M of eq. (10).
    """
    if _is_plus(arm):
        return ca.vertcat(
            ca.horzcat(b, b, b, b),
            ca.horzcat(0, d * b, 0, -d * b),
            ca.horzcat(d * b, 0, -d * b, 0),
            ca.horzcat(kappa, -kappa, kappa, -kappa))
    db = d * b
    cr, cp = arm_coefficients(arm)
    return ca.vertcat(
        ca.horzcat(b, b, b, b),
        ca.horzcat(*(c * db for c in cr)),
        ca.horzcat(*(c * db for c in cp)),
        ca.horzcat(kappa, -kappa, kappa, -kappa))


def _is_plus(arm):
    """``arm`` is the "+" frame as numbers (then (10) keeps its structural zeros)."""
    return all(isinstance(a, (int, float)) for a in arm) and tuple(map(float, arm)) == PLUS_ARM


def mixer(w_sq, b, kappa, d, arm=PLUS_ARM):
    """Eq. (10): thrust (N) and torques (N m) from squared rotor speeds (rad^2/s^2).

    Parameters
    ----------
    w_sq : casadi.SX
        (4,) squared rotor speeds w_i^2, rad^2/s^2.
    b : float or casadi.SX
        Rotor lift coefficient, N s^2/rad^2.
    kappa : float or casadi.SX
        Rotor drag-torque coefficient, N m s^2/rad^2.
    d : float or casadi.SX
        Distance from each rotor to the centre of mass, m.
    arm : tuple of (float or casadi.SX)
        (cos, sin) of rotor 1's arm angle (:func:`mixer_matrix`).

    Returns
    -------
    casadi.SX
        (4,) [T (N), tau1, tau2, tau3 (N m)].
    """
    return mixer_matrix(b, kappa, d, arm) @ w_sq


def mixer_inverse(T, tau, b, kappa, d, arm=PLUS_ARM):
    """Inverse of eq. (10) in closed form: squared rotor speeds for a thrust and torque.

    w_i^2 = T/4b + (cr_i tau1 + cp_i tau2)/2db + s_i tau3/4k, with the lever coefficients
    of :func:`arm_coefficients` (their rows are orthogonal with squared norm 2 on either
    frame) and s = (1, -1, 1, -1).  On the "+" frame:
    w1^2 = T/4b + tau2/2db + tau3/4k,  w2^2 = T/4b + tau1/2db - tau3/4k,
    w3^2 = T/4b - tau2/2db + tau3/4k,  w4^2 = T/4b - tau1/2db - tau3/4k.
    May be negative (end of section 3); clipping is the caller's decision.

    Parameters
    ----------
    T : float or casadi.SX
        Total thrust, N.
    tau : casadi.SX
        (3,) body torque, N m.
    b : float or casadi.SX
        Rotor lift coefficient, N s^2/rad^2.
    kappa : float or casadi.SX
        Rotor drag-torque coefficient, N m s^2/rad^2.
    d : float or casadi.SX
        Distance from each rotor to the centre of mass, m.
    arm : tuple of (float or casadi.SX)
        (cos, sin) of rotor 1's arm angle (:func:`mixer_matrix`).

    Returns
    -------
    casadi.SX
        (4,) squared rotor speeds w_i^2, rad^2/s^2 (possibly negative).
    """
    a, c, k = T / (4 * b), 1 / (2 * d * b), 1 / (4 * kappa)
    if _is_plus(arm):
        return ca.vertcat(a + c * tau[1] + k * tau[2], a + c * tau[0] - k * tau[2],
                          a - c * tau[1] + k * tau[2], a - c * tau[0] - k * tau[2])
    cr, cp = arm_coefficients(arm)
    lever = [c * (cr[i] * tau[0] + cp[i] * tau[1]) for i in range(4)]
    return ca.vertcat(a + lever[0] + k * tau[2], a + lever[1] - k * tau[2],
                      a + lever[2] + k * tau[2], a + lever[3] - k * tau[2])


def disturbance(t, amplitude, frequency):
    """Section 4.2: d_i(t) = A_i sin(w_i t) (paper: A = 0.8, 0.5, 0.2; w = 1.5, 2, 2).

    Parameters
    ----------
    t : float or casadi.SX
        Time, s.
    amplitude : float or casadi.SX
        (3,) amplitudes A_i, N m (as a torque) or rad/s^2 (as an angular acceleration).
    frequency : float or casadi.SX
        (3,) angular frequencies w_i, rad/s.

    Returns
    -------
    casadi.SX
        (3,) disturbance d(t), in the unit of ``amplitude``.
    """
    return amplitude * ca.sin(frequency * t)


def plant_rhs(x, w, t, th, with_disturbance=True, reversible=False):
    """dx/dt of the plant (3), (7) driven by rotor speeds ``w`` (rad/s) at time ``t`` (s).

    ``th`` is a :class:`quadsym.theta.Theta` over PLANT_THETA_NAMES.  A rotor turning at
    w makes the lift b w^2 and the drag torque kappa w^2 of (10); with ``reversible=True``
    (ideal actuators, ``Vehicle.rotor_limits == "ideal"``) w is signed and they are
    ``b w abs(w)`` and ``kappa w abs(w)``: a reversed rotor pushes the other way.  Each
    rotor's lift and drag torque are scaled by its effectiveness (1 = healthy).  The section 4.2
    disturbance enters as a torque (N m, added to tau) and/or as an angular
    acceleration (rad/s^2, added to dOmega/dt), as the parameter vector says;
    ``with_disturbance=False`` leaves it out of the expression (a faster plant for
    undisturbed runs).

    Parameters
    ----------
    x : casadi.SX
        (13,) state in the order of :data:`quadsym.layout.STATE_NAMES` (m, m/s, quaternion,
        rad/s).
    w : casadi.SX
        (4,) rotor speeds, rad/s (signed if ``reversible``).
    t : float or casadi.SX
        Time, s.
    th : quadsym.theta.Theta
        Plant parameters over PLANT_THETA_NAMES (SI units).
    with_disturbance : bool
        Include the section 4.2 disturbance terms.
    reversible : bool
        Signed rotor speeds (ideal actuators): lift ``b w abs(w)``.

    Returns
    -------
    casadi.SX
        (13,) state derivative dx/dt (m/s, m/s^2, 1/s, rad/s^2).
    """
    v, q, Om = x[layout.V], x[layout.Q], x[layout.OMEGA]
    eff = ca.vertcat(th.eff_1, th.eff_2, th.eff_3, th.eff_4)
    Tt = mixer(eff * (w * ca.fabs(w) if reversible else w ** 2), th.b, th.kappa, th.d,
               (th.arm_cos, th.arm_sin))
    d_tau, d_acc = 0, 0
    if with_disturbance:
        freq = ca.vertcat(th.dist_freq_1, th.dist_freq_2, th.dist_freq_3)
        d_tau = disturbance(t, ca.vertcat(th.dist_torque_1, th.dist_torque_2, th.dist_torque_3), freq)
        d_acc = disturbance(t, ca.vertcat(th.dist_accel_1, th.dist_accel_2, th.dist_accel_3), freq)
    return ca.vertcat(
        v,
        position_dynamics(Tt[0], th.m, th.g, q),
        quaternion_kinematics(q, Om),
        attitude_dynamics(th.J, Om, Tt[1:4] + d_tau, th.J_inv) + d_acc)
