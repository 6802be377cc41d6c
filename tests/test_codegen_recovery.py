"""The exported C controller never latches itself off (issue 21, part 7).

Before: ``filter_zeta = 2.56e280`` was accepted by the C check and by Python; one step
returned rc 0 with every rotor at omega_max and left the filter memory near 1e279, and
every later step (after the good value returned) was rejected with rc 6 until
``quadsym_ctrl_reset``: a permanent motor stop from one bad parameter write.  Now

- parameters are checked against the plausible ranges of :mod:`quadsym.plausible`, one
  source for Python's validation and the generated C check (so such values are refused
  by both);
- a memory outside its bounds is re-initialised from the current measurement (counted in
  ``n_mem_resets``), and a step that fails its result check (rc 6) re-initialises it too.

Oracles: the Python reference from a fresh (zero) memory, the plausible table itself, and
the fuzz harness under ASan/UBSan (codegen/c/fuzz.c), which on the previous export finds
latches of 100+ steps and a division by zero within the first thousand steps.
"""
import math

import numpy as np
import pytest

import quadsym
from quadsym import ControllerConfig, Gains, ParameterError, Vehicle, layout, plausible
from quadsym.theta import CONTROLLER_THETA_NAMES
from quadsym_codegen import build, fuzz
from quadsym_codegen.build import CController
from quadsym_codegen.export import export_c
from quadsym_codegen.vectors import random_inputs


@pytest.fixture(scope="module", params=["double", "float"])
def ctrl(request, tmp_path_factory):
    tmp = tmp_path_factory.mktemp(f"recovery_{request.param}")
    exp = export_c(tmp / "e", precision=request.param, vectors=False)
    return CController(exp, tmp / "b")


def _good(k=0):
    X, R = random_inputs(4, seed=11)
    return X[k], R[k]


def _fresh_python(x, r):
    return quadsym.Controller().step(x, r)


def _close(c, w, want):
    tol = 2e-3 if c.dtype == np.float32 else 1e-9
    assert np.allclose(w, want, rtol=tol, atol=tol * 400), (w, want)


def test_the_issue_case_is_refused_and_good_parameters_fly_at_once(ctrl):
    c = ctrl
    c.init()
    x, r = _good()
    assert c.step(x, r)[0] == 0
    c.params.filter_zeta = 2.56e30 if c.dtype == np.float32 else 2.56e280
    rc, w = c.step(x, r)
    assert rc == build.ERR_PARAMS and np.array_equal(w, np.zeros(4))
    with pytest.raises(ParameterError, match=r"^ControllerConfig.filter_zeta = 2.56e\+280 1 must be in"):
        ControllerConfig(filter_zeta=2.56e280)
    c.params.filter_zeta = 1.0
    c.reset()
    rc, w = c.step(x, r)
    assert rc == 0
    _close(c, w, _fresh_python(x, r))


def test_a_memory_out_of_its_bounds_is_reinitialised_not_carried(ctrl):
    """A stray write puts 1e279 in the filter's rate memory: the next step re-initialises
    the memory (as reset would), flies, and counts it."""
    c = ctrl
    c.init()
    x, r = _good(1)
    assert c.step(*_good(0))[0] == 0
    c.ctrl.mem[layout.MEM_NAMES.index("mw1")] = 1e30 if c.dtype == np.float32 else 1e279
    rc, w = c.step(x, r)
    assert rc == 0 and c.ctrl.n_mem_resets == 1
    _close(c, w, _fresh_python(x, r))
    c.ctrl.mem[layout.MEM_NAMES.index("mq2")] = math.nan
    assert c.step(x, r)[0] == 0 and c.ctrl.n_mem_resets == 2


def test_a_rejected_result_reinitialises_the_memory_so_the_next_step_flies(ctrl):
    c = ctrl
    c.init()
    x, r = _good()
    assert c.step(x, r)[0] == 0
    xb = x.copy()
    xb[layout.OMEGA] = 1e30 if c.dtype == np.float32 else 1e200     # Omega x J Omega = Inf
    assert c.step(xb, r)[0] == build.ERR_NONFINITE_RESULT
    assert c.ctrl.n_mem_resets == 1 and np.array_equal(c.mem, np.zeros(layout.NMEM))
    x1, r1 = _good(2)
    rc, w = c.step(x1, r1)
    assert rc == 0
    _close(c, w, _fresh_python(x1, r1))


def test_minus_zero_omega_min_is_refused_and_the_safe_output_is_plus_zero(ctrl):
    c = ctrl
    c.init()
    c.params.omega_min = -0.0
    rc, w = c.step(*_good())
    assert rc == build.ERR_PARAMS
    assert np.array_equal(w, np.zeros(4)) and not np.signbit(w).any()


#: theta name -> how Python is given it (a constructor of the part that holds it).
PYTHON_FIELD = {
    "m": lambda v: Vehicle(m=v, b=1.0), "g": lambda v: Vehicle(g=v, b=1.0),
    "b": lambda v: Vehicle(b=v, m=1e-3, omega_max=1e5),
    "kappa": lambda v: Vehicle(kappa=v), "d": lambda v: Vehicle(d=v),
    "omega_min": lambda v: Vehicle(omega_min=v, omega_max=max(400.0, 2 * v)),
    "omega_max": lambda v: Vehicle(omega_max=v, b=1.0, m=1e-3),
    "Jxx": lambda v: Vehicle(J=np.diag([v, 0.0049, 0.0088])),
    "Jyy": lambda v: Vehicle(J=np.diag([0.0049, v, 0.0088])),
    "Jzz": lambda v: Vehicle(J=np.diag([0.0049, 0.0049, v])),
    "Jxy": lambda v: Vehicle(J=[[1e4, v, 0], [v, 1e4, 0], [0, 0, 1]]),
    "Jxz": lambda v: Vehicle(J=[[1e4, 0, v], [0, 1, 0], [v, 0, 1e4]]),
    "Jyz": lambda v: Vehicle(J=[[1, 0, 0], [0, 1e4, v], [0, v, 1e4]]),
    "K_px": lambda v: Gains(K_p=(v, 4.5, 4.5)), "K_py": lambda v: Gains(K_p=(4.2, v, 4.5)),
    "K_pz": lambda v: Gains(K_p=(4.2, 4.5, v)), "K_dx": lambda v: Gains(K_d=(v, 3.8, 3.8)),
    "K_dy": lambda v: Gains(K_d=(3.8, v, 3.8)), "K_dz": lambda v: Gains(K_d=(3.8, 3.8, v)),
    "beta_1": lambda v: Gains(beta_1=v), "beta_2": lambda v: Gains(beta_2=v),
    "psi_d": lambda v: Gains(psi_d=v),
    "h": lambda v: ControllerConfig(rate_hz=1.0 / v, filter_wn=min(15.0, 0.1 / v)),
    "filter_wn": lambda v: ControllerConfig(filter_wn=v, rate_hz=1e6),
    "filter_zeta": lambda v: ControllerConfig(filter_zeta=v, filter_wn=1e-3),
}


def _outside(rng):
    """Values just outside each end of ``rng`` (by a relative 1e-6, or 1e-9 at 0)."""
    out = []
    for end, sign in ((rng.lo, -1), (rng.hi, 1)):
        out.append(end + sign * (abs(end) * 1e-6 if end else 1e-9))
    return out


@pytest.mark.parametrize("name", CONTROLLER_THETA_NAMES)
def test_python_and_c_refuse_the_same_values_outside_each_plausible_range(ctrl, name):
    """One table, two checks: a value just outside its range is refused by the C step
    (rc 5) and, for every field Python takes, by the dataclass."""
    c = ctrl
    rng = plausible.RANGES[name]
    for value in _outside(rng):
        c.init()
        setattr(c.params, name, value)
        assert c.step(*_good())[0] == build.ERR_PARAMS, (name, value)
        if name in PYTHON_FIELD:
            with pytest.raises(ParameterError):
                PYTHON_FIELD[name](value)
    if name in PYTHON_FIELD:            # the ends themselves (where closed) are accepted
        for end, is_open in ((rng.lo, rng.open_lo), (rng.hi, rng.open_hi)):
            # not omega_min's 1e5 (it must be < omega_max <= 1e5), nor a product of
            # inertia at +-1e4 (J > 0 needs |Jxy| < sqrt(Jxx Jyy) <= 1e4): 0.999 of it
            if name in ("Jxy", "Jxz", "Jyz"):
                end *= 0.999
            if not is_open and (name, end) != ("omega_min", rng.hi):
                PYTHON_FIELD[name](end)


@pytest.mark.needs("sanitizers")
@pytest.mark.parametrize("precision,seed", [("double", 0), ("float", 1)])
def test_the_fuzz_harness_under_asan_ubsan_finds_no_latch(tmp_path, precision, seed):
    """300,000 steps with hostile writes into every parameter and the memory: no sanitizer
    report, no NaN/Inf/negative/-0 output, none above the accepted omega_max, and after
    good parameters return at most one rejected step (the run's worst streak is 0)."""
    exp = export_c(tmp_path / "e", precision=precision, vectors=False)
    exe = fuzz.build_fuzzer(exp, tmp_path / "b")
    counts, err = fuzz.run_fuzzer(exe, 300_000, seed)
    assert counts["returncode"] == 0, err[-3000:]
    assert counts["violations"] == 0 and counts["worst_latch"] <= 1, counts
    assert counts["param_writes"] > 5000 and counts["mem_writes"] > 1000, counts
    assert counts["rc0"] > 50_000 and counts["rc5"] > 50_000 and counts["mem_resets"] > 100, counts
