"""Hand-derived oracles of analysis/linearize.py (test-only; independent of CasADi).

``hand_linearization``: the plant's A, B at hover; ``hand_closed_loop_blocks``: the PD
closed loop at hover as 2x2 and 4x4 blocks.
"""
import numpy as np

from quadsym.params import Params


def _sorted(roots):
    return np.array(sorted(roots, key=lambda c: (round(c.real, 7), round(c.imag, 7))))


def hand_linearization(params=None):
    """The same A, B derived by hand (test oracle).

    dp/dt = v; dv/dt = g e3 - (T/m) R(q) e3 with R(q) e3 ~ (2 q2, -2 q1, 1) so
    dvx/dq2 = -2 g, dvy/dq1 = 2 g; dq_v/dt ~ Omega/2; dOmega/dt = J^-1 tau.  Inputs:
    dT/dw_i = 2 b w_h, d tau/dw = 2 w_h M[1:4, :] of eq. (10).
    """
    params = Params() if params is None else params
    v = params.vehicle
    wh = v.hover_rotor_speed
    A = np.zeros((12, 12))
    A[0:3, 3:6] = np.eye(3)
    A[3, 7] = -2 * v.g
    A[4, 6] = 2 * v.g
    A[6:9, 9:12] = 0.5 * np.eye(3)
    M = np.array([[v.b] * 4, [0, v.d * v.b, 0, -v.d * v.b], [v.d * v.b, 0, -v.d * v.b, 0],
                  [v.kappa, -v.kappa, v.kappa, -v.kappa]])
    B = np.zeros((12, 4))
    B[5, :] = -2 * wh * M[0] / v.m
    B[9:12, :] = np.linalg.solve(v.J_matrix, 2 * wh * M[1:4])
    return A, B




def hand_closed_loop_blocks(gains, g=9.81):
    """Oracle: the PD closed loop at hover, derived by hand, as 2x2 and 4x4 blocks.

    z and yaw decouple: s^2 + K_dz s + K_pz and s^2 + beta_2 s + beta_1 beta_2/2.  The x axis
    couples with pitch (state x, vx, e2, w2), y with roll (y, vy, e1, w1) [signs flip,
    spectrum equal]; with mu = -K_p x - K_d vx (reference 0):

    * dvx/dt = mu - 2 g e2  (thrust tilted by the attitude error)
    * Omega_d,true = -(d mu/dt along the actual dvx/dt)/g, Omega_d,used = -(d mu/dt along mu)/g
    * de2/dt = (w2 - Omega_d,true)/2
    * dw2/dt = -beta_2 (w2 - Omega_d,used + beta_1 e2) + dOmega_d,used/dt (along mu).

    Returns (list of blocks, the sorted eigenvalues of all blocks).
    """
    blocks = []
    for kp, kd in zip(gains.K_p[:2], gains.K_d[:2]):
        x, vx, e2, w2 = np.eye(4)
        mu = -kp * x - kd * vx
        dvx = mu - 2 * g * e2
        dmu_true = -kp * vx - kd * dvx
        dmu_des = -kp * vx - kd * mu
        ddmu_des = -kp * mu - kd * dmu_des
        de2 = 0.5 * (w2 + dmu_true / g)
        dw2 = -gains.beta_2 * (w2 + dmu_des / g + gains.beta_1 * e2) - ddmu_des / g
        blocks.append(np.array([vx, dvx, de2, dw2]))
    kp, kd = gains.K_p[2], gains.K_d[2]
    blocks.append(np.array([[0.0, 1.0], [-kp, -kd]]))
    b1, b2 = gains.beta_1, gains.beta_2
    blocks.append(np.array([[0.0, 0.5], [-b2 * b1, -b2]]))   # yaw: (e3, w3)
    eig = np.concatenate([np.linalg.eigvals(B) for B in blocks])
    return blocks, _sorted(eig)


