"""Linearized stability (analysis/linearize.py): numbers against hand derivations."""
import json

import control
import numpy as np
import pytest

from quadsym_analysis import linearize as lz
from quadsym_analysis import linearize_report as lzr
from quadsym_analysis.settings import LinearizeSettings
from linearize_oracle import hand_closed_loop_blocks, hand_linearization
from quadsym.params import Gains, Params


@pytest.fixture(scope="module")
def pd_result():
    return lz.pd_analysis(Params(), rate_hz=1000.0, step=0.2, duration=6.0)


def test_hover_A_B_against_hand_derivation():
    A, B, wh = lz.hover_linearization()
    Ah, Bh = hand_linearization()
    assert wh == pytest.approx(np.sqrt(0.468 * 9.81 / (4 * 2.9e-5)))
    assert np.max(np.abs(A - Ah)) < 1e-12
    assert np.max(np.abs(B - Bh)) < 1e-12
    assert A[3, 7] == pytest.approx(-2 * 9.81) and A[4, 6] == pytest.approx(2 * 9.81)
    assert B[5, 0] == pytest.approx(-2 * 2.9e-5 * wh / 0.468)
    # roll torque tau1 = d b (w2^2 - w4^2): d(wx')/d w2 = 2 d b w_h / Jxx
    assert B[9, 1] == pytest.approx(2 * 0.225 * 2.9e-5 * wh / 0.0049)


def test_hover_is_controllable_with_full_rank():
    A, B, _ = lz.hover_linearization()
    ok, rank = lz.controllability(A, B)
    assert ok and rank == 12
    # without the yaw torque column space (kappa -> rotor drag) the yaw pair is lost
    Bm = B.copy()
    Bm[11, :] = 0.0
    assert lz.controllability(A, Bm) == (False, 10)


def test_pd_eigenvalues_equal_hand_derived_blocks(pd_result):
    eig = pd_result["eig"]
    assert eig.size == 12 and np.all(eig.real < 0)
    assert np.max(np.abs(eig - hand_closed_loop_blocks(pd_result["gains"], Params().vehicle.g)[1])) < 1e-9
    # the z and yaw loops are the characteristic polynomials of the gains
    for poly in ([1, 3.8, 4.5], [1, 5.0, 15.0]):
        for root in np.roots(poly):
            assert np.min(np.abs(eig - root)) < 1e-9


def test_pd_roll_pitch_poles_differ_from_the_ideal_cascade(pd_result):
    # the exact Omega_d differentiates q_d along p'' = mu: trace falls by K_dx + K_dy
    eig, ideal = pd_result["eig"], pd_result["ideal"]
    assert np.sum(eig.real) - np.sum(ideal.real) == pytest.approx(3.8 + 3.8, abs=1e-9)
    assert np.min(np.abs(eig - (-0.6 + 2.4248711305964j))) < 1e-9   # x-pitch, hand-derived
    assert np.min(np.abs(eig - (-2.5 + 2.9580398915498j))) < 1e-9   # yaw


def test_pd_instability_predicted_when_K_d_exceeds_beta_2():
    g = Gains.pd(K_p=(4.2, 4.5, 4.5), K_d=(5.5, 5.5, 3.8), beta_1=6.0, beta_2=5.0)
    _, oracle = hand_closed_loop_blocks(g)
    cl = lz.closed_loop_functions(Params(gains=Gains(K_d=(5.5, 5.5, 3.8))), g)
    eig = np.linalg.eigvals(np.array(cl(np.zeros(12), np.zeros(3))[1]))
    assert np.max(eig.real) > 0 and np.max(oracle.real) == pytest.approx(np.max(eig.real), abs=1e-9)


def test_loop_transfer_functions_against_hand(pd_result):
    loops = {L["input"]: L for L in pd_result["loops"]}
    s = control.tf("s")
    for name, hand in (("T", (3.8 * s + 4.5) / s ** 2), ("tau3", 5.0 * (s + 3.0) / s ** 2)):
        L = loops[name]["tf"]
        for w in (0.3, 2.0, 15.0):
            assert complex(L(1j * w)) == pytest.approx(complex(hand(1j * w)), rel=1e-6)
        gm, pm, _, wcp = control.margin(hand)
        assert loops[name]["phase_margin_deg"] == pytest.approx(pm, abs=1e-6)
        assert loops[name]["gain_crossover_rad_s"] == pytest.approx(wcp, rel=1e-6)
        assert np.isinf(loops[name]["gain_margin"])
    # z loop by hand: |L(jw)| = 1 at w^4 = 3.8^2 w^2 + 4.5^2
    w2 = (3.8 ** 2 + np.sqrt(3.8 ** 4 + 4 * 4.5 ** 2)) / 2
    assert loops["T"]["gain_crossover_rad_s"] == pytest.approx(np.sqrt(w2), rel=1e-6)


def test_linear_step_matches_nonlinear_simulation_quadratically(pd_result):
    st = pd_result["step"]
    assert st["max_abs_difference_m"] < 0.03                 # 0.2 m step: 10 % (nonlinear)
    assert st["small_step_max_abs_difference_m"] < 3e-4       # 0.02 m step: 1 %
    ratio = st["max_abs_difference_m"] / st["small_step_max_abs_difference_m"]
    assert 70 < ratio < 130                                    # quadratic in the step size


def test_dilation_slopes_are_the_homogeneity_degrees():
    d = lz.dilation_slopes(Gains())
    assert d["position_slope"] == pytest.approx(0.75 - 1, abs=1e-9)
    assert d["attitude_slope"] == pytest.approx(-2 / 7, abs=2e-3)


def test_position_jacobian_is_infinite_at_zero_and_reported_as_nan():
    ev = lz.position_axis_jacobian_eigs(0.0, 0.1, 4.2, 3.8, 0.75, 6 / 7)
    assert np.all(np.isnan(ev))
    ev1 = lz.position_axis_jacobian_eigs(1e-4, 0.0 + 1e-5, 4.2, 3.8, 0.75, 6 / 7)
    ev2 = lz.position_axis_jacobian_eigs(1e-8, 1e-8 ** (7 / 8) * 0.1, 4.2, 3.8, 0.75, 6 / 7)
    assert np.max(np.abs(ev2)) > np.max(np.abs(ev1))


def test_run_linearize_writes_documented_keys(tmp_path):
    res = lzr.run_linearize(str(tmp_path), "pd", settings=LinearizeSettings(duration=4.0), plots=True)
    data = json.loads((tmp_path / "linearize.json").read_text())
    for key in ("A", "B", "state_names", "input_names", "controllable", "closed_loop_eigenvalues",
                "loops", "step_comparison", "homogeneity"):
        assert key in data
    assert data["state_names"] == list(lz.STATE_NAMES) and len(data["A"]) == 12
    assert data["controllable"] is True
    assert all(len(p) == 2 for p in data["closed_loop_eigenvalues"])
    for png in ("poles_pd.png", "bode_pd.png", "step_pd.png", "disturbance_pd.png"):
        assert (tmp_path / png).stat().st_size > 1000
    md = (tmp_path / "linearize.md").read_text()
    import math
    for loop in data["loops"]:          # every loop's row of margins in the report is the JSON's
        g = loop["gain_margin"]
        gm = "inf" if g is None else (f"{g:.4g} ({20 * math.log10(g):.1f} dB, "
                                      f"{'gain increase' if g > 1 else 'gain reduction'})")
        row = f"| {loop['channel']} | {gm} | {loop['phase_margin_deg']:.1f} |"
        assert row in md, row
    assert res["closed_loop_eigenvalues"] == data["closed_loop_eigenvalues"]


def test_run_linearize_ft_reports_unbounded_jacobian(tmp_path):
    res = lzr.run_linearize(str(tmp_path), "ft", settings=LinearizeSettings(duration=6.0, operating_points=60),
                            plots=True)
    f = res["finite_time"]
    assert "closed_loop_eigenvalues" not in res
    assert f["equilibrium_jacobian"].startswith("unbounded")
    rows = [r for r in f["trajectory"] if r["finite"]]
    big = [r["attitude_spectral_radius"] for r in rows if r["ev_norm"] < 1e-5]
    mid = [r["attitude_spectral_radius"] for r in rows if 1e-2 < r["ev_norm"] < 1e-1]
    # eigenvalues grow as the error shrinks (in the median: isolated spikes occur where a
    # component of xi crosses 0, where the Jacobian is unbounded too)
    assert big and mid and np.median(big) > 20 * np.median(mid)
    assert (tmp_path / "poles_ft.png").stat().st_size > 1000


def test_cli_linearize(tmp_path, capsys):
    from quadsym.cli import main
    assert main(["linearize", "--controller", "pd", "--out-dir", str(tmp_path), "--duration", "3",
                 "--no-plots"]) == 0
    out = capsys.readouterr().out
    assert "controllable = True (rank 12)" in out and "-0.6" in out
    data = json.loads((tmp_path / "linearize.json").read_text())
    assert data["input_names"] == ["w1", "w2", "w3", "w4"]
    assert main(["linearize", "--out-dir", str(tmp_path), "--step", "2"]) == 2
    assert "step = 2.0" in capsys.readouterr().err


def test_homogeneity_degrees_of_the_paper():
    h = lz.homogeneity(Gains())
    assert h["position"]["degree_value"] == pytest.approx(-0.25)
    assert h["position"]["weights_value"] == [2.0, 1.75]
    assert h["attitude"]["degree_value"] == pytest.approx(-2 / 7)
    assert h["attitude"]["weights_value"] == pytest.approx([1.0, 5 / 7])


def test_public_arguments_are_documented():
    # python-control's docstrings_test idea: every parameter of the command runners is documented
    import inspect
    from quadsym_analysis.lyapunov_report import run_lyapunov
    for fn in (run_lyapunov, lzr.run_linearize):
        doc = fn.__doc__
        for name in inspect.signature(fn).parameters:
            assert f"{name} :" in doc or f", {name} :" in doc or f"{name}," in doc, (fn.__name__, name)


def test_margin_figures_against_closed_forms():
    """L = 1/s: phase margin 90 deg at 1 rad/s, so the delay margin is pi/2 s, Ms -> 1
    (high frequency) and Mt -> 1 (low); L = 2/(s+1)^3: phase crossover at sqrt(3), |L| = 1/4
    there, a gain-increase margin of 4 (12.04 dB)."""
    import numpy as np
    import control
    from quadsym_analysis.linearize import margin_figures
    w = np.logspace(-4, 4, 20001)
    f = margin_figures(1 / (1j * w), w, np.inf, 90.0, 1.0)
    assert f["gain_margin_db"] is None and f["gain_margin_kind"] is None
    np.testing.assert_allclose(f["delay_margin_s"], np.pi / 2, rtol=1e-12)
    np.testing.assert_allclose([f["sensitivity_peak"], f["complementary_peak"]], 1.0, atol=1e-3)
    L = control.tf([2.0], [1.0, 3.0, 3.0, 1.0])
    gm, pm, wcg, wcp = control.margin(L)
    np.testing.assert_allclose([gm, wcg], [4.0, np.sqrt(3.0)], rtol=1e-6)
    f = margin_figures(np.array([complex(L(1j * x)) for x in w]), w, gm, pm, wcp)
    np.testing.assert_allclose(f["gain_margin_db"], 20 * np.log10(4.0), rtol=1e-6)
    assert f["gain_margin_kind"] == "gain increase"
    # the delay margin is the delay that puts the loop on the stability boundary
    tau = f["delay_margin_s"]
    np.testing.assert_allclose(np.angle(complex(L(1j * wcp))) - wcp * tau, -np.pi, atol=1e-9)
    assert margin_figures(np.ones(3), np.ones(3), 0.5, 30.0, 1.0)["gain_margin_kind"] == "gain reduction"


def test_the_disturbance_response_predicts_the_simulated_amplitude():
    """Oracle: the nonlinear simulation (PD, exact Omega_d, at hover) under one axis of
    section 4.2's disturbance as a small angular acceleration; its steady position amplitude
    is the linear prediction |G(j w)| |J A| to 0.5 %."""
    from dataclasses import replace
    import numpy as np
    from quadsym import Params, simulate
    from quadsym_analysis import linearize as lz
    p = Params()
    sc = replace(p.scenario, q0=(1.0, 0.0, 0.0, 0.0), references=((0.0, (0.0, 0.0, 0.0)),),
                 disturbance="accel", disturbance_amplitude=(0.008, 0.0, 0.0))
    q = replace(p, scenario=sc)
    pred = lz.pd_analysis(q, duration=0.5)["disturbance"]["section_4_2"][
        "predicted_position_amplitude_m"]["accel"][0]
    tr = simulate("pd", params=q, duration=30.0, omega_d="exact")
    sim = np.max(np.linalg.norm(tr.p[-8000:], axis=1))
    np.testing.assert_allclose(sim, pred, rtol=5e-3)
