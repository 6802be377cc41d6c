"""The interval check of dV2/dt < 0 (analysis/attitude_interval.py).

Oracles: arb (python-flint, 200 bits) at random points for the numpy interval arithmetic; scipy
quadrature for M; the chain-rule dV2/dt of attitude_lyapunov with 64 quadrature nodes for
the homogeneous reduction G; a linear system with a quadratic V (stable: proved, unstable:
counterexample) for the branch and bound; the closed-form counterexample on e_v = 0 for the
paper's beta_2 = 5.  The full proof for beta_2 = 12 takes about a minute (docs/analysis.md);
here the CLI runs with a 2 s budget.
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from flint import arb, ctx
from scipy import integrate

from quadsym_analysis import attitude_interval as ai
from quadsym_analysis import attitude_lyapunov as al
from quadsym_analysis import interval
from quadsym_analysis import lyapunov_checks as lc

R = -2 / 7
R2 = 1 + R
ROOT = Path(__file__).resolve().parents[1]


def _random_intervals(rng, n, scale=2.0):
    x = rng.uniform(-scale, scale, (2, n))
    return np.sort(x, axis=0)


def test_interval_operations_contain_the_arb_values_at_inner_points():
    rng = np.random.default_rng(0)
    (al_, ah), (bl, bh) = _random_intervals(rng, 400), _random_intervals(rng, 400)
    A, B = interval.Iv(al_, ah), interval.Iv(bl, bh)
    t, s = rng.uniform(0, 1, 400), rng.uniform(0, 1, 400)
    x, y = al_ + t * (ah - al_), bl + s * (bh - bl)
    k = 5 / 7
    ctx.prec = 200
    K = arb(5) / 7                      # the exact exponent; numpy's is the nearest double
    ops = {
        "add": (A + B, lambda u, v: arb(u) + arb(v)),
        "sub": (A - B, lambda u, v: arb(u) - arb(v)),
        "mul": (A * B, lambda u, v: arb(u) * arb(v)),
        "sqr": (A.sqr(), lambda u, v: arb(u) ** 2),
        "abs_pow": (A.abs_pow(1 + k), lambda u, v: abs(arb(u)) ** (1 + K)),
        "sig_pow": (A.sig_pow(k), lambda u, v: (abs(arb(u)) ** K) * (1 if u >= 0 else -1)),
        "sqrt": (A.sqr().sqrt(), lambda u, v: abs(arb(u))),
    }
    for name, (iv, f) in ops.items():
        for i in range(400):
            v = f(x[i], y[i])
            assert arb(iv.lo[i]) <= v <= arb(iv.hi[i]), (name, x[i], y[i], iv.lo[i], iv.hi[i])
    ctx.prec = 53
    # degenerate intervals stay a few ulp wide
    P = interval.Iv(x).abs_pow(1 + k)
    assert np.all(P.hi - P.lo <= 1e-12 * np.abs(P.hi) + 1e-99)


def test_libm_pow_is_far_more_accurate_than_the_widening_assumes():
    """The enclosures of |x|^k trust numpy's pow to POW_REL = 1e-13 relative: check it against arb."""
    rng = np.random.default_rng(6)
    x = 10.0 ** rng.uniform(-30, 3, 3000)
    ctx.prec = 200
    for k, K in ((5 / 7, arb(5) / 7), (12 / 7, arb(12) / 7), (7 / 5, arb(7) / 5)):
        y = np.power(x, k)
        worst = max(abs(float((arb(float(yi)) - arb(float(xi)) ** K) / arb(float(xi)) ** K))
                    for xi, yi in zip(x, y))
        assert worst < 1e-14 < interval.POW_REL, (k, worst)
    ctx.prec = 53


def test_m_tables_enclose_the_quadrature_value_and_are_monotone():
    x, m1l, m1h, m2l, m2h = ai.m_tables(R, 8)
    assert np.all(m1l <= m1h) and np.all(m2l <= m2h)
    assert np.all(np.diff(0.5 * (m1l + m1h)) > 0) and np.all(np.diff(0.5 * (m2l + m2h)) < 0)
    rng = np.random.default_rng(1)
    T = ai.m_tables(R, 12)
    for a, b in rng.normal(size=(60, 2)) * rng.choice([0.01, 1.0, 10.0], (60, 1)):
        pts = [0.0] if min(a, b) < 0 < max(a, b) else None
        q = integrate.quad(lambda u: R2 * abs(u - a) ** (1 - R2) * abs(u) ** (R2 - 1), a, b,
                           points=pts, epsabs=0, epsrel=1e-12, limit=400)[0]
        ball = ai.m_arb(a, b, R)
        assert abs(float(ball.mid()) - q) <= 1e-7 * max(1.0, abs(q)), (a, b)
        lo, hi = ai.m_point(a, b, T)
        assert lo <= float(ball.mid()) <= hi and hi - lo < 5e-3 * max(abs(a), abs(b)), (a, b, lo, hi)


def _states(rng, n):
    return lc.sample_attitude(n, rng, 5.0)


def _sphere_point(X, beta_1):
    """(y on S, lam) of states X: a = -c e_v, xi of (38), lam = max(|a|_inf, |xi|_inf)."""
    c = beta_1 ** (1 / R2)
    a = -c * X[:, 1:4]
    xi = np.sign(X[:, 4:7]) * np.abs(X[:, 4:7]) ** (1 / R2) - a
    y = np.hstack([a, xi])
    lam = np.max(np.abs(y), axis=1)
    return y / lam[:, None], lam


@pytest.mark.parametrize("beta_2", [5.0, 12.0])
def test_sup_over_theta_bounds_dv2_of_the_quadrature_reference_and_is_attained(beta_2):
    rng = np.random.default_rng(2)
    X = _states(rng, 300)
    f = al.fast_check_function(R, nodes=64)
    dv2 = lc.evaluate(f, X, al.params_vector(6.0, beta_2), backend="casadi")["dV2"]
    y, lam = _sphere_point(X, 6.0)
    G = ai.sup_g(y, y, 6.0, beta_2, R)
    scale = lam ** (1 + R2)
    assert np.all(dv2 <= scale * G.hi + 1e-6 * (1 + np.abs(dv2)))
    # the maximising theta, atan2(max(C, 0), B), gives a state whose dV2 is the sup
    T = ai.m_tables(R, 12)
    for i in range(20):
        P = ai.sup_g(y[i], y[i], 6.0, beta_2, R, tables=T, parts=True)
        B, C = (0.5 * (P[k].lo + P[k].hi)[0] for k in ("B", "C"))
        theta = min(max(np.arctan2(max(C, 0.0), B), 1e-9), np.pi - 1e-9)
        Xs = ai.sphere_to_state(y[i], theta, 6.0, R)[None, :]
        y2, lam2 = _sphere_point(Xs, 6.0)
        v = lc.evaluate(f, Xs, al.params_vector(6.0, beta_2), backend="casadi")["dV2"][0]
        assert np.allclose(y2[0], y[i], atol=1e-9)
        assert abs(v / lam2[0] ** (1 + R2) - 0.5 * (G.lo[i] + G.hi[i])) <= G.hi[i] - G.lo[i] + 1e-6


def test_eq48_enclosure_bounds_the_residual_of_48():
    rng = np.random.default_rng(3)
    X = _states(rng, 300)
    f = al.fast_check_function(R, nodes=64)
    res = lc.evaluate(f, X, al.params_vector(6.0, 12.0), backend="casadi")["eq48"]
    y, lam = _sphere_point(X, 6.0)
    G = ai.sup_g(y, y, 6.0, 12.0, R, check="eq48")
    assert np.all(res <= lam ** (1 + R2) * G.hi + 1e-6 * (1 + np.abs(res)))


def _rotations():
    import itertools
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((-1.0, 1.0), repeat=3):
            Rm = np.zeros((3, 3))
            Rm[range(3), perm] = signs
            if np.linalg.det(Rm) > 0:
                yield Rm


def test_g_is_invariant_under_the_rotations_of_the_axes_and_two_faces_cover_the_sphere():
    rng = np.random.default_rng(4)
    y = rng.uniform(-1, 1, (200, 6))
    base = ai.sup_g(y, y, 6.0, 12.0, R)
    rots = list(_rotations())
    assert len(rots) == 24
    for Rm in rots:
        z = np.hstack([y[:, :3] @ Rm.T, y[:, 3:] @ Rm.T])
        g = ai.sup_g(z, z, 6.0, 12.0, R)
        assert np.all((g.lo <= base.hi + 1e-9) & (base.lo <= g.hi + 1e-9))
    # every point of S is a rotation of a point of the two root boxes
    k = rng.integers(0, 6, 200)
    y[np.arange(200), k] = rng.choice([-1.0, 1.0], 200)
    lo, hi = ai.sphere_faces()
    for p in y:
        images = [np.concatenate([Rm @ p[:3], Rm @ p[3:]]) for Rm in rots]
        assert any(np.all((lo[f] - 1e-12 <= q) & (q <= hi[f] + 1e-12)) for q in images for f in (0, 1))


def test_enclosures_contain_point_values_and_shrink_with_the_box():
    rng = np.random.default_rng(5)
    c = rng.uniform(-1, 1, (500, 6))
    c[:, 0] = 1.0
    c[250:, 3:] *= 0.05                                  # near xi = 0, where the margin is smallest
    widths = []
    for w in (0.04, 0.02, 0.01):
        lo, hi = c - w, c + w
        lo[:, 0] = hi[:, 0] = 1.0
        G = ai.sup_g(lo, hi, 6.0, 12.0, R, refine=1)
        inner = lo + rng.uniform(0, 1, lo.shape) * (hi - lo)
        p = ai.sup_g(inner, inner, 6.0, 12.0, R)
        assert np.all((G.lo <= p.lo) & (p.hi <= G.hi))
        for check in ai.CHECKS:                         # the refined upper bound, both checks
            Gr = ai.sup_g(lo, hi, 6.0, 12.0, R, check=check, refine=3)
            pts = [lo + rng.uniform(0, 1, lo.shape) * (hi - lo) for _ in range(4)]
            top = np.max([ai.sup_g(q, q, 6.0, 12.0, R, check=check).lo for q in pts], axis=0)
            plain = ai.sup_g(lo, hi, 6.0, 12.0, R, check=check, refine=1).hi
            assert np.all(top <= Gr.hi) and np.all(Gr.hi <= plain) and np.any(Gr.hi < plain - 1e-3)
        widths.append(np.median(G.hi - G.lo))
    assert widths[0] > 1.6 * widths[1] > 1.6 ** 2 * widths[2]


def _quadratic_enclosure(A, P):
    """Interval enclosure of dV/dt = x'(A'P + PA) x on boxes (V = x'Px, linear system)."""
    Q = A.T @ P + P @ A

    def enclose(lo, hi):
        x = [interval.Iv(lo[:, i], hi[:, i]) for i in range(3)]
        total = interval.Iv(np.zeros(len(lo)))
        for i in range(3):
            total = total + Q[i, i] * x[i].sqr()
            for j in range(i + 1, 3):
                total = total + (2 * Q[i, j]) * (x[i] * x[j])
        return total
    return enclose


def _cube_faces():
    lo, hi = [], []
    for k in range(3):
        for s in (-1.0, 1.0):
            l, h = -np.ones(3), np.ones(3)
            l[k] = h[k] = s
            lo.append(l)
            hi.append(h)
    return np.array(lo), np.array(hi)


def test_branch_and_bound_proves_a_stable_linear_system_and_refutes_an_unstable_one():
    from scipy.linalg import solve_continuous_lyapunov
    A = np.array([[-1.0, 4.0, 0.0], [-2.0, -1.0, 1.0], [0.0, -1.0, -0.5]])
    P = solve_continuous_lyapunov(A.T, -np.eye(3))        # A'P + PA = -I
    lo, hi = _cube_faces()
    res = interval.branch_and_bound(_quadratic_enclosure(A, P), lo, hi, budget_s=10)
    assert res["proved"] and res["coverage"] == 1.0 and res["boxes_undecided"] == 0
    Au = A + 1.2 * np.eye(3)                               # eigenvalue real parts > 0
    res = interval.branch_and_bound(_quadratic_enclosure(Au, P), lo, hi, budget_s=10)
    assert not res["proved"] and res["counterexamples"]
    x = np.array(res["counterexamples"][0]["point"])
    assert x @ (Au.T @ P + P @ Au) @ x > 0
    res = interval.branch_and_bound(_quadratic_enclosure(Au, P), lo, hi, budget_s=1.0, max_boxes=50,
                              stop_on_counterexample=False)
    assert not res["proved"]


@pytest.mark.parametrize("beta_2", [5.0, 8.0])
def test_failing_gains_are_not_proved_and_the_counterexample_is_a_real_violation(beta_2):
    """beta_2 = 5 (the paper; closed form on e_v = 0) and 8 (sampled violations, IPOPT +0.74)."""
    res = ai.interval_check(6.0, beta_2, R, budget_s=20)
    assert res["proved"] is False and res["counterexample"]["lower_bound"] > 0
    X = np.array([list(res["counterexample"]["state"].values())])
    f = al.fast_check_function(R, nodes=64)
    dv2 = lc.evaluate(f, X, al.params_vector(6.0, beta_2), backend="casadi")["dV2"][0]
    y, lam = _sphere_point(X, 6.0)
    G = ai.sup_g(y, y, 6.0, beta_2, R)          # G(theta) from midpoints: within the enclosure's width
    assert dv2 > 0 and abs(dv2 / lam[0] ** (1 + R2) - res["counterexample"]["G_at_theta"]) <= G.hi[0] - G.lo[0]


def test_bad_arguments_are_rejected_by_name():
    for kw, msg in ((dict(beta_2=-1.0), "beta_2 = -1.0"), (dict(r=0.0), "r = 0.0"),
                    (dict(check="eq52"), "check = 'eq52'"), (dict(budget_s=0.0), "budget_s = 0.0"),
                    (dict(table_bits=30), "table_bits = 30"), (dict(refine=0), "refine = 0")):
        args = dict(beta_1=6.0, beta_2=12.0, r=R) | kw
        with pytest.raises(ValueError, match=msg):
            ai.interval_check(**args)
    with pytest.raises(ValueError, match="box 0: lo"):
        ai.sup_g(np.ones((1, 6)), np.zeros((1, 6)), 6.0, 12.0, R)
    with pytest.raises(ValueError, match="must be finite"):
        interval.branch_and_bound(lambda l, h: interval.Iv(l[:, 0]), [[np.nan]], [[1.0]])


def _cli(tmp_path, *extra):
    return subprocess.run([sys.executable, "-m", "quadsym.cli", "lyapunov", "--out-dir",
                           str(tmp_path / "o"), "--states-per-domain", "10", "--starts", "0", "--duration", "1",
                           "--lemma2-duration", "0.5", "--no-plots", *extra],
                          capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)))


@pytest.mark.slow
def test_cli_interval_writes_the_block_the_progress_and_the_report(tmp_path):
    res = _cli(tmp_path, "--beta-2", "9", "--interval", "--interval-budget", "2",
               "--verdict-budget", "2", "--ignore", "eq48", "eq51", "eq52", "eq52_e0_nonneg")
    assert res.returncode == 0, res.stderr
    v = json.loads((tmp_path / "o" / "lyapunov.json").read_text())["verdicts"]
    assert v["dV2"]["verdict"] == "undecided"      # --interval's 2 s run, reused
    assert v["dV2"]["coverage"] == json.loads((tmp_path / "o" / "lyapunov.json").read_text())[
        "interval_check"]["coverage"]
    b = json.loads((tmp_path / "o" / "lyapunov.json").read_text())["interval_check"]
    assert set(b) >= {"beta_1", "beta_2", "r", "domain", "boxes_proved", "boxes_undecided",
                      "max_depth", "proved", "coverage", "seconds"}
    assert b["beta_2"] == 9.0 and 0 < b["coverage"] <= 1 and b["boxes_proved"] > 0
    assert b["proved"] == (b["boxes_undecided"] == 0) and b["counterexample"] is None
    assert "interval check (dV2" in res.stdout and "interval check:" in res.stderr
    assert "Rigorous interval check" in (tmp_path / "o" / "lyapunov.md").read_text()
    bad = _cli(tmp_path, "--r", "0", "--interval")
    assert bad.returncode == 2 and "--interval: r = 0" in bad.stderr
