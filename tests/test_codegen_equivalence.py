"""The compiled C export is the Python reference controller (issue 3: proof of sameness).

Oracle: :class:`quadsym.Controller` and its CasADi function (``mapaccum`` of the very
Function the reference calls, memory carried), against the C library built with the
strict flags and called through its public API (ctypes; ``codegen/c/harness.c`` loops
over the same API in C).
"""
import math
import re

import numpy as np
import pytest

import quadsym
from quadsym import layout
from quadsym.controller import QUATERNION_NORM_TOLERANCE
from quadsym.params import Params
from quadsym.theta import CONTROLLER_THETA_NAMES

from quadsym_codegen import build
from quadsym_codegen.build import CController, defined_symbols, undefined_symbols
from quadsym_codegen.export import export_c
from quadsym_codegen import vectors
from quadsym_codegen.vectors import TOLERANCES, random_inputs, representable

N_MAIN = 100_000
OMEGA_MAX = Params().vehicle.omega_max
IDX = {n: i for i, n in enumerate(CONTROLLER_THETA_NAMES)}


def reference_run(py, X, R, theta=None):
    """The reference's Function mapped over the sequence, memory carried from zero."""
    return vectors.reference_run(py.function, X, R, py.theta if theta is None else theta)


def rel(a, b):
    return np.abs(a - b) / np.maximum(np.abs(b), 1.0)


@pytest.fixture(scope="module")
def exports(tmp_path_factory):
    out = {}
    for prec in ("double", "float"):
        d = tmp_path_factory.mktemp(f"export_{prec}")
        out[prec] = CController(export_c(d, precision=prec, vectors=False),
                                build_dir=tmp_path_factory.mktemp(f"build_{prec}"))
    return out


@pytest.fixture(scope="module")
def inputs():
    return random_inputs(N_MAIN, seed=2026)


def test_random_inputs_cover_the_regimes(inputs):
    X, R = inputs
    e = (R - X[:, layout.P]).ravel()
    assert np.mean(np.abs(e) > 1) > 0.2 and np.mean(np.abs(e) < 1) > 0.5
    assert np.sum((np.abs(e) > 0) & (np.abs(e) < 1e-9)) > 1000       # sig^a steep near 0
    assert np.sum(e == 0) > 100
    q = X[:, layout.Q] / np.linalg.norm(X[:, layout.Q], axis=1)[:, None]
    yaw = np.arctan2(2 * (q[:, 0] * q[:, 3] + q[:, 1] * q[:, 2]), 1 - 2 * (q[:, 2] ** 2 + q[:, 3] ** 2))
    assert np.sum(np.abs(np.abs(yaw) - math.pi / 2) < 1e-4) > 1000     # yaw near Assumption 1's limit
    anti = np.all(X[1:, layout.Q] == -X[:-1, layout.Q], axis=1)
    assert anti.sum() > 5000                                          # q followed by -q
    n = np.linalg.norm(X[:, layout.Q], axis=1)
    assert n.min() < 0.96 and n.max() > 1.04 and np.all(np.abs(n - 1) < QUATERNION_NORM_TOLERANCE)


@pytest.mark.slow
def test_double_equals_reference_on_100k_inputs(exports, inputs):
    X, R = inputs
    py = quadsym.Controller()
    W, M, A = reference_run(py, X, R)
    w, m, a, rc = exports["double"].run(X, R)
    assert np.all(rc == 0)
    # stated tolerance: 1e-12 relative (scale max(|value|, 1)); measured: 0 (bit-identical)
    assert rel(w, W).max() <= 1e-12
    assert rel(m, M).max() <= 1e-12
    assert rel(a, A).max() <= 1e-12
    assert np.max(np.abs(w ** 2 - W ** 2)) <= TOLERANCES["double"] * OMEGA_MAX ** 2
    # the inputs reach both clip limits and the inside
    assert np.any(w == 0.0) and np.any(w == OMEGA_MAX) and np.any((w > 1) & (w < OMEGA_MAX - 1))


@pytest.mark.slow
def test_float_within_stated_tolerance_on_100k_inputs(exports, inputs):
    X, R = inputs
    Xf, Rf = representable(X, "float"), representable(R, "float")
    py = quadsym.Controller()
    W, M, A = reference_run(py, Xf, Rf, representable(py.theta, "float"))
    w, m, a, rc = exports["float"].run(X, R)
    assert np.all(rc == 0)
    err2 = np.abs(w ** 2 - W ** 2) / OMEGA_MAX ** 2
    assert err2.max() <= TOLERANCES["float"]          # measured ~1e-6
    assert np.quantile(err2, 0.99) <= 1e-6
    assert rel(a, A).max() <= 1e-4                    # every diagnostic (measured ~2e-5)
    assert rel(m, M).max() <= 1e-4                    # memory carried in float


@pytest.mark.parametrize("controller,omega_d", [("pd", "filter"), ("ft", "backward"),
                                                ("ft", "zero"), ("ft", "exact"),
                                                ("pd", "backward")])
def test_other_controllers_and_modes_equal_reference(tmp_path, controller, omega_d):
    X, R = random_inputs(5000, seed=hash((controller, omega_d)) % 1000)
    c = CController(export_c(tmp_path / "e", controller=controller, omega_d=omega_d,
                             vectors=False), build_dir=tmp_path / "b")
    py = quadsym.Controller(controller, omega_d=omega_d)
    W, M, A = reference_run(py, X, R)
    w, m, a, rc = c.run(X, R)
    assert np.all(rc == 0)
    assert rel(w, W).max() <= 1e-12
    assert rel(m, M).max() <= 1e-12
    assert rel(a, A).max() <= 1e-9 if omega_d == "exact" else rel(a, A).max() <= 1e-12


def test_reference_step_is_the_mapped_function(exports):
    """Controller.step in a Python loop == the mapaccum used above == the C library."""
    X, R = random_inputs(1500, seed=5)
    py = quadsym.Controller()
    steps = np.array([py.step(x, r) for x, r in zip(X, R)])
    W, _, _ = reference_run(quadsym.Controller(), X, R)
    c = exports["double"]
    c.init()
    ws = np.array([c.step(x, r)[1] for x, r in zip(X, R)])
    assert np.array_equal(steps, W)
    assert rel(ws, steps).max() <= 1e-12


def test_parameters_are_tunable_at_run_time(exports):
    """psi_d near Assumption 1's limit, other gains and limits set through the struct."""
    X, R = random_inputs(4000, seed=11)
    c = exports["double"]
    py = quadsym.Controller()
    for changes in ({"psi_d": 1.55}, {"psi_d": -1.55, "K_px": 2.0, "beta_1": 3.0},
                    {"omega_max": 250.0, "omega_min": 50.0, "filter_wn": 30.0, "h": 0.002}):
        c.init()
        theta = py.theta.copy()
        for k, v in changes.items():
            setattr(c.params, k, v)
            theta[IDX[k]] = v
        assert np.array_equal(c.theta, theta)
        W, _, A = reference_run(py, X, R, theta)
        w, _, a, rc = c.run(X, R)
        assert np.all(rc == 0)
        assert rel(w, W).max() <= 1e-12 and rel(a, A).max() <= 1e-12
        assert w.min() >= theta[IDX["omega_min"]] and w.max() <= theta[IDX["omega_max"]]


def test_parameter_changes_mid_run_take_effect_and_bad_ones_leave_the_memory(exports):
    """The step caches the parameter-only terms and refreshes them when params change:
    a change between two steps acts at the next step (memory carried); a bad value is
    rejected (rc 5, safe output, memory and diagnostics kept) at every step until it is
    undone, after which the run continues as if it had never been set."""
    X, R = random_inputs(300, seed=21)
    c = exports["double"]
    py = quadsym.Controller()
    f = py.function
    th0 = py.theta.copy()
    th1 = th0.copy()
    th1[IDX["K_px"]], th1[IDX["psi_d"]] = 2.5, 0.4
    c.init()
    mem = np.zeros(layout.NMEM)
    for k in range(300):
        th = th1 if 100 <= k < 200 else th0
        if k == 100:
            c.params.K_px, c.params.psi_d = 2.5, 0.4
        if k == 200:
            c.params.K_px, c.params.psi_d = th0[IDX["K_px"]], th0[IDX["psi_d"]]
        if k in (150, 151, 152):     # a bad value for three steps, then undone
            saved_mem, saved_aux = c.mem.copy(), c.aux.copy()
            c.params.K_pz = 8.0           # K_pz + K_dz > g (Remark 2)
            rc, w = c.step(X[k], R[k])
            assert rc == build.ERR_PARAMS and np.array_equal(w, np.zeros(4))
            assert np.array_equal(c.mem, saved_mem) and np.array_equal(c.aux, saved_aux, equal_nan=True)
            c.params.K_pz = th0[IDX["K_pz"]]
        rc, w = c.step(X[k], R[k])
        w_ref, mem, _ = f(X[k], R[k], mem, th)
        mem = np.array(mem).ravel()
        assert rc == 0
        assert np.array_equal(w, np.array(w_ref).ravel()), k
        assert np.array_equal(c.mem, mem), k


def test_init_loads_the_paper_values_and_reset_clears_memory(exports):
    for prec, c in exports.items():
        c.init()
        assert np.allclose(c.theta, quadsym.Controller().theta, rtol=1e-7 if prec == "float" else 0,
                           atol=0)
        X, R = random_inputs(10, seed=1)
        c.run(X, R)
        assert c.mem[0] == 1.0 and c.ctrl.n_steps == 10
        c.params.K_px = 1.0
        c.reset()
        assert np.all(c.mem == 0) and np.all(np.isnan(c.aux)) and c.ctrl.n_steps == 0
        assert c.params.K_px == 1.0                      # reset keeps the parameters
        c.init()
        assert c.params.K_px == pytest.approx(4.2)


# ---- bad input -----------------------------------------------------------------------

def _good():
    X, R = random_inputs(3, seed=3)
    return X[0], R[0]


@pytest.mark.parametrize("prec", ["double", "float"])
@pytest.mark.parametrize("where,index", [("state", i) for i in range(13)] + [("ref", i) for i in range(3)])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_nonfinite_input_is_rejected_with_safe_output(exports, prec, where, index, bad):
    c = exports[prec]
    c.init()
    x, r = _good()
    c.step(x, r)
    mem, aux = c.mem, c.aux
    xb, rb = x.copy(), r.copy()
    (xb if where == "state" else rb)[index] = bad
    with pytest.raises(ValueError):
        quadsym.Controller().step(xb, rb)              # the reference rejects it too
    rc, w = c.step(xb, rb)
    assert rc == (build.ERR_STATE_NONFINITE if where == "state" else build.ERR_REF_NONFINITE)
    assert np.array_equal(w, np.zeros(4))              # safe output: omega_min (0 by default)
    assert np.array_equal(c.mem, mem) and np.array_equal(c.aux, aux, equal_nan=True)
    assert c.ctrl.last_status == rc and c.ctrl.n_rejected == 1


def test_safe_output_is_omega_min_and_memory_is_kept(exports):
    """After a rejected step the next good step equals the reference that never saw it."""
    c = exports["double"]
    c.init()
    c.params.omega_min = 30.0
    X, R = random_inputs(50, seed=9)
    py = quadsym.Controller()
    py.theta = py.theta.copy()
    py.theta[IDX["omega_min"]] = 30.0
    for k in range(50):
        if k % 7 == 3:
            xb = X[k].copy()
            xb[10] = math.nan
            rc, w = c.step(xb, R[k])
            assert rc == build.ERR_STATE_NONFINITE and np.array_equal(w, np.full(4, 30.0))
        rc, w = c.step(X[k], R[k])
        assert rc == 0
        assert rel(w, py.step(X[k], R[k])).max() <= 1e-12


@pytest.mark.parametrize("prec", ["double", "float"])
def test_quaternion_norm_far_from_one_is_rejected_and_near_one_normalised(exports, prec):
    c = exports[prec]
    x, r = _good()
    x = representable(x, prec)
    q = x[layout.Q] / np.linalg.norm(x[layout.Q])
    tol = QUATERNION_NORM_TOLERANCE
    for scale in (0.0, 1e-3, 1 - tol - 1e-3, 1 + tol + 1e-3, 2.0, 1e30):
        xb = x.copy()
        xb[layout.Q] = q * scale
        c.init()
        with pytest.raises(ValueError):
            quadsym.Controller().step(xb, r)
        rc, w = c.step(xb, r)
        assert rc == build.ERR_QUATERNION and np.array_equal(w, np.zeros(4))
    c.init()
    xu = x.copy()
    xu[layout.Q] = q
    _, w_unit = c.step(xu, r)
    for scale in (1 - tol + 1e-3, 0.97, 1.03, 1 + tol - 1e-3):
        xb = x.copy()
        xb[layout.Q] = q * scale
        c.init()
        rc, w = c.step(xb, r)
        assert rc == 0
        assert np.max(np.abs(w ** 2 - w_unit ** 2)) <= TOLERANCES[prec] * OMEGA_MAX ** 2


def test_antipodal_quaternions_match_the_reference_for_both_signs(exports):
    """q and -q are the same attitude, but eq. (29) gives e(-q) = -e(q) and (32) uses e_v
    without regard to the sign of e_0, so the paper's torque differs (unwinding; see
    docs/paper_notes.md, note 12).  The C export must reproduce the reference for both signs."""
    X, R = random_inputs(500, seed=21, antipodal_fraction=0)
    c = exports["double"]
    ie = slice(layout.aux_index("e0"), layout.aux_index("e3") + 1)
    differ = 0
    for x, r in zip(X, R):
        xm = x.copy()
        xm[layout.Q] *= -1
        outs = []
        for state in (x, xm):
            c.init()
            py = quadsym.Controller()
            rc, w = c.step(state, r)
            assert rc == 0 and rel(w, py.step(state, r)).max() <= 1e-12
            outs.append((w, c.aux[ie]))
        assert np.allclose(outs[1][1], -outs[0][1], rtol=0, atol=1e-15)   # e(-q) = -e(q)
        differ += np.max(np.abs(outs[0][0] - outs[1][0])) > 1.0
    assert differ > 100


def _step_with_parameter(c, name, value):
    """One step of a freshly initialised controller with params.<name> = value."""
    c.init()
    setattr(c.params, name, value)
    return c.step(*_good())


@pytest.mark.parametrize("name,value", [("K_px", math.nan), ("m", math.inf), ("b", 0.0),
                                        ("kappa", -1e-6), ("h", 0.0), ("omega_min", -1.0),
                                        ("omega_min", 400.0), ("filter_wn", math.nan)])
def test_bad_parameters_are_rejected(exports, name, value):
    rc, w = _step_with_parameter(exports["double"], name, value)
    assert rc == build.ERR_PARAMS
    assert np.array_equal(w, np.zeros(4))      # omega_min is not a valid limit either: 0


@pytest.mark.parametrize("changes,python_rule", [
    ({"K_pz": 8.0}, "Remark 2"), ({"beta_2": -5.0}, "must be > 0"), ({"beta_1": 0.0}, "must be > 0"),
    ({"K_dy": 0.0}, "must be > 0"), ({"filter_zeta": 0.0}, "must be > 0"),
    ({"filter_zeta": -1.0}, "must be > 0"), ({"Jxx": -0.0049}, "positive definite"),
    ({"Jxy": 0.01}, "positive definite"), ({"psi_d": 3.0}, "pi/2"), ({"h": 1.0}, "filter_wn"),
])
def test_parameters_python_rejects_are_rejected_in_c(exports, changes, python_rule):
    """The C range check mirrors quadsym.params: the same values fail in both places."""
    from quadsym import ParameterError, Params
    from quadsym.params import ControllerConfig, Gains, Vehicle
    name, value = next(iter(changes.items()))
    with pytest.raises(ParameterError, match=re.escape(python_rule)):
        v, g = Vehicle(), Gains()
        if name in ("K_pz", "K_dy"):
            kp, kd = list(g.K_p), list(g.K_d)
            (kp if name[2] == "p" else kd)["xyz".index(name[-1])] = value
            Params(gains=Gains(K_p=kp, K_d=kd))
        elif name in ("beta_1", "beta_2", "psi_d"):
            Gains(**{name: value})
        elif name in ("filter_zeta",):
            ControllerConfig(filter_zeta=value)
        elif name == "h":
            ControllerConfig(rate_hz=1.0 / value)
        else:
            J = np.array(v.J)
            i, j = {"Jxx": (0, 0), "Jxy": (0, 1)}[name]
            J[i, j] = J[j, i] = value
            Vehicle(J=J.tolist())
    c = exports["double"]
    rc, w = _step_with_parameter(c, name, value)
    assert rc == build.ERR_PARAMS
    assert np.array_equal(w, np.zeros(4))
    c.init()
    assert c.step(*_good())[0] == 0


def test_nonfinite_result_is_detected_although_the_clip_would_hide_it(exports):
    """Omega = 1e200 is finite; Omega x J Omega overflows.  The reference's clipped w is
    finite (fmin/fmax turn Inf/NaN into limits), so only the explicit check catches it."""
    x, r = _good()
    x[layout.OMEGA] = 1e200
    py = quadsym.Controller()
    w_py = py.step(x, r)
    assert np.all(np.isfinite(w_py)) and not np.all(np.isfinite(py.aux))
    c = exports["double"]
    c.init()
    rc, w = c.step(x, r)
    assert rc == build.ERR_NONFINITE_RESULT and np.array_equal(w, np.zeros(4))


def test_null_arguments(exports):
    c = exports["double"]
    c.init()
    x, r = _good()
    xa, ra = np.ascontiguousarray(x), np.ascontiguousarray(r)
    w = np.full(4, -1.0)
    assert c.raw_step(None, ra.ctypes.data, w.ctypes.data) == build.ERR_NULL
    assert np.array_equal(w, np.zeros(4))
    assert c.raw_step(xa.ctypes.data, None, w.ctypes.data) == build.ERR_NULL
    assert c.raw_step(xa.ctypes.data, ra.ctypes.data, None) == build.ERR_NULL
    assert c.ctrl.n_rejected == 3


def test_rotor_speeds_are_clipped_to_the_limits(exports):
    X, R = random_inputs(20000, seed=8)
    for prec, c in exports.items():
        c.init()
        c.params.omega_min, c.params.omega_max = 100.0, 300.0
        w, _, a, rc = c.run(X, R)
        assert np.all(rc == 0)
        assert w.min() == pytest.approx(100.0) and w.max() == pytest.approx(300.0)
        assert np.all((w >= 100.0 * (1 - 1e-7)) & (w <= 300.0 * (1 + 1e-7)))
        if prec == "double":
            at_limit = np.sum((w == 100.0) | (w == 300.0), axis=1)
            assert np.array_equal(a[:, layout.aux_index("n_clipped")], at_limit)


# ---- symbols (nm) --------------------------------------------------------------------

FORBIDDEN = {"malloc", "calloc", "realloc", "free"}
DOUBLE_MATH = {"pow", "sqrt", "sin", "cos", "sincos", "tan", "asin", "acos", "atan", "atan2",
               "exp", "log", "fmin", "fmax", "fabs", "floor", "ceil", "fmod", "hypot"}


@pytest.mark.parametrize("prec", ["double", "float"])
def test_no_heap_no_mutable_globals(exports, prec):
    objs = exports[prec].objects
    und = set(undefined_symbols(objs))
    assert not und & FORBIDDEN
    allowed = DOUBLE_MATH | {s + "f" for s in DOUBLE_MATH} | {"memcmp"} \
        | {"quadsym_ctrl_casadi", "quadsym_ctrl_casadi_params"}   # memcmp: parameter-change test
    assert und <= allowed
    out = build._run(["nm", *objs]).stdout
    kinds = {line.split()[-2] for line in out.splitlines() if len(line.split()) == 3}
    assert not kinds & set("DdBbCG"), f"writable data in the export: {kinds}"


def test_float_build_calls_no_double_math(exports):
    und = set(undefined_symbols(exports["float"].objects))
    assert "sqrtf" in und and und & {"powf", "expf"}        # it does call float math
    assert not und & DOUBLE_MATH
    und_d = set(undefined_symbols(exports["double"].objects))
    assert "sqrt" in und_d and und_d & {"pow", "exp"}


def test_prefix_renames_every_symbol(tmp_path):
    exp = export_c(tmp_path / "e", prefix="myctl", precision="float", vectors=False)
    c = CController(exp, build_dir=tmp_path / "b")
    syms = defined_symbols(c.objects)
    assert syms and all(s.startswith("myctl_") for s in syms), syms
    assert {f"myctl_ctrl_{f}_{exp.manifest['abi_tag']}" for f in ("init", "reset", "step")} <= set(syms)
    assert exp.manifest["abi_tag"].startswith("f32_")
    import re
    for p in exp.out_dir.glob("myctl_ctrl*"):
        assert not re.findall(r"\b(?:quadsym|QUADSYM)_\w+", p.read_text()), p.name
    X, R = random_inputs(200, seed=4)
    w, _, _, rc = c.run(X, R)
    assert np.all(rc == 0) and np.all(np.isfinite(w))


def test_export_is_built_from_the_reference_expressions(tmp_path):
    """Same CasADi algorithm as quadsym.Controller's function (only the name differs):
    their generated C is identical after renaming."""
    import casadi as ca

    def c_of(f):
        cg = ca.CodeGenerator("x.c", {"with_header": False, "verbose": False})
        cg.add(f)
        return cg.dump().replace(f.name(), "F")

    py = quadsym.Controller()
    exp = export_c(tmp_path, vectors=False)
    assert exp.function.name() == "quadsym_ctrl_casadi" and py.function.name() != exp.function.name()
    assert c_of(exp.function) == c_of(py.function)
    assert exp.function.n_instructions() == py.function.n_instructions()
