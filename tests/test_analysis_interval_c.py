"""The compiled enclosure of the interval check (analysis/c/attitude_interval.c).

Oracles: the numpy enclosure of quadsym_analysis.attitude_interval.sup_g (equal up to the
C code's wider outward rounding, 1e-12 relative); the numpy split rule; the chain-rule
dV2/dt with 64 quadrature nodes at inner points of the boxes (the true value must lie
below the C upper bound); and the verdicts of the numpy engine on gains it decides fast.
"""
import numpy as np
import pytest

from quadsym_analysis import attitude_interval as ai
from quadsym_analysis import attitude_lyapunov as al
from quadsym_analysis import lyapunov_checks as lc
from quadsym_analysis.attitude_interval_c import CompiledEnclosure
from quadsym_analysis.interval import _split_axis

R = -2 / 7
R2 = 1 + R


def _boxes(rng, n):
    """Boxes of every size on and around the two faces, some touching a = 0 or xi = 0."""
    c = rng.uniform(-1, 1, (n, 6))
    w = rng.uniform(0, 1, (n, 6)) * 10.0 ** rng.uniform(-5, 0, (n, 1))
    c[: n // 4, 1:3] *= 1e-3                    # near the one-axis curve where the margin is least
    c[n // 4: n // 2, 3:] *= 1e-2               # near xi = 0
    lo, hi = np.clip(c - w, -1, 1), np.clip(c + w, -1, 1)
    lo[: n // 2, 0] = hi[: n // 2, 0] = 1.0
    lo[n // 2: n // 2 + 10] = hi[n // 2: n // 2 + 10] = 0.0
    lo[n // 2: n // 2 + 10, 3] = hi[n // 2: n // 2 + 10, 3] = 1.0   # a = 0: direction unknown
    return lo, hi


@pytest.mark.parametrize("check", ai.CHECKS)
@pytest.mark.parametrize("refine", [1, 3])
def test_c_enclosure_equals_the_numpy_enclosure(check, refine):
    rng = np.random.default_rng(11)
    lo, hi = _boxes(rng, 4000)
    tab = ai.m_tables(R)
    ce = CompiledEnclosure(ai.constants(6.0, 9.0, R, check), R, tab, refine, 0.0)
    try:
        g = ce.enclose(lo, hi)
    finally:
        ce.close()
    ref = ai.sup_g(lo, hi, 6.0, 9.0, R, check, tab, refine=refine)
    assert np.all(np.isfinite(g.lo) & np.isfinite(g.hi))
    tol = 1e-12 * (1 + np.abs(ref.hi))
    assert np.all(np.abs(g.hi - ref.hi) <= tol) and np.all(np.abs(g.lo - ref.lo) <= 1e-12 * (1 + np.abs(ref.lo)))
    # the C end points are at least as wide as numpy's where they differ (two ulps vs one)
    assert np.mean(g.hi >= ref.hi) > 0.5


def test_c_upper_bound_is_above_the_true_dv2_at_inner_points():
    rng = np.random.default_rng(12)
    n = 400
    X = np.hstack([rng.normal(size=(n, 4)), rng.uniform(-5, 5, (n, 3))])
    X[:, :4] /= np.linalg.norm(X[:, :4], axis=1, keepdims=True)
    c = 6.0 ** (1 / R2)
    a = -c * X[:, 1:4]
    xi = np.sign(X[:, 4:7]) * np.abs(X[:, 4:7]) ** (1 / R2) - a
    y = np.hstack([a, xi])
    lam = np.max(np.abs(y), axis=1)
    y = y / lam[:, None]
    w = rng.uniform(0, 0.05, (n, 6))              # boxes around the state's sphere point
    lo, hi = np.clip(y - w, -1, 1), np.clip(y + w, -1, 1)
    f = al.fast_check_function(R, nodes=64)
    dv2 = lc.evaluate(f, X, al.params_vector(6.0, 9.0), backend="casadi")["dV2"]
    ce = CompiledEnclosure(ai.constants(6.0, 9.0, R, "dV2"), R, ai.m_tables(R), 3, 0.0)
    try:
        g = ce.enclose(lo, hi)
    finally:
        ce.close()
    assert np.all(dv2 <= lam ** (1 + R2) * g.hi + 1e-6 * (1 + np.abs(dv2)))


def test_c_split_rule_is_the_numpy_rule():
    rng = np.random.default_rng(13)
    lo, hi = _boxes(rng, 1500)
    tab = ai.m_tables(R)
    ce = CompiledEnclosure(ai.constants(6.0, 10.0, R, "dV2"), R, tab, 3, 0.0)
    try:
        k = ce.split(lo, hi)
    finally:
        ce.close()
    # the compiled rule scores the collapsed boxes with the plain enclosure (refine off)
    ref = _split_axis(lambda l, h: ai.sup_g(l, h, 6.0, 10.0, R, "dV2", tab, refine=1), lo, hi, "best")
    assert k.dtype.kind == "i" and np.all((0 <= k) & (k < 6))
    assert np.mean(k == ref) > 0.99


def test_both_engines_give_the_same_verdicts():
    for engine in ai.ENGINES:
        ok = ai.interval_check(2.0, 20.0, R, "dV2", budget_s=60, engine=engine)
        assert ok["proved"] and ok["coverage"] == 1.0 and ok["engine"] == engine
        bad = ai.interval_check(6.0, 5.0, R, "dV2", budget_s=60, engine=engine)
        assert not bad["proved"] and bad["counterexample"]["lower_bound"] > 0
    c = ai.interval_check(6.0, 12.0, R, "dV2", budget_s=120)
    assert c["proved"] and c["engine"] == "c"


def test_unknown_engine_is_rejected_by_name():
    with pytest.raises(ValueError, match="engine = 'fortran' must be one of"):
        ai.interval_check(6.0, 12.0, R, engine="fortran")


def test_tables_are_kept_on_disk_and_a_damaged_file_is_recomputed(tmp_path, monkeypatch):
    import subprocess
    import sys
    monkeypatch.setenv("QUADSYM_CACHE", str(tmp_path))
    code = ("import time; from quadsym_analysis import attitude_interval as ai; t = time.perf_counter(); "
            "T = ai.m_tables(-2/7, 8); print(time.perf_counter() - t, float(T[1][100]), float(T[4][7]))")
    first = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    files = list((tmp_path / "m_tables").glob("*.npz"))
    assert len(files) == 1 and not list((tmp_path / "m_tables").glob(".tmp-*"))
    again = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert again[1:] == first[1:] and float(again[0]) < float(first[0])
    data = bytearray(files[0].read_bytes())
    data[len(data) // 2] ^= 0xFF                     # one flipped byte: the SHA-256 no longer matches
    files[0].write_bytes(bytes(data))
    fixed = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert fixed[1:] == first[1:]
    fresh = ai.m_tables.__wrapped__(-2 / 7, 8)
    assert ai._load_tables(files[0]) is not None and float(fresh[1][100]) == float(first[1])
