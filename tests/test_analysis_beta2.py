"""The smallest beta_2 the attitude inequalities hold for (quadsym_analysis.beta2_scan)."""
import pytest

from quadsym_analysis import beta2_scan as bs
from quadsym_analysis.constants import proof_constants

KW = dict(samples=4000, starts=2, seed=3)


@pytest.fixture(scope="module")
def scan():
    return bs.scan(beta_1=6.0, r=-2 / 7, lower=5.0, upper=20.0, tol=0.15, **KW)


@pytest.mark.slow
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
                          str(tmp_path / "o"), "--states-per-domain", "4000", "--starts", "2",
                          "--lemma2-duration", "2", "--duration", "4", "--beta-2-scan", "--no-plots",
                          "--robustness-n", "16"],
                         capture_output=True, text=True, timeout=900,
                         env=dict(os.environ, PYTHONPATH=str(root)))
    assert res.returncode == 1, res.stderr        # the paper's gains refute dV2/dt (verdicts)
    b = json.loads((tmp_path / "o" / "lyapunov.json").read_text())["beta_2_scan"]
    assert set(b) >= {"beta_1", "r", "beta_2_min_empirical", "bracket", "beta_2_min_proof"}
    lo, hi = b["bracket"]
    assert lo < hi == b["beta_2_min_empirical"] and b["beta_2_min_proof"] > 1000
    assert [f["beta_2"] for f in b["flight"]] == [5.0, hi]
    assert "smallest beta_2" in (tmp_path / "o" / "lyapunov.md").read_text()
    rob = b["robustness"]
    assert rob["beta_2"] == [5.0, hi] and rob["n"] == 16
    assert [c["name"] for c in rob["campaigns"]] == [name for name, _ in bs.ROBUSTNESS_CAMPAIGNS]
    for camp in rob["campaigns"]:
        assert [r["theta_c_beta_2"] for r in camp["runs"]] == [{"ft": 5.0, "pd": 5.0}, {"ft": hi, "pd": hi}]
        assert all(camp["paired_beta_2"][0][c]["runs_differing"] > 0 for c in ("ft", "pd"))
    assert "### Robustness" in (tmp_path / "o" / "lyapunov.md").read_text()
    assert "robustness [motor_lag]: FT success" in res.stdout


def test_beta_2_scan_figure_is_drawn_from_the_block(tmp_path):
    from quadsym_analysis.beta2_report import plot_scan as _plot_beta_2_scan
    steps = [dict(beta_2=b, holds=b >= 10, worst={"eq48": dict(value=100.0 / b - 9.0, source="s"),
                                                 "eq52": dict(value=50.0 / b - 4.5, source="s")})
             for b in (5.0, 9.0, 12.0, 20.0)]
    block = dict(beta_1=6.0, r=-2 / 7, beta_2_min_empirical=12.0, bracket=[9.0, 12.0],
                 beta_2_min_proof=3557.0, steps=steps)
    name = _plot_beta_2_scan(tmp_path, block)
    assert name == "beta2_scan.png" and (tmp_path / name).stat().st_size > 5000


#: A small robustness comparison: one motor-lag campaign, 24 draws of 8 s.
ROB = dict(n=24, seed=2, duration=8.0, campaigns=(("lag", (("motor_lag", 0.15),)),), workers=1)


@pytest.fixture(scope="module")
def robustness():
    return bs.robustness_comparison((5.0, 9.6875), **ROB)


def test_robustness_flies_both_gain_sets_on_the_same_draws(robustness):
    rob = robustness
    assert rob["beta_2"] == [5.0, 9.6875] and (rob["n"], rob["seed"], rob["duration_s"]) == (24, 2, 8.0)
    camp, = rob["campaigns"]
    assert camp["knobs"] == {"motor_lag": 0.15} and len(camp["tau_m_edges_s"]) == 9
    assert [r["theta_c_beta_2"] for r in camp["runs"]] == [{"ft": 5.0, "pd": 5.0}, {"ft": 9.6875, "pd": 9.6875}]
    for run in camp["runs"]:
        for c, r in run["controllers"].items():
            assert sum(r["fractions"].values()) == pytest.approx(1.0, abs=1e-12)
            assert r["fractions"]["converged"] == r["success_rate"] == r["converged"] / 24
    pair, = camp["paired_beta_2"]
    for c in ("ft", "pd"):
        p = pair[c]
        assert p["both"] + p["this_only"] + p["reference_only"] + p["neither"] == 24
        conv = [run["controllers"][c]["converged"] for run in camp["runs"]]
        assert p["both"] + p["reference_only"] == conv[0] and p["both"] + p["this_only"] == conv[1]
        assert p["success_diff"] == pytest.approx((conv[1] - conv[0]) / 24)
        assert p["runs_differing"] == 24       # another beta_2 in theta_c moves every flight


def test_robustness_block_is_the_campaign_its_command_runs(robustness, tmp_path):
    """The recorded ``quadsym campaign`` command of the second beta_2, run as a user runs it,
    gives the block's outcome counts and statistics: the comparison is that campaign."""
    import json
    import subprocess
    import sys
    camp = robustness["campaigns"][0]
    cmd = camp["commands"][1].split()
    assert cmd[:2] == ["quadsym", "campaign"] and "--beta-2" in cmd and cmd[-1] == "OUT"
    argv = [sys.executable, "-m", "quadsym.cli"] + cmd[1:-1] + [str(tmp_path / "c"), "--workers", "1",
                                                                "--no-plots", "--quiet"]
    res = subprocess.run(argv, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    s = json.loads((tmp_path / "c" / "summary.json").read_text())
    assert s["spec"]["gains"]["beta_2"] == 9.6875
    for c, r in camp["runs"][1]["controllers"].items():
        for k in ("converged", "failures", "t_conv_median_s", "res_norm_median_m", "peak_tilt_median_deg"):
            assert s["controllers"][c][k] == r[k], (c, k)


def test_robustness_report_and_figure_are_drawn_from_the_block(robustness, tmp_path):
    from quadsym_analysis.beta2_report import plot_robustness as _plot_beta_2_robustness, robustness_markdown as _robustness_markdown
    text = "\n".join(_robustness_markdown(robustness))
    rows = [ln for ln in text.splitlines() if ln.startswith("| lag |")]
    assert len(rows) == 2 * 2 + 2      # (beta_2, controller) rows, then (controller) paired rows
    r = robustness["campaigns"][0]["runs"][1]["controllers"]["ft"]
    assert f"| lag | 9.688 | FT | 9.688 | {r['fractions']['converged']:.3f} |" in text
    assert "--beta-2 9.6875" in text
    name = _plot_beta_2_robustness(tmp_path, robustness)
    assert name == "beta2_robustness.png" and (tmp_path / name).stat().st_size > 5000


def test_robustness_rejects_bad_input_by_name():
    with pytest.raises(ValueError, match="beta_2_values = \\(\\) must hold at least one"):
        bs.robustness_comparison((), **ROB)
    with pytest.raises(ValueError, match="Gains.beta_2 = -1.0 must be > 0"):
        bs.robustness_comparison((5.0, -1.0), **ROB)
    with pytest.raises(ValueError, match="N = 0 must be an integer >= 1"):
        bs.robustness_comparison((5.0,), **dict(ROB, n=0))
