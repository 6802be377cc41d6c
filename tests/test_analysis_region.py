"""The certified region of attraction (analysis/attitude_region.py) and the rigorous beta_2 scan
(analysis/beta2_proof.py).

Oracles: scipy's closed form of W (attitude_lyapunov.w_closed_form) for the W tables and
their enclosures; V2 of random states by attitude_lyapunov.v2_numpy (the separable lower
bound, the pilot's box); the torque of (32) in plain numpy at random states of the
certified set (the torque box, the rotor inequalities through the mixer's inverse); the
direct cross product for the gyroscopic bound; the closed form on e_v = 0 and a re-run of
the interval check at the scan's answer.
"""
import re

import numpy as np
import pytest

from quadsym.params import Gains, Vehicle
from quadsym_analysis import attitude_lyapunov as al
from quadsym_analysis import attitude_region as ar
from quadsym_analysis import beta2_proof as bp

R = -2 / 7
R2 = 1 + R
C = 6.0 ** (1 / R2)


def _sig(x, k):
    return np.sign(x) * np.abs(x) ** k


def _states(rng, n, omega=6.0):
    e = rng.normal(size=(n, 4))
    e /= np.linalg.norm(e, axis=1, keepdims=True)
    return np.hstack([e, rng.uniform(-omega, omega, (n, 3))])


@pytest.fixture(scope="module")
def tables():
    return ar.w_tables(R)


def test_w_tables_and_point_enclosures_contain_the_closed_form(tables):
    rng = np.random.default_rng(1)
    a, b = rng.uniform(-3, 3, 3000), rng.uniform(-3, 3, 3000)
    a[:100] = 0.0
    b[100:200] = a[100:200]                                  # W = 0 on the diagonal
    ref = al.w_closed_form(_sig(b, R2), _sig(a, R2), R)
    lo, hi = ar.w_point(a, b, tables)
    assert np.all(lo <= ref + 1e-12 * (1 + ref)) and np.all(ref <= hi + 1e-12 * (1 + ref))
    width = (hi - lo) / (1 + ref)                            # 12-bit tables: tight, widest near
    assert np.median(width) < 1e-3 and width.max() < 1e-2    # b = 0 (w1 has an infinite slope there)
    # boxes: every inner point's W lies in the box enclosure
    al_, ah = np.sort(rng.uniform(-2, 2, (2, 500)), axis=0)
    bl, bh = np.sort(rng.uniform(-2, 2, (2, 500)), axis=0)
    wl, wh = ar.w_box(al_, ah, bl, bh, tables)
    for _ in range(5):
        x = al_ + rng.uniform(0, 1, 500) * (ah - al_)
        y = bl + rng.uniform(0, 1, 500) * (bh - bl)
        w = al.w_closed_form(_sig(y, R2), _sig(x, R2), R)
        assert np.all(wl <= w + 1e-12) and np.all(w <= wh + 1e-12)


def test_v2_is_at_least_the_separable_bound_and_the_unit_set_bounds_hold(tables):
    rng = np.random.default_rng(2)
    X = _states(rng, 20000)
    a = -C * X[:, 1:4]
    b = _sig(X[:, 4:7], 1 / R2)
    W = al.w_closed_form(X[:, 4:7], -6.0 * _sig(X[:, 1:4], R2), R)
    V2 = al.v2_numpy(X, 6.0, R)
    phi = X[:, 1:4] ** 2 + W
    assert np.all(V2 >= phi.sum(axis=1) - 1e-12)
    X1, B1 = ar.unit_bounds(6.0, R, tables)
    # on phi_j <= c_j the bounds scale with sqrt(c_j): check every sampled axis
    c = phi.ravel()
    xi, bb = np.abs(b - a).ravel(), np.abs(b).ravel()
    assert np.all(xi <= X1 * np.sqrt(c) * (1 + 1e-12) + 1e-12)
    assert np.all(bb <= B1 * np.sqrt(c) * (1 + 1e-12) + 1e-12)
    assert np.max(xi / np.sqrt(c)) > 0.5 * X1                # and they are not loose by much


def test_gyro_bound_is_above_the_cross_product():
    rng = np.random.default_rng(3)
    J = np.array([[0.01, 0.001, -0.002], [0.001, 0.012, 0.0005], [-0.002, 0.0005, 0.02]])
    om = np.array([1.0, 2.0, 0.5])
    bound = ar.gyro_bound(J, om)
    W = rng.uniform(-1, 1, (20000, 3)) * om
    g = np.abs(np.cross(W, W @ J.T))
    assert np.all(g <= bound) and np.all(g.max(axis=0) > 0.5 * bound)
    Jd = np.diag([0.0049, 0.0049, 0.0088])
    assert ar.gyro_bound(Jd, om)[2] == 0.0                  # (J_y - J_x) Omega_x Omega_y = 0


def test_the_certified_set_commands_only_torques_the_rotors_hold(tables):
    g, v = Gains(beta_2=14.0), Vehicle()
    res = ar.certified_level(g, v, tables)
    c = res["level"]
    assert 0 < c < 4
    from quadsym.model import mixer_matrix
    Minv = np.linalg.inv(np.array(mixer_matrix(v.b, v.kappa, v.d, v.arm), dtype=float))
    J = np.asarray(v.J)
    rng = np.random.default_rng(4)
    n = 400000
    ev = rng.normal(size=(n, 3)) * rng.uniform(0, 0.6, (n, 1)) ** 2     # errors up to ~40 deg
    ev = ev[np.linalg.norm(ev, axis=1) < 1]
    e0 = np.sqrt(1 - np.sum(ev ** 2, axis=1))
    f_star = -g.beta_1 * _sig(ev, R2)                    # near the virtual control (36): low V2
    Om = f_star * rng.uniform(0, 1.2, (len(ev), 1)) + rng.normal(size=ev.shape) * 0.3
    X = np.hstack([e0[:, None], ev, Om])
    X = X[al.v2_numpy(X, g.beta_1, R) <= c]
    assert len(X) > 1000
    e, Om = X[:, 1:4], X[:, 4:7]
    xi = _sig(Om, 1 / R2) + C * e
    tau = -g.beta_2 * _sig(xi, 1 + 2 * R) @ J.T + np.cross(Om, Om @ J.T)
    assert np.all(np.abs(tau) <= np.array(res["torque_bound"]))
    u = (Minv @ np.vstack([np.full(len(X), v.m * v.g), tau.T])).T
    assert np.all(u >= v.omega_min ** 2) and np.all(u <= v.omega_max ** 2)
    # just above the level, the box no longer passes
    cells = ar._simplex_cells()
    unit = ar.unit_bounds(g.beta_1, R, tables)
    assert not np.all(ar.rotors_hold(ar.torque_bounds(1.05 * c * cells, g, J, unit), v))


def test_the_pilot_box_lies_in_the_certified_set(tables):
    g = Gains(beta_2=14.0)
    res = ar.region_of_attraction(g, Vehicle())
    box = res["boxes"]["balanced"]
    assert box["angle_deg"] > 0 and box["rate_rad_s"] > 0 and "proved to converge" in res["statement"]
    rng = np.random.default_rng(5)
    n = 50000
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    ang = np.radians(box["angle_deg"]) * rng.uniform(0, 1, n) ** 0.2
    X = np.hstack([np.cos(ang / 2)[:, None], np.sin(ang / 2)[:, None] * axis,
                   rng.choice([-1.0, 1.0], (n, 3)) * box["rate_rad_s"] * rng.uniform(0.9, 1, (n, 3))])
    assert np.all(al.v2_numpy(X, g.beta_1, R) <= res["level"])
    a, w = np.array(res["boundary"]["angles_deg"]), np.array(res["boundary"]["rates_rad_s"])
    assert np.all(np.diff(w[w >= 0]) <= 1e-12)              # a larger error leaves less rate


def test_the_scan_brackets_the_threshold_and_is_deterministic():
    s1 = bp.scan(6.0, R, boxes=300_000)
    s2 = bp.scan(6.0, R, boxes=300_000, threads=1)
    for c in bp.CHECKS:
        assert s1[c]["attempts"] == [dict(a, seconds=b["seconds"]) for a, b in
                                     zip(s2[c]["attempts"], s1[c]["attempts"])] or \
            [(a["beta_2"], a["verdict"], a["boxes"]) for a in s1[c]["attempts"]] == \
            [(a["beta_2"], a["verdict"], a["boxes"]) for a in s2[c]["attempts"]]
        assert s1[c]["refuted_below"] < s1[c]["proved_from"]
    k = 0.5 * (2 - R2) * R2 * C
    assert abs(s1["dV2"]["refuted_below"] - k) < 1e-9 and abs(s1["eq48"]["refuted_below"] - k - 1) < 1e-9
    assert s1["smallest_passing"] == max(s1["dV2"]["proved_from"], s1["eq48"]["proved_from"])
    from quadsym_analysis.attitude_interval import sup_g
    y = np.random.default_rng(6).uniform(-1, 1, (500, 6))
    g1 = sup_g(y, y, 6.0, 10.0, R, refine=1)
    g2 = sup_g(y, y, 6.0, 12.0, R, refine=1)
    assert np.all(g2.lo <= g1.hi)                            # the residual falls with beta_2
    with pytest.raises(ValueError, match="boxes = 0 must be an integer >= 1"):
        bp.scan(6.0, R, boxes=0)
    with pytest.raises(ValueError, match="r = 0.0 must be in"):
        bp.scan(6.0, 0.0)


def _cli(tmp_path, *args):
    import subprocess
    import sys
    return subprocess.run([sys.executable, "-m", "quadsym.cli", "lyapunov", "--out-dir",
                           str(tmp_path / "out"), "--states-per-domain", "2000", "--starts", "2",
                           "--duration", "3", "--lemma2-duration", "2", *args],
                          capture_output=True, text=True, timeout=600)


@pytest.mark.slow
def test_cli_certifies_the_region_flies_it_and_reports_it(tmp_path):
    import json
    res = _cli(tmp_path, "--beta-2", "14", "--region-flights", "--scan-boxes", "200000",
               "--ignore", "eq51", "eq52", "eq52_e0_nonneg")
    assert res.returncode == 0, res.stdout + res.stderr
    out = json.loads((tmp_path / "out" / "lyapunov.json").read_text())
    assert out["verdicts"]["dV2"]["verdict"] == "proved"
    own = out["region_of_attraction"]["own"]
    assert own["certified"] and 0 < own["level"] < 4 and own["beta_2"] == 14.0
    box = own["boxes"]["balanced"]
    assert box["angle_deg"] > 0 and box["rate_rad_s"] > 0
    fl = own["flights"]
    assert len(fl["inside"]) == 40 and fl["all_converged"] and fl["none_clipped"]
    assert fl["outside"]["clipped_steps"] > 0                 # outside the box the rotors clip
    t = out["beta_2_threshold"]
    assert t["boxes"] == 200000 and t["dV2"]["refuted_below"] < t["dV2"]["proved_from"]
    assert (tmp_path / "out" / "region_of_attraction.png").stat().st_size > 10000
    md = (tmp_path / "out" / "lyapunov.md").read_text()
    assert "## What the rotors can hold: the certified region of attraction" in md
    assert "is proved to converge with these rotors" in res.stdout
    assert "region flights: 40 corner starts, all converged: True, none clipped: True" in res.stdout


@pytest.mark.slow
def test_cli_says_why_the_papers_gains_have_no_region(tmp_path):
    import json
    res = _cli(tmp_path, "--scan-boxes", "100000", "--no-plots")
    assert res.returncode == 1
    out = json.loads((tmp_path / "out" / "lyapunov.json").read_text())
    own = out["region_of_attraction"]["own"]
    assert own["certified"] is False and "dV2/dt < 0 is not proved" in own["reason"]
    none = _cli(tmp_path, "--scan-boxes", "0", "--no-plots")
    out = json.loads((tmp_path / "out" / "lyapunov.json").read_text())
    assert none.returncode == 1 and "region_of_attraction" not in out and "beta_2_threshold" not in out


def test_eq51_on_the_hemisphere_is_proved_and_holds_at_sampled_states(tables):
    res = ar.prove_eq51_hemisphere(R, tables)
    assert res["proved"] and res["max_ratio"] < 1 and res["near_diagonal_bound"] < 2
    rng = np.random.default_rng(7)
    X = _states(rng, 50000, omega=20.0)
    X[:, 0] = np.abs(X[:, 0])
    xi = _sig(X[:, 4:7], 1 / R2) + C * X[:, 1:4]
    rhs = 2.0 * (np.sum(X[:, 1:4] ** 2, axis=1) + np.sum(xi ** 2, axis=1))
    assert np.all(al.v2_numpy(X, 6.0, R) <= rhs * (1 + 1e-12))
    a = np.linspace(-1, 1, 20001)                            # the per-axis ratio on the two faces
    ratio = al.w_closed_form(1.0, _sig(a, R2), R) / (2 * (1 - a) ** 2 + 1e-300)
    assert np.nanmax(ratio[a < 1]) < res["max_ratio"] + 1e-3


def test_eq52_hemisphere_enclosure_bounds_the_residual_of_52():
    from quadsym_analysis import attitude_interval as ai
    from quadsym_analysis import lyapunov_checks as lc
    from quadsym_analysis.attitude_interval_c import CompiledEnclosure
    rng = np.random.default_rng(8)
    X = _states(rng, 400)
    X[:, 0] = np.abs(X[:, 0])
    f = al.fast_check_function(R, nodes=64)
    res = lc.evaluate(f, X, al.params_vector(6.0, 14.0), backend="casadi")["eq52"]
    a = -C * X[:, 1:4]
    xi = _sig(X[:, 4:7], 1 / R2) - a
    y = np.hstack([a, xi])
    lam = np.max(np.abs(y), axis=1)
    y = y / lam[:, None]
    G = ai.sup_g(y, y, 6.0, 14.0, R, check="eq52_e0_nonneg")
    assert np.all(res <= lam ** (1 + R2) * G.hi + 1e-6 * (1 + np.abs(res)))
    ce = CompiledEnclosure(ai.constants(6.0, 14.0, R, "eq52_e0_nonneg"), R, ai.m_tables(R), 3, 0.0)
    try:
        g = ce.enclose(y, y)
    finally:
        ce.close()
    assert np.all(np.abs(g.hi - G.hi) <= 1e-12 * (1 + np.abs(G.hi)))
    ok = ai.interval_check(6.0, 20.0, R, "eq52_e0_nonneg", budget_s=60)
    assert ok["proved"] and ok["counterexample"] is None
    weak = ai.interval_check(6.0, 6.0, R, "eq52_e0_nonneg", budget_s=30)
    assert not weak["proved"] and weak["counterexample"] is None   # a failing bound refutes nothing


def test_region_flights_fly_as_certified_and_report_the_motor_lag_apart():
    from quadsym import presets
    from quadsym_analysis.region_flights import region_flights
    p = presets.load("crazyflie2")
    assert p.vehicle.motor_tau > 0
    res = ar.region_of_attraction(p.gains, p.vehicle)
    assert res["limited_by"].startswith("V2 < 4")        # its rotors hold every torque below it
    fl = region_flights(p, res["boxes"]["balanced"])
    assert fl["motor_tau_s"] == 0.0 and fl["all_converged"] and fl["none_clipped"]
    lag = fl["with_motor_lag"]
    assert lag["motor_tau_s"] == p.vehicle.motor_tau and lag["flights"] == 40
    assert 0 <= lag["converged"] <= 40 and lag["worst_final_error_deg"] >= 0


def test_bad_arguments_are_rejected_by_name(tables):
    from quadsym_analysis.region_flights import region_flights
    from quadsym.params import Params
    cases = [(lambda: ar.w_tables(0.0), "r = 0.0 must be in (-1/2, 0)"),
             (lambda: ar.w_tables(R, bits=3), "bits = 3 must be an integer in 6..18"),
             (lambda: ar.unit_bounds(-1.0, R, tables), "beta_1 = -1.0 must be a finite number > 0"),
             (lambda: ar.box_level(200.0, 0.0, 6.0, R, tables), "angle_deg = 200.0 must be in [0, 180]"),
             (lambda: ar.box_level(10.0, float("nan"), 6.0, R, tables), "rate = nan must be a finite rate"),
             (lambda: ar.boundary(0.0, 6.0, R, tables), "level = 0.0 must be in (0, 4]"),
             (lambda: ar.prove_eq51_hemisphere(-0.6), "r = -0.6 must be in (-1/2, 0)"),
             (lambda: region_flights(Params(), dict(angle_deg=-1.0, rate_rad_s=0.1)), "angle_deg must be in"),
             (lambda: region_flights(Params(), dict(angle_deg=1.0, rate_rad_s=0.1), duration=0.0),
              "duration = 0.0 must be")]
    for call, msg in cases:
        with pytest.raises(ValueError, match=re.escape(msg)):
            call()
