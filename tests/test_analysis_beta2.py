"""The smallest beta_2 the attitude inequalities hold for (quadsym_analysis.beta2_scan)."""
import pytest

from quadsym_analysis import beta2_scan as bs
from quadsym_analysis.constants import proof_constants

KW = dict(samples=4000, starts=2, seed=3)


@pytest.fixture(scope="module")
def scan():
    return bs.scan(beta_1=6.0, r=-2 / 7, lower=5.0, upper=20.0, tol=0.15, **KW)


def test_bracket_is_verified_at_both_ends(scan):
    lo, hi = scan["bracket"]
    assert 5.0 <= lo < hi <= 20.0 and (hi - lo) <= 0.15 * hi
    assert bs.holds(6.0, lo, -2 / 7, **KW)[0] is False
    assert bs.holds(6.0, hi, -2 / 7, **KW)[0] is True
    # and with other samples (another seed), the ends keep their verdicts
    assert bs.holds(6.0, hi * 1.05, -2 / 7, samples=4000, starts=2, seed=11)[0] is True
    assert bs.holds(6.0, 5.0, -2 / 7, samples=4000, starts=2, seed=11)[0] is False


def test_paper_beta_2_fails_and_the_proof_needs_far_more(scan):
    assert scan["steps"][0]["beta_2"] == 5.0 and scan["steps"][0]["holds"] is False
    pc = proof_constants(6.0, 5.0, -2 / 7)
    assert scan["beta_2_min_proof"] == pc["beta_2_min_corrected"]
    assert scan["beta_2_min_proof"] > 100 * scan["beta_2_min_empirical"]
    assert set(scan) >= {"beta_1", "r", "beta_2_min_empirical", "bracket", "beta_2_min_proof"}


def test_ends_that_do_not_bracket_are_rejected_by_name():
    with pytest.raises(ValueError, match="upper = 6.0"):
        bs.scan(lower=5.0, upper=6.0, **KW)
    with pytest.raises(ValueError, match="beta_2 = -1"):
        bs.holds(6.0, -1.0, -2 / 7, **KW)


@pytest.mark.slow
def test_cli_lyapunov_beta_2_scan_block(tmp_path):
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    res = subprocess.run([sys.executable, "-m", "quadsym.cli", "lyapunov", "--out-dir",
                          str(tmp_path / "o"), "--samples", "4000", "--starts", "2",
                          "--lemma2-duration", "2", "--duration", "4", "--beta-2-scan", "--no-plots"],
                         capture_output=True, text=True, timeout=900,
                         env=dict(os.environ, PYTHONPATH=str(root)))
    assert res.returncode == 0, res.stderr
    b = json.loads((tmp_path / "o" / "lyapunov.json").read_text())["beta_2_scan"]
    assert set(b) >= {"beta_1", "r", "beta_2_min_empirical", "bracket", "beta_2_min_proof"}
    lo, hi = b["bracket"]
    assert lo < hi == b["beta_2_min_empirical"] and b["beta_2_min_proof"] > 1000
    assert [f["beta_2"] for f in b["flight"]] == [5.0, hi]
    assert "smallest beta_2" in (tmp_path / "o" / "lyapunov.md").read_text()


def test_beta_2_scan_figure_is_drawn_from_the_block(tmp_path):
    from quadsym_analysis.lyapunov_report import _plot_beta_2_scan
    steps = [dict(beta_2=b, holds=b >= 10, worst={"eq48": dict(value=100.0 / b - 9.0, source="s"),
                                                 "eq52": dict(value=50.0 / b - 4.5, source="s")})
             for b in (5.0, 9.0, 12.0, 20.0)]
    block = dict(beta_1=6.0, r=-2 / 7, beta_2_min_empirical=12.0, bracket=[9.0, 12.0],
                 beta_2_min_proof=3557.0, steps=steps)
    name = _plot_beta_2_scan(tmp_path, block)
    assert name == "beta2_scan.png" and (tmp_path / name).stat().st_size > 5000
