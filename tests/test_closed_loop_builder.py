"""The one closed-loop builder (quadsym.closed_loop) and the one RK4 period
(quadsym.integrators.rk4_period) against independent oracles: a numpy RK4 of the plant,
the closed-form motor response, hand-computed delay/limits/sign rules."""
import ast
import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from numpy_reference import Reference
from quadsym import layout
from quadsym.closed_loop import (closed_loop_period, motor_lag_input, noisy_measurement,
                                 signed_measurement)
from quadsym.controller import controller_function
from quadsym.integrators import plant_step_function, rk4_period, zero_order_hold
from quadsym.params import Params
from quadsym.theta import (CONTROLLER_THETA_NAMES, PLANT_THETA_NAMES, Theta, controller_theta,
                           plant_theta)

ROOT = Path(__file__).resolve().parent.parent
P = Params()


def _state(seed=0):
    rng = np.random.default_rng(seed)
    q = rng.standard_normal(4)
    return np.r_[rng.standard_normal(3), 0.3 * rng.standard_normal(3), q / np.linalg.norm(q),
                 0.5 * rng.standard_normal(3)]


@pytest.mark.parametrize("substeps", [1, 3])
def test_zoh_period_is_classical_rk4_of_the_plant_in_numpy(substeps):
    """plant_step_function("rk4") = RK4 of the numpy plant (tests/numpy_reference.py),
    written independently, then |q| = 1."""
    ref = Reference(dist_accel=(0.1, 0.2, 0.3))
    sc = P.scenario.__class__(disturbance="accel", disturbance_amplitude=(0.1, 0.2, 0.3))
    thp = plant_theta(P.vehicle, sc)
    x, w, t, h = _state(), np.array([300.0, 320.0, 310.0, 290.0]), 0.37, 2e-3
    got = np.array(plant_step_function("rk4", substeps, None, True)(x, w, t, h, thp)).ravel()
    xk = ref.period(x, w, t, h, substeps)
    # the oracle's rotation is built from q / |q| (Euler angles), the plant's from q as
    # integrated: RK4's inner stages leave |q| = 1 by O((|Omega| dt)^2), 2e-12 in v here
    np.testing.assert_allclose(got, xk, rtol=0, atol=1e-11)
    np.testing.assert_allclose(got[6:10], xk[6:10], rtol=0, atol=1e-15)
    assert abs(np.linalg.norm(got[layout.Q]) - 1) < 1e-15


@pytest.mark.parametrize("substeps", [1, 2, 3])
def test_motor_lag_input_is_the_exact_first_order_response(substeps):
    """u(frac) = w_cmd + (w_0 - w_cmd) exp(-frac h / tau) at every RK4 stage point."""
    h, tau = 1e-3, 0.004
    w_cmd, w0 = np.array([400.0, 350.0, 300.0, 250.0]), np.array([200.0, 260.0, 330.0, 250.0])
    u = motor_lag_input(ca.DM(w_cmd), ca.DM(w0), 1.0, math.exp(-h / (2 * tau)), math.exp(-h / tau),
                        substeps)
    for i in range(substeps):
        for j in (0, 1, 2):
            frac = (i + j / 2) / substeps
            want = w_cmd + (w0 - w_cmd) * math.exp(-frac * h / tau)
            np.testing.assert_allclose(np.array(u(frac)).ravel(), want, rtol=1e-14)
    # lag off (on = 0, a_half = a = 0, as the campaign encodes it): the held command
    off = motor_lag_input(ca.DM(w_cmd), ca.DM(w0), 0.0, 0.0, 0.0, substeps)
    assert all(np.array_equal(np.array(off(f)).ravel(), w_cmd) for f in (0.0, 0.5, 1.0))


def test_rk4_with_a_held_motor_is_the_zoh_period():
    """The input as a function of time: a lag input that is constant gives the ZOH period."""
    x, w, t, h = _state(1), ca.DM([310.0, 300.0, 305.0, 295.0]), 0.0, 1e-3
    thp = plant_theta(P.vehicle, P.scenario)
    th = Theta(ca.DM(thp), PLANT_THETA_NAMES)
    a = rk4_period(ca.DM(x), zero_order_hold(w), t, h, th, 2, False)
    b = rk4_period(ca.DM(x), motor_lag_input(w, w, 1.0, 0.6, 0.36, 2), t, h, th, 2, False)
    np.testing.assert_array_equal(np.array(ca.evalf(a)), np.array(ca.evalf(b)))


def test_signed_and_noisy_measurements():
    x = _state(2)
    x[6] = -abs(x[6])
    xs = ca.SX.sym("x", 13)
    s = ca.SX.sym("s")
    f = ca.Function("f", [xs, s], [signed_measurement(xs, s, False), signed_measurement(xs, None, True),
                                   signed_measurement(xs, s, True)])
    a, b, c = (np.array(v).ravel() for v in f(x, -1.0))
    np.testing.assert_array_equal(a, np.r_[x[:6], -x[6:10], x[10:]])
    np.testing.assert_array_equal(b, np.r_[x[:6], -x[6:10], x[10:]])   # q0 < 0 -> -q
    np.testing.assert_array_equal(c, x)                                 # -(-q)
    assert signed_measurement(xs) is xs
    nz = np.arange(12) / 10.0
    got = np.array(ca.Function("n", [xs], [noisy_measurement(xs, 0.1, 0.2, 0.3, 0.4, ca.DM(nz))])(x)).ravel()
    q = x[6:10]
    E = 0.5 * np.array([[-q[1], -q[2], -q[3]], [q[0], -q[3], q[2]], [q[3], q[0], -q[1]],
                        [-q[2], q[1], q[0]]])   # eq. (8)
    np.testing.assert_allclose(got, np.r_[x[0:3] + 0.1 * nz[0:3], x[3:6] + 0.2 * nz[3:6],
                                          q + E @ (0.3 * nz[6:9]), x[10:13] + 0.4 * nz[9:12]], atol=1e-15)


def _numeric_period(**opts):
    ex = P.gains_for("ft").exponents()
    from quadsym.structure import LoopStructure
    ctrl = controller_function(LoopStructure(ex, P.config.omega_d, P.config.exact_floor))
    x, ref, mem = ca.SX.sym("x", 13), ca.SX.sym("ref", 3), ca.SX.sym("mem", layout.NMEM)
    thc, thp, t = ca.SX.sym("thc", len(CONTROLLER_THETA_NAMES)), ca.SX.sym("thp", len(PLANT_THETA_NAMES)), ca.SX.sym("t")
    cl = closed_loop_period(ctrl, x, ref, mem, thc, thp, t, disturbance=False, **opts)
    return ctrl, ca.Function("p", [x, ref, mem, thc, thp, t], list(cl))


def test_period_without_options_is_the_controller_then_the_zoh_plant():
    ctrl, f = _numeric_period()
    x, ref, mem = _state(3), np.array([1.0, -2.0, -3.0]), np.zeros(layout.NMEM)
    thc = controller_theta(P.vehicle, P.gains_for("ft"), P.config)
    thp = plant_theta(P.vehicle, P.scenario)
    out = [np.array(v).ravel() for v in f(x, ref, mem, thc, thp, 0.2)]
    w, mem1, aux = (np.array(v).ravel() for v in ctrl(x, ref, mem, thc))
    x1 = np.array(plant_step_function("rk4", 1, None, False)(x, w, 0.2, P.config.h, thp)).ravel()
    np.testing.assert_array_equal(out[0], x)               # x_meas
    np.testing.assert_allclose(out[1], w, rtol=1e-14)       # w_cmd
    np.testing.assert_allclose(out[6], x1, rtol=1e-13, atol=1e-15)
    np.testing.assert_array_equal(out[4], out[1])          # no delay, no limits: the command
    np.testing.assert_array_equal(out[7], out[5])          # ZOH: the motors end at the target


def test_delay_and_limits_as_options():
    w_prev = np.array([100.0, 380.0, 250.0, 50.0])
    lo, hi = 120.0, 360.0
    on = ca.SX.sym("on")
    ctrl, _ = _numeric_period()
    x, ref, mem = ca.SX.sym("x", 13), ca.SX.sym("ref", 3), ca.SX.sym("mem", layout.NMEM)
    thc, thp = ca.SX.sym("thc", len(CONTROLLER_THETA_NAMES)), ca.SX.sym("thp", len(PLANT_THETA_NAMES))
    cl = closed_loop_period(ctrl, x, ref, mem, thc, thp, 0.0, disturbance=False,
                            delay=(on, ca.DM(w_prev)), limits=(lo, hi))
    f = ca.Function("f", [x, ref, mem, thc, thp, on], [cl.w_cmd, cl.w_delayed, cl.w_target])
    args = (_state(4), np.zeros(3), np.zeros(layout.NMEM),
            controller_theta(P.vehicle, P.gains_for("ft"), P.config), plant_theta(P.vehicle, P.scenario))
    w_cmd, w_del, w_tgt = (np.array(v).ravel() for v in f(*args, 1.0))
    np.testing.assert_array_equal(w_del, w_prev)                 # one-sample delay
    np.testing.assert_array_equal(w_tgt, [120.0, 360.0, 250.0, 120.0])
    w_cmd0, w_del0, _ = (np.array(v).ravel() for v in f(*args, 0.0))
    np.testing.assert_array_equal(w_del0, w_cmd0)


def test_motor_lag_needs_rk4():
    ctrl, _ = _numeric_period()
    x, ref, mem = ca.MX.sym("x", 13), ca.MX.sym("ref", 3), ca.MX.sym("mem", layout.NMEM)
    thc, thp = ca.MX.sym("thc", len(CONTROLLER_THETA_NAMES)), ca.MX.sym("thp", len(PLANT_THETA_NAMES))
    with pytest.raises(ValueError, match="integrator = 'cvodes'.*needs 'rk4'"):
        closed_loop_period(ctrl, x, ref, mem, thc, thp, 0.0, integrator="cvodes", h_cvodes=1e-3,
                           lag=(1.0, 0.5, 0.25, ca.DM.zeros(4)))


def _calls(path, name):
    tree = ast.parse(path.read_text())
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call)
            and getattr(n.func, "id", getattr(n.func, "attr", None)) == name]


def test_one_rk4_one_renormalisation_one_closed_loop():
    """The plant's right-hand side is integrated in quadsym/integrators.py only; the
    quaternion is renormalised there only; the closed loop is wired in closed_loop.py and
    used by the simulator and the campaign."""
    files = sorted((ROOT / "quadsym").rglob("*.py")) + sorted((ROOT / "codegen").rglob("*.py"))
    rhs = {f.relative_to(ROOT).as_posix() for f in files if _calls(f, "plant_rhs")}
    assert rhs == {"quadsym/integrators.py"}
    renorm = {f.relative_to(ROOT).as_posix() for f in files
              if any("norm_2(" in line and ("layout.Q]" in line or "6:10]" in line)
                     for line in f.read_text().splitlines())}
    assert renorm == {"quadsym/integrators.py"}
    users = {f.relative_to(ROOT).as_posix() for f in files if _calls(f, "closed_loop_period")}
    assert users == {"quadsym/horizon.py", "quadsym/campaign/loop.py"}


def test_signed_measurement_run_time_canonical_flag_equals_the_fixed_one():
    from quadsym.closed_loop import signed_measurement
    x, s, flag = ca.SX.sym("x", layout.NX), ca.SX.sym("s"), ca.SX.sym("canonical")
    run_time = ca.Function("m", [x, s, flag], [signed_measurement(x, s, flag)])
    fixed = {c: ca.Function("f", [x, s], [signed_measurement(x, s, c)]) for c in (False, True)}
    rng = np.random.default_rng(5)
    for _ in range(20):
        xv = rng.standard_normal(layout.NX)
        xv[layout.Q] *= rng.choice([-1.0, 1.0])
        for sv in (-1.0, 1.0):
            for c, fv in ((False, 0.0), (True, 1.0)):
                np.testing.assert_array_equal(np.array(run_time(xv, sv, fv)),
                                              np.array(fixed[c](xv, sv)))
    q = np.array(run_time(np.r_[np.zeros(6), -0.5, 0.5, 0.5, 0.5, np.zeros(3)], 1.0, 1.0))
    assert q[6, 0] == 0.5 and q[7, 0] == -0.5          # q0 < 0 -> the q0 >= 0 representative
