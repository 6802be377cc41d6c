"""Loading the compiled kernels must not change the process's floating-point state.

A shared object linked with -ffast-math carries crtfastmath.o, which switches the process
to flush-to-zero when it is loaded: subnormal numbers silently become 0 in every later
computation (numpy, CasADi, the simulator).  This test loads every compiled evaluator the
project builds and checks that a subnormal survives.
"""
import numpy as np

import quadsym


def subnormal_survives():
    tiny = np.float64(2.2250738585072014e-308)
    return (tiny / np.float64(4.0)) != 0.0


def test_compiled_kernels_keep_subnormals():
    assert subnormal_survives()
    quadsym.simulate(duration=0.01)
    assert subnormal_survives()
    import casadi as ca
    from quadsym.native_function import compile_function
    y = ca.SX.sym("y")
    f = compile_function(ca.Function("fm", [y], [ca.exp(y)]), flags=("-O3", "-ffast-math"))
    assert float(f(1.0)) == np.e or abs(float(f(1.0)) - np.e) < 1e-15
    assert subnormal_survives()
    from quadsym_analysis import simd_eval as simd
    if simd.isa() is not None:
        import casadi as ca
        x = ca.SX.sym("x", 2)
        p = ca.SX.sym("p", 1)
        call = simd.simd_function(ca.Function("f", [x, p], [ca.exp(x) * p]))
        out = call(np.ones((8, 2)), [2.0])
        assert np.allclose(out, 2 * np.e)
    assert subnormal_survives()
