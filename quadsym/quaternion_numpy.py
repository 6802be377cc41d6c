"""Numpy helpers for quaternions, scalar first: the one numpy home of the quaternion maths
that the CasADi builders (quadsym.quaternion) do not serve, i.e. post-processing arrays of
logged quaternions (N, 4) and drawing random initial attitudes in the campaign.  Each is
tested against the builders (tests/test_quaternion.py)."""
import numpy as np


def multiply(a, b):
    """Hamilton product a (x) b of two quaternions (4,) (numpy; = quadsym.quaternion.multiply).

    Parameters
    ----------
    a, b : numpy.ndarray
        Quaternions (4,), scalar first (dimensionless).

    Returns
    -------
    numpy.ndarray
        The product a (x) b (4,), scalar first.
    """
    a0, av, b0, bv = a[0], a[1:], b[0], b[1:]
    return np.concatenate([[a0 * b0 - av @ bv], a0 * bv + b0 * av + np.cross(av, bv)])


def quaternion_to_euler(q):
    """Eq. (6) (with atan2) for an (N, 4) array: (N, 3) roll, pitch, yaw in rad.

    Parameters
    ----------
    q : numpy.ndarray
        Unit quaternions (N, 4) or one (4,), scalar first (dimensionless).

    Returns
    -------
    numpy.ndarray
        Euler angles (phi, theta, psi) (N, 3) (rad).
    """
    q = np.atleast_2d(q)
    q0, q1, q2, q3 = q.T
    phi = np.arctan2(2 * (q0 * q1 + q2 * q3), 1 - 2 * (q1 ** 2 + q2 ** 2))
    theta = np.arcsin(np.clip(2 * (q0 * q2 - q1 * q3), -1.0, 1.0))
    psi = np.arctan2(2 * (q0 * q3 + q1 * q2), 1 - 2 * (q2 ** 2 + q3 ** 2))
    return np.column_stack([phi, theta, psi])


def tilt_cosine(q):
    """R33 = q0^2 - q1^2 - q2^2 + q3^2 = cos(tilt) of (N, 4) quaternions (the body z axis
    against the inertial z axis); tilt < 90 deg <=> R33 > 0 (Assumption 1).

    Parameters
    ----------
    q : numpy.ndarray
        Unit quaternions (N, 4) or one (4,), scalar first (dimensionless).

    Returns
    -------
    numpy.ndarray
        cos(tilt) (N,) (dimensionless).
    """
    q = np.atleast_2d(q)
    return q[:, 0] ** 2 - q[:, 1] ** 2 - q[:, 2] ** 2 + q[:, 3] ** 2


def tilt_deg(q):
    """Tilt angle (deg) of (N, 4) quaternions, arccos of :func:`tilt_cosine`.

    Parameters
    ----------
    q : numpy.ndarray
        Unit quaternions (N, 4) or one (4,), scalar first (dimensionless).

    Returns
    -------
    numpy.ndarray
        Tilt angle of the body z axis from the inertial z axis (N,) (deg).
    """
    return np.degrees(np.arccos(np.clip(tilt_cosine(q), -1.0, 1.0)))
