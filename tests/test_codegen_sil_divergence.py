"""The SIL's rotor-speed difference is the finite-time law's slope at zero, not the C code.

Measured on 3 s of the section 4 run (the first transient, where the FT difference
reaches its 40 s maximum of 2.3e-2 rad/s).  Oracles: the Python reference on the
C-flown states (the C controller is exact), the mixer (10) applied to the two w^2
(which torque differs), an independent evaluation of the inner term xi of (32) and of
sig^(r_3) at the worst sample (the predicted yaw torque), and the PD baseline (Lipschitz
exponents: no amplification).
"""
import numpy as np
import pytest

from quadsym_codegen.sil import sil
from quadsym_codegen.sil_divergence import divergence


@pytest.fixture(scope="module")
def figures():
    return {c: divergence(sil(controller=c, precision="double", duration=3.0), c)
            for c in ("ft", "pd")}


def test_the_c_controller_equals_python_on_the_states_it_saw(figures):
    assert figures["ft"]["c_vs_python_same_states"] == 0.0
    assert figures["pd"]["c_vs_python_same_states"] == 0.0


def test_ft_difference_is_yaw_torque_from_sig_r3_near_zero(figures):
    d = figures["ft"]
    assert d["dw_max"] > 1e-2 and d["dp"] < 1e-9          # rotors differ, positions agree
    assert d["dq"] > 1e-10 and d["dOmega"] > 1e-7         # the attitude loop carries it
    ch = d["channels_worst"]
    assert ch[3] > 100 * ch[:3].max()                      # a yaw torque difference
    assert abs(ch[3] - d["dtau3_predicted"]) <= 1e-2 * ch[3]   # = beta_2 Jzz d sig^r3(xi_3)
    assert abs(d["xi_c"][2]) < 1e-7 and d["slope"][2] > 1e4   # xi_3 at zero: steep
    assert np.sign(d["xi_c"][2]) != np.sign(d["xi_python"][2])
    assert d["xi3_sign_changes"] > 20                      # the discrete-time FT law chatters
    assert d["chatter_dw"] > d["dw_max"]                   # larger within one run


def test_pd_baseline_shows_no_amplification(figures):
    d = figures["pd"]
    assert d["dw_max"] < 1e-9 and d["dq"] < 1e-13
