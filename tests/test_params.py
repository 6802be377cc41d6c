"""Every validation rule raises, naming field, value and rule."""
import math

import numpy as np
import pytest

from quadsym import ControllerConfig, Gains, ParameterError, Params, Scenario, Vehicle


@pytest.mark.parametrize("make,match", [
    (lambda: Gains(alpha_1=0.0), r"Gains.alpha_1 = 0.0 must be in \(0, 1\)"),
    (lambda: Gains(alpha_1=1.2, free_alpha_2=True), r"Gains.alpha_1 = 1.2 must be in \(0, 1\)"),
    (lambda: Gains(alpha_2=0.8), r"Gains.alpha_2 = 0.8 must equal 2 alpha_1/\(1 \+ alpha_1\)"),
    (lambda: Gains(K_p=(4.2, -1.0, 4.5)), r"Gains.K_p = .* must be > 0"),
    (lambda: Gains(K_d=(3.8, 0.0, 3.8)), r"Gains.K_d = .* must be > 0"),
    (lambda: Gains(beta_1=0.0), r"Gains.beta_1 = 0.0 must be > 0"),
    (lambda: Gains(beta_2=-5.0), r"Gains.beta_2 = -5.0 must be > 0"),
    (lambda: Gains(r=-0.5), r"Gains.r = -0.5 must be in \(-1/2, 0\]"),
    (lambda: Gains(r=0.1), r"Gains.r = 0.1 must be in \(-1/2, 0\]"),
    (lambda: Gains(psi_d=2.0), r"Gains.psi_d = 2.0 must satisfy \|psi_d\| < pi/2"),
    (lambda: Gains(beta_1=float("nan")), r"Gains.beta_1 = nan must be finite"),
    (lambda: Gains(K_p=(1, 2)), r"Gains.K_p = .* must have 3 elements"),
    (lambda: Vehicle(m=0.0), r"Vehicle.m = 0.0 must be > 0"),
    (lambda: Vehicle(b=float("inf")), r"Vehicle.b = inf must be finite"),
    (lambda: Vehicle(J=((1, 0.5, 0), (0, 1, 0), (0, 0, 1))), r"Vehicle.J = .* must be symmetric"),
    (lambda: Vehicle(J=((1, 0, 0), (0, -1, 0), (0, 0, 1))), r"Vehicle.J = .* must be positive definite"),
    (lambda: Vehicle(omega_min=500.0), r"Vehicle.omega_min = 500.0 must be < omega_max = 400.0"),
    (lambda: ControllerConfig(rate_hz=0.0), r"ControllerConfig.rate_hz = 0.0 must be > 0"),
    (lambda: ControllerConfig(omega_d="magic"), r"ControllerConfig.omega_d = 'magic' must be one of"),
    (lambda: ControllerConfig(rate_hz=50.0, filter_wn=15.0), r"ControllerConfig.filter_wn = 15.0"),
    (lambda: Scenario(q0=(0.9, 0.3, -0.2, -0.3)), r"Scenario.q0 = .* has norm 1.01489; it must be within 0.001 of 1"),
    (lambda: Scenario(q0=(1.0, 0.0, 0.0)), r"Scenario.q0 = .* must have 4 elements"),
    (lambda: Scenario(p0=(0.0, float("nan"), 0.0)), r"Scenario.p0 = .* must be finite"),
    (lambda: Scenario(disturbance="wind"), r"Scenario.disturbance = 'wind' must be one of"),
    (lambda: Scenario(references=((0.0, (1, 2, 3)), (0.0, (1, 1, 1)))), r"references\[1\].t_start = 0.0 must be >"),
    (lambda: Params(gains=Gains(K_p=(4.2, 4.5, 6.0), K_d=(3.8, 3.8, 3.9))),
     r"K_pz \+ K_dz = 9.9 must be < g = 9.81 \(Remark 2\)"),
])
def test_validation_rules(make, match):
    with pytest.raises(ParameterError, match=match):
        make()


def test_paper_defaults():
    p = Params()
    assert p.vehicle.m == 0.468 and p.vehicle.g == 9.81 and p.vehicle.b == 2.9e-5
    assert p.vehicle.kappa == 1.1e-6 and p.vehicle.d == 0.225
    assert np.diag(p.vehicle.J_matrix).tolist() == [0.0049, 0.0049, 0.0088]
    g = p.gains
    assert (g.K_p, g.K_d) == ((4.2, 4.5, 4.5), (3.8, 3.8, 3.8))
    assert (g.alpha_1, g.alpha_2, g.beta_1, g.beta_2) == (0.75, 6 / 7, 6.0, 5.0)
    assert g.r == -2 / 7 and g.r_2 == pytest.approx(5 / 7) and g.r_3 == pytest.approx(3 / 7)
    assert p.scenario.reference_at([0.0, 20.0, 20.001]).tolist() == [[2, 2, -3], [2, 2, -3], [3, 1, 1]]


def test_initial_quaternion_is_normalised():
    q = np.array(Scenario().q0)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15)
    raw = np.array([0.8832, 0.3, -0.2, -0.3])
    assert q == pytest.approx(raw / np.linalg.norm(raw), abs=1e-15)
    assert np.linalg.norm(raw) == pytest.approx(1.0000211, abs=1e-7)


def test_pd_baseline_is_the_same_gains_with_unit_exponents():
    pd = Params().gains_for("pd")
    assert pd.exponents() == (1.0, 1.0, 1.0, 1.0)
    assert pd.K_p == Params().gains.K_p and pd.beta_1 == 6.0 and pd.beta_2 == 5.0
    with pytest.raises(ParameterError, match="controller = 'lqr' must be one of"):
        Params().gains_for("lqr")


def test_frozen():
    with pytest.raises(Exception):
        Vehicle().m = 1.0
    assert math.isfinite(Vehicle().hover_rotor_speed)


@pytest.mark.parametrize("kw,match", [
    (dict(omega_max=100.0), r"Vehicle.omega_max = 100.0 rad/s must exceed the hover speed sqrt\(m g / 4 b\) = 198.943"),
    (dict(omega_min=300.0, omega_max=400.0), r"Vehicle.omega_min = 300.0 rad/s must be below the hover speed 198.943"),
])
def test_rotor_limits_must_allow_hover(kw, match):
    with pytest.raises(ParameterError, match=match):
        Vehicle(**kw)
