"""Theorem 2's argument for the hybrid attitude law (quadsym_analysis.attitude_law_lyapunov).

Oracles: the paper's own checks (quadsym_analysis.attitude_lyapunov) at e~ = h e, closed-form
identities (V1 = 2 - 2 e~0, |e~_v|^2 = 1 - e~0^2, Delta V1 = -4 delta), the invariance
(e, h) -> (-e, -h), and simulated flights for Lemma 2.
"""
import numpy as np
import pytest

from quadsym_analysis import attitude_lyapunov as al
from quadsym_analysis import attitude_law_lyapunov as hl
from quadsym_analysis import lyapunov_checks as lc

R = -2 / 7
DELTA = 0.1
P0 = al.params_vector(6.0, 5.0)


@pytest.fixture(scope="module")
def flow():
    rng = np.random.default_rng(4)
    X = hl.sample_flow_set(20_000, rng, DELTA)
    f = hl.check_function(R, DELTA)
    return X, lc.evaluate(f, X, np.r_[P0, 1.0]), lc.evaluate(f, np.column_stack(
        [-X[:, :4], X[:, 4:]]), np.r_[P0, -1.0])


def test_rho_delta():
    assert hl.rho_delta(R, 0.1) == pytest.approx(2 / 0.9)
    assert hl.rho_delta(R, 0.5) == 4.0
    with pytest.raises(ValueError, match="delta = 1.0 must be in"):
        hl.rho_delta(R, 1.0)


def test_used_error_is_h_e_on_the_flow_set_and_jumps_on_the_jump_set():
    import casadi as ca
    e, h = ca.SX.sym("e", 4), ca.SX.sym("h")
    f = ca.Function("u", [e, h], [hl.used_error(e, h, DELTA)])
    rng = np.random.default_rng(0)
    for q in lc.unit_quaternions(500, rng):
        for s in (1.0, -1.0):
            got = np.array(f(q, s)).ravel()
            want = s * q if s * q[0] >= -DELTA else -s * q
            np.testing.assert_array_equal(got, want)


def test_hybrid_checks_are_invariant_to_the_sign_of_e_with_h(flow):
    _, a, b = flow
    for k in hl.OUTPUT_NAMES:
        np.testing.assert_array_equal(a[k], b[k])


def test_flow_equations_are_the_papers_at_e_tilde(flow):
    """(35)-(48) are unchanged: the hybrid residuals of (37), (48) and dV1, dV2 equal the
    paper's checks evaluated at e~ (= e here, h = +1), on the flow set incl. the band."""
    X, a, _ = flow
    p = lc.evaluate(al.check_function(R), X, P0)
    for k in ("V1", "V2", "dV1", "dV2", "eq37", "eq48"):
        np.testing.assert_allclose(a[k], p[k], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(a["V1"], 2 - 2 * X[:, 0], atol=1e-12)            # (34)


def test_modified_49_51_hold_on_the_whole_flow_set_where_the_papers_need_e0_nonneg(flow):
    X, a, _ = flow
    band = X[:, 0] < 0
    assert band.sum() > 1000                       # e0 in (-delta, 0): the band is sampled
    for k in ("eq37", "eq49", "eq51"):
        assert np.all(a[k] <= lc.TOLERANCE), k
    # the paper's (49), V1 <= 2 e_v.e_v, fails at every state of the band (e0 < 0)
    assert np.all((2 - 2 * X[band, 0]) > 2 * np.sum(X[band, 1:4] ** 2, 1))
    # (48) and (52') are as true as the paper's (48), (52): same violations (paper gains)
    frac48 = np.mean(a["eq48"] <= lc.TOLERANCE)
    assert 0.9 < frac48 < 1.0


def test_jumps_decrease_v1_by_4_delta_but_not_always_v2():
    j = hl.jump_changes(20_000, np.random.default_rng(1), 6.0, R, DELTA)
    assert j["delta_V1"] == pytest.approx(-4 * DELTA, abs=1e-12)
    assert 0.3 < j["fraction_V2_increases"] < 0.7         # measured 0.497 (docs)
    assert j["delta_V2_max"] > 0 > j["delta_V2_min"]


def test_lemma2_from_a_start_spinning_away_jumps_once_and_settles_within_the_bound():
    label, q0, w0 = hl.LEMMA2_STARTS[3]
    hyb = hl.lemma2_hybrid(label, q0, "hybrid", omega0=w0)
    pap = hl.lemma2_hybrid(label, q0, "paper", omega0=w0)
    assert hyb["jumps"] == 1 and pap["jumps"] == 0
    assert hyb["within_bound"] and pap["within_bound"]
    assert hyb["e0_min_used"] >= -DELTA and pap["e0_min_used"] < -0.5
    assert hyb["settling_time_s"] < pap["settling_time_s"]   # 2.19 s vs 2.74 s (docs)
