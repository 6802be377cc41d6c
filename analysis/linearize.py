"""``quadsym linearize``: hover linearization, the PD baseline's poles and margins, FT Jacobian growth.

Minimal state (12): ``z = (x, y, z, vx, vy, vz, q1, q2, q3, wx, wy, wz)``: the quaternion
constraint |q| = 1 removes q0, which is recovered as q0 = +sqrt(1 - |q_v|^2) (the chart
around hover q = (1, 0, 0, 0)).  Inputs: the rotor speeds ``w1..w4`` (rad/s) of
:func:`quadsym.model.plant_rhs`; for loop breaking, the generalised inputs (T, tau) of
eq. (10).  All Jacobians are CasADi ``jacobian`` of the simulator's expressions:
:func:`quadsym.model.plant_rhs` and :func:`quadsym.controller.controller_function`.

The closed loops use Omega_d in the ``"exact"`` mode (derivatives of q_d along the designed
position loop, quadsym.omega_d): it is memoryless, so the continuous-time closed loop is
ẑ = f(z, k(z)).  (The ``"filter"`` and ``"backward"`` modes add discrete-time memory.)
"""
import json
import os
from dataclasses import replace
from functools import lru_cache

import casadi as ca
import control
import numpy as np

from quadsym import layout
from quadsym.controller import controller_function
from quadsym.model import mixer, mixer_inverse, plant_rhs
from quadsym.params import (PLANT_THETA_NAMES, ControllerConfig, Gains, Params, Scenario, Theta,
                            controller_theta, plant_theta)

STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz", "q1", "q2", "q3", "wx", "wy", "wz")
INPUT_NAMES = layout.ROTOR_NAMES
GENERALISED_INPUT_NAMES = ("T", "tau1", "tau2", "tau3")
OMEGA_D_MODE = "exact"
#: Loop-breaking channels: (name, generalised input index, loops it closes).
CHANNELS = (("thrust (z)", 0), ("roll tau1 (y, phi)", 1), ("pitch tau2 (x, theta)", 2), ("yaw tau3 (psi)", 3))


def full_state(z):
    """The 13-state of layout.STATE_NAMES from the minimal 12-state (q0 = +sqrt(1 - |q_v|^2))."""
    qv = z[6:9]
    return ca.vertcat(z[0:6], ca.sqrt(1.0 - ca.dot(qv, qv)), qv, z[9:12])


def minimal_state(x):
    """Drop q0 from 13-states (N, 13) -> (N, 12), with the sign chosen so q0 >= 0."""
    x = np.atleast_2d(np.asarray(x, float)).copy()
    s = np.where(x[:, 6:7] < 0, -1.0, 1.0)
    x[:, 6:10] *= s
    return np.delete(x, 6, axis=1)


def _plant_theta(params):
    return Theta(plant_theta(params.vehicle, replace(params.scenario, disturbance="none")),
                 PLANT_THETA_NAMES)


def plant_minimal(z, w, params):
    """dz/dt of the plant (3), (7) in the minimal state (12 x 1 expression)."""
    f = plant_rhs(full_state(z), w, 0.0, _plant_theta(params), with_disturbance=False)
    return ca.vertcat(f[0:6], f[7:13])


def hover_linearization(params=None):
    """A (12x12), B (12x4) of the plant at hover: z = 0, w_i = sqrt(m g / 4 b) (rad/s).

    Returns (A, B, w_hover) as numpy arrays; A in 1/s (mixed units), B per rad/s.
    """
    params = Params() if params is None else params
    z, w = ca.SX.sym("z", 12), ca.SX.sym("w", 4)
    f = plant_minimal(z, w, params)
    wh = params.vehicle.hover_rotor_speed
    J = ca.Function("AB", [z, w], [ca.jacobian(f, z), ca.jacobian(f, w), f])
    A, B, f0 = J(np.zeros(12), np.full(4, wh))
    if np.max(np.abs(np.array(f0))) > 1e-9:
        raise RuntimeError(f"hover is not an equilibrium: |f| = {np.max(np.abs(np.array(f0))):.3g}")
    return np.array(A), np.array(B), wh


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


def controllability(A, B):
    """(controllable, rank) of the pair (A, B) (python-control ``ctrb``)."""
    rank = int(np.linalg.matrix_rank(control.ctrb(A, B)))
    return rank == A.shape[0], rank


def closed_loop_functions(params, gains, config=None):
    """CasADi Functions of the continuous closed loop in the minimal state.

    Returns ``cl(z, ref) -> (f, A_cl, B_ref, u, K_u)`` where f = dz/dt, A_cl = df/dz,
    B_ref = df/dref, u = (T, tau) produced by the rotors, K_u = du/dz.
    """
    config = ControllerConfig() if config is None else config
    config = replace(config, omega_d=OMEGA_D_MODE)
    ctrl = controller_function(gains.exponents(), OMEGA_D_MODE, config.exact_floor)
    thc = controller_theta(params.vehicle, gains, config)
    z, ref = ca.SX.sym("z", 12), ca.SX.sym("ref", 3)
    w, _, _ = ctrl(full_state(z), ref, np.zeros(layout.NMEM), thc)
    f = plant_minimal(z, w, params)
    v = params.vehicle
    u = mixer(w ** 2, v.b, v.kappa, v.d)
    return ca.Function("closed_loop", [z, ref],
                       [f, ca.jacobian(f, z), ca.jacobian(f, ref), u, ca.jacobian(u, z)],
                       ["z", "ref"], ["f", "A_cl", "B_ref", "u", "K_u"])


def input_map(params):
    """d w / d (T, tau) at hover (4x4): rotor speeds from the inverse of eq. (10)."""
    v = params.vehicle
    T, tau = ca.SX.sym("T"), ca.SX.sym("tau", 3)
    w = ca.sqrt(mixer_inverse(T, tau, v.b, v.kappa, v.d))
    F = ca.Function("dw", [T, tau], [ca.jacobian(w, ca.vertcat(T, tau))])
    return np.array(F(v.m * v.g, np.zeros(3)))


def ideal_cascade_roots(gains):
    """Roots of s^2 + K_d s + K_p (x, y, z) and s^2 + beta_2 s + beta_1 beta_2/2 (x3).

    The closed loop at hover would be this block-triangular cascade if Omega_d were the
    true rate of q_d.  It is not: quadsym's ``"exact"`` Omega_d differentiates q_d along
    the *designed* position loop p'' = mu, which differs from the actual p'' by the tilt
    of the attitude error, -2 g e2 (x) and +2 g e1 (y).  See :func:`hand_closed_loop_blocks`.
    """
    roots = []
    for kp, kd in zip(gains.K_p, gains.K_d):
        roots += list(np.roots([1.0, kd, kp]))
    for _ in range(3):
        roots += list(np.roots([1.0, gains.beta_2, gains.beta_1 * gains.beta_2 / 2.0]))
    return _sorted(roots)


def _sorted(roots):
    return np.array(sorted(roots, key=lambda c: (round(c.real, 7), round(c.imag, 7))))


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


def loop_transfer_functions(A, Bu, K):
    """L_j(s) = -K_j (sI - A - sum_{k != j} B_k K_k)^-1 B_j for each generalised input j.

    Breaking the loop at input j with the other three closed; negative-feedback
    convention, so margins are those of python-control ``margin(L_j)``.
    """
    out = []
    for name, j in CHANNELS:
        others = [k for k in range(4) if k != j]
        Aj = A + Bu[:, others] @ K[others, :]
        sys = control.ss(Aj, Bu[:, [j]], -K[[j], :], 0)
        tf = control.minreal(control.ss2tf(sys), tol=1e-4, verbose=False)
        gm, pm, wcg, wcp = control.margin(tf)
        out.append(dict(channel=name, input=GENERALISED_INPUT_NAMES[j], tf=tf,
                        gain_margin=float(gm), phase_margin_deg=float(pm),
                        gain_crossover_rad_s=float(wcp), phase_crossover_rad_s=float(wcg)))
    return out


def _json_num(x):
    x = float(x)
    return x if np.isfinite(x) else ("inf" if x > 0 else ("-inf" if x < 0 else "nan"))


def pd_analysis(params, rate_hz=1000.0, step=0.2, duration=10.0):
    """Closed-loop linearization of the PD baseline at hover and its comparison with simulation."""
    from quadsym.simulation import simulate
    g = params.gains_for("pd")
    cl = closed_loop_functions(params, g)
    f0, Acl, Bref, u0, Ku = (np.array(a) for a in cl(np.zeros(12), np.zeros(3)))
    eig = _sorted(np.linalg.eigvals(Acl))
    A, B, wh = hover_linearization(params)
    Bu = B @ input_map(params)
    loops = loop_transfer_functions(A, Bu, Ku)
    # step response of the linear model (reference step of `step` m on x, y, z) vs simulation
    C = np.hstack([np.eye(3), np.zeros((3, 9))])
    sys = control.ss(Acl, Bref, C, 0)
    t = np.arange(int(round(duration * rate_hz))) / rate_hz
    ref = np.full((3, t.size), step)
    lin = control.forced_response(sys, T=t, U=ref)
    scen = Scenario(q0=(1.0, 0.0, 0.0, 0.0), references=((0.0, (step, step, step)),))
    tr = simulate("pd", duration=duration, rate_hz=rate_hz, omega_d=OMEGA_D_MODE,
                  params=replace(params, scenario=scen))
    y_lin = np.asarray(lin.outputs).T
    err = np.abs(y_lin - tr.p)
    small = step / 10.0
    tr_s = simulate("pd", duration=duration, rate_hz=rate_hz, omega_d=OMEGA_D_MODE,
                    params=replace(params, scenario=Scenario(q0=(1.0, 0.0, 0.0, 0.0),
                                                             references=((0.0, (small,) * 3),))))
    err_small = float(np.max(np.abs(y_lin / 10.0 - tr_s.p)))
    wn, zeta = [], []
    for lam in eig:
        wn.append(abs(lam))
        zeta.append(-lam.real / abs(lam))
    return dict(
        gains=g, eig=eig, wn=np.array(wn), zeta=np.array(zeta), Acl=Acl, Bref=Bref, loops=loops,
        oracle=hand_closed_loop_blocks(g, params.vehicle.g)[1], ideal=ideal_cascade_roots(g), t=t, y_lin=y_lin, y_nl=tr.p,
        step=dict(step_m=step, duration_s=duration, rate_hz=rate_hz,
                  max_abs_difference_m=float(err.max()),
                  max_abs_difference_per_axis_m=[float(v) for v in err.max(0)],
                  relative_to_step=float(err.max() / step),
                  small_step_m=small, small_step_max_abs_difference_m=err_small,
                  small_step_relative=err_small / small),
    )


# ---- finite-time controller: Jacobians along the trajectory, homogeneity ---------------

def homogeneity(gains=None):
    """Homogeneity degrees of the finite-time loops (Lemma 1 / (24) and (32) near e = 1).

    Position (24): e'' = -K_p sig^a1(e) - K_d sig^a2(e') is homogeneous of degree
    kappa = alpha_1 - 1 with weights (2, 1 + alpha_1) for (e, e') (alpha_2 = 2 alpha_1/(1 +
    alpha_1) is exactly what makes it so).  Attitude near e = (1, 0): de_v/dt ~ Omega_e/2,
    dOmega_e/dt = -beta_2 sig^r3(sig^(1/r2)(Omega_e) + beta_1^(1/r2) e_v) is homogeneous of
    degree r with weights (1, r_2) for (e_v, Omega_e).  A Jacobian at the dilated state
    delta_lambda(x) has eigenvalues lambda^kappa times those at x: they grow without bound
    as lambda -> 0 because kappa < 0.
    """
    g = Gains() if gains is None else gains
    return dict(
        position=dict(degree="alpha_1 - 1", weights="(e, de) = (2, 1 + alpha_1)",
                      eigenvalue_scaling="|lambda_J| ~ |e|^((alpha_1 - 1)/2)",
                      degree_value=float(g.alpha_1 - 1), weights_value=[2.0, float(1 + g.alpha_1)]),
        attitude=dict(degree="r", weights="(e_v, Omega_e) = (1, r_2) (homogeneous approximation at e0 = 1)",
                      eigenvalue_scaling="|lambda_J| ~ |e_v|^r",
                      degree_value=float(g.r), weights_value=[1.0, float(g.r_2)]),
    )


@lru_cache(maxsize=None)
def _position_jacobian(alpha_1, alpha_2):
    from .position_lyapunov import closed_loop_field
    X, P = ca.SX.sym("X", 2), ca.SX.sym("P", 2)
    return ca.Function("J", [X, P], [ca.jacobian(closed_loop_field(X, P, alpha_1, alpha_2), X)])


def position_axis_jacobian_eigs(e, de, K_p, K_d, alpha_1, alpha_2):
    """Eigenvalues of the Jacobian of (17) at (e, de) (m, m/s), one axis; CasADi AD.

    Where e or de is exactly 0 (with an exponent < 1) the Jacobian is infinite: NaNs are
    returned (and counted by the callers), never passed on silently.
    """
    J = np.array(_position_jacobian(alpha_1, alpha_2)([e, de], [K_p, K_d]))
    if not np.all(np.isfinite(J)):
        return np.full(2, np.nan)
    return np.linalg.eigvals(J)


def attitude_error_jacobian_function(r):
    """Function (e_v[3], Omega_e[3], P[8]) -> 6x6 Jacobian of (30) under (32), e0 = +sqrt(1-|e_v|^2)."""
    from .attitude_lyapunov import closed_loop_field
    y, P = ca.SX.sym("y", 6), ca.SX.sym("P", 8)
    ev = y[0:3]
    X = ca.vertcat(ca.sqrt(1 - ca.dot(ev, ev)), ev, y[3:6])
    F = closed_loop_field(X, P, r)
    g = ca.vertcat(F[1:4], F[4:7])
    return ca.Function("Jatt", [y, P], [ca.jacobian(g, y)])


def dilation_slopes(gains, lambdas=(1e-1, 1e-2, 1e-3, 1e-4)):
    """log-log slope of the Jacobian spectral radius under exact dilation (both loops).

    Position: states (lambda^2 e1, lambda^(1+alpha_1) de1) with (e1, de1) = (0.5, -0.3), slope
    per log lambda, expected alpha_1 - 1.  Attitude: (lambda e_v1, lambda^r_2 Omega_e1),
    expected r (approximately: (30) is only approximately homogeneous).
    """
    from .attitude_lyapunov import params_vector
    a1, a2 = gains.alpha_1, gains.alpha_2
    rp, ra = [], []
    Jatt = attitude_error_jacobian_function(gains.r)
    P = params_vector(gains.beta_1, gains.beta_2)
    ev1, we1 = np.array([0.2, -0.1, 0.15]), np.array([0.3, 0.2, -0.25])
    for lam in lambdas:
        ev = position_axis_jacobian_eigs(lam ** 2 * 0.5, -lam ** (1 + a1) * 0.3, gains.K_p[0], gains.K_d[0], a1, a2)
        rp.append(np.max(np.abs(ev)))
        Ja = np.array(Jatt(np.r_[lam * ev1, lam ** gains.r_2 * we1], P))
        ra.append(np.max(np.abs(np.linalg.eigvals(Ja))))
    L = np.log(np.array(lambdas))
    sp = np.polyfit(L, np.log(rp), 1)[0]
    sa = np.polyfit(L, np.log(ra), 1)[0]
    return dict(lambdas=list(lambdas), position_spectral_radius=[float(x) for x in rp],
                attitude_spectral_radius=[float(x) for x in ra],
                position_slope=float(sp), position_expected=float(a1 - 1),
                attitude_slope=float(sa), attitude_expected=float(gains.r))


def ft_analysis(params, rate_hz=1000.0, duration=10.0, samples=200):
    """Jacobians of the FT closed loop at operating points along a simulated run."""
    from quadsym.simulation import simulate
    from .attitude_lyapunov import params_vector
    from .lyapunov_checks import trajectory_states
    g = params.gains_for("ft")
    tr = simulate("ft", duration=duration, rate_hz=rate_hz, omega_d=OMEGA_D_MODE, params=params)
    cl = closed_loop_functions(params, g)
    Jatt = attitude_error_jacobian_function(g.r)
    P = params_vector(g.beta_1, g.beta_2)
    Xa, Xp = trajectory_states(tr)
    n = tr.t.size
    idx = np.unique(np.geomspace(1, n - 1, int(samples)).astype(int))
    xs = np.column_stack([tr.p, tr.v, tr.q, tr.omega])
    z = minimal_state(xs)
    rows = []
    for k in idx:
        Acl = np.array(cl(z[k], tr.ref[k])[1])
        Ja = np.array(Jatt(np.r_[Xa[k, 1:4] * np.sign(Xa[k, 0] or 1.0), Xa[k, 4:7]], P))
        ep = Xp[k, 0, :]
        Jp = position_axis_jacobian_eigs(ep[0], ep[1], g.K_p[0], g.K_d[0], g.alpha_1, g.alpha_2)
        ok = bool(np.all(np.isfinite(Acl)) and np.all(np.isfinite(Ja)))
        rows.append(dict(
            t=float(tr.t[k]), position_error_m=float(np.linalg.norm(tr.ref[k] - tr.p[k])),
            ev_norm=float(np.linalg.norm(Xa[k, 1:4])), ex_m=float(abs(ep[0])),
            full_spectral_radius=float(np.max(np.abs(np.linalg.eigvals(Acl)))) if ok else None,
            full_max_real=float(np.max(np.linalg.eigvals(Acl).real)) if ok else None,
            attitude_spectral_radius=float(np.max(np.abs(np.linalg.eigvals(Ja)))) if ok else None,
            position_x_spectral_radius=(float(np.max(np.abs(Jp))) if np.all(np.isfinite(Jp)) else None),
            finite=bool(ok)))
    return dict(rows=rows, dilation=dilation_slopes(g), gains=g)


def run_linearize(out_dir, controller="pd", gains=None, rate_hz=1000.0, step=0.2, duration=10.0,
                  samples=200, seed=0, plots=True):
    """Write ``linearize.json``, ``linearize.md`` and PNG plots into ``out_dir``.

    Parameters
    ----------
    out_dir : str
    controller : "ft" or "pd"
        "pd": closed-loop linearization at hover, eigenvalues, margins, step comparison.
        "ft": the Jacobian at hover is unbounded; Jacobians along the simulated run and
        under dilation instead.  The plant linearization (A, B) is written for both.
    gains : quadsym.params.Gains, optional
    rate_hz : float
        Controller rate of the simulations, Hz.
    step : float
        Reference step for the linear-vs-nonlinear comparison, m (kept inside |e| <= 1,
        where sat is linear).
    duration : float
        Seconds simulated.
    samples : int
        Operating points along the run (FT).
    seed : int
        Unused (the analysis is deterministic); accepted for a uniform command line.
    plots : bool

    Returns
    -------
    dict
        The content of ``linearize.json``.
    """
    if controller not in ("ft", "pd"):
        raise ValueError(f"controller = {controller!r} must be 'ft' or 'pd'")
    if not 0 < step <= 1.0:
        raise ValueError(f"step = {step!r} m must be in (0, 1] (the linear region of sat)")
    if int(samples) < 2:
        raise ValueError(f"samples = {samples!r} must be >= 2")
    os.makedirs(out_dir, exist_ok=True)
    params = Params() if gains is None else Params(gains=gains)
    A, B, wh = hover_linearization(params)
    ctr, rank = controllability(A, B)
    res = dict(command="linearize", controller=controller, state_names=list(STATE_NAMES),
               input_names=list(INPUT_NAMES), A=A.tolist(), B=B.tolist(),
               hover=dict(rotor_speed_rad_s=wh, omega_d_mode=OMEGA_D_MODE,
                          minimal_state="q0 dropped, q0 = +sqrt(1 - |q_v|^2)"),
               controllable=bool(ctr), controllability_rank=rank,
               open_loop_eigenvalues=[[float(l.real), float(l.imag)] for l in np.linalg.eigvals(A)],
               homogeneity=homogeneity(params.gains_for("ft") if not params.gains.is_pd else None))
    pd = ft = None
    if controller == "pd":
        pd = pd_analysis(params, rate_hz, step, duration)
        res["closed_loop_eigenvalues"] = [[float(l.real), float(l.imag)] for l in pd["eig"]]
        res["hand_derived_eigenvalues"] = [[float(l.real), float(l.imag)] for l in pd["oracle"]]
        res["ideal_cascade_eigenvalues"] = [[float(l.real), float(l.imag)] for l in pd["ideal"]]
        res["natural_frequencies_rad_s"] = [float(x) for x in pd["wn"]]
        res["damping_ratios"] = [float(x) for x in pd["zeta"]]
        res["A_cl"] = pd["Acl"].tolist()
        res["loops"] = [dict(channel=L["channel"], input=L["input"],
                             num=[float(c) for c in np.ravel(L["tf"].num[0][0])],
                             den=[float(c) for c in np.ravel(L["tf"].den[0][0])],
                             gain_margin=_json_num(L["gain_margin"]),
                             phase_margin_deg=_json_num(L["phase_margin_deg"]),
                             gain_crossover_rad_s=_json_num(L["gain_crossover_rad_s"]),
                             phase_crossover_rad_s=_json_num(L["phase_crossover_rad_s"]))
                        for L in pd["loops"]]
        res["step_comparison"] = pd["step"]
    else:
        ft = ft_analysis(params, rate_hz, duration, samples)
        rows = ft["rows"]
        res["finite_time"] = dict(
            equilibrium_jacobian=("unbounded: sig^a with 0 < a < 1 has derivative a |x|^(a-1) -> inf "
                                  "at x = 0 (d mu/d e = K_p alpha_1 |e|^(alpha_1 - 1), d tau/d xi ~ "
                                  "|xi|^(r_3 - 1)); the controller is not Lipschitz at hover, so no "
                                  "closed-loop eigenvalues exist there"),
            trajectory=rows, dilation=ft["dilation"],
            non_finite_points=int(sum(not r["finite"] for r in rows)),
            omega_d_mode=OMEGA_D_MODE)
        tail = [r for r in rows if r["finite"] and r["ev_norm"] > 1e-9]
        if len(tail) > 4:
            ev = np.array([r["ev_norm"] for r in tail])
            sr = np.array([r["attitude_spectral_radius"] for r in tail])
            res["finite_time"]["trajectory_slope_attitude"] = float(np.polyfit(np.log(ev), np.log(sr), 1)[0])
    with open(os.path.join(out_dir, "linearize.json"), "w") as fh:
        json.dump(res, fh, indent=1)
    if plots:
        _plots(out_dir, A, B, pd, ft)
    with open(os.path.join(out_dir, "linearize.md"), "w") as fh:
        md = markdown(res)
        if not plots:
            md = md.replace("Plots: poles_pd.png, bode_pd.png, step_pd.png.", "Plots: not written (--no-plots).")
            md = md.replace("Plot: poles_ft.png.", "Plot: not written (--no-plots).")
        fh.write(md)
    return res


def _plots(out_dir, A, B, pd, ft):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    if pd is not None:
        fig, ax = plt.subplots(figsize=(6, 5))
        ax.plot(pd["eig"].real, pd["eig"].imag, "x", ms=9, label="Jacobian eigenvalues")
        ax.plot(pd["oracle"].real, pd["oracle"].imag, "o", mfc="none", ms=12, label="hand-derived blocks")
        ax.plot(pd["ideal"].real, pd["ideal"].imag, "+", ms=10, label="ideal cascade (true Omega_d)")
        ax.axvline(0, color="k", lw=0.5)
        ax.set_xlabel("Re (1/s)")
        ax.set_ylabel("Im (rad/s)")
        ax.set_title("PD closed loop at hover")
        ax.legend()
        fig.tight_layout()
        fig.savefig(os.path.join(out_dir, "poles_pd.png"), dpi=110)
        plt.close(fig)
        fig, axs = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
        w = np.logspace(-2, 3, 500)
        for L in pd["loops"]:
            resp = control.frequency_response(L["tf"], w)
            axs[0].loglog(w, np.ravel(resp.magnitude), label=L["channel"])
            axs[1].semilogx(w, np.degrees(np.unwrap(np.ravel(resp.phase))), label=L["channel"])
        axs[0].axhline(1, color="k", lw=0.5)
        axs[1].axhline(-180, color="k", lw=0.5)
        axs[0].set_ylabel("|L(jw)|")
        axs[1].set_ylabel("phase (deg)")
        axs[1].set_xlabel("w (rad/s)")
        axs[0].legend(fontsize=8)
        axs[0].set_title("Loop transfer functions, broken at each generalised input")
        fig.tight_layout()
        fig.savefig(os.path.join(out_dir, "bode_pd.png"), dpi=110)
        plt.close(fig)
        fig, ax = plt.subplots(figsize=(8, 4.5))
        for i, nm in enumerate("xyz"):
            ax.plot(pd["t"], pd["y_nl"][:, i], label=f"{nm} nonlinear simulation")
            ax.plot(pd["t"], pd["y_lin"][:, i], "--", label=f"{nm} linear model")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("position (m)")
        ax.set_title(f"PD step of {pd['step']['step_m']} m: max difference "
                     f"{pd['step']['max_abs_difference_m']:.2e} m")
        ax.legend(fontsize=8, ncol=2)
        fig.tight_layout()
        fig.savefig(os.path.join(out_dir, "step_pd.png"), dpi=110)
        plt.close(fig)
    if ft is not None:
        rows = [r for r in ft["rows"] if r["finite"]]
        fig, axs = plt.subplots(1, 2, figsize=(12, 4.5))
        ev = np.array([r["ev_norm"] for r in rows])
        axs[0].loglog(ev, [r["attitude_spectral_radius"] for r in rows], ".", label="attitude error (30)+(32), 6x6")
        axs[0].loglog(ev, [r["full_spectral_radius"] for r in rows], ".", label="full closed loop, 12x12")
        axs[0].set_xlabel("|e_v| along the run")
        axs[0].set_ylabel("spectral radius of the Jacobian (1/s)")
        axs[0].legend(fontsize=8)
        axs[0].set_title("FT: Jacobian eigenvalues grow as the error shrinks")
        d = ft["dilation"]
        axs[1].loglog(d["lambdas"], d["position_spectral_radius"], "o-",
                      label=f"position, slope {d['position_slope']:.3f} (alpha_1-1 = {d['position_expected']:.3f})")
        axs[1].loglog(d["lambdas"], d["attitude_spectral_radius"], "s-",
                      label=f"attitude, slope {d['attitude_slope']:.3f} (r = {d['attitude_expected']:.3f})")
        axs[1].set_xlabel("dilation lambda")
        axs[1].legend(fontsize=8)
        axs[1].set_title("Under exact dilation")
        fig.tight_layout()
        fig.savefig(os.path.join(out_dir, "poles_ft.png"), dpi=110)
        plt.close(fig)


def markdown(res):
    """The Markdown report of :func:`run_linearize`."""
    L = [f"# Linearized stability ({res['controller']})", "",
         f"Minimal state (12): {', '.join(res['state_names'])}; {res['hover']['minimal_state']}. "
         f"Inputs: {', '.join(res['input_names'])} (rad/s), hover at {res['hover']['rotor_speed_rad_s']:.4g} rad/s. "
         f"Controllable: {res['controllable']} (rank {res['controllability_rank']} of 12). "
         f"Open-loop eigenvalues: all 0 (a chain of integrators).", ""]
    A, B = np.array(res["A"]), np.array(res["B"])
    L.append("Nonzero entries of A: " + ", ".join(
        f"A[{res['state_names'][i]},{res['state_names'][j]}] = {A[i, j]:.4g}" for i, j in zip(*np.nonzero(A))))
    L.append("")
    L.append("Nonzero entries of B: " + ", ".join(
        f"B[{res['state_names'][i]},{res['input_names'][j]}] = {B[i, j]:.4g}" for i, j in zip(*np.nonzero(B))))
    if "closed_loop_eigenvalues" in res:
        L += ["", "## PD baseline at hover (Omega_d exact)", "",
              "| eigenvalue (CasADi Jacobian) | hand-derived (hand_closed_loop_blocks) | natural frequency (rad/s) | damping |", "|---|---|---:|---:|"]
        for (a, b), (c, d), wn, z in zip(res["closed_loop_eigenvalues"], res["hand_derived_eigenvalues"],
                                         res["natural_frequencies_rad_s"], res["damping_ratios"]):
            L.append(f"| {a:+.6f} {b:+.6f}j | {c:+.6f} {d:+.6f}j | {wn:.4f} | {z:.4f} |")
        ideal = ", ".join(f"{a:+.4g}{b:+.4g}j" for a, b in res["ideal_cascade_eigenvalues"])
        L += ["", "The ideal cascade (Omega_d the true rate of q_d) would have: " + ideal + ". The roll "
              "and pitch poles differ because the exact Omega_d of quadsym differentiates q_d along "
              "the designed p'' = mu (the trace rises by K_dx + K_dy: damping is lost; with K_d > beta_2 hover is unstable)."]
        L += ["", "| loop broken at | gain margin | phase margin (deg) | crossover (rad/s) |", "|---|---:|---:|---:|"]
        for l in res["loops"]:
            L.append(f"| {l['channel']} | {l['gain_margin']} | {l['phase_margin_deg']} | {l['gain_crossover_rad_s']} |")
        s = res["step_comparison"]
        L += ["", f"Step of {s['step_m']} m on x, y, z from hover: the linear model and the nonlinear "
              f"simulation ({s['rate_hz']:g} Hz) differ by at most {s['max_abs_difference_m']:.3g} m "
              f"({100 * s['relative_to_step']:.3g} % of the step); for a {s['small_step_m']:g} m step "
              f"{s['small_step_max_abs_difference_m']:.3g} m ({100 * s['small_step_relative']:.3g} %): the "
              "difference is quadratic in the step size, i.e. nonlinear, not a modelling error.", "",
              "Plots: poles_pd.png, bode_pd.png, step_pd.png."]
    if "finite_time" in res:
        f = res["finite_time"]
        d = f["dilation"]
        L += ["", "## Finite-time controller", "", f"Jacobian at the equilibrium: {f['equilibrium_jacobian']}.", "",
              f"Under exact dilation the Jacobian spectral radius scales with slope {d['position_slope']:.4f} "
              f"(position, expected alpha_1 - 1 = {d['position_expected']:.4f}) and {d['attitude_slope']:.4f} "
              f"(attitude, expected r = {d['attitude_expected']:.4f}).", ""]
        if "trajectory_slope_attitude" in f:
            L.append(f"Along the run, log(spectral radius) vs log|e_v| has slope "
                     f"{f['trajectory_slope_attitude']:.3f}.")
        rows = [r for r in f["trajectory"] if r["finite"]]
        L += ["", "Isolated spikes of the spectral radius away from the equilibrium occur where one "
              "component of xi (or of e_v, Omega_e, the position errors) crosses 0: the Jacobian is "
              "unbounded on those sets too, not only at the equilibrium."]
        L += ["", "| t (s) | |p_d - p| (m) | |e_v| | attitude spectral radius | full spectral radius |",
              "|---:|---:|---:|---:|---:|"]
        for r in rows[:: max(1, len(rows) // 12)]:
            L.append(f"| {r['t']:.3f} | {r['position_error_m']:.3g} | {r['ev_norm']:.3g} | "
                     f"{r['attitude_spectral_radius']:.4g} | {r['full_spectral_radius']:.4g} |")
        L += ["", "Plot: poles_ft.png."]
    h = res["homogeneity"]
    L += ["", "## Homogeneity", "",
          f"- position (24): degree {h['position']['degree']} = {h['position']['degree_value']:.4g}, "
          f"weights {h['position']['weights']} = {h['position']['weights_value']}; "
          f"{h['position']['eigenvalue_scaling']}",
          f"- attitude: degree {h['attitude']['degree']} = {h['attitude']['degree_value']:.4g}, "
          f"weights {h['attitude']['weights']} = {[round(w, 4) for w in h['attitude']['weights_value']]}; "
          f"{h['attitude']['eigenvalue_scaling']}", ""]
    return "\n".join(L)
