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


# --- the attitude and rate residuals of the fault factors (campaign loop window metrics) ---

@pytest.mark.parametrize("disturbance", ["none", "accel"])
def test_fault_loop_window_metrics_equal_ultimate_bound_of_simulate(disturbance):
    """No fault (delay 0): the campaign loop is the simulator's closed loop, and its
    accumulated window metrics (all five quantities) equal ultimate_bound of simulate()'s
    recorded trajectory, FT and PD (the native SIMD/scalar kernel against the compiled
    horizon: rounding only; PD's undisturbed |e_v| is ~7e-13, hence the absolute floor)."""
    from quadsym.simulation import simulate
    spec, draws = pr.fault_spec("delay", disturbance=disturbance, values=(0.0,))
    got = pr.fly_constructed(spec, draws)
    for c in ("ft", "pd"):
        b = pr.window_bounds(*got[c])
        want = pr.ultimate_bound(simulate(controller=c, disturbance=disturbance,
                                          duration=pr.DURATION_S))
        for q in pr.QUANTITIES:
            assert b[q][0] == pytest.approx(want[q], rel=1e-6, abs=1e-15), (c, q)


def _rotation_error_numpy(e):
    """C of eq. (30), (1 - 2 ev.ev) I + 2 ev ev^T - 2 e0 ev^x, per row of e (N, 4)."""
    from numpy_reference import skew
    ev = e[:, 1:4]
    return np.array([(1 - 2 * v @ v) * np.eye(3) + 2 * np.outer(v, v) - 2 * e0 * skew(v)
                     for e0, v in zip(e[:, 0], ev)])


def test_fault_loop_window_metrics_are_the_max_over_the_recorded_trajectory():
    """Motor lag 10 ms, a one-sample delay and sensor noise (position, attitude, rate) at
    once, FT: the loop's res_att / res_rate equal max |e_v| and max |Omega - C Omega_d| over
    t_k >= t_window computed in numpy from the per-sample trajectory (CasADi's VM), with e
    and Omega_d replayed through the controller on the noisy measurement and the memory
    the loop carried, and C by hand (eq. 30); and the native kernel that precision flies
    gives the same window maxima for the same noise sequence."""
    from numpy_reference import Emat
    from quadsym import layout
    from quadsym.campaign import loop as F, vectors as V
    from quadsym.campaign.sampling import criteria_vector, run_vectors
    from quadsym.campaign.spec import Criteria
    from quadsym.controller import controller_function
    from quadsym.theta import Theta, controller_theta
    from dataclasses import replace
    spec, draws = pr.fault_spec("motor_lag", controllers=("ft",), values=(0.01,))
    spec = replace(spec, duration=3.0, criteria=Criteria(window=1.5), knobs=dict(
        motor_lag=0.01, delay=1.0, noise_pos=1e-3, noise_att=1e-3, noise_rate=1e-2))
    draws.update(delay=np.ones(1), noise_pos=np.full(1, 1e-3), noise_att=np.full(1, 1e-3),
                 noise_rate=np.full(1, 1e-2))
    ls = spec.loop_spec("ft", draws)
    assert ls.with_lag and ls.with_noise
    p = spec.params()
    thc = controller_theta(p.vehicle, p.gains_for("ft"), p.config)
    acc0, run = run_vectors(spec, draws)
    crit = criteria_vector(spec)
    n, L = spec.n_samples, ls.segment
    g = np.random.default_rng(np.random.SeedSequence([spec.seed, 0, 1]))   # the runner's noise
    noise = np.vstack([g.standard_normal((L, V.NNOISE)) for _ in range(-(-n // L))])[:n]
    A, Y = F.trajectory_function(ls, n)(acc0[0], run[0], thc, crit, noise.T)
    A = np.column_stack([acc0[0], np.array(A)])          # acc_0 .. acc_n
    X = np.array(Y).T[:, :layout.NX]                      # x_0 .. x_(n-1)
    np.testing.assert_array_equal(X, A[:layout.NX, :n].T)
    mem = A[layout.NX:layout.NX + layout.NMEM, :n].T
    R = Theta(run[0], V.RUN_PARAM_NAMES)
    q = X[:, 6:10]
    Xm = np.column_stack([X[:, 0:3] + R.noise_p * noise[:, 0:3], X[:, 3:6] + R.noise_v * noise[:, 3:6],
                          q + 0.5 * np.einsum("nij,nj->ni", np.array([Emat(qq) for qq in q]),
                                              R.noise_att * noise[:, 6:9]),
                          X[:, 10:13] + R.noise_rate * noise[:, 9:12]])
    ctrl = controller_function(ls.structure)
    ref = np.array([R.xd, R.yd, R.zd])
    _, _, aux = ctrl.map(n)(Xm.T, np.tile(ref[:, None], n), mem.T, np.tile(thc[:, None], n))
    aux = np.array(aux).T
    e = aux[:, layout.aux_index("e0"):layout.aux_index("e3") + 1]
    wd = aux[:, layout.aux_index("Wd1"):layout.aux_index("Wd3") + 1]
    om_e = X[:, 10:13] - np.einsum("nij,nj->ni", _rotation_error_numpy(e), wd)
    win = np.arange(n) * spec.h >= crit[V.CRITERIA_NAMES.index("t_window")]
    want_att = np.linalg.norm(e[win, 1:4], axis=1).max()
    want_rate = np.linalg.norm(om_e[win], axis=1).max()
    I = V.acc_index
    assert want_att > 1e-5 and want_rate > 1e-3           # the faults show
    assert A[I("res_att"), -1] == pytest.approx(want_att, rel=1e-12)
    assert A[I("res_rate"), -1] == pytest.approx(want_rate, rel=1e-12)
    assert A[I("res_x"), -1] == pytest.approx(np.abs(X[win, 0] - ref[0]).max(), rel=1e-12)
    b = pr.window_bounds(*pr.fly_constructed(spec, draws)["ft"])
    assert b["att"][0] == pytest.approx(want_att, rel=1e-6)
    assert b["rate"][0] == pytest.approx(want_rate, rel=1e-6)


def test_fault_attitude_exponents_are_reproducible():
    """Two noise seeds: PD's attitude and rate residuals grow linearly with position noise
    (every signal of a linear loop), FT's as noise^0.8 and noise^0.6 over the regime (the
    cascade predicts alpha_1 = 0.75 and alpha_1 r_2 = 0.54), the two seeds within 0.15.
    Two ranges of motor lag: FT's attitude exponent ~3.2 over 5-15 ms and 10-30 ms, within
    0.5 of each other, near the attitude loop's prediction 3.5."""
    x = np.array(pr.FAULT_FACTORS["noise_pos"]["values"])
    lo, hi = pr.FAULT_FACTORS["noise_pos"]["regime"]
    sel = (x >= lo) & (x <= hi)
    fits = {}
    for seed in (0, 1):
        b = pr.fault_bounds("noise_pos", seed=seed)
        for c, q in (("pd", "att"), ("pd", "rate"), ("ft", "att"), ("ft", "rate")):
            p, r2 = pr.fit_power_law(x[sel], np.array(b[c][q])[sel])
            assert r2 > 0.98, (seed, c, q, r2)
            fits.setdefault((c, q), []).append(p)
    for (c, q), (p0, p1) in fits.items():
        assert abs(p0 - p1) < 0.15, (c, q, p0, p1)
    assert all(abs(p - 1.0) < 0.15 for k in (("pd", "att"), ("pd", "rate")) for p in fits[k])
    assert all(0.65 < p < 1.0 for p in fits[("ft", "att")])
    assert all(0.45 < p < 0.75 for p in fits[("ft", "rate")])
    lags = np.array(pr.FAULT_FACTORS["motor_lag"]["values"])
    att = np.array(pr.fault_bounds("motor_lag", controllers=("ft",))["ft"]["att"])
    r1, r2_ = (lags >= 0.005) & (lags <= 0.015), (lags >= 0.01) & (lags <= 0.03)
    p1, _ = pr.fit_power_law(lags[r1], att[r1])
    p2, _ = pr.fit_power_law(lags[r2_], att[r2_])
    assert abs(p1 - p2) < 0.5 and 2.7 < p1 < 3.8 and 2.7 < p2 < 3.8, (p1, p2)


@pytest.mark.slow
def test_cli_precision_fault_factors_carry_every_quantity(tmp_path):
    """``quadsym precision --factors delay,noise_pos`` in a subprocess: the fault entries
    have bounds, fits and predictions for position, attitude and rate, the delay a note
    and ratios instead of a fit, and the noise figure shows the attitude panel's data."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    res = subprocess.run([sys.executable, "-m", "quadsym.cli", "precision", "--out-dir",
                          str(tmp_path), "--factors", "delay,noise_pos"], capture_output=True,
                         text=True, timeout=600, env={**os.environ, "PYTHONPATH": str(root)})
    assert res.returncode == 0, res.stderr
    doc = json.loads((tmp_path / "precision.json").read_text())
    by = {(f["factor"], f["disturbance"]): f for f in doc["factors"]}
    assert set(by) == {("delay", "none"), ("delay", "accel"), ("noise_pos", "none"),
                       ("noise_pos", "accel")}
    noise = by[("noise_pos", "none")]
    for c in ("ft", "pd"):
        for q in ("pos_x", "pos_y", "pos_z", "att", "rate"):
            assert all(v is not None and v > 0 for v in noise["bounds"][c][q]), (c, q)
            assert noise["fit"][c][q]["exponent"] is not None
            assert noise["fit_regime"][c][q]["r2"] is not None
    assert noise["predicted_exponent"]["pd"]["att"] == 1.0
    assert noise["predicted_exponent"]["ft_cascade"]["att"] == pytest.approx(0.75)
    assert noise["predicted_exponent"]["ft_cascade"]["rate"] == pytest.approx(0.75 * 5 / 7)
    assert 0.65 < noise["fit_regime"]["ft"]["att"]["exponent"] < 1.0
    delay = by[("delay", "none")]
    assert delay["fit"]["ft"]["att"] == {"exponent": None, "r2": None} and "period" in delay["note"]
    assert 1.05 < delay["relative_to_first"]["ft"]["att"][1] < 2.0   # the delay raises |e_v|
    assert (tmp_path / "precision_noise_pos_none.png").stat().st_size > 1000
    md = (tmp_path / "precision.md").read_text()
    assert "Position noise, undisturbed" in md and "One-sample delay" in md


def test_fault_factor_bad_input_names_the_argument():
    with pytest.raises(ValueError, match=r"factor = 'wind' must be one of"):
        pr.fault_spec("wind")
    with pytest.raises(ValueError, match=r"values = \[-0.001\] for motor_lag must be finite"):
        pr.fault_spec("motor_lag", values=(-0.001,))
    with pytest.raises(ValueError, match=r"values = \[nan\] for noise_pos"):
        pr.fault_spec("noise_pos", values=(float("nan"),))
    with pytest.raises(ValueError, match=r"values = \[2.0\] for delay must be 0 or 1"):
        pr.fault_spec("delay", values=(2.0,))
    with pytest.raises(ValueError, match=r"factors = \['wind'\] must be among"):
        pr.measure(factors=("wind",))
    from dataclasses import replace
    p = Params()
    with pytest.raises(ValueError, match=r"its other \[config\] and \[scenario\] values must be the defaults"):
        pr.measure(replace(p, config=replace(p.config, filter_wn=20.0)), factors=("delay",))


def test_fault_factors_fly_the_users_vehicle_and_gains():
    """A preset's vehicle, gains and motor lag reach the campaign's fault loop."""
    from quadsym import presets
    x500 = presets.load("x500")
    spec, draws = pr.fault_spec("noise_pos", values=(1e-4,), params=x500)
    assert spec.params().vehicle == x500.vehicle and spec.params().gains == x500.gains
    assert draws["tau_m"][0] == x500.vehicle.motor_tau and spec.loop_spec("ft").with_lag
    spec, draws = pr.fault_spec("motor_lag", values=(0.0, 0.02), params=x500)
    assert list(draws["tau_m"]) == [0.0, 0.02]      # the factor's values replace the vehicle's
    assert list(draws["m"]) == [x500.vehicle.m] * 2
