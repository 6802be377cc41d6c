"""sig / sat of Definitions 1-2 against hand-computed values."""
import casadi as ca
import numpy as np
import pytest

from quadsym.powers import sat, sig, sig_floored, abs_power

x = ca.SX.sym("x")


def f(expr):
    return ca.Function("f", [x], [expr, ca.jacobian(expr, x)])


def val(expr, v):
    out, d = f(expr)(v)
    return float(out), float(d)


@pytest.mark.parametrize("v,a,expected", [
    (8.0, 1 / 3, 2.0), (-8.0, 1 / 3, -2.0), (0.0, 0.75, 0.0), (0.25, 0.5, 0.5),
    (-0.25, 0.5, -0.5), (3.0, 1.0, 3.0), (-2.0, 0.0, -1.0), (0.0, 0.0, 0.0)])
def test_sig_values(v, a, expected):
    assert val(sig(x, a), v)[0] == pytest.approx(expected, rel=1e-15, abs=1e-15)


@pytest.mark.parametrize("v,a,expected", [
    (2.0, 0.75, 1.0), (-5.0, 0.75, -1.0), (1.0, 0.75, 1.0), (-1.0, 0.5, -1.0),
    (0.0625, 0.5, 0.25), (-0.0625, 0.75, -0.125), (0.3, 1.0, 0.3), (7.0, 1.0, 1.0)])
def test_sat_values(v, a, expected):
    assert val(sat(x, a), v)[0] == pytest.approx(expected, rel=1e-15)


def test_sat_is_continuous_at_one_and_odd():
    for a in (0.3, 0.75, 6 / 7, 1.0):
        for v in (1 - 1e-12, 1 + 1e-12):
            assert val(sat(x, a), v)[0] == pytest.approx(1.0, abs=1e-11)
        for v in np.linspace(-3, 3, 13):
            assert val(sat(x, a), -v)[0] == -val(sat(x, a), v)[0]


def test_pd_exponent_one_is_linear_and_differentiates_at_zero():
    # exponent 1 must be the plain identity: CasADi would give d(sign(x)|x|)/dx = 0 at 0
    assert val(sig(x, 1.0), 0.0) == (0.0, 1.0)
    assert val(sat(x, 1.0), 0.0) == (0.0, 1.0)


def test_sig_derivative_at_zero_is_not_finite_but_floored_is():
    _, d = val(sig(x, 0.75), 0.0)
    assert not np.isfinite(d)          # the paper's sig^a is not Lipschitz at 0
    v, d = val(sig_floored(x, 0.75, 1e-4), 0.0)
    assert v == 0.0 and d == pytest.approx(1e-4 ** -0.25)
    for v in (-2.0, -1e-3, 1e-4, 0.3):
        assert val(sig_floored(x, 0.75, 1e-4), v)[0] == pytest.approx(val(sig(x, 0.75), v)[0], rel=1e-14)


def test_bad_exponents_are_rejected():
    with pytest.raises(ValueError, match="exponent a = -0.5"):
        sig(x, -0.5)
    with pytest.raises(ValueError, match="must be in \\[0, 1\\]"):
        sat(x, 1.5)
    with pytest.raises(ValueError, match="floor"):
        sig_floored(x, 0.5, 0.0)


@pytest.mark.parametrize("a", [0.25, 0.5, 0.75])
def test_quarter_exponents_by_square_roots_equal_pow_within_an_ulp(a):
    """abs_power's sqrt forms (used for alpha_1 = 3/4) against numpy's correctly rounded-ish pow."""
    y = ca.SX.sym("y")
    f = ca.Function("f", [y], [abs_power(y, a)])
    assert a in (0.25, 0.5, 0.75) and "sqrt" in str(f(y)) and "exp" not in str(f(y))
    rng = np.random.default_rng(3)
    ys = np.concatenate([10.0 ** rng.uniform(-300, 3, 20000), rng.uniform(0, 1, 20000), [1.0, 4.0]])
    got = np.array(f.map(ys.size)(ys)).ravel()
    ref = ys ** a
    ulp = np.abs(got - ref) / np.spacing(ref)
    assert ulp.max() <= 2.0
    assert float(f(0.0)) == 0.0 and float(f(1.0)) == 1.0


def test_other_exponents_by_exp_log_are_exactly_zero_at_zero():
    y = ca.SX.sym("y")
    f = ca.Function("f", [y], [abs_power(y, 6 / 7)])
    assert "exp" in str(f(y)) and float(f(0.0)) == 0.0
    assert float(f(2.0)) == pytest.approx(2.0 ** (6 / 7), rel=4e-16)
