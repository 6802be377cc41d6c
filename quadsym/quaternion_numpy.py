"""Numpy helpers for post-processing arrays of quaternions (N, 4), scalar first."""
import numpy as np


def quaternion_to_euler(q):
    """Eq. (6) (with atan2) for an (N, 4) array: (N, 3) roll, pitch, yaw in rad."""
    q = np.atleast_2d(q)
    q0, q1, q2, q3 = q.T
    phi = np.arctan2(2 * (q0 * q1 + q2 * q3), 1 - 2 * (q1 ** 2 + q2 ** 2))
    theta = np.arcsin(np.clip(2 * (q0 * q2 - q1 * q3), -1.0, 1.0))
    psi = np.arctan2(2 * (q0 * q3 + q1 * q2), 1 - 2 * (q2 ** 2 + q3 ** 2))
    return np.column_stack([phi, theta, psi])


def tilt_cosine(q):
    """R33 = q0^2 - q1^2 - q2^2 + q3^2 = cos(tilt) of (N, 4) quaternions (the body z axis
    against the inertial z axis); tilt < 90 deg <=> R33 > 0 (Assumption 1)."""
    q = np.atleast_2d(q)
    return q[:, 0] ** 2 - q[:, 1] ** 2 - q[:, 2] ** 2 + q[:, 3] ** 2


def tilt_deg(q):
    """Tilt angle (deg) of (N, 4) quaternions, arccos of :func:`tilt_cosine`."""
    return np.degrees(np.arccos(np.clip(tilt_cosine(q), -1.0, 1.0)))
