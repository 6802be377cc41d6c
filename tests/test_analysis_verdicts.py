"""Verdicts of the Lyapunov checks: proved, refuted, not refuted, undecided; exit codes.

Oracles: the closed form on e_v = 0 against the CasADi check function (AD through the
quadrature) and against a central difference of V2 with the integral in closed form
(scipy's hypergeometric functions); a toy linear system whose stability is known; the
command's exit code through a subprocess.
"""
import json
import subprocess
import sys

import numpy as np
import pytest
from scipy.linalg import solve_continuous_lyapunov

from quadsym_analysis import attitude_lyapunov as al
from quadsym_analysis import lyapunov_checks as lc
from quadsym_analysis import verdicts as vd
from quadsym_analysis.interval import Iv, branch_and_bound

R = -2 / 7


@pytest.mark.parametrize("name", ["dV2", "eq48", "eq52", "eq51"])
def test_the_closed_form_witness_is_confirmed_by_the_check_function(name):
    """Paper's gains: the certified residual at the witness, against the CasADi residual
    (its quadrature is good to ~3e-4 there)."""
    w = vd.closed_form_witness(name, 6.0, 5.0, R)
    assert w["certified"] and w["value"][0] > 0
    X = np.array([[w["state"][k] for k in al.STATE_NAMES]])
    got = lc.evaluate(al.check_function(R), X, al.params_vector(6.0, 5.0))[name][0]
    assert got > 0
    np.testing.assert_allclose(got, w["value"][0], rtol=1e-3)


def test_the_closed_form_dv2_is_the_derivative_of_v2_along_the_loop():
    """d/dt V2 by a central difference of V2 (integral in closed form, scipy) along (30)."""
    import casadi as ca
    X, P = ca.SX.sym("X", 7), ca.SX.sym("P", 8)
    F = ca.Function("F", [X, P], [al.closed_loop_field(X, P, R)])
    for b2, w in ((5.0, 1.0), (5.0, 0.3), (6.0, 2.0)):
        x0 = np.array([1, 0, 0, 0, w, 0, 0.0])
        f = np.array(F(x0, al.params_vector(6.0, b2))).ravel()
        h = 1e-6
        d = (al.v2_numpy(x0 + h * f, 6.0, R) - al.v2_numpy(x0 - h * f, 6.0, R))[0] / (2 * h)
        c = vd._attitude_coefficients(6.0, b2, R)
        q = (1 + c["r2"]) / c["r2"]
        closed = w ** q * (float(c["k"].lo) - b2)
        np.testing.assert_allclose(d, closed, rtol=1e-4, atol=1e-8)


def test_no_witness_where_the_closed_form_holds():
    assert vd.closed_form_witness("dV2", 6.0, 10.0, R) is None
    assert vd.closed_form_witness("eq48", 6.0, 10.0, R) is None
    assert vd.closed_form_witness("eq37", 6.0, 5.0, R) is None
    assert vd.closed_form_witness("dV2", 6.0, 5.0, 0.0) is None      # PD: no finite-time proof


def _toy(A, P):
    """dV/dt = x'(A'P + PA)x of V = x'Px on the boundary of the unit square (degree 2:
    its sign there is its sign everywhere but 0), enclosed in Iv arithmetic."""
    Q = A.T @ P + P @ A
    lo = np.array([[1, -1], [-1, -1], [-1, 1], [-1, -1]], float)
    hi = np.array([[1, 1], [-1, 1], [1, 1], [1, -1]], float)

    def enclose(l, h):
        x1, x2 = Iv(l[:, 0], h[:, 0]), Iv(l[:, 1], h[:, 1])
        return x1.sqr() * Iv(Q[0, 0]) + x1 * x2 * Iv(2 * Q[0, 1]) + x2.sqr() * Iv(Q[1, 1])

    def run(budget_s):
        res = branch_and_bound(enclose, lo, hi, budget_s=budget_s)
        cex = None
        if res["counterexamples"]:
            c = res["counterexamples"][0]
            cex = dict(state=dict(x1=float(c["point"][0]), x2=float(c["point"][1])),
                       value=[c["lower_bound"], None], certified=True, method="toy")
        return dict(proved=res["proved"], coverage=res["coverage"], counterexample=cex,
                    method="interval branch and bound", domain="R^2 minus 0 by homogeneity")
    return run


def test_the_same_machinery_proves_a_stable_toy_and_refutes_an_unstable_one():
    A = np.array([[0.0, 1.0], [-2.0, -3.0]])
    P = solve_continuous_lyapunov(A.T, -np.eye(2))
    ok = vd.decide("toy", {}, enclosure=_toy(A, P), budget_s=5)
    assert ok["verdict"] == "proved" and ok["coverage"] == 1.0
    B = np.array([[0.0, 1.0], [2.0, -1.0]])           # eigenvalues 1 and -2: unstable
    bad = vd.decide("toy", {}, enclosure=_toy(B, np.eye(2)), budget_s=5)
    assert bad["verdict"] == "refuted"
    x = np.array([bad["witness"]["state"]["x1"], bad["witness"]["state"]["x2"]])
    assert x @ (B.T + B) @ x > 0                      # the witness really violates it


def test_decide_without_a_certificate():
    clean = dict(points=100, holds_fraction=1.0, violations=0, worst=dict(value=-1.0, state={}))
    dirty = dict(points=100, holds_fraction=0.9, violations=10, worst=dict(value=3.0, state={}))
    assert vd.decide("eq37", {"sampled": clean})["verdict"] == "not refuted"
    assert vd.decide("eq37", {"sampled": clean, "local": dirty})["verdict"] == "undecided"
    out = vd.decide("eq37", {"sampled": clean, "local": dirty})
    assert out["samples"]["local"] == dict(count=100, holds_fraction=0.9, violations=10, worst=3.0)


def test_exit_codes():
    block = {"a": {"verdict": "proved"}, "b": {"verdict": "not refuted"}}
    assert vd.exit_code(block) == 0
    assert vd.exit_code(block, "proved") == 1
    block["c"] = {"verdict": "refuted"}
    assert vd.exit_code(block) == 1
    assert vd.exit_code(block, ignore=("c",)) == 0
    with pytest.raises(ValueError, match="require = 'all' must be one of"):
        vd.exit_code(block, "all")
    with pytest.raises(ValueError, match=r"ignore = \['z'\] must name inequalities"):
        vd.exit_code(block, ignore=("z",))


def _cli(tmp_path, *args):
    return subprocess.run([sys.executable, "-m", "quadsym.cli", "lyapunov", "--out-dir",
                           str(tmp_path / "out"), "--states-per-domain", "2000", "--starts", "4",
                           "--duration", "3", "--lemma2-duration", "2", "--no-plots", *args],
                          capture_output=True, text=True)


@pytest.mark.slow
def test_the_papers_gains_are_refuted_with_exit_code_1(tmp_path):
    res = _cli(tmp_path)
    assert res.returncode == 1, res.stderr
    out = json.loads((tmp_path / "out" / "lyapunov.json").read_text())
    v = out["verdicts"]
    assert list(v) == list(vd.VERDICT_NAMES)
    for name in ("dV2", "eq48", "eq52", "eq51"):
        assert v[name]["verdict"] == "refuted", name
        assert v[name]["witness"]["value"][0] > 0
    assert v["eq37"]["verdict"] == "proved"                  # an identity (static_proof)
    assert v["eq51_e0_nonneg"]["verdict"] == "proved"        # W <= 2 xi^2 per axis
    assert v["eq18_x"]["samples"]["sampled_x"]["count"] == 2000
    md = (tmp_path / "out" / "lyapunov.md").read_text()
    assert md.splitlines()[2] == "## Verdicts"
    for name in ("eq18_x", "eq18_z", "eq20_y"):            # closed forms of (16)-(20)
        assert v[name]["verdict"] == "proved" and "closed form" in v[name]["method"]
    assert "verdicts: 8 proved, 5 refuted, 0 not refuted, 0 undecided; exit code 1" in res.stdout


@pytest.mark.slow
def test_gains_the_interval_check_proves_and_require_proved(tmp_path):
    res = _cli(tmp_path, "--beta-1", "2", "--beta-2", "20", "--ignore", "eq51", "eq52")
    out = json.loads((tmp_path / "out" / "lyapunov.json").read_text())
    v = out["verdicts"]
    assert v["dV2"]["verdict"] == "proved" and v["eq48"]["verdict"] == "proved"
    assert v["eq51"]["verdict"] == "refuted"          # e0 = -1, whatever the gains
    assert res.returncode == 0, res.stdout + res.stderr
    strict = _cli(tmp_path, "--beta-1", "2", "--beta-2", "20", "--ignore", "eq51", "eq52",
                  "--require", "proved", "--verdict-budget", "0")
    assert strict.returncode == 1                     # without the interval checks: "not refuted"
    assert "dV2: not refuted" in strict.stdout.replace("  ", " ").replace("  ", " ")
    bad = _cli(tmp_path, "--ignore", "eq99")
    assert bad.returncode == 2 and "invalid choice: 'eq99'" in bad.stderr


def test_violation_panel_titles_state_the_domain_and_agree_with_the_table():
    from quadsym.report import fmt
    from quadsym_analysis.lyapunov_report import _per_domain, panel_title
    res = np.array([-1.0, 0.5, -2.0, -0.1, np.nan])
    part = lc.summarise(res, np.zeros((5, 1)), ("x",))
    title = panel_title("dV2", res, "sampled_sphere_box", 3)
    assert title == f"dV2: {fmt(0.75, decimals=4)} of 4 hold\nsampled_sphere_box, 3 shown"
    assert f"{fmt(0.75, decimals=4)} of 4 sampled_sphere_box" == _per_domain({"sampled_sphere_box": part})
