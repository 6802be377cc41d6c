"""Quaternions, scalar first (eq. 4), as CasADi expressions: eqs. (5)-(9), (29)-(31).

Convention (one place): q = [q0, qv] rotates body vectors into the inertial NED frame,
R(q) = (q0^2 - qv.qv) I + 2 qv qv^T + 2 q0 qv^x, and the Euler angles are the
aerospace Z-Y-X sequence, R = Rz(psi) Ry(theta) Rx(phi), which is the rotation that the
position model (3) uses.  Eq. (6) is this convention's inverse.  Eq. (5) as printed is
*not* (it permutes the angles between the components; see
:func:`euler_to_quaternion_as_printed` and the README's notes on the paper), so
:func:`euler_to_quaternion` implements the inverse of (6) instead.
"""
import casadi as ca


def skew(v):
    """v^x of eq. (9): skew(v) @ w == cross(v, w).

    Parameters
    ----------
    v : casadi.SX or casadi.MX
        A 3-vector (any unit; e.g. an angular velocity in rad/s or a quaternion's vector part).

    Returns
    -------
    casadi.SX or casadi.MX
        The 3x3 skew-symmetric matrix v^x (the unit of ``v``).
    """
    return ca.vertcat(
        ca.horzcat(0, -v[2], v[1]),
        ca.horzcat(v[2], 0, -v[0]),
        ca.horzcat(-v[1], v[0], 0))


def E(q):
    """E(q) of eq. (8): dq/dt = 1/2 E(q) Omega (4x3).

    Parameters
    ----------
    q : casadi.SX or casadi.MX
        A quaternion (4,), scalar first (dimensionless); also the error e of eq. (31).

    Returns
    -------
    casadi.SX or casadi.MX
        The 4x3 matrix E(q) = [-qv^T; qv^x + q0 I3] (dimensionless).
    """
    return ca.vertcat(-q[1:4].T, skew(q[1:4]) + q[0] * ca.SX.eye(3))


def multiply(a, b):
    """Hamilton product a (x) b, scalar first.

    Parameters
    ----------
    a, b : casadi.SX or casadi.MX
        Quaternions (4,), scalar first (dimensionless).

    Returns
    -------
    casadi.SX or casadi.MX
        The product a (x) b (4,), scalar first: the rotation b followed by a.
    """
    a0, av, b0, bv = a[0], a[1:4], b[0], b[1:4]
    return ca.vertcat(a0 * b0 - ca.dot(av, bv), a0 * bv + b0 * av + ca.cross(av, bv))


def conjugate(q):
    """conj(q) = (q0, -q_v), scalar first: the inverse rotation of a unit quaternion.

    Parameters
    ----------
    q : casadi.SX or casadi.MX
        A quaternion (4,), scalar first (dimensionless).

    Returns
    -------
    casadi.SX or casadi.MX
        The conjugate (q0, -qv) (4,).
    """
    return ca.vertcat(q[0], -q[1:4])


def rotation_matrix(q):
    """R(q), body -> inertial, for a unit quaternion.

    Parameters
    ----------
    q : casadi.SX or casadi.MX
        A unit quaternion (4,), scalar first (dimensionless), body -> inertial NED.

    Returns
    -------
    casadi.SX or casadi.MX
        The 3x3 rotation matrix R(q) = (q0^2 - qv.qv) I + 2 qv qv^T + 2 q0 qv^x.
    """
    q0, qv = q[0], q[1:4]
    return (q0 ** 2 - ca.dot(qv, qv)) * ca.SX.eye(3) + 2 * (qv @ qv.T) + 2 * q0 * skew(qv)


def euler_to_quaternion(phi, theta, psi):
    """Z-Y-X Euler angles (rad) -> unit quaternion: the exact inverse of eq. (6).

    This replaces eq. (5) as printed (which is not the inverse of (6)).

    Parameters
    ----------
    phi : casadi.SX or casadi.MX or float
        Roll angle (rad).
    theta : casadi.SX or casadi.MX or float
        Pitch angle (rad).
    psi : casadi.SX or casadi.MX or float
        Yaw angle (rad).

    Returns
    -------
    casadi.SX or casadi.MX
        The unit quaternion (4,), scalar first, of R = Rz(psi) Ry(theta) Rx(phi).
    """
    cf, sf = ca.cos(phi / 2), ca.sin(phi / 2)
    ct, st = ca.cos(theta / 2), ca.sin(theta / 2)
    cp, sp = ca.cos(psi / 2), ca.sin(psi / 2)
    return ca.vertcat(
        cf * ct * cp + sf * st * sp,
        sf * ct * cp - cf * st * sp,
        cf * st * cp + sf * ct * sp,
        cf * ct * sp - sf * st * cp)


def euler_to_quaternion_as_printed(phi, theta, psi):
    """Eq. (5) exactly as printed in the paper; kept only so a test can show it is wrong.

    Parameters
    ----------
    phi : casadi.SX or casadi.MX or float
        Roll angle (rad).
    theta : casadi.SX or casadi.MX or float
        Pitch angle (rad).
    psi : casadi.SX or casadi.MX or float
        Yaw angle (rad).

    Returns
    -------
    casadi.SX or casadi.MX
        The quaternion (4,) of eq. (5) as printed (not the inverse of eq. (6)).
    """
    cf, sf = ca.cos(phi / 2), ca.sin(phi / 2)
    ct, st = ca.cos(theta / 2), ca.sin(theta / 2)
    cp, sp = ca.cos(psi / 2), ca.sin(psi / 2)
    return ca.vertcat(
        cp * cf * ct + sp * sf * st,
        sp * cf * ct - cp * sf * st,
        cp * sf * ct + sp * cf * st,
        cp * cf * st - sp * sf * ct)


def quaternion_to_euler(q):
    """Eq. (6), with atan2 for the two arctangents and the asin argument clipped to [-1, 1].

    Parameters
    ----------
    q : casadi.SX or casadi.MX
        A unit quaternion (4,), scalar first (dimensionless).

    Returns
    -------
    casadi.SX or casadi.MX
        The Z-Y-X Euler angles (phi, theta, psi) (3,) (rad).
    """
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    phi = ca.atan2(2 * (q0 * q1 + q2 * q3), 1 - 2 * (q1 ** 2 + q2 ** 2))
    theta = ca.asin(ca.fmin(ca.fmax(2 * (q0 * q2 - q1 * q3), -1.0), 1.0))
    psi = ca.atan2(2 * (q0 * q3 + q1 * q2), 1 - 2 * (q2 ** 2 + q3 ** 2))
    return ca.vertcat(phi, theta, psi)


def quaternion_error(qd, q):
    """Quaternion error e of eq. (29): e0 = qd0 q0 + qdv.qv, ev = qd0 qv - qdv^x qv - q0 qdv.

    This is e = conj(qd) (x) q, the rotation from the desired to the body frame.

    Parameters
    ----------
    qd : casadi.SX or casadi.MX
        Desired attitude quaternion q_d (4,), scalar first (eq. 27; dimensionless).
    q : casadi.SX or casadi.MX
        Attitude quaternion q (4,), scalar first (dimensionless).

    Returns
    -------
    casadi.SX or casadi.MX
        The quaternion error e = (e0, ev) (4,) of eq. (29).
    """
    qd0, qdv, q0, qv = qd[0], qd[1:4], q[0], q[1:4]
    return ca.vertcat(qd0 * q0 + ca.dot(qdv, qv), qd0 * qv - skew(qdv) @ qv - q0 * qdv)


def error_rotation(e):
    """C of eq. (30): (1 - 2 ev.ev) I + 2 ev ev^T - 2 e0 ev^x = R(e)^T (desired -> body).

    Parameters
    ----------
    e : casadi.SX or casadi.MX
        The quaternion error (4,) of eq. (29), scalar first (dimensionless).

    Returns
    -------
    casadi.SX or casadi.MX
        The 3x3 rotation matrix C, desired frame -> body frame.
    """
    e0, ev = e[0], e[1:4]
    return (1 - 2 * ca.dot(ev, ev)) * ca.SX.eye(3) + 2 * (ev @ ev.T) - 2 * e0 * skew(ev)


def normalize(q):
    """``q / |q|`` (the projection onto unit quaternions after each plant period).

    Parameters
    ----------
    q : casadi.SX or casadi.MX
        A nonzero quaternion (4,), scalar first.

    Returns
    -------
    casadi.SX or casadi.MX
        The unit quaternion ``q / |q|`` (4,).
    """
    return q / ca.norm_2(q)
