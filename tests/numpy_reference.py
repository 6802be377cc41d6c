"""An independent plain-numpy implementation of the paper's plant and controllers.

Written from the paper's equations without using quadsym's CasADi builders: it is the
oracle the CasADi closed loop is tested against, and the per-step baseline of the
simulation benchmark.  Position dynamics use eq. (3) literally, with the Euler angles of
eq. (6); the mixer inverse is a linear solve of eq. (10).
"""
import math

import numpy as np


def sig(x, a):
    return np.sign(x) * np.abs(x) ** a


def sat(x, a):
    x = np.asarray(x, dtype=float)
    return np.where(np.abs(x) > 1, np.sign(x), sig(np.clip(x, -1, 1), a))


def skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def cross(a, b):
    """a x b of 3-vectors (numpy's formula, without np.cross's per-call overhead)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def qmul(a, b):
    return np.concatenate([[a[0] * b[0] - a[1:] @ b[1:]],
                           a[0] * b[1:] + b[0] * a[1:] + cross(a[1:], b[1:])])


def euler_from_q(q):  # eq. (6)
    q0, q1, q2, q3 = q
    return (math.atan2(2 * (q0 * q1 + q2 * q3), 1 - 2 * (q1 ** 2 + q2 ** 2)),
            math.asin(max(-1.0, min(1.0, 2 * (q0 * q2 - q1 * q3)))),
            math.atan2(2 * (q0 * q3 + q1 * q2), 1 - 2 * (q2 ** 2 + q3 ** 2)))


def q_from_euler(phi, theta, psi):
    """Z-Y-X: product of elementary rotations q_z(psi) (x) q_y(theta) (x) q_x(phi)."""
    qz = np.array([math.cos(psi / 2), 0, 0, math.sin(psi / 2)])
    qy = np.array([math.cos(theta / 2), 0, math.sin(theta / 2), 0])
    qx = np.array([math.cos(phi / 2), math.sin(phi / 2), 0, 0])
    return qmul(qmul(qz, qy), qx)


def Emat(q):  # eq. (8)
    return np.vstack([-q[1:], skew(q[1:]) + q[0] * np.eye(3)])


def mixer_matrix(b, kappa, d):  # eq. (10)
    return np.array([[b, b, b, b], [0, d * b, 0, -d * b], [d * b, 0, -d * b, 0],
                     [kappa, -kappa, kappa, -kappa]])


class Reference:
    """Controller (16), (26), (29), (32) + mixer (10) and the plant (3), (7), RK4 with ZOH.

    ``rotors="ideal"``: the rotor speeds are sign(w^2) sqrt(|w^2|) of the unclipped inverse
    of (10) and the rotors make M (w|w|) (Vehicle.rotor_limits = "ideal").
    """

    def __init__(self, m=0.468, g=9.81, J=np.diag([0.0049, 0.0049, 0.0088]), b=2.9e-5,
                 kappa=1.1e-6, d=0.225, K_p=(4.2, 4.5, 4.5), K_d=(3.8, 3.8, 3.8),
                 alpha_1=0.75, alpha_2=6 / 7, beta_1=6.0, beta_2=5.0, r=-2 / 7, psi_d=0.0,
                 omega_min=0.0, omega_max=400.0, h=1e-3, omega_d="filter", wn=20.0, zeta=1.0,
                 dist_torque=(0, 0, 0), dist_accel=(0, 0, 0), dist_freq=(1.5, 2.0, 2.0),
                 rotors="clipped"):
        self.__dict__.update(locals())
        self.J = np.asarray(J, float)
        self.Ji = np.linalg.inv(self.J)
        self.K_p, self.K_d = np.array(K_p), np.array(K_d)
        self.M = mixer_matrix(b, kappa, d)
        self.r2, self.r3 = 1 + r, 1 + 2 * r
        self.dist_torque, self.dist_accel = np.array(dist_torque), np.array(dist_accel)
        self.dist_freq = np.array(dist_freq)
        self.reset()

    def reset(self):
        self.k = 0
        self.qf = None
        self.wf = np.zeros(3)
        self.q_prev = None
        self.w_prev = None

    def control(self, x, ref):
        p, v, q, Om = x[0:3], x[3:6], x[6:10] / np.linalg.norm(x[6:10]), x[10:13]
        mu = self.K_p * sat(ref - p, self.alpha_1) + self.K_d * sat(-v, self.alpha_2)  # (16)
        m, g, ps = self.m, self.g, self.psi_d
        T_d = m * math.sqrt(mu[0] ** 2 + mu[1] ** 2 + (g - mu[2]) ** 2)  # (26)
        phi_d = math.asin(max(-1, min(1, -m * (mu[0] * math.sin(ps) - mu[1] * math.cos(ps)) / T_d)))
        theta_d = math.atan(-(mu[0] * math.cos(ps) + mu[1] * math.sin(ps)) / (g - mu[2]))
        qd = q_from_euler(phi_d, theta_d, ps)
        h = self.h
        if self.omega_d == "filter":
            if self.qf is None:
                self.qf, self.wf = qd.copy(), np.zeros(3)
            dq = qmul(self.qf * np.array([1, -1, -1, -1]), qd)
            dw = self.wn ** 2 * 2 * np.sign(dq[0] if dq[0] != 0 else 1) * dq[1:] \
                - 2 * self.zeta * self.wn * self.wf
            q_trk, Wd, dWd = self.qf, self.wf, dw
            w_next = self.wf + h * dw
            qn = self.qf + 0.5 * h * Emat(self.qf) @ w_next
            self.qf, self.wf = qn / np.linalg.norm(qn), w_next
        elif self.omega_d == "backward":
            q_trk = qd
            Wd = np.zeros(3) if self.q_prev is None else \
                (2 / h) * np.sign(qmul(self.q_prev * np.array([1, -1, -1, -1]), qd)[0] or 1) \
                * qmul(self.q_prev * np.array([1, -1, -1, -1]), qd)[1:]
            dWd = np.zeros(3) if self.w_prev is None else (Wd - self.w_prev) / h
            self.w_prev = Wd if self.q_prev is not None else None
            self.q_prev = qd
        else:  # zero
            q_trk, Wd, dWd = qd, np.zeros(3), np.zeros(3)
        qt0, qtv = q_trk[0], q_trk[1:]
        e0 = qt0 * q[0] + qtv @ q[1:]  # (29)
        ev = qt0 * q[1:] - skew(qtv) @ q[1:] - q[0] * qtv
        C = (1 - 2 * ev @ ev) * np.eye(3) + 2 * np.outer(ev, ev) - 2 * e0 * skew(ev)
        Oe = Om - C @ Wd
        xi = sig(Oe, 1 / self.r2) + self.beta_1 ** (1 / self.r2) * ev  # (32)
        J = self.J
        tau = -self.beta_2 * J @ sig(xi, self.r3) + cross(Om, J @ Om) \
            - J @ (skew(Oe) @ C @ Wd - C @ dWd)
        w_sq = np.linalg.solve(self.M, np.concatenate([[T_d], tau]))  # (10)
        if self.rotors == "ideal":                                     # signed, not clipped
            return np.sign(w_sq) * np.sqrt(np.abs(w_sq))
        w_sq = np.clip(w_sq, self.omega_min ** 2, self.omega_max ** 2)
        return np.sqrt(w_sq)

    def rhs(self, x, w, t):
        v, q, Om = x[3:6], x[6:10], x[10:13]
        Tt = self.M @ (w * np.abs(w) if self.rotors == "ideal" else w ** 2)
        phi, theta, psi = euler_from_q(q / np.linalg.norm(q))
        T, m, g = Tt[0], self.m, self.g
        acc = np.array([  # eq. (3)
            -T / m * (math.cos(phi) * math.sin(theta) * math.cos(psi) + math.sin(phi) * math.sin(psi)),
            -T / m * (math.cos(phi) * math.sin(theta) * math.sin(psi) - math.sin(phi) * math.cos(psi)),
            -T / m * math.cos(phi) * math.cos(theta) + g])
        s = np.sin(self.dist_freq * t)
        dOm = self.Ji @ (-cross(Om, self.J @ Om) + Tt[1:] + self.dist_torque * s) \
            + self.dist_accel * s  # eq. (7)
        return np.concatenate([v, acc, 0.5 * Emat(q) @ Om, dOm])

    def simulate(self, x0, ref_fn, n):
        """n samples of the sampled-data loop; returns states x_0..x_{n-1} and rotor speeds."""
        x = np.array(x0, float)
        xs, ws = np.empty((n, 13)), np.empty((n, 4))
        h = self.h
        for k in range(n):
            t = k * h
            w = self.control(x, ref_fn(t))
            xs[k], ws[k] = x, w
            x = self.period(x, w, t, h)
        return xs, ws

    def period(self, x, w, t, h, substeps=1):
        """One ZOH period of the plant: RK4 in ``substeps`` steps, then |q| = 1."""
        dt, xk = h / substeps, np.array(x, float)
        for i in range(substeps):
            tk = t + i * dt
            k1 = self.rhs(xk, w, tk)
            k2 = self.rhs(xk + dt / 2 * k1, w, tk + dt / 2)
            k3 = self.rhs(xk + dt / 2 * k2, w, tk + dt / 2)
            k4 = self.rhs(xk + dt * k3, w, tk + dt)
            xk = xk + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        xk[6:10] /= np.linalg.norm(xk[6:10])
        return xk
