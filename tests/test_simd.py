"""quadsym.simd: what GCC makes of a CasADi body in the SIMD loop.

Three ways the loop silently loses its speed, each checked in the compiled object's imported
symbols (its dynamic string table) and by running it against numpy:

* sin(x) and cos(x) of one x merged into one call of ``sincos``, which has no vector
  variant: the whole loop then runs one point at a time;
* ``sqrt(sqrt(y))`` (how :func:`quadsym.powers.abs_power` takes y^(1/4) and y^(3/4)) folded
  by -ffast-math into ``pow(y, 0.25)``, a call of libmvec's vector pow that costs several
  exp/log pairs, instead of two square-root instructions;
* a call GCC does not know as free of side effects (a sin declared under another name, as
  tried once) left in the branch of a select: the loop then has control flow and is not
  vectorised at all, every call a scalar libm call.
"""
import ctypes
import platform
import re

import casadi as ca
import numpy as np
import pytest

from quadsym import powers, simd

pytestmark = pytest.mark.machine(platform.machine() in ("x86_64", "AMD64"),
                                 "the SIMD kernels are built for x86-64 only")

B = 8


def _source(f):
    return simd.C_PRELUDE + f"""
#define IN0(i) (in0[(i) * {B} + j])
#define OUT0(i) out0[(i) * {B} + j]
void qs_test_eval(const double *in0, double *out0) {{
#pragma omp simd
  for (long j = 0; j < {B}; ++j) {{
{simd.casadi_body(f)}
  }}
}}
"""


def _imports(so):
    """The names in the shared object's symbol strings (what it calls from libm/libmvec)."""
    data = so.read_bytes()
    return {s.decode() for s in data.split(b"\0") if s and len(s) < 64 and s.isascii()}


#: libm's scalar functions: every one the prelude declares a vector variant of, sincos, and
#: sqrt (an instruction).  A SIMD loop of constant length that imports one is not vectorised.
SCALAR_MATH = set(re.findall(r"QS_SIMD double (\w+)\(", simd.C_PRELUDE)) | {"sincos", "sqrt"}


def _trig_and_quarter_powers():
    x = ca.SX.sym("x")
    y = ca.fabs(x)
    out = ca.vertcat(ca.sin(x) * ca.cos(x), ca.cos(x), powers.abs_power(y, 0.25),
                     powers.abs_power(y, 0.75), powers.sig(x, 0.75),
                     ca.if_else(x > 0, ca.sin(2 * x), 0), ca.if_else(x < 1, ca.exp(x), 1))
    return ca.Function("trig_quarter", [x], [out])


def _want(x):
    y = np.abs(x)
    return np.vstack([np.sin(x) * np.cos(x), np.cos(x), y ** 0.25, y ** 0.75, np.sign(x) * y ** 0.75,
                      np.where(x > 0, np.sin(2 * x), 0.0), np.where(x < 1, np.exp(np.minimum(x, 1.0)), 1.0)])


def test_sin_cos_pairs_selects_and_quarter_powers_stay_vector_instructions():
    f = _trig_and_quarter_powers()
    so = simd.build_library(_source(f).encode(), "avx2", "test_simd_calls")
    names = _imports(so)
    assert {"_ZGVdN4v_sin", "_ZGVdN4v_cos", "_ZGVdN4v_exp"} <= names, sorted(n for n in names if "ZGV" in n)
    assert not SCALAR_MATH & names, sorted(SCALAR_MATH & names)
    assert not [n for n in names if "pow" in n or "sincos" in n], sorted(names)


@pytest.mark.machine(simd.widest_kernel() is not None, "this CPU runs no SIMD kernel (AVX2 or AVX-512)")
def test_the_simd_body_computes_what_numpy_computes():
    f = _trig_and_quarter_powers()
    so = simd.build_library(_source(f).encode(), "avx2", "test_simd_calls")
    fn = ctypes.CDLL(str(so)).qs_test_eval
    fn.restype = None
    fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    x = np.array([-2.5, -1e-3, 0.0, 1e-300, 0.3, 1.0, 7.0, 1e3])
    want = _want(x)
    out = np.zeros(want.shape)
    fn(x.ctypes.data, out.ctypes.data)
    np.testing.assert_allclose(out, want, rtol=4e-16 * 8, atol=1e-300)
    assert out[2, 2] == 0.0 and out[3, 2] == 0.0     # exactly 0 at 0


@pytest.mark.parametrize("kernel, prefix", [("avx2", "_ZGVdN4"), ("avx512", "_ZGVeN8")])
@pytest.mark.parametrize("knobs, disturbance", [
    ({}, "none"),                                                       # the paper's FT loop
    ({"dist_amp": 0.5, "noise_pos": 0.001, "motor_lag": 0.01}, "accel"),  # sin of t, noise, lag
])
def test_every_call_of_the_campaign_kernel_is_a_vector_call(knobs, disturbance, kernel, prefix):
    """The FT loop (alpha_1 = 3/4: two square roots per sat) in both SIMD kernels (built
    here, run or not), with and without section 4.2's disturbance: its exp/log (and sin)
    are libmvec's vector calls, its quarter powers square roots, and nothing is left to
    scalar libm."""
    from quadsym.campaign import kernel as campaign_kernel, spec as specs
    spec = specs.CampaignSpec(n=1, duration=1.0, criteria=specs.Criteria(hold=0.5), kernel=kernel,
                              knobs=knobs, disturbance=disturbance)
    ls = spec.loop_spec("ft", None)
    assert ls.structure.exponents[0] == 0.75
    src = campaign_kernel.kernel_source(ls)
    assert "sqrt(" in src and ("=sin(" in src) == (disturbance != "none")
    names = _imports(campaign_kernel.library_path(ls))      # the object the campaign loads
    assert {f"{prefix}v_exp", f"{prefix}v_log"} <= names, sorted(n for n in names if "ZGV" in n)
    assert (disturbance != "none") == (f"{prefix}v_sin" in names)
    assert not SCALAR_MATH & names, sorted(SCALAR_MATH & names)
    assert not [n for n in names if "pow" in n], sorted(n for n in names if "ZGV" in n)
