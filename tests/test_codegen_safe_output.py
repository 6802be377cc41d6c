"""The C export's safe output never depends on rejected values (issue 9, part 6).

Policy (stated in the generated header): on every rejected step (return code 1-7) the
four rotor speeds are the "motors stopped" command of the last ACCEPTED parameters,
their omega_min, or 0 if no parameters have been accepted since init.  Oracle: the
values the test itself accepted before (a hand-kept record), never the struct's.
Driven from Python through ctypes, on the library built with the strict flags, with
corrupted parameter structs: b = -1 with omega_min = 390 (a valid limit, below
omega_max = 400), omega_min = 1e300, NaN in each field, before and after a first
accepted step, and after reset.
"""
import math

import numpy as np
import pytest

from quadsym import layout
from quadsym.theta import CONTROLLER_THETA_NAMES

from quadsym_codegen import build
from quadsym_codegen.build import CController
from quadsym_codegen.export import export_c
from quadsym_codegen.vectors import random_inputs

#: Rejected values the output must not follow (omega_min candidates, incl. valid ones).
REJECTED_OMEGA_MIN = (390.0, 1e300, math.nan, -1.0, 100.0, math.inf)


@pytest.fixture(scope="module", params=["double", "float"])
def ctrl(request, tmp_path_factory):
    d = tmp_path_factory.mktemp(f"safe_{request.param}")
    return CController(export_c(d / "e", precision=request.param, vectors=False),
                       build_dir=d / "b")


def _good(k=0):
    X, R = random_inputs(5, seed=3)
    return X[k], R[k]


def _corrupt_b(c, omega_min):
    """The issue's case: a negative lift coefficient and some omega_min."""
    c.params.b = -1.0
    c.params.omega_min = omega_min


def _rejected_outputs(c, theta_ok, corrupt):
    """For every rejected omega_min: corrupt the struct, step (rc 5), restore; outputs."""
    out = []
    for om in REJECTED_OMEGA_MIN:
        corrupt(c, om)
        rc, w = c.step(*_good())
        assert rc == build.ERR_PARAMS, (om, rc)
        out.append(w)
        c.set_theta(theta_ok)
    return np.array(out)


def test_before_any_accepted_step_the_safe_output_is_zero(ctrl):
    c = ctrl
    c.init()
    theta0 = c.theta
    w = _rejected_outputs(c, theta0, _corrupt_b)
    assert np.array_equal(w, np.zeros_like(w))
    # NaN in any one field, with omega_min = 390 (valid) beside it
    for name in CONTROLLER_THETA_NAMES:
        c.init()
        setattr(c.params, name, math.nan)
        if name != "omega_min":
            c.params.omega_min = 390.0
        rc, w = c.step(*_good())
        assert rc == build.ERR_PARAMS and np.array_equal(w, np.zeros(4)), name
    # a valid omega_min set after init but never accepted: a rejected *input* gives 0
    c.init()
    c.params.omega_min = 30.0
    x, r = _good()
    x[layout.OMEGA.start] = math.nan
    rc, w = c.step(x, r)
    assert rc == build.ERR_STATE_NONFINITE and np.array_equal(w, np.zeros(4))
    assert c.ctrl.n_steps == 0


def test_after_an_accepted_step_the_safe_output_is_the_accepted_omega_min(ctrl):
    c = ctrl
    c.init()
    c.params.omega_min = 30.0
    theta_ok = c.theta
    rc, w = c.step(*_good())
    assert rc == 0 and w.min() >= 30.0
    w = _rejected_outputs(c, theta_ok, _corrupt_b)
    assert np.array_equal(w, np.full_like(w, 30.0))
    # omega_min alone out of range (not finite, negative, >= omega_max = 400)
    for om in (1e300, math.nan, math.inf, -1.0, 400.0, 500.0):
        c.params.omega_min = om
        rc, w = c.step(*_good())
        assert rc == build.ERR_PARAMS and np.array_equal(w, np.full(4, 30.0)), om
        c.set_theta(theta_ok)
    # NaN in each field (omega_min = 390 beside it): always 30
    for name in CONTROLLER_THETA_NAMES:
        setattr(c.params, name, math.nan)
        if name != "omega_min":
            c.params.omega_min = 390.0
        rc, w = c.step(*_good())
        assert rc == build.ERR_PARAMS and np.array_equal(w, np.full(4, 30.0)), name
        c.set_theta(theta_ok)
    # every other rejection, with corrupted parameters in the struct at the same time
    x, r = _good()
    for bad_x, bad_r, want in [
            ({layout.OMEGA.start: math.nan}, {}, build.ERR_STATE_NONFINITE),
            ({}, {1: math.inf}, build.ERR_REF_NONFINITE),
            ({layout.Q.start: 5.0}, {}, build.ERR_QUATERNION)]:
        xb, rb = x.copy(), r.copy()
        for i, v in bad_x.items():
            xb[i] = v
        for i, v in bad_r.items():
            rb[i] = v
        for om in REJECTED_OMEGA_MIN:
            _corrupt_b(c, om)
            rc, w = c.step(xb, rb)
            assert rc == want and np.array_equal(w, np.full(4, 30.0)), (want, om)
            c.set_theta(theta_ok)
    # a NULL state pointer, with corrupted parameters
    _corrupt_b(c, 390.0)
    ra = np.ascontiguousarray(r, dtype=c.dtype)
    wb = np.full(4, -7.0, dtype=c.dtype)
    assert c.raw_step(None, ra.ctypes.data, wb.ctypes.data) == build.ERR_NULL
    assert np.array_equal(wb, np.full(4, 30.0))
    c.set_theta(theta_ok)
    # the corruption undone: accepted again, normal output
    rc, w = c.step(*_good(1))
    assert rc == 0 and w.min() >= 30.0


def test_the_safe_output_follows_the_last_accepted_parameters(ctrl):
    c = ctrl
    c.init()
    c.params.omega_min = 30.0
    assert c.step(*_good())[0] == 0
    c.params.omega_min = 100.0                 # valid, but not yet taken by a step
    x, r = _good()
    xb = x.copy()
    xb[0] = math.nan
    rc, w = c.step(xb, r)                      # rejected before the parameters are read
    assert rc == build.ERR_STATE_NONFINITE and np.array_equal(w, np.full(4, 30.0))
    rc, w = c.step(x, r)                       # now accepted
    assert rc == 0 and w.min() >= 100.0
    _corrupt_b(c, 390.0)
    rc, w = c.step(x, r)
    assert rc == build.ERR_PARAMS and np.array_equal(w, np.full(4, 100.0))


def test_a_finite_state_that_overflows_gives_the_accepted_safe_output(ctrl):
    c = ctrl
    c.init()
    c.params.omega_min = 30.0
    x, r = _good()
    x[layout.OMEGA] = 1e30 if c.dtype == np.float32 else 1e200     # Omega x J Omega = Inf
    rc, w = c.step(x, r)           # the parameters were valid: accepted, then the result fails
    assert rc == build.ERR_NONFINITE_RESULT and np.array_equal(w, np.full(4, 30.0))


def test_reset_keeps_the_last_accepted_safe_output_and_init_clears_it(ctrl):
    c = ctrl
    c.init()
    c.params.omega_min = 30.0
    theta_ok = c.theta
    assert c.step(*_good())[0] == 0
    c.reset()                                  # clears memory; the accepted limits stay
    w = _rejected_outputs(c, theta_ok, _corrupt_b)
    assert np.array_equal(w, np.full_like(w, 30.0))
    assert c.step(*_good())[0] == 0
    c.init()                                   # back to the defaults, nothing accepted yet
    w = _rejected_outputs(c, c.theta, _corrupt_b)
    assert np.array_equal(w, np.zeros_like(w))
