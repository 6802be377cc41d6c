"""The mathematics of ``quadsym linearize``: hover linearization, PD poles and margins, FT Jacobians.

The command's runner, plots and Markdown are in :mod:`quadsym_analysis.linearize_report`; the
hand-derived oracles the results are tested against are in tests/linearize_oracle.py.

Minimal state (12): ``z = (x, y, z, vx, vy, vz, q1, q2, q3, wx, wy, wz)``: the quaternion
constraint ``|q| = 1`` removes q0, which is recovered as ``q0 = +sqrt(1 - |q_v|^2)`` (the chart
around hover q = (1, 0, 0, 0)).  Inputs: the rotor speeds ``w1..w4`` (rad/s) of
:func:`quadsym.model.plant_rhs`; for loop breaking, the generalised inputs (T, tau) of
eq. (10).  All Jacobians are CasADi ``jacobian`` of the simulator's expressions:
:func:`quadsym.model.plant_rhs` and :func:`quadsym.controller.controller_function`.

The closed loops use Omega_d in the ``"exact"`` mode (derivatives of q_d along the designed
position loop, quadsym.omega_d): it is memoryless, so the continuous-time closed loop is
ẑ = f(z, k(z)).  (The ``"filter"`` and ``"backward"`` modes add discrete-time memory.)
"""
from dataclasses import replace
from functools import lru_cache

import casadi as ca
import control
import numpy as np

from quadsym import layout
from quadsym.controller import controller_function
from quadsym.model import mixer, mixer_inverse, plant_rhs
from quadsym.params import NO_DISTURBANCE, ControllerConfig, Gains, Params, Scenario, Vehicle
from quadsym.structure import LoopStructure
from quadsym.theta import PLANT_THETA_NAMES, Theta, controller_theta, plant_theta

from .settings import LinearizeSettings

STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz", "q1", "q2", "q3", "wx", "wy", "wz")
INPUT_NAMES = layout.ROTOR_NAMES
GENERALISED_INPUT_NAMES = ("T", "tau1", "tau2", "tau3")
OMEGA_D_MODE = "exact"
#: Loop-breaking channels: (name, generalised input index, loops it closes).
CHANNELS = (("thrust (z)", 0), ("roll tau1 (y, phi)", 1), ("pitch tau2 (x, theta)", 2), ("yaw tau3 (psi)", 3))


def full_state(z):
    """The 13-state of layout.STATE_NAMES from the minimal 12-state (``q0 = +sqrt(1 - |q_v|^2)``).

    Parameters
    ----------
    z : casadi.SX
        Minimal 12-state: p (m), v (m/s), q_v, Omega (rad/s).

    Returns
    -------
    casadi.SX
        The 13-state (p, v, q, Omega).
    """
    qv = z[6:9]
    return ca.vertcat(z[0:6], ca.sqrt(1.0 - ca.dot(qv, qv)), qv, z[9:12])


def minimal_state(x):
    """Drop q0 from 13-states (N, 13) -> (N, 12), with the sign chosen so q0 >= 0.

    Parameters
    ----------
    x : array_like
        Full states (N, 13): p (m), v (m/s), q, Omega (rad/s).

    Returns
    -------
    numpy.ndarray
        Minimal states (N, 12).
    """
    x = np.atleast_2d(np.asarray(x, float)).copy()
    s = np.where(x[:, 6:7] < 0, -1.0, 1.0)
    x[:, 6:10] *= s
    return np.delete(x, 6, axis=1)


def _plant_theta(params):
    return Theta(plant_theta(params.vehicle, replace(params.scenario, disturbance=NO_DISTURBANCE)),
                 PLANT_THETA_NAMES)


def plant_minimal(z, w, params):
    """dz/dt of the plant (3), (7) in the minimal state (12 x 1 expression).

    Parameters
    ----------
    z : casadi.SX
        Minimal 12-state: p (m), v (m/s), q_v, Omega (rad/s).
    w : casadi.SX
        Rotor speeds w1..w4 (rad/s).
    params : quadsym.Params
        Vehicle and scenario (the disturbance is switched off).

    Returns
    -------
    casadi.SX
        dz/dt (12 x 1).
    """
    f = plant_rhs(full_state(z), w, 0.0, _plant_theta(params), with_disturbance=False)
    return ca.vertcat(f[0:6], f[7:13])


def hover_linearization(params=None):
    """A (12x12), B (12x4) of the plant at hover: z = 0, w_i = sqrt(m g / 4 b) (rad/s).

    Returns (A, B, w_hover) as numpy arrays; A in 1/s (mixed units), B per rad/s.

    Parameters
    ----------
    params : quadsym.Params or None
        Vehicle and scenario (default ``Params()``).

    Returns
    -------
    tuple
        (A, B, w_hover): A (12, 12), B (12, 4) and the hover rotor speed (rad/s).

    Raises
    ------
    RuntimeError
        If hover is not an equilibrium of the plant.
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


def controllability(A, B):
    """(controllable, rank) of the pair (A, B) (python-control ``ctrb``).

    Parameters
    ----------
    A : numpy.ndarray
        State matrix (n, n).
    B : numpy.ndarray
        Input matrix (n, m).

    Returns
    -------
    tuple
        (controllable : bool, rank : int) of the controllability matrix.
    """
    rank = int(np.linalg.matrix_rank(control.ctrb(A, B)))
    return rank == A.shape[0], rank


def closed_loop_functions(params, gains, config=None):
    """CasADi Functions of the continuous closed loop in the minimal state.

    Returns ``cl(z, ref) -> (f, A_cl, B_ref, u, K_u)`` where f = dz/dt, A_cl = df/dz,
    B_ref = df/dref, u = (T, tau) produced by the rotors, K_u = du/dz.  With a motor lag
    (``Vehicle.motor_tau > 0``) z has 16 entries: the 12 of the plant, then the motor
    speeds' offsets from hover (rad/s), d w_m/dt = (w_cmd - w_m)/motor_tau.

    Parameters
    ----------
    params : quadsym.Params
        Vehicle and scenario.
    gains : quadsym.params.Gains
        Controller gains.
    config : quadsym.params.ControllerConfig or None
        Controller configuration (its Omega_d mode is replaced by ``"exact"``); None uses
        the default.

    Returns
    -------
    casadi.Function
        ``closed_loop(z, ref) -> (f, A_cl, B_ref, u, K_u)``, ref the position reference (m).
    """
    config = ControllerConfig() if config is None else config
    config = replace(config, omega_d=OMEGA_D_MODE)
    ctrl = controller_function(LoopStructure(gains.exponents(), OMEGA_D_MODE, config.exact_floor))
    thc = controller_theta(params.vehicle, gains, config)
    v = params.vehicle
    n = 12 + (layout.NU if v.motor_tau > 0 else 0)
    z, ref = ca.SX.sym("z", n), ca.SX.sym("ref", 3)
    w, _, _ = ctrl(full_state(z[:12]), ref, np.zeros(layout.NMEM), thc)
    if v.motor_tau > 0:     # the motor speeds are 4 more states: d w_m/dt = (w - w_m)/tau_m
        w_hover = v.hover_rotor_speed
        w_m = w_hover + z[12:]
        f = ca.vertcat(plant_minimal(z[:12], w_m, params), (w - w_m) / v.motor_tau)
        w = w_m
    else:
        f = plant_minimal(z, w, params)
    u = mixer(w ** 2, v.b, v.kappa, v.d, v.arm)
    return ca.Function("closed_loop", [z, ref],
                       [f, ca.jacobian(f, z), ca.jacobian(f, ref), u, ca.jacobian(u, z)],
                       ["z", "ref"], ["f", "A_cl", "B_ref", "u", "K_u"])


def input_map(params):
    """d w / d (T, tau) at hover (4x4): rotor speeds from the inverse of eq. (10).

    Parameters
    ----------
    params : quadsym.Params
        Vehicle (mass m (kg), g (m/s^2), b, kappa, d of eq. (10)).

    Returns
    -------
    numpy.ndarray
        (4, 4) Jacobian d w / d (T, tau), rad/s per N and per N m.
    """
    v = params.vehicle
    T, tau = ca.SX.sym("T"), ca.SX.sym("tau", 3)
    w = ca.sqrt(mixer_inverse(T, tau, v.b, v.kappa, v.d, v.arm))
    F = ca.Function("dw", [T, tau], [ca.jacobian(w, ca.vertcat(T, tau))])
    return np.array(F(v.m * v.g, np.zeros(3)))


def ideal_cascade_roots(gains):
    """Roots of s^2 + K_d s + K_p (x, y, z) and s^2 + beta_2 s + beta_1 beta_2/2 (x3).

    The closed loop at hover would be this block-triangular cascade if Omega_d were the
    true rate of q_d.  It is not: quadsym's ``"exact"`` Omega_d differentiates q_d along
    the *designed* position loop p'' = mu, which differs from the actual p'' by the tilt
    of the attitude error, -2 g e2 (x) and +2 g e1 (y) (the hand-derived blocks of
    tests/linearize_oracle.py reproduce the actual poles).

    Parameters
    ----------
    gains : quadsym.params.Gains
        PD gains K_p, K_d (m/s^2 per unit of sat) and beta_1, beta_2 (1/s).

    Returns
    -------
    numpy.ndarray
        The 12 roots (1/s, complex), sorted.
    """
    roots = []
    for kp, kd in zip(gains.K_p, gains.K_d):
        roots += list(np.roots([1.0, kd, kp]))
    for _ in range(3):
        roots += list(np.roots([1.0, gains.beta_2, gains.beta_1 * gains.beta_2 / 2.0]))
    return _sorted(roots)


def _sorted(roots):
    return np.array(sorted(roots, key=lambda c: (round(c.real, 7), round(c.imag, 7))))


def with_motor_lag(A, Bu, tau):
    """The plant at hover with each generalised input behind the motor lag 1/(tau s + 1).

    All four rotors lag alike, so near hover the produced (T, tau) lag the commanded ones
    by the same first-order response: states (z, u), du/dt = (u_cmd - u)/tau.

    Parameters
    ----------
    A : numpy.ndarray
        Plant state matrix at hover (12, 12).
    Bu : numpy.ndarray
        Input matrix for the generalised inputs (12, 4).
    tau : float
        Motor time constant, s (> 0).

    Returns
    -------
    tuple
        (A_aug (16, 16), B_aug (16, 4)) with the command u_cmd as the input.
    """
    n, m = A.shape[0], Bu.shape[1]
    A_aug = np.block([[A, Bu], [np.zeros((m, n)), -np.eye(m) / tau]])
    B_aug = np.vstack([np.zeros((n, m)), np.eye(m) / tau])
    return A_aug, B_aug


def disturbance_response(Acl, J, omega=None, scenario=None):
    """Frequency response from a body torque disturbance (N m) to the position (m), PD at hover.

    The torque enters dOmega/dt through J^-1 (rows wx, wy, wz of the minimal state), and
    G(jw) = C (jw I - A_cl)^-1 B_d with C the position rows.

    Parameters
    ----------
    Acl : numpy.ndarray
        Closed-loop state matrix at hover (12, 12; 16 with the motor states).
    J : numpy.ndarray
        Inertia matrix (3, 3), kg m^2.
    omega : array_like, optional
        Frequencies, rad/s (default 1e-2 .. 1e2, 400 points).
    scenario : quadsym.Scenario, optional
        Its section 4.2 amplitudes and frequencies (rad/s) give the predicted position
        amplitudes; default ``Scenario()``.

    Returns
    -------
    dict
        ``omega_rad_s``; per torque axis ``gain_m_per_N_m`` (the 2-norm of the position
        response, (3, len(omega))); ``static_gain_m_per_N_m`` and ``peak_gain_m_per_N_m``
        with ``peak_rad_s`` per axis; ``section_4_2`` {amplitude, frequency_rad_s,
        predicted_position_amplitude_m {torque, accel}}: the linear loop's steady position
        amplitude (m) for each axis of d(t) alone, read as a torque (N m) or as an angular
        acceleration (rad/s^2).
    """
    from quadsym.params import Scenario
    omega = np.logspace(-2, 2, 400) if omega is None else np.asarray(omega, float)
    sc = Scenario() if scenario is None else scenario
    n = Acl.shape[0]
    Bd = np.zeros((n, 3))
    Bd[9:12] = np.linalg.inv(np.asarray(J, float))
    C = np.zeros((3, n))
    C[:, 0:3] = np.eye(3)

    def G(w):
        return C @ np.linalg.solve(1j * w * np.eye(n) - Acl, Bd)
    gain = np.array([np.linalg.norm(G(w), axis=0) for w in omega]).T        # (3, len(omega))
    k = np.argmax(gain, axis=1)
    amp, freq = np.array(sc.disturbance_amplitude), np.array(sc.disturbance_frequency)
    Jm = np.asarray(J, float)
    # axis j of d(t) = A_j sin(w_j t) alone: as a torque (N m), or as an angular acceleration
    # (rad/s^2, the torque J A_j e_j)
    pred = [float(np.linalg.norm(G(freq[j])[:, j]) * amp[j]) for j in range(3)]
    pred_acc = [float(np.linalg.norm(G(freq[j]) @ (Jm[:, j] * amp[j]))) for j in range(3)]
    return dict(omega_rad_s=omega.tolist(), gain_m_per_N_m=gain.tolist(),
                static_gain_m_per_N_m=[float(v) for v in np.linalg.norm(C @ np.linalg.solve(-Acl, Bd), axis=0)],
                peak_gain_m_per_N_m=[float(gain[j, k[j]]) for j in range(3)],
                peak_rad_s=[float(omega[k[j]]) for j in range(3)],
                section_4_2=dict(amplitude=amp.tolist(), frequency_rad_s=freq.tolist(),
                                 predicted_position_amplitude_m=dict(torque=pred, accel=pred_acc)))


def margin_figures(L, omega, gm, pm_deg, wc):
    """Margins as engineers read them, from the loop's frequency response ``L`` on ``omega``.

    Parameters
    ----------
    L : array_like
        L(j omega) (continuous) or L(e^(j omega h)) (discrete), complex, on ``omega``.
    omega : array_like
        Frequencies, rad/s (a fine log grid up to the loop's bandwidth and beyond).
    gm : float
        Gain margin (ratio; inf if the phase never crosses -180 deg).
    pm_deg : float
        Phase margin, deg.
    wc : float
        Gain-crossover frequency, rad/s.

    Returns
    -------
    dict
        ``gain_margin_db`` (20 log10 gm; None when infinite), ``gain_margin_kind``
        ("gain increase" when the loop goes unstable as its gain grows by gm > 1, "gain
        reduction" when it does as its gain shrinks to gm < 1, None when infinite),
        ``delay_margin_s`` (pm / wc: the extra loop delay that uses the phase margin up),
        ``sensitivity_peak`` Ms = ``max |1/(1 + L)|``, ``complementary_peak`` Mt =
        ``max |L/(1 + L)|`` and their frequencies (rad/s).
    """
    L, omega = np.asarray(L, complex), np.asarray(omega, float)
    S, T = 1.0 / (1.0 + L), L / (1.0 + L)
    ks, kt = int(np.argmax(np.abs(S))), int(np.argmax(np.abs(T)))
    finite = np.isfinite(gm) and gm > 0
    return dict(
        gain_margin_db=float(20 * np.log10(gm)) if finite else None,
        gain_margin_kind=(None if not finite else "gain increase" if gm > 1 else "gain reduction"),
        delay_margin_s=(float(np.radians(pm_deg) / wc) if np.isfinite(pm_deg) and np.isfinite(wc)
                        and wc > 0 else None),
        sensitivity_peak=float(np.abs(S[ks])), sensitivity_peak_rad_s=float(omega[ks]),
        complementary_peak=float(np.abs(T[kt])), complementary_peak_rad_s=float(omega[kt]))


#: The keys :func:`margin_figures` adds to a loop entry.
MARGIN_KEYS = ("gain_margin_db", "gain_margin_kind", "delay_margin_s", "sensitivity_peak",
               "sensitivity_peak_rad_s", "complementary_peak", "complementary_peak_rad_s")
#: Frequencies (rad/s) on which the continuous loops' Ms, Mt are evaluated.
FIGURE_OMEGA = np.logspace(-3, 4, 6000)


def loop_transfer_functions(A, Bu, K):
    """L_j(s) = -K_j (sI - A - sum_{k != j} B_k K_k)^-1 B_j for each generalised input j.

    Breaking the loop at input j with the other three closed; negative-feedback
    convention, so margins are those of python-control ``margin(L_j)``.

    Parameters
    ----------
    A : numpy.ndarray
        Plant state matrix at hover (12, 12).
    Bu : numpy.ndarray
        Input matrix for the generalised inputs (T (N), tau (N m)), (12, 4).
    K : numpy.ndarray
        Feedback gain du/dz of the controller, (4, 12).

    Returns
    -------
    list of dict
        Per channel: ``channel``, ``input``, ``tf``, ``gain_margin``, ``phase_margin_deg``
        (deg), ``gain_crossover_rad_s`` and ``phase_crossover_rad_s`` (rad/s), and the
        figures of :func:`margin_figures`.
    """
    out = []
    for name, j in CHANNELS:
        others = [k for k in range(4) if k != j]
        Aj = A + Bu[:, others] @ K[others, :]
        sys = control.ss(Aj, Bu[:, [j]], -K[[j], :], 0)
        tf = control.minreal(control.ss2tf(sys), tol=1e-4, verbose=False)
        gm, pm, wcg, wcp = control.margin(tf)
        resp = np.array([complex(tf(1j * w)) for w in FIGURE_OMEGA])
        out.append(dict(channel=name, input=GENERALISED_INPUT_NAMES[j], tf=tf,
                        gain_margin=float(gm), phase_margin_deg=float(pm),
                        gain_crossover_rad_s=float(wcp), phase_crossover_rad_s=float(wcg),
                        **margin_figures(resp, FIGURE_OMEGA, float(gm), float(pm), float(wcp))))
    return out


def pd_analysis(params, rate_hz=ControllerConfig.rate_hz, step=LinearizeSettings.step,
                duration=LinearizeSettings.duration):
    """Closed-loop linearization of the PD baseline at hover and its comparison with simulation.

    Parameters
    ----------
    params : quadsym.Params
        Vehicle, gains and configuration.
    rate_hz : float
        Controller rate of the simulations (Hz).
    step : float
        Reference step on x, y and z (m).
    duration : float
        Length of the step responses (s).

    Returns
    -------
    dict
        Gains, poles ``eig`` (1/s), ``wn`` (rad/s), ``zeta``, the closed-loop matrices, the
        loops of :func:`loop_transfer_functions`, the ideal cascade roots and the linear
        vs nonlinear step responses (m) with their differences.
    """
    from quadsym.simulation import simulate
    g = params.gains_for("pd")
    cl = closed_loop_functions(params, g)
    n_z = 12 + (layout.NU if params.vehicle.motor_tau > 0 else 0)
    f0, Acl, Bref, u0, Ku = (np.array(a) for a in cl(np.zeros(n_z), np.zeros(3)))
    eig = _sorted(np.linalg.eigvals(Acl))
    A, B, wh = hover_linearization(params)
    Bu = B @ input_map(params)
    tau_m = params.vehicle.motor_tau
    if tau_m > 0:     # the loop is broken at the command, before the motors' lag
        no_lag = replace(params, vehicle=replace(params.vehicle, motor_tau=Vehicle.motor_tau))
        K_cmd = np.array(closed_loop_functions(no_lag, g)(np.zeros(12), np.zeros(3))[4])
        A, Bu = with_motor_lag(A, Bu, tau_m)
        Ku = np.hstack([K_cmd, np.zeros((4, 4))])
    loops = loop_transfer_functions(A, Bu, Ku)
    # step response of the linear model (reference step of `step` m on x, y, z) vs simulation
    C = np.hstack([np.eye(3), np.zeros((3, Acl.shape[0] - 3))])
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
        disturbance=disturbance_response(Acl, params.vehicle.J_matrix, scenario=params.scenario),
        gains=g, eig=eig, wn=np.array(wn), zeta=np.array(zeta), Acl=Acl, Bref=Bref, loops=loops,
        ideal=ideal_cascade_roots(g), t=t, y_lin=y_lin, y_nl=tr.p,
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

    Parameters
    ----------
    gains : quadsym.params.Gains or None
        Gains (alpha_1, r); None uses the defaults.

    Returns
    -------
    dict
        ``position`` and ``attitude``: degree, weights and eigenvalue scaling (text and values).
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

    Parameters
    ----------
    e : float
        Position error e = x_d - x (m).
    de : float
        Its rate (m/s).
    K_p : float
        Proportional gain of (16) (m/s^2 per unit of sat).
    K_d : float
        Derivative gain of (16) (m/s^2 per unit of sat).
    alpha_1, alpha_2 : float
        Exponents of (16) (dimensionless).

    Returns
    -------
    numpy.ndarray
        The two eigenvalues (1/s), or NaNs where the Jacobian is infinite.
    """
    J = np.array(_position_jacobian(alpha_1, alpha_2)([e, de], [K_p, K_d]))
    if not np.all(np.isfinite(J)):
        return np.full(2, np.nan)
    return np.linalg.eigvals(J)


def attitude_error_jacobian_function(r):
    """Function (e_v[3], Omega_e[3], P[8]) -> 6x6 Jacobian of (30) under (32), ``e0 = +sqrt(1-|e_v|^2)``.

    Parameters
    ----------
    r : float
        Exponent r of Theorem 2, in (-1/2, 0] (dimensionless).

    Returns
    -------
    casadi.Function
        ``Jatt(y, P)`` with y = (e_v, Omega_e (rad/s)) and P of
        :func:`quadsym_analysis.attitude_lyapunov.params_vector`.
    """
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

    Parameters
    ----------
    gains : quadsym.params.Gains
        Finite-time gains (K_p, K_d, alpha_1, alpha_2, beta_1, beta_2, r).
    lambdas : sequence of float
        Dilation factors lambda in (0, 1) (dimensionless).

    Returns
    -------
    dict
        Spectral radii (1/s) per lambda, the fitted and expected slopes.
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


def ft_analysis(params, rate_hz=ControllerConfig.rate_hz, duration=LinearizeSettings.duration,
                samples=LinearizeSettings.operating_points):
    """Jacobians of the FT closed loop at operating points along a simulated run.

    Parameters
    ----------
    params : quadsym.Params
        Vehicle, gains and configuration.
    rate_hz : float
        Controller rate of the simulation (Hz).
    duration : float
        Length of the simulation (s).
    samples : int
        Number of operating points (log-spaced in time).

    Returns
    -------
    dict
        ``rows`` (per operating point: time (s), errors (m), spectral radii (1/s)),
        ``dilation`` (:func:`dilation_slopes`) and ``gains``.
    """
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
