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
    (lambda: Scenario(q0=(0.9, 0.3, -0.2, -0.3)), r"Scenario.q0 = .* has norm 1.01489; it must be within quaternion_tolerance = 0.001 of 1"),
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


# The odd values of issue 9 (part 5): each must raise ParameterError naming the field, the
# value and the rule -- never TypeError, OverflowError, a numpy error or a warning.
ODD_VALUES = [
    (lambda: Vehicle(m=True), r"^Vehicle.m = True must be a real number \(int or float\), not a bool$"),
    (lambda: ControllerConfig(filter_zeta="1.0"),
     r"^ControllerConfig.filter_zeta = '1.0' must be a real number \(int or float\), not a str$"),
    (lambda: Vehicle(d=1 + 0j), r"^Vehicle.d = \(1\+0j\) must be a real number .*not a complex$"),
    (lambda: Vehicle(kappa=None), r"^Vehicle.kappa = None must be a real number .*not a NoneType$"),
    (lambda: Vehicle(m=np.bool_(True)), r"^Vehicle.m = np.True_ must be a real number .*not a bool$"),
    (lambda: Vehicle(m=np.datetime64("2020")), r"^Vehicle.m = np.datetime64\('2020'\) must be a real"),
    (lambda: Vehicle(m=np.timedelta64(1, "s")), r"^Vehicle.m = np.timedelta64\(1,'s'\) must be a real"),
    (lambda: Vehicle(m=np.complex128(1.0)), r"^Vehicle.m = np.complex128\(1\+0j\) must be a real"),
    (lambda: Vehicle(m=__import__("decimal").Decimal("1.0")), r"^Vehicle.m = Decimal\('1.0'\) must be a real"),
    (lambda: Vehicle(m=10 ** 400), r"^Vehicle.m = 1000000000.*\(401 characters\) must be finite"),
    (lambda: Vehicle(m=10 ** 5000), r"^Vehicle.m = <int of 16610 bits> must be finite"),
    (lambda: Vehicle(m=np.longdouble("1e4000")), r"^Vehicle.m = np.longdouble\('1e\+4000'\) must be finite"),
    (lambda: Vehicle(g=float("nan")), r"^Vehicle.g = nan must be finite"),
    (lambda: Gains(K_p=[[4.2, 4.5, 4.5]]), r"^Gains.K_p = \[\[4.2, 4.5, 4.5\]\] must have 3 elements \(x, y, z\); it has 1$"),
    (lambda: Gains(K_p=[4.2, [4.5], 4.5]), r"^Gains.K_p = \[4.2, \[4.5\], 4.5\] must have 3 real numbers .*element \[1\] is a list$"),
    (lambda: Gains(K_d=(3.8, True, 3.8)), r"^Gains.K_d = \(3.8, True, 3.8\) .*element \[1\] is a bool$"),
    (lambda: Gains(K_d="abc"), r"^Gains.K_d = 'abc' must be a tuple, list or array of 3 real numbers"),
    (lambda: Gains(K_d=np.ones((3, 1))), r"^Gains.K_d = array\(\[\[1.\], \[1.\], \[1.\]\]\) must have 3 elements .*shape is \(3, 1\)$"),
    (lambda: Gains(free_alpha_2=1), r"^Gains.free_alpha_2 = 1 must be True or False, not an int$"),
    (lambda: Gains(alpha_1=-1.0), r"^Gains.alpha_1 = -1.0 must be in \(0, 1\)"),
    (lambda: Vehicle(J=np.eye(3)[:2]), r"^Vehicle.J = .* must be a 3x3 matrix; its shape is \(2, 3\)$"),
    (lambda: Vehicle(J=((1, 0, 0), (0, 1, 0), "abc")), r"^Vehicle.J = \(\(1, 0, 0\), \(0, 1, 0\), 'abc'\) must be a 3x3 matrix; row \[2\] is a str$"),
    (lambda: Scenario(q0=np.array([1, 0, 0, 0], dtype=complex)), r"^Scenario.q0 = .* element \[0\] is a complex128$"),
    (lambda: Scenario(references="abc"), r"^Scenario.references = 'abc' must be a non-empty tuple"),
    (lambda: Scenario(references=[(0.0, (1, 2))]), r"^Scenario.references\[0\].position = \(1, 2\) must have 3"),
    (lambda: Scenario(disturbance=["accel"]), r"^Scenario.disturbance = \['accel'\] must be one of \('none', 'torque', 'accel'\)$"),
    (lambda: Params(vehicle=Gains()), r"^Params.vehicle = Gains\(.* must be a quadsym.Vehicle"),
    # 1e300 and friends: finite, but a derived quantity overflows (or underflows) a float
    (lambda: Vehicle(omega_max=1e300), r"^Vehicle.omega_max = 1e\+300: omega_max\^2 overflows a float"),
    (lambda: Vehicle(b=1e-310), r"^Vehicle.b = 1e-310: 1/\(4 b\) in the mixer inverse overflows a float"),
    (lambda: Vehicle(m=1e300, g=1e300), r"^Vehicle.m = 1e\+300, g = 1e\+300: the weight m g overflows"),
    (lambda: Vehicle(m=5e-324, g=0.1), r"^Vehicle.m = 5e-324, g = 0.1: the weight m g underflows to 0"),
    (lambda: Vehicle(m=5e-324), r"^Vehicle.m = 5e-324, b = 2.9e-05, omega_max = 400.0: the largest "
                                r"acceleration 4 b omega_max\^2 / m overflows"),
    (lambda: Vehicle(J=((1e-310, 0, 0), (0, 1e-310, 0), (0, 0, 1e-310))), r"^Vehicle.J = .*: J\^-1 overflows"),
    (lambda: Gains(beta_1=1e300), r"^Gains.beta_1 = 1e\+300 \(r = -0.2857142857142857\): beta_1\^\(1/r_2\) of \(32\) overflows"),
    (lambda: Gains(K_p=(1e308, 1.0, 1.0), K_d=(1e308, 1.0, 1.0)), r"^Gains.K_p = .*the bound K_px \+ K_dx .* overflows"),
    (lambda: ControllerConfig(rate_hz=1e-310), r"^ControllerConfig.rate_hz = 1e-310: the period h = 1/rate_hz overflows"),
    (lambda: ControllerConfig(rate_hz=1e300, filter_wn=1e299), r"^ControllerConfig.rate_hz = 1e\+300 Hz must be in \[1, 1e\+06\]"),
    (lambda: Scenario(p0=(-1.7e308, 0, 0), references=((0.0, (1.7e308, 0, 0)),)),
     r"^Scenario.p0 = .*references\[0\].position = .*: the position error p_d - p0 overflows"),
    # finite, but no vehicle or gain anyone flies: the plausible ranges (quadsym.plausible),
    # shared with the exported C controller's parameter check
    (lambda: Vehicle(m=1e306, b=1e300, omega_max=2000, J=np.eye(3) * 1e300),
     r"^Vehicle.m = 1e\+306 kg must be in \[0.001, 1000\] \(the plausible range shared with the "
     r"exported C controller's parameter check"),
    (lambda: ControllerConfig(filter_zeta=2.56e280), r"^ControllerConfig.filter_zeta = 2.56e\+280 1 must be in \[0.001, 100\]"),
    (lambda: ControllerConfig(filter_zeta=99.0, filter_wn=200.0),
     r"^ControllerConfig.filter_zeta = 99.0 must satisfy 4 filter_zeta filter_wn h \+ \(filter_wn h\)\^2 < 4"),
    (lambda: Vehicle(omega_max=1e-157), r"^Vehicle.omega_max = 1e-157"),
    (lambda: Vehicle(J=np.diag([0.0049, 0.0049, 2e4])), r"^Vehicle.J = .* has Jzz = 20000.0 kg m\^2, which must be in \[1e-09, 10000\]"),
    (lambda: Gains(K_d=(3.8, 3.8, 1e-9)), r"^Gains.K_d = \(3.8, 3.8, 1e-09\) has K_dz = 1e-09 m/s\^2, which must be in \[1e-06, 1000\]"),
    (lambda: ControllerConfig(rate_hz=1e7, filter_wn=15.0), r"^ControllerConfig.rate_hz = 10000000.0 Hz must be in \[1, 1e\+06\]"),
    (lambda: Params(config=ControllerConfig(exact_floor=1e-300)),
     r"^Params.config.exact_floor = 1e-300 with gains.alpha_1 = 0.75: the derivative bound .* overflows"),
]


@pytest.mark.parametrize("make,match", ODD_VALUES)
def test_odd_values_of_issue_9_raise_parameter_error(make, match):
    import warnings
    with warnings.catch_warnings(), np.errstate(all="raise"):
        warnings.simplefilter("error")
        with pytest.raises(ParameterError, match=match):
            make()


def test_minus_zero_omega_min_is_stored_as_plus_zero():
    """-0.0 passes "omega_min >= 0"; stored as it is, the safe output would be -0.0."""
    assert math.copysign(1.0, Vehicle(omega_min=-0.0).omega_min) == 1.0


def test_good_values_are_stored_normalised():
    v = Vehicle(m=np.float32(0.5), g=10, J=np.diag([0.005, 0.005, 0.009]), omega_max=np.int64(500))
    assert (type(v.m), v.m, type(v.g), v.g, v.omega_max) == (float, 0.5, float, 10.0, 500.0)
    assert v.J == ((0.005, 0.0, 0.0), (0.0, 0.005, 0.0), (0.0, 0.0, 0.009))
    assert all(type(x) is float for row in v.J for x in row)
    g = Gains(K_p=np.array([1, 2, 3]), K_d=[1.0, np.float64(2.0), 3], free_alpha_2=np.bool_(False))
    assert g.K_p == (1.0, 2.0, 3.0) and g.K_d == (1.0, 2.0, 3.0) and g.free_alpha_2 is False
    s = Scenario(references=[[0, [1, 2, 3]]], disturbance=np.str_("accel"))
    assert s.references == ((0.0, (1.0, 2.0, 3.0)),) and type(s.disturbance) is str


def test_alpha_2_has_one_rule_in_gains():
    """alpha_2 defaults to Theorem 1's 2 alpha_1/(1 + alpha_1), computed by one helper."""
    assert Gains.theorem1_alpha_2(0.75) == 6 / 7 and Gains().alpha_2 == 6 / 7
    assert Gains(alpha_1=0.5).alpha_2 == pytest.approx(2 / 3, abs=1e-15)
    assert Gains.theorem1_alpha_2(1) == 1.0
    with pytest.raises(ParameterError, match=r"Gains.alpha_1 = 'x' must be a real number"):
        Gains.theorem1_alpha_2("x")


def test_theta_builders_reject_what_is_not_their_dataclass():
    from quadsym.theta import controller_theta, plant_theta
    with pytest.raises(ParameterError, match=r"^controller_theta.gains = None must be a quadsym.Gains$"):
        controller_theta(Vehicle(), None, ControllerConfig())
    with pytest.raises(ParameterError, match=r"^plant_theta.scenario = 'section 4' must be a quadsym.Scenario$"):
        plant_theta(Vehicle(), "section 4")
    with pytest.raises(ParameterError, match=r"^describe: cls = 3 must be a parameter dataclass$"):
        __import__("quadsym.params").params.describe(3, "m")
