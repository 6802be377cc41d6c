"""Where finite-time precision is lost (quadsym_analysis.precision): measured exponents, reproducibly."""
import numpy as np
import pytest

from quadsym_analysis import precision as pr
from quadsym.params import Gains, Params


def test_power_law_fit_recovers_a_known_exponent():
    x = np.array([1.0, 2.0, 4.0, 8.0, 16.0])
    p, r2 = pr.fit_power_law(x, 3e-5 * x ** -2.5)
    assert abs(p + 2.5) < 1e-12 and r2 > 1 - 1e-12
    assert pr.fit_power_law(x, np.full(5, 1e-16)) == (None, None)   # below the floor


def test_predicted_exponents_from_the_homogeneity_weights():
    pe = pr.predicted_exponents(Gains())
    # alpha_1 = 3/4: position weights (2, 7/4), degree -1/4 -> |e| ~ tau^8;
    # r = -2/7: attitude weights (1, 5/7), degree -2/7 -> |e_v| ~ tau^3.5, |Omega_e| ~ tau^2.5
    ft = pe["exponents"]["filter_wn"]["ft"]
    assert ft["pos_x"] == pytest.approx(-8.0) and ft["att"] == pytest.approx(-3.5)
    assert ft["rate"] == pytest.approx(-2.5)
    assert pe["exponents"]["rate_hz"]["ft"]["pos_x"] == pytest.approx(-8.0)


@pytest.fixture(scope="module")
def filter_scan():
    """FT undisturbed, the command-filter bandwidth over two overlapping ranges."""
    from quadsym.simulation import prebuild, simulate
    wn = (10.0, 12.0, 15.0, 20.0, 25.0, 30.0)
    p = Params()
    kws = [pr._run_kwargs(p, "filter_wn", v, "ft", "none") for v in wn]
    prebuild(kws)
    return np.array(wn), np.array([pr.ultimate_bound(simulate(**kw))["pos_x"] for kw in kws])


def test_filter_bandwidth_exponent_is_reproducible_over_two_ranges(filter_scan):
    wn, b = filter_scan
    p_lo, r_lo = pr.fit_power_law(wn[:4], b[:4])
    p_hi, r_hi = pr.fit_power_law(wn[2:], b[2:])
    assert r_lo > 0.99 and r_hi > 0.99
    assert abs(p_lo - p_hi) < 1.0
    # and near what homogeneity predicts for a parasitic time constant 1/wn (-8)
    assert -10.0 < p_lo < -6.5 and -10.0 < p_hi < -6.5


@pytest.mark.slow
def test_rate_does_not_set_the_position_residual():
    """The finding: at filter_wn = 15 rad/s the x residual is the same from 500 Hz to 4 kHz."""
    from quadsym.simulation import prebuild, simulate
    p = Params()
    kws = [pr._run_kwargs(p, "rate_hz", r, "ft", "none") for r in (500.0, 4000.0)]
    prebuild(kws)
    b = [pr.ultimate_bound(simulate(**kw))["pos_x"] for kw in kws]
    assert 1e-6 < b[0] < 1e-3
    assert abs(np.log(b[1] / b[0])) < np.log(1.3)        # eightfold rate, < 30 % change


@pytest.mark.slow
def test_cli_precision_writes_the_documented_keys(tmp_path):
    import json
    import subprocess
    import sys
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    res = subprocess.run([sys.executable, "-m", "quadsym.cli", "precision", "--out-dir",
                          str(tmp_path), "--factors", "filter_wn"], capture_output=True, text=True,
                         timeout=900, env={**__import__("os").environ, "PYTHONPATH": str(root)})
    assert res.returncode == 0, res.stderr
    assert "FT x residual ~ filter_wn^p" in res.stdout
    doc = json.loads((tmp_path / "precision.json").read_text())
    (f0,) = [f for f in doc["factors"] if f["disturbance"] == "none"]
    assert set(f0) >= {"factor", "unit", "values", "bounds", "fit", "predicted_exponent"}
    assert set(f0["bounds"]) == {"ft", "pd"} and len(f0["bounds"]["ft"]["pos_x"]) == len(f0["values"])
    assert set(f0["fit"]["ft"]["pos_x"]) == {"exponent", "r2"}
    assert f0["predicted_exponent"]["ft"]["pos_x"] == pytest.approx(-8.0)
    assert (tmp_path / "precision_filter_wn_none.png").stat().st_size > 1000
    bad = subprocess.run([sys.executable, "-m", "quadsym.cli", "precision", "--out-dir",
                          str(tmp_path), "--factors", "wind"], capture_output=True, text=True,
                         env={**__import__("os").environ, "PYTHONPATH": str(root)})
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1


def test_fault_factors_through_the_campaign_loop():
    """PD's position residual grows linearly with position noise (exponent 1, as for any
    linear loop); FT's stays at the command filter's residual for motor lags up to 10 ms."""
    pd = pr.fault_bounds("noise_pos", controllers=("pd",))["pd"]["pos_x"]
    p, r2 = pr.fit_power_law(pr.FAULT_FACTORS["noise_pos"]["values"], pd)
    assert abs(p - 1.0) < 0.15 and r2 > 0.99
    ft = pr.fault_bounds("motor_lag", controllers=("ft",))["ft"]["pos_x"]
    lags = pr.FAULT_FACTORS["motor_lag"]["values"]
    small = [b for lag, b in zip(lags, ft) if lag <= 0.01]
    assert max(small) / min(small) < 1.1 and 1e-5 < min(small) < 1e-4
