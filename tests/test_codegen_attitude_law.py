"""The hybrid attitude law's step compiles to C and computes what the Python builder does.

Scope: the CasADi C of :func:`quadsym.controller.controller_function` with
``attitude_law="hybrid"`` (the very Function ``codegen/export.py`` exports), compiled with
strict warnings, against CasADi's virtual machine over a flight with the measured
quaternion's sign flipped at random, memory carried; and the whole C export
(``quadsym_codegen.export_c(attitude_law="hybrid")``, the struct API) against the same reference.
"""
import numpy as np
import pytest

from quadsym import ControllerConfig, Params, layout
from quadsym.native_function import compile_function
from quadsym.controller import controller_function
from quadsym.theta import controller_theta

STRICT = ("-O2", "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-Wno-unused-parameter")
ZQ = slice(layout.MEM_NAMES.index("zq0"), layout.MEM_NAMES.index("zq3") + 1)


@pytest.mark.parametrize("controller", ["ft", "pd"])
@pytest.mark.parametrize("omega_d", ["filter", "backward"])
def test_compiled_hybrid_step_equals_the_python_function(controller, omega_d):
    p = Params(config=ControllerConfig(attitude_law="hybrid", omega_d=omega_d))
    gains = p.gains_for(controller)
    from quadsym.structure import LoopStructure
    f = controller_function(LoopStructure.of(p, controller))
    c = compile_function(f, flags=STRICT)
    theta = controller_theta(p.vehicle, gains, p.config)
    rng = np.random.default_rng(11)
    mem_py = mem_c = np.zeros(layout.NMEM)
    q = rng.standard_normal(4)
    jumps, flips = 0, 0
    for k in range(3000):
        q = q + 0.03 * rng.standard_normal(4)           # a wandering attitude ...
        q /= np.linalg.norm(q)
        s = rng.choice([-1.0, 1.0])                       # ... measured with either sign
        flips += s < 0
        x = np.r_[rng.normal(0, 1, 6), s * q, rng.normal(0, 2, 3)]
        ref = rng.normal(0, 1, 3)
        a = [np.array(v).ravel() for v in f(x, ref, mem_py, theta)]
        b = [np.array(v).ravel() for v in c(x, ref, mem_c, theta)]
        for u, v in zip(a, b):
            np.testing.assert_allclose(v, u, rtol=1e-13, atol=1e-12)
        jumps += bool(a[1][ZQ] @ mem_py[ZQ] < 0)        # the hysteresis sign jumped
        mem_py, mem_c = a[1], b[1]
    assert flips > 1000 and jumps > 0


@pytest.mark.parametrize("controller", ["ft", "pd"])
def test_exported_hybrid_law_equals_python_under_sign_flips(tmp_path, controller):
    """quadsym_codegen.export_c(attitude_law="hybrid") -> strict C build -> the same w, mem, aux as
    the Python builder over a flight whose measured quaternion flips sign at random."""
    from quadsym_codegen.build import CController
    from quadsym_codegen.export import export_c, load_export
    from quadsym_codegen.vectors import reference_run
    p = Params(config=ControllerConfig(attitude_law="hybrid"))
    exp = export_c(tmp_path / "e", controller=controller, params=p, vectors=False)
    assert exp.manifest["inputs"]["options"]["attitude_law"] == "hybrid"
    assert load_export(tmp_path / "e").options.attitude_law == "hybrid"
    c = CController(exp, build_dir=tmp_path / "b")
    rng = np.random.default_rng(5)
    n = 4000
    q = rng.standard_normal(4)
    X = np.empty((n, layout.NX))
    for k in range(n):
        q = q + 0.03 * rng.standard_normal(4)
        q /= np.linalg.norm(q)
        X[k] = np.r_[rng.normal(0, 1, 6), rng.choice([-1.0, 1.0]) * q, rng.normal(0, 2, 3)]
    R = rng.normal(0, 1, (n, 3))
    gains = p.gains_for(controller)
    from quadsym.structure import LoopStructure
    f = controller_function(LoopStructure.of(p, controller, omega_d="filter"))
    W, M, A = reference_run(f, X, R, controller_theta(p.vehicle, gains, p.config))
    w, m, a, rc = c.run(X, R)
    assert np.all(rc == 0)
    scale = lambda u: np.maximum(1.0, np.abs(u))
    assert np.max(np.abs(w - W) / scale(W)) <= 1e-12
    assert np.max(np.abs(m - M) / scale(M)) <= 1e-12
    assert np.max(np.abs(a - A) / scale(A)) <= 1e-10
    # the paper's law on the same flight gives other torques: the option is really exported
    paper = CController(export_c(tmp_path / "p", controller=controller, vectors=False),
                        build_dir=tmp_path / "pb")
    assert np.max(np.abs(paper.run(X, R)[0] - w)) > 1.0


def test_sil_flies_the_exported_hybrid_law_like_the_python_loop():
    """SIL: the exported hybrid C controller against the CasADi plant equals the all-Python
    closed loop of the same law (section 4, double)."""
    from quadsym_codegen.sil import POSITION_TOLERANCE, sil
    p = Params(config=ControllerConfig(attitude_law="hybrid"))
    res = sil(precision="double", duration=20.0, params=p)
    assert np.all(res.rc == 0) and res.position_error <= POSITION_TOLERANCE["double"]
    assert res.position_error < 1e-9


@pytest.mark.needs("qemu-system-arm")
@pytest.mark.parametrize("prec", ["float", "double"])
def test_the_hybrid_export_runs_on_an_emulated_cortex_m4f_and_matches_python(tmp_path, prec):
    """The M4F image of the hybrid export in QEMU, compared on the target with the Python
    reference of the hybrid law (random states of both quaternion signs, memory carried)."""
    from quadsym_codegen import cross
    from quadsym_codegen.export import export_c
    e = export_c(tmp_path / "e", precision=prec, vectors=False, attitude_law="hybrid")
    assert e.options.attitude_law == "hybrid"
    r = cross.run_on_emulator(e, tmp_path / "b", n=600)
    assert r["steps"] == 600 and r["rc_bad"] == 0, r
    assert r["passed"] and r["max_err"] <= cross.EMULATOR_TOLERANCE[prec], r
