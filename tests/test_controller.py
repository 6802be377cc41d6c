"""The controller step: fixed signature, hand-computed hover, numpy oracle, bad input."""
import numpy as np
import pytest

from numpy_reference import Reference
from quadsym import Controller, ParameterError, Params, layout
from quadsym.controller import controller_function
from quadsym.params import OMEGA_D_MODES, Gains
from quadsym.theta import CONTROLLER_THETA_NAMES
from quadsym.simulation import simulate


@pytest.mark.parametrize("mode", OMEGA_D_MODES)
@pytest.mark.parametrize("gains", [Gains(), Gains.pd()])
def test_fixed_signature(mode, gains):
    from quadsym.structure import LoopStructure
    f = controller_function(LoopStructure(gains.exponents(), mode))
    assert [f.name_in(i) for i in range(f.n_in())] == ["x", "ref", "mem", "theta"]
    assert [f.size_in(i) for i in range(f.n_in())] == [
        (layout.NX, 1), (layout.NREF, 1), (layout.NMEM, 1), (len(CONTROLLER_THETA_NAMES), 1)]
    assert [f.name_out(i) for i in range(f.n_out())] == ["w", "mem_next", "aux"]
    assert [f.size_out(i) for i in range(f.n_out())] == [(layout.NU, 1), (layout.NMEM, 1), (layout.NAUX, 1)]


@pytest.mark.parametrize("kind", ["ft", "pd"])
@pytest.mark.parametrize("mode", OMEGA_D_MODES)
def test_hover_at_target_gives_hover_rotor_speeds(kind, mode):
    # mu = 0 -> T_d = m g, q_d = 1, e = 1, tau = 0 -> w_i^2 = m g / 4 b (hand computation)
    c = Controller(kind, omega_d=mode)
    x = np.r_[2.0, 2.0, -3.0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0]
    for _ in range(3):
        w = c.step(x, [2.0, 2.0, -3.0])
    assert w == pytest.approx(np.full(4, np.sqrt(0.468 * 9.81 / (4 * 2.9e-5))), rel=1e-14)
    assert np.all(np.isfinite(c.aux))


def test_first_step_matches_numpy_oracle():
    x0 = Params().scenario.initial_state()
    for kind, ref_kw in (("ft", {}), ("pd", dict(alpha_1=1.0, alpha_2=1.0, r=0.0))):
        for mode in ("filter", "backward", "zero"):
            w = Controller(kind, omega_d=mode).step(x0, [2, 2, -3])
            w_ref = Reference(omega_d=mode, wn=15.0, **ref_kw).control(x0, np.array([2.0, 2.0, -3.0]))
            assert w == pytest.approx(w_ref, rel=1e-12)


@pytest.mark.parametrize("mode", ["filter", "backward", "zero"])
def test_step_sequence_matches_numpy_oracle_on_the_same_states(mode):
    """Memory carried across calls; states from a closed-loop run (no chaos amplification)."""
    tr = simulate(controller="ft", omega_d=mode, duration=3.0)
    c = Controller("ft", omega_d=mode)
    ref = Reference(omega_d=mode, wn=15.0)
    xs = np.column_stack([tr.p, tr.v, tr.q, tr.omega])
    # The oracle forms q_d with (26)'s asin/atan and (27)'s trig, the controller with
    # half-angle identities (equal to 3e-16); backward differences divide that by h and
    # h^2 (measured: 1.1e-7 rad/s at w = 2.7 rad/s; filter 3.6e-10, zero 4e-13).
    atol = 1e-6 if mode == "backward" else 1e-8
    for k in range(0, xs.shape[0]):
        w = c.step(xs[k], tr.ref[k])
        w_ref = ref.control(xs[k], tr.ref[k])
        assert w == pytest.approx(tr.w[k], rel=1e-12, abs=1e-9)  # simulator = Controller
        assert w == pytest.approx(w_ref, rel=1e-9, abs=atol)     # = independent numpy


def test_reset_clears_memory():
    x0 = Params().scenario.initial_state()
    c = Controller("ft", omega_d="backward")
    a = [c.step(x0 + 0.01 * k, [2, 2, -3]) for k in range(3)]
    c.reset()
    assert np.all(c.mem == 0)
    b = [c.step(x0 + 0.01 * k, [2, 2, -3]) for k in range(3)]
    assert np.array(a) == pytest.approx(np.array(b), rel=0, abs=0)


def test_exact_mode_is_finite_where_sig_derivative_is_unbounded():
    c = Controller("ft", omega_d="exact")
    for x in (np.r_[2.0, 2.0, -3.0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0],          # e = 0, v = 0 exactly
              np.r_[2.0, 2.0 + 1e-300, -3.0, 0, 1e-300, 0, 1, 0, 0, 0, 0, 0, 0]):
        w = c.step(x, [2.0, 2.0, -3.0])
        assert np.all(np.isfinite(w)) and np.all(np.isfinite(c.aux))


def test_bad_input_is_rejected_naming_the_argument():
    c = Controller()
    x = Params().scenario.initial_state()
    bad = x.copy()
    bad[4] = np.nan
    # one error type for bad input: ParameterError (a ValueError), as for parameters
    with pytest.raises(ParameterError, match=r"state\[4\] = nan must be finite"):
        c.step(bad, [0, 0, 0])
    with pytest.raises(ParameterError, match=r"ref\[2\] = inf must be finite"):
        c.step(x, [0, 0, np.inf])
    far = x.copy()
    far[6:10] *= 1.5
    with pytest.raises(ParameterError, match=r"state quaternion norm = 1.5 must be within 0.1 of 1"):
        c.step(far, [0, 0, 0])
    zero = x.copy()
    zero[6:10] = 0.0
    with pytest.raises(ParameterError, match=r"state quaternion norm = 0 must be within 0.1 of 1"):
        c.step(zero, [0, 0, 0])
    with pytest.raises(ParameterError, match=r"ref has 2 elements, expected 3"):
        c.step(x, [0, 0])
    with pytest.raises(ParameterError, match=r"ref = 'abc' must be 3 real numbers"):
        c.step(x, "abc")
    assert issubclass(ParameterError, ValueError)
    slightly = x.copy()
    slightly[6:10] *= 1.01                      # normalised, same command as the unit quaternion
    assert Controller().step(slightly, [2, 2, -3]) == pytest.approx(Controller().step(x, [2, 2, -3]), rel=1e-13)


def test_rotor_speeds_are_clipped_to_the_limits():
    c = Controller("ft", omega_d="zero")
    x = np.r_[0, 0, 0, 0, 0, 0, 0.0, 1.0, 0, 0, 30.0, -30.0, 10.0]   # upside down, spinning fast
    w = c.step(x, [2, 2, -3])
    assert np.all(w >= 0.0) and np.all(w <= 400.0)
    assert c.aux[layout.aux_index("n_clipped")] >= 1


from hypothesis import given, settings, strategies as st  # noqa: E402

_f = st.floats(-3, 3, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(st.lists(_f, min_size=13, max_size=13), st.lists(_f, min_size=3, max_size=3),
       st.sampled_from(["ft", "pd"]), st.sampled_from(["filter", "backward", "zero"]))
def test_random_states_match_numpy_oracle(x, ref, kind, mode):
    x = np.array(x)
    x[6:10] = x[6:10] / np.linalg.norm(x[6:10]) if np.linalg.norm(x[6:10]) > 0.1 else [1, 0, 0, 0]
    x[[0, 3, 10]] *= 1e-3 ** (abs(x[1]) > 2)          # some components near zero, where sig^a is steep
    kw = {} if kind == "ft" else dict(alpha_1=1.0, alpha_2=1.0, r=0.0)
    c, r = Controller(kind, omega_d=mode), Reference(omega_d=mode, wn=15.0, **kw)
    for k in range(2):                                   # memory carried to the second call
        xk = x + 0.01 * k
        xk[6:10] /= np.linalg.norm(xk[6:10])
        w, w_ref = c.step(xk, ref), r.control(xk, np.array(ref))
        assert w == pytest.approx(w_ref, rel=1e-9, abs=1e-6)


@pytest.mark.parametrize("mode", ["filter", "backward", "exact", "zero"])
def test_split_step_is_the_controller_bit_for_bit(mode):
    """step_fn(x, ref, mem, params_fn(theta)) == controller_function(x, ref, mem, theta)
    exactly, and only params_fn sees theta (the hoisting of quadsym.controller)."""
    import casadi as ca
    from quadsym.controller import controller_function, controller_split
    from quadsym.params import Gains
    ex = Gains().exponents()
    from quadsym.structure import LoopStructure
    params_fn, step_fn = controller_split(LoopStructure(ex, mode))
    f = controller_function(LoopStructure(ex, mode))
    assert step_fn.name_in() == ["x", "ref", "mem", "phi"]
    c = Controller("ft", omega_d=mode)
    rng = np.random.default_rng(5)
    theta = c.theta.copy()
    theta[list(CONTROLLER_THETA_NAMES).index("psi_d")] = 0.3
    phi = params_fn(theta)
    x0 = Params().scenario.initial_state()
    mem = np.zeros(layout.NMEM)
    for _ in range(200):
        x = x0 + rng.normal(0, 0.2, 13)
        x[6:10] /= np.linalg.norm(x[6:10])
        r = rng.normal(0, 2, 3)
        a, b = f(x, r, mem, theta), step_fn(x, r, mem, phi)
        for u, v in zip(a, b):
            assert np.array_equal(np.array(u), np.array(v))
        mem = np.array(a[1]).ravel()
    assert not step_fn.has_free() and not params_fn.has_free()
    assert params_fn.size1_out(0) == phi.numel() and isinstance(phi, ca.DM)
