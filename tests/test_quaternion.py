"""Quaternion conventions, eqs. (5)-(9), (29)-(31), against closed-form identities."""
import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from quadsym import quaternion as Q
from quadsym.model import position_dynamics, position_dynamics_euler

q_s = ca.SX.sym("q", 4)
qd_s = ca.SX.sym("qd", 4)
a_s = ca.SX.sym("a", 3)

e2q = ca.Function("e2q", [a_s], [Q.euler_to_quaternion(a_s[0], a_s[1], a_s[2])])
e2q_printed = ca.Function("e2q5", [a_s], [Q.euler_to_quaternion_as_printed(a_s[0], a_s[1], a_s[2])])
q2e = ca.Function("q2e", [q_s], [Q.quaternion_to_euler(q_s)])
qerr = ca.Function("qerr", [qd_s, q_s], [Q.quaternion_error(qd_s, q_s)])
C_of = ca.Function("C", [q_s], [Q.error_rotation(q_s)])
R_of = ca.Function("R", [q_s], [Q.rotation_matrix(q_s)])
E_of = ca.Function("E", [q_s], [Q.E(q_s)])

angles = st.tuples(st.floats(-1.55, 1.55), st.floats(-1.55, 1.55), st.floats(-3.1, 3.1))


def rot(axis, ang):
    c, s = math.cos(ang), math.sin(ang)
    return {"x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
            "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


@settings(max_examples=300, deadline=None)
@given(angles)
def test_euler_round_trip(a):
    q = np.array(e2q(a)).ravel()
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-14)
    assert np.array(q2e(q)).ravel() == pytest.approx(np.array(a), abs=1e-9)


@settings(max_examples=100, deadline=None)
@given(angles)
def test_rotation_matrix_is_zyx_euler(a):
    q = np.array(e2q(a)).ravel()
    R_expected = rot("z", a[2]) @ rot("y", a[1]) @ rot("x", a[0])
    assert np.array(R_of(q)) == pytest.approx(R_expected, abs=1e-13)


def test_equation_5_as_printed_is_not_the_inverse_of_equation_6():
    a = np.array([0.3, -0.2, 0.5])
    back = np.array(q2e(np.array(e2q_printed(a)).ravel())).ravel()
    assert np.abs(back - a).max() > 0.1     # the erratum the README records
    # it swaps the roles of the angles: (5) is our convention with (phi, theta, psi) permuted
    assert np.array(e2q_printed([0.0, 0.0, 0.4])).ravel() == pytest.approx(
        np.array(e2q([0.4, 0.0, 0.0])).ravel(), abs=1e-15)


def test_quaternion_error_known_rotations():
    c, s = math.cos(math.pi / 4), math.sin(math.pi / 4)
    qd = [c, 0, 0, s]                          # desired: yaw 90 deg
    assert np.array(qerr(qd, [1, 0, 0, 0])).ravel() == pytest.approx([c, 0, 0, -s], abs=1e-15)
    assert np.array(qerr(qd, qd)).ravel() == pytest.approx([1, 0, 0, 0], abs=1e-15)
    # body rolled 60 deg relative to a desired yaw: e = conj(qd) (x) q = roll 60
    q = np.array(Q.multiply(ca.DM(qd), ca.DM([math.cos(math.pi / 6), math.sin(math.pi / 6), 0, 0]))).ravel()
    assert np.array(qerr(qd, q)).ravel() == pytest.approx(
        [math.cos(math.pi / 6), math.sin(math.pi / 6), 0, 0], abs=1e-15)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=4, max_size=4), st.lists(st.floats(-1, 1), min_size=4, max_size=4))
def test_error_C_is_the_rotation_from_desired_to_body(qv, qdv):
    q, qd = np.array(qv), np.array(qdv)
    if np.linalg.norm(q) < 1e-3 or np.linalg.norm(qd) < 1e-3:
        return
    q, qd = q / np.linalg.norm(q), qd / np.linalg.norm(qd)
    e = np.array(qerr(qd, q)).ravel()
    C = np.array(C_of(e))
    assert C @ C.T == pytest.approx(np.eye(3), abs=1e-12)
    assert np.linalg.det(C) == pytest.approx(1.0, abs=1e-12)
    # C = R(e)^T = R(q)^T R(qd): maps desired-frame vectors to the body frame
    assert C == pytest.approx(np.array(R_of(q)).T @ np.array(R_of(qd)), abs=1e-12)


def test_E_matrix_identities():
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        Em = np.array(E_of(q))
        assert Em.T @ Em == pytest.approx(np.eye(3), abs=1e-14)    # E^T E = I for unit q
        assert q @ Em == pytest.approx(np.zeros(3), abs=1e-14)      # dq/dt keeps |q|
        w = rng.normal(size=3)
        prod = np.array(Q.multiply(ca.DM(q), ca.DM(np.r_[0, w]))).ravel()
        assert Em @ w == pytest.approx(prod, abs=1e-14)               # q (x) (0, w)


def test_skew_is_cross_product():
    v, w = np.array([1.0, -2.0, 0.5]), np.array([0.3, 0.7, -1.1])
    assert np.array(Q.skew(ca.DM(v))) @ w == pytest.approx(np.cross(v, w), abs=1e-15)


@settings(max_examples=100, deadline=None)
@given(angles, st.floats(0.1, 20))
def test_position_dynamics_quaternion_form_equals_equation_3(a, T):
    T_s = ca.SX.sym("T")
    f_q = ca.Function("fq", [T_s, q_s], [position_dynamics(T_s, 0.468, 9.81, q_s)])
    f_e = ca.Function("fe", [T_s, a_s], [position_dynamics_euler(T_s, 0.468, 9.81, a_s[0], a_s[1], a_s[2])])
    q = np.array(e2q(a)).ravel()
    assert np.array(f_q(T, q)).ravel() == pytest.approx(np.array(f_e(T, a)).ravel(), abs=1e-12)


def test_numpy_helpers_agree_with_the_builders():
    """quadsym.quaternion_numpy (the one numpy home) against the CasADi builders."""
    import casadi as ca
    from quadsym import quaternion_numpy as qn
    a_, b_ = ca.SX.sym("a", 4), ca.SX.sym("b", 4)
    mul = ca.Function("m", [a_, b_], [Q.multiply(a_, b_)])
    rot = ca.Function("R", [a_], [Q.rotation_matrix(a_)])
    rng = np.random.default_rng(3)
    for _ in range(500):
        a, b = rng.standard_normal(4), rng.standard_normal(4)
        assert np.allclose(qn.multiply(a, b), np.array(mul(a, b)).ravel(), rtol=0, atol=1e-14)
        q = b / np.linalg.norm(b)
        assert abs(qn.tilt_cosine(q)[0] - float(rot(q)[2, 2])) < 1e-15
        e = qn.quaternion_to_euler(q)[0]
        back = np.array(e2q(e)).ravel()
        assert np.allclose(back * np.sign(back[0]), q * np.sign(q[0]), atol=1e-12)
