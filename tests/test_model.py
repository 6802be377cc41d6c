"""Plant (3), (7), mixer (10), desired attitude (26) against hand computations."""
import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from quadsym.authority import torque_authority
from quadsym.desired_attitude import desired_thrust_attitude
from quadsym.model import mixer, mixer_inverse, mixer_matrix, plant_rhs, position_dynamics_euler
from quadsym.params import Scenario, Vehicle
from quadsym.theta import PLANT_THETA_NAMES, Theta, plant_theta

b, kappa, d = 2.9e-5, 1.1e-6, 0.225


def test_mixer_matrix_is_equation_10():
    M = np.array(ca.DM(mixer_matrix(b, kappa, d)))
    assert M == pytest.approx(np.array([[b, b, b, b], [0, d * b, 0, -d * b],
                                        [d * b, 0, -d * b, 0], [kappa, -kappa, kappa, -kappa]]))


@settings(max_examples=100, deadline=None)
@given(st.floats(0.5, 20), st.lists(st.floats(-1, 1), min_size=3, max_size=3))
def test_mixer_inverse_inverts_mixer(T, tau):
    tau = ca.DM(tau)
    w_sq = mixer_inverse(ca.DM(T), tau, b, kappa, d)
    back = np.array(ca.DM(mixer(w_sq, b, kappa, d))).ravel()
    assert back == pytest.approx(np.r_[T, np.array(tau).ravel()], rel=1e-12, abs=1e-12)


def test_hover_rotor_speed_by_hand():
    # m g / (4 b) = 0.468 * 9.81 / 1.16e-4 = 39578.79 -> 198.943 rad/s
    assert Vehicle().hover_rotor_speed == pytest.approx(math.sqrt(0.468 * 9.81 / (4 * 2.9e-5)))
    assert Vehicle().hover_rotor_speed == pytest.approx(198.9429, abs=1e-3)


def test_hover_is_an_equilibrium_of_the_plant():
    x = ca.SX.sym("x", 13)
    w = ca.SX.sym("w", 4)
    thp = ca.SX.sym("thp", len(PLANT_THETA_NAMES))
    f = ca.Function("f", [x, w, thp], [plant_rhs(x, w, 0.0, Theta(thp, PLANT_THETA_NAMES))])
    x_h = np.r_[1.0, 2.0, -3.0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0]
    wh = np.full(4, Vehicle().hover_rotor_speed)
    dx = np.array(f(x_h, wh, plant_theta(Vehicle(), Scenario()))).ravel()
    assert dx == pytest.approx(np.zeros(13), abs=1e-12)
    # 10 % more thrust accelerates upwards (-z in NED) by 0.21 g... exactly 0.21 g
    dx = np.array(f(x_h, wh * math.sqrt(1.21), plant_theta(Vehicle(), Scenario()))).ravel()
    assert dx[5] == pytest.approx(-0.21 * 9.81, rel=1e-12)


def test_disturbance_enters_as_torque_or_as_acceleration():
    x = ca.SX.sym("x", 13)
    thp = ca.SX.sym("thp", len(PLANT_THETA_NAMES))
    t = ca.SX.sym("t")
    f = ca.Function("f", [x, t, thp], [plant_rhs(x, ca.DM.ones(4) * Vehicle().hover_rotor_speed, t,
                                                 Theta(thp, PLANT_THETA_NAMES))])
    x_h = np.r_[0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0]
    tt = 0.7
    dist = np.array([0.8 * math.sin(1.5 * tt), 0.5 * math.sin(2 * tt), 0.2 * math.sin(2 * tt)])
    J = np.diag([0.0049, 0.0049, 0.0088])
    dx = np.array(f(x_h, tt, plant_theta(Vehicle(), Scenario(disturbance="torque")))).ravel()
    assert dx[10:] == pytest.approx(np.linalg.solve(J, dist), rel=1e-12)
    dx = np.array(f(x_h, tt, plant_theta(Vehicle(), Scenario(disturbance="accel")))).ravel()
    assert dx[10:] == pytest.approx(dist, rel=1e-12)


@settings(max_examples=200, deadline=None)
@given(st.floats(-8, 8), st.floats(-8, 8), st.floats(-8, 8), st.floats(-1.4, 1.4))
def test_desired_attitude_26_realises_mu_through_25(mux, muy, muz, psi):
    m, g = 0.468, 9.81
    T_d, phi_d, theta_d = desired_thrust_attitude(ca.DM([mux, muy, muz]), m, g, psi)
    acc = np.array(ca.DM(position_dynamics_euler(T_d, m, g, phi_d, theta_d, psi))).ravel()
    assert acc == pytest.approx([mux, muy, muz], abs=1e-10)
    assert abs(float(phi_d)) < math.pi / 2 and abs(float(theta_d)) < math.pi / 2


def test_torque_authority_by_hand():
    # roll: w1 = w3, 2 w1^2 = w2^2 + w4^2, w4 = 0  ->  tau1 = d T / 2; yaw: tau3 = kappa T / b
    T = 0.468 * 9.81
    auth = torque_authority()
    assert auth == pytest.approx([d * T / 2, d * T / 2, kappa * T / b], rel=1e-9)
    amp = np.array(Scenario().disturbance_amplitude)
    assert (amp / auth)[0] > 1.5 and (amp / auth)[2] > 1.1   # 4.2's torque exceeds authority


def test_trig_free_desired_quaternion_equals_26_then_27():
    """desired_quaternion (half-angle identities) = euler_to_quaternion of (26)'s angles."""
    from quadsym.desired_attitude import desired_quaternion, desired_quaternion_from_angles
    mu, psi = ca.SX.sym("mu", 3), ca.SX.sym("psi")
    f = ca.Function("f", [mu, psi], list(desired_quaternion(mu, 0.468, 9.81, psi)))
    g = ca.Function("g", [mu, psi], list(desired_quaternion_from_angles(mu, 0.468, 9.81, psi)))
    rng = np.random.default_rng(7)
    worst_q = worst_T = 0.0
    for _ in range(3000):
        m = rng.uniform(-8.3, 8.3, 3) * 10.0 ** rng.uniform(-12, 0, 3)  # incl. tiny tilts
        m[2] = rng.uniform(-8.3, 8.3)                                   # g - mu_z > 1.5
        p = rng.uniform(-1.5, 1.5)
        (Ta, qa), (Tb, qb) = f(m, p), g(m, p)
        worst_T = max(worst_T, abs(float(Ta - Tb)) / float(Tb))
        worst_q = max(worst_q, float(ca.mmax(ca.fabs(qa - qb))))
        assert abs(float(ca.norm_2(qa)) - 1.0) < 1e-15
    assert worst_T < 1e-15 and worst_q < 1e-15


def test_desired_quaternion_has_no_trigonometry_of_the_state():
    """The per-sample part of the step calls no sin/cos/asin/atan2 (only psi_d's pair, hoisted)."""
    from quadsym.controller import controller_split
    from quadsym.params import Gains
    from quadsym.structure import LoopStructure
    params_fn, step_fn = controller_split(LoopStructure(Gains().exponents(), "filter"))
    ops = {step_fn.instruction_id(k) for k in range(step_fn.n_instructions())}
    trig = {ca.OP_SIN, ca.OP_COS, ca.OP_ASIN, ca.OP_ATAN2, ca.OP_ATAN, ca.OP_ACOS, ca.OP_TAN}
    assert not ops & trig
    pops = {params_fn.instruction_id(k) for k in range(params_fn.n_instructions())}
    assert {ca.OP_SIN, ca.OP_COS} <= pops
