"""Lyapunov checks (analysis/): numbers against independent oracles."""
import casadi as ca
import numpy as np
import pytest
from scipy import integrate

from quadsym_analysis import attitude_lyapunov as al
from quadsym_analysis import constants
from quadsym_analysis import lyapunov_checks as lc
from quadsym_analysis import position_lyapunov as pl

R = -2 / 7
R2 = 5 / 7


def _sig(x, a):
    return np.sign(x) * np.abs(x) ** a


@pytest.fixture(scope="module")
def states():
    return lc.sample_attitude(4000, np.random.default_rng(11), 5.0)


@pytest.fixture(scope="module")
def field_fn():
    X, P = ca.SX.sym("X", 7), ca.SX.sym("P", 8)
    return ca.Function("fld", [X, P], [al.closed_loop_field(X, P, R)])


# ---- the integral of (39) -----------------------------------------------------------

def test_exponents_of_the_paper():
    r2, r3 = al.exponents(R)
    assert r2 == pytest.approx(5 / 7) and 1 / r2 == pytest.approx(7 / 5) and r3 == pytest.approx(3 / 7)
    assert al.rho(R) == 2.0
    with pytest.raises(ValueError, match="r = -0.6"):
        al.exponents(-0.6)


@pytest.mark.parametrize("f, fs", [(1.3, 0.4), (0.4, 1.3), (-2.0, -0.1), (-0.1, -2.0), (0.7, -0.9),
                                   (-3.0, 2.0), (1e-4, 2.5), (2.0, 0.0), (0.0, -1.5), (5.0, 1e-9)])
def test_closed_form_integral_matches_quadrature_cases(f, fs):
    assert al.w_closed_form(f, fs, R) == pytest.approx(al.w_quadrature(f, fs, R), rel=1e-9, abs=1e-14)


def test_closed_form_integral_matches_quadrature_random():
    rng = np.random.default_rng(0)
    f, fs = (rng.standard_normal(300) * np.exp(rng.uniform(-5, 2, 300)) for _ in range(2))
    cf = al.w_closed_form(f, fs, R)
    q = np.array([al.w_quadrature(a, b, R) for a, b in zip(f, fs)])
    assert np.max(np.abs(cf - q) / np.abs(q)) < 1e-8
    assert np.all(cf > 0)   # the integral of (39) is positive off f = f*


def test_integral_is_homogeneous_of_degree_two():
    # W(lambda^r2 f, lambda^r2 f*) = lambda^2 W(f, f*): an identity of the closed form
    for lam in (0.1, 3.0):
        assert al.w_closed_form(lam ** R2 * 0.8, lam ** R2 * -0.3, R) == pytest.approx(
            lam ** 2 * al.w_closed_form(0.8, -0.3, R), rel=1e-10)


def test_pd_integral_is_half_xi_squared():
    assert al.w_closed_form(1.5, -0.5, 0.0) == pytest.approx(0.5 * 2.0 ** 2)


def test_gauss_legendre_integral_against_closed_form():
    rng = np.random.default_rng(1)
    n = 3000
    f, fs = (rng.standard_normal(n) * np.exp(rng.uniform(-5, 2, n)) for _ in range(2))
    a, b = ca.SX.sym("a"), ca.SX.sym("b")
    F = ca.Function("w", [a, b], [al.w_gauss_legendre(a, b, R)])
    gl = np.array(F.map(n)(f, fs)).ravel()
    assert np.max(np.abs(gl - al.w_closed_form(f, fs, R)) / al.w_closed_form(f, fs, R)) < 1e-5


def test_v2_casadi_equals_closed_form(states):
    out = lc.evaluate(al.check_function(R), states, al.params_vector(6, 5))
    v2 = al.v2_numpy(states, 6.0, R)
    assert np.max(np.abs(out["V2"] - v2) / v2) < 1e-4
    assert np.allclose(out["V1"], 2 - 2 * states[:, 0], atol=1e-12)   # (34) on the sphere


# ---- the closed loop and the derivatives ----------------------------------------------

def test_closed_loop_field_against_hand_formula(states, field_fn):
    F = np.array(field_fn.map(states.shape[0])(states.T, al.params_vector(6, 5))).T
    e, We = states[:, :4], states[:, 4:]
    xi = _sig(We, 7 / 5) + 6 ** (7 / 5) * e[:, 1:]
    assert np.allclose(F[:, 4:], -5 * _sig(xi, 3 / 7), atol=1e-10)       # dOmega_e = -beta_2 xi^r3
    de0 = -0.5 * np.sum(e[:, 1:] * We, 1)
    dev = 0.5 * (np.cross(e[:, 1:], We) + e[:, :1] * We)
    assert np.allclose(F[:, 0], de0, atol=1e-12) and np.allclose(F[:, 1:4], dev, atol=1e-12)


def test_closed_loop_does_not_depend_on_omega_d(states, field_fn):
    P0 = al.params_vector(6, 5)
    P1 = al.params_vector(6, 5, (0.7, -1.2, 0.4), (3.0, 0.5, -2.0))
    F0 = np.array(field_fn.map(states.shape[0])(states.T, P0))
    F1 = np.array(field_fn.map(states.shape[0])(states.T, P1))
    assert np.max(np.abs(F0 - F1)) < 1e-9


def test_ad_and_chain_rule_dv2_against_finite_difference_of_closed_form(states, field_fn):
    P = al.params_vector(6, 5)
    F = np.array(field_fn.map(states.shape[0])(states.T, P)).T
    h = 1e-5
    fd = (al.v2_numpy(states + h * F, 6, R) - al.v2_numpy(states - h * F, 6, R)) / (2 * h)
    ad = lc.evaluate(al.check_function(R), states, P)["dV2"]
    fast = lc.evaluate(al.fast_check_function(R), states, P)["dV2"]
    assert np.max(np.abs(ad - fd) / (1 + np.abs(fd))) < 5e-3
    assert np.median(np.abs(ad - fd) / (1 + np.abs(fd))) < 1e-5
    assert np.max(np.abs(fast - fd) / (1 + np.abs(fd))) < 2e-3


def test_eq37_is_an_identity(states):
    out = lc.evaluate(al.check_function(R), states, al.params_vector(6, 5))
    assert np.max(np.abs(out["eq37"])) < 1e-12


def test_no_nan_where_components_vanish():
    X = np.array([[1, 0, 0, 0, 0.3, -0.2, 0.1], [0.8, 0.6, 0, 0, 0, 0, 0], [1, 0, 0, 0, 0, 0, 0],
                  [1, 0, 0, 0, 0.1, 0, 0]], float)
    for fn in (al.check_function(R), al.fast_check_function(R)):
        out = lc.evaluate(fn, X, al.params_vector(6, 5))
        assert all(np.all(np.isfinite(v)) for v in out.values())
        assert out["V2"][2] == 0.0 and out["dV2"][2] == 0.0


@pytest.mark.parametrize("beta_2", [5.0, 8.0])
def test_dv2_on_ev_zero_has_a_closed_form(beta_2):
    # On e_v = 0: M_j = r2 sig^(1/r2)(Omega_j), de_j/dt = Omega_j/2, so
    # dV2/dt = ((2 - r2) r2 beta_1^(1/r2) / 2 - beta_2) sum |Omega_j|^(1 + 1/r2):
    # positive for the paper's beta_2 = 5 < 5.643 (V2 increases), negative for beta_2 = 8.
    W = np.array([[0.3, -0.2, 0.1], [1.5, 0.7, -2.0], [-0.01, 0.02, 0.5]])
    X = np.hstack([np.tile([1.0, 0, 0, 0], (3, 1)), W])
    k = (2 - R2) * R2 * 6 ** (1 / R2) / 2
    assert k == pytest.approx(5.6415, abs=1e-4)
    expect = (k - beta_2) * np.sum(np.abs(W) ** (1 + 1 / R2), 1)
    for fn in (al.check_function(R), al.fast_check_function(R)):
        got = lc.evaluate(fn, X, al.params_vector(6, beta_2))["dV2"]
        assert np.allclose(got, expect, rtol=2e-3)
    assert np.all(expect > 0) if beta_2 == 5.0 else np.all(expect < 0)


# ---- constants and the gain sets ---------------------------------------------------------

def test_c1_is_the_tight_lemma4_constant():
    # 2^(1-r2) |e| |xi|^r2 <= 1/2 |e|^(1+r2) + c1 |xi|^(1+r2), with equality somewhere
    c1 = constants.c1(R)
    assert c1 == pytest.approx(0.83164, abs=1e-4)
    t = np.logspace(-3, 3, 20001)      # t = |e| / |xi|, the inequality is homogeneous
    ratio = 2 ** (1 - R2) * t / (0.5 * t ** (1 + R2) + c1)
    assert ratio.max() == pytest.approx(1.0, abs=1e-6)


def test_paper_gains_break_the_proofs_condition_on_beta_2():
    k = constants.proof_constants(6.0, 5.0, R)
    assert k["rho"] == 2.0
    assert k["c2_as_printed"] == pytest.approx(2314.4, rel=1e-3)
    # hand: K = 6^(7/5)/2 * 2^(2/7) = 7.491, gamma = (12/7)/(6 (5/7) K 6), c2 = 3K + 3K 6 gamma^(-5/7)/(12/7)
    K = 6 ** 1.4 / 2 * 2 ** (2 / 7)
    gam = (12 / 7) / (6 * (5 / 7) * K * 6)
    assert k["c2_as_printed"] == pytest.approx(3 * K + 3 * K * 6 * gam ** (-5 / 7) / (12 / 7), rel=1e-12)
    assert k["c2_corrected"] == pytest.approx(3555.14, rel=1e-5)
    assert not k["meets_beta_2_condition"]
    assert constants.proof_constants(2.0, 50.0, R)["beta_2_min_corrected"] == pytest.approx(46.43, abs=0.01)


def test_gain_sets_paper_proof_consistent_and_wrong():
    X = lc.sample_attitude(20000, np.random.default_rng(5), 5.0)
    fn = al.check_function(R)
    frac = {}
    for label, b1, b2 in (("paper", 6, 5), ("proof", 2, 50), ("wrong", 6, 0.5)):
        out = lc.evaluate(fn, X, al.params_vector(b1, b2))
        frac[label] = {k: np.mean(out[k] <= lc.TOLERANCE) for k in ("eq48", "eq52", "dV2")}
    assert frac["proof"]["eq48"] == 1.0 and frac["proof"]["eq52"] == 1.0     # consistent with Theorem 2
    assert 0.95 < frac["paper"]["eq48"] < 0.99                               # counterexamples to (48)
    assert frac["paper"]["dV2"] < 1.0                                         # V2 even increases
    assert frac["wrong"]["eq48"] < 0.5 and frac["wrong"]["dV2"] < 0.9


def test_eq51_fails_only_on_the_negative_hemisphere():
    X = lc.sample_attitude(20000, np.random.default_rng(6), 5.0)
    out = lc.evaluate(al.check_function(R), X, al.params_vector(6, 5))
    bad = out["eq51"] > lc.TOLERANCE
    assert bad.any() and np.all(X[bad, 0] < 0)


def test_falsification_beats_sampling_for_eq48():
    rng = np.random.default_rng(7)
    fn = al.check_function(R)
    P = al.params_vector(6, 5)
    X = lc.sample_attitude(5000, rng, 5.0)
    out = lc.evaluate(fn, X, P)
    starts = list(X[np.argsort(-out["eq48"])[:4]])
    res = lc.falsify(fn, "eq48", P, starts, [-1] * 4 + [-5] * 3, [1] * 4 + [5] * 3)
    assert res["best_value"] >= out["eq48"].max()
    assert res["best_value"] == pytest.approx(322.74, abs=0.05)   # box corner, |Omega_e,j| = 5
    assert np.allclose(np.abs(res["best_state"][4:]), 5.0, atol=1e-6)


def test_local_violations_are_scale_invariant():
    # (48) is homogeneous near e = 1: the violated fraction does not shrink with the region
    from quadsym_analysis.lyapunov import local_attitude_samples
    fn, P = al.check_function(R), al.params_vector(6, 5)
    fr = []
    for eps in (1e-2, 1e-4):
        X = local_attitude_samples(20000, np.random.default_rng(8), eps, 5.0, R)
        fr.append(np.mean(lc.evaluate(fn, X, P)["eq48"] <= 0.0))
    assert fr[0] < 0.8 and abs(fr[0] - fr[1]) < 0.03


# ---- position loop ----------------------------------------------------------------------

def test_sat_integral_against_quadrature():
    a1 = 0.75
    f = ca.Function("I", [e := ca.SX.sym("e")], [pl.sat_integral(e, a1)])
    for x in (-3.0, -0.4, 0.0, 0.9, 1.0, 2.5):
        q = integrate.quad(lambda s: _sig(np.clip(s, -1, 1), a1), 0, x, points=[-1, 1] if abs(x) > 1 else None)[0]
        assert float(f(x)) == pytest.approx(q, rel=1e-10, abs=1e-14)


def test_position_dv_is_eq20_and_nonpositive():
    X = lc.sample_position(20000, np.random.default_rng(9), 5.0, 5.0)
    out = lc.evaluate(pl.check_function(0.75, 6 / 7), X, np.array([4.2, 3.8]))
    de = X[:, 1]
    rhs = -3.8 * _sig(np.clip(de, -1, 1), 6 / 7) * de
    assert np.allclose(out["dV"], rhs, atol=1e-12)
    assert np.all(out["eq20"] <= 0) and np.all(out["V"] > 0)
    assert np.allclose(out["V"], pl.v_numpy(X[:, 0], de, 4.2, 0.75), atol=1e-12)


def test_wrong_position_gain_produces_violations():
    X = lc.sample_position(5000, np.random.default_rng(10), 5.0, 5.0)
    out = lc.evaluate(pl.check_function(0.75, 6 / 7), X, np.array([4.2, -1.0]))
    assert np.mean(out["eq20"] > 0) > 0.9


def test_settling_time_of_v2_is_the_metrics_rule():
    from quadsym.metrics import settled_from
    t = np.arange(6.0)
    assert settled_from(t, np.array([5, 1, 1e-9, 2, 1e-9, 0]) > 1e-6) == 4.0
    assert settled_from(t, np.ones(6) > 1e-6) is None
    assert settled_from(t + 1.0, np.zeros(6) > 1e-6) == 1.0       # never outside: t[0]


def test_ev_zero_constant_matches_the_sampled_threshold():
    from quadsym_analysis.constants import ev_zero_coefficient
    k = ev_zero_coefficient(6.0, R)
    X = np.hstack([np.tile([1.0, 0, 0, 0], (200, 1)), np.random.default_rng(12).uniform(-3, 3, (200, 3))])
    fn = al.fast_check_function(R)
    below = lc.evaluate(fn, X, al.params_vector(6, k - 0.01))["dV2"]
    above = lc.evaluate(fn, X, al.params_vector(6, k + 0.01))["dV2"]
    assert np.all(below > 0) and np.all(above < 0)
    eq48 = lc.evaluate(fn, X, al.params_vector(6, k + 1.01))["eq48"]
    assert np.all(eq48 <= 0)


@pytest.mark.slow
def test_cli_lyapunov_end_to_end(tmp_path, capsys):
    import json
    from quadsym.cli import main
    rc = main(["lyapunov", "--out-dir", str(tmp_path), "--states-per-domain", "2000", "--starts", "2",
               "--duration", "3", "--lemma2-duration", "4", "--seed", "3"])
    assert rc == 1          # refuted: dV2/dt, (48), (51), (52) (tests/test_analysis_verdicts.py)
    data = json.loads((tmp_path / "lyapunov.json").read_text())
    names = [c["name"] for c in data["checks"]]
    for n in ("eq18", "eq20", "eq37", "eq48", "eq51", "eq52"):
        assert n in names
    for c in data["checks"]:
        assert set(("name", "points", "holds_fraction", "worst")) <= set(c)
        assert set(c["worst"]) >= {"state", "value"}
    by = {c["name"]: c for c in data["checks"]}
    assert by["eq20"]["holds_fraction"] == 1.0 and by["eq37"]["holds_fraction"] == 1.0
    assert by["eq48"]["holds_fraction"] < 0.95 and by["eq48"]["worst"]["value"] > 300
    assert data["constants"]["rho"] == 2.0 and data["constants"]["c1"] == pytest.approx(0.8316, abs=1e-4)
    l2 = {e["label"]: e for e in data["lemma2"]}
    assert l2["paper"]["bound_paper_s"] == pytest.approx(
        l2["paper"]["V2_0"] ** (1 / 7) / (2 ** (-6 / 7) / 7), rel=1e-12)
    assert all(e["within_paper_bound"] for e in data["lemma2"])
    for png in ("violations_attitude.png", "violations_position.png", "lemma2.png"):
        assert (tmp_path / png).stat().st_size > 1000
    assert "eq48" in (tmp_path / "lyapunov.md").read_text()


@pytest.mark.parametrize("argv, msg", [
    (["--beta-2", "-1"], "beta_2"),
    (["--K-d", "3.8", "3.8", "6"], "Remark 2"),
    (["--r", "-0.7"], "r = -0.7"),
    (["--states-per-domain", "3"], "--states-per-domain: '3' must be an integer >= 10"),
    (["--controller", "pd", "--r", "-0.2"], "--controller pd fixes"),
])
def test_cli_lyapunov_bad_values_exit_2(tmp_path, capsys, argv, msg):
    from quadsym.cli import main
    try:
        rc = main(["lyapunov", "--out-dir", str(tmp_path)] + argv)
    except SystemExit as exc:       # a flag's own type refused it (argparse)
        rc = exc.code
    assert rc == 2
    err = capsys.readouterr().err
    assert msg in err and err.count("\n") == 1


def test_simd_backend_agrees_with_casadi_vm(states):
    from quadsym_analysis.simd_eval import isa
    if isa() is None:   # no AVX2: the SIMD backend must refuse loudly, "auto" falls back
        with pytest.raises(RuntimeError, match="SIMD backend"):
            lc.evaluate(al.check_function(R), states, al.params_vector(6, 5), backend="simd")
        return
    for fn in (al.check_function(R), pl.check_function(0.75, 6 / 7)):
        X = states if fn.size1_in(0) == 7 else lc.sample_position(4000, np.random.default_rng(2))
        P = al.params_vector(6, 5) if fn.size1_in(0) == 7 else np.array([4.2, 3.8])
        a = lc.evaluate(fn, X, P, backend="simd")
        b = lc.evaluate(fn, X, P, backend="casadi")
        for k in a:
            assert np.allclose(a[k], b[k], rtol=1e-9, atol=1e-12), k
