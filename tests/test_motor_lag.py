"""Vehicle.motor_tau: the first-order rotor lag in the ordinary flight, the linearization,
the campaign and the SIL, against closed forms."""
import math
import subprocess
import sys
from dataclasses import replace

import control
import numpy as np
import pytest

from quadsym import Params, simulate
from quadsym.params import ParameterError

TAU = 0.03


def _lagged(tau=TAU, **vehicle):
    p = Params()
    return replace(p, vehicle=replace(p.vehicle, motor_tau=tau, **vehicle))


def test_motor_speeds_follow_the_exact_first_order_response():
    """w_m(t_k+1) = w_k + (w_m(t_k) - w_k) exp(-h/tau): the closed form of the lag over a
    period of held command w_k, checked on every sample of a flight."""
    p = _lagged()
    r = simulate("ft", params=p, duration=3.0)
    h = p.config.h
    a = math.exp(-h / TAU)
    pred = r.w[:-1] + (r.w_motor[:-1] - r.w[:-1]) * a
    np.testing.assert_allclose(r.w_motor[1:], pred, rtol=1e-13, atol=1e-10)
    np.testing.assert_allclose(r.w_motor[0], p.vehicle.hover_rotor_speed, rtol=0)   # starts at hover
    assert r.meta["motor_tau"] == TAU
    assert np.abs(r.w[0] - r.w_motor[0]).max() > 50     # the lag is really exercised


def test_no_lag_is_the_papers_loop_and_a_tiny_lag_approaches_it():
    """A 1 us lag: the motors reach each command within the period, but the first RK4
    stage of a period still sees the speed at t_k (the previous command), so the flights
    differ at O(h): 2e-4 m on a 3 m manoeuvre."""
    r0 = simulate("pd", duration=4.0)
    assert r0.w_motor is None and r0.meta["motor_tau"] == 0.0
    r1 = simulate("pd", params=_lagged(1e-6), duration=4.0)
    np.testing.assert_allclose(r1.p, r0.p, atol=5e-4)


def test_a_lag_the_gains_cannot_take_is_visible_in_the_flight():
    """A slow motor (0.15 s) against the paper's attitude gains: the tilt rings."""
    r = simulate("pd", params=_lagged(0.15), duration=6.0)
    r0 = simulate("pd", duration=6.0)
    assert np.abs(r.omega).max() > 1.5 * np.abs(r0.omega).max()


def test_the_lag_needs_rk4():
    with pytest.raises(ParameterError, match="a motor lag .* is flown with 'rk4' only"):
        simulate(params=_lagged(), integrator="cvodes", duration=0.01)


def test_thrust_loop_gains_exactly_the_lag_factor():
    """Near hover z decouples: L_z with the lag is L_z / (tau s + 1), at every frequency
    (to the 1e-4 pole-zero cancellation tolerance of the reports' minreal)."""
    from quadsym_analysis.linearize import pd_analysis
    l0 = pd_analysis(Params(), duration=0.5)["loops"][0]["tf"]
    l1 = pd_analysis(_lagged(), duration=0.5)["loops"][0]["tf"]
    for w in (0.1, 1.0, 3.0, 10.0, 100.0):
        s = 1j * w
        np.testing.assert_allclose(l1(s), l0(s) / (TAU * s + 1), rtol=1e-4)


def test_the_linearized_loop_has_the_motor_states():
    from quadsym_analysis.discrete import SampledLoop
    from quadsym_analysis.linearize import pd_analysis
    res = pd_analysis(_lagged(), duration=0.5)
    assert res["Acl"].shape == (16, 16)
    # four more closed-loop poles; the slowest ones barely move for a fast motor
    fast = pd_analysis(_lagged(1e-4), duration=0.5)["eig"]
    eig0 = pd_analysis(Params(), duration=0.5)["eig"]
    assert len(fast) == 16
    assert max(np.abs(fast - e).min() for e in eig0) < 2e-3
    assert np.sort(fast.real)[:4].max() < -5e3          # the motors' own poles, near -1/tau
    L = SampledLoop(_lagged(), "pd")
    assert L.state_names[12:16] == ("wm1", "wm2", "wm3", "wm4")
    A, _ = L.matrices()
    assert A.shape == (22, 22) and np.abs(np.linalg.eigvals(A)).max() < 1


def test_a_campaign_flies_the_vehicles_lag_and_its_knob_adds_to_it():
    from quadsym.campaign.sampling import sample_draws
    from quadsym.campaign.spec import CampaignSpec
    spec = CampaignSpec(n=4, vehicle=_lagged().vehicle, knobs={"motor_lag": 0.01})
    d = sample_draws(spec, 0, 4)
    assert np.all(d["tau_m"] >= TAU) and np.all(d["tau_m"] <= TAU + 0.01)
    assert spec.loop_spec("ft").with_lag
    nominal = CampaignSpec(n=4)
    assert not nominal.loop_spec("ft").with_lag


def test_sil_flies_the_lagged_vehicle_through_the_c_controller(tmp_path):
    path = tmp_path / "lag.toml"
    Params(vehicle=_lagged().vehicle).to_toml(path)
    res = subprocess.run([sys.executable, "-m", "quadsym.cli", "sil", "--params", str(path),
                          "--duration", "3"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert "rejected steps 0" in res.stdout and "PASS" in res.stdout


@pytest.mark.slow
def test_linearize_command_flies_the_presets_lag(tmp_path):
    import json
    res = subprocess.run([sys.executable, "-m", "quadsym.cli", "linearize", "--preset", "crazyflie2",
                          "--controller", "pd", "--no-plots", "--out-dir", str(tmp_path / "lin")],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert "motor lag 0.072 s: the closed loops below add the 4 motor speeds as states" in res.stdout
    lin = json.loads((tmp_path / "lin" / "linearize.json").read_text())
    assert len(lin["closed_loop_eigenvalues"]) == 16
    assert lin["discrete"]["stable"]


def test_the_discrete_margins_include_the_motors_and_tend_to_the_lag_free_ones():
    """loop_margins breaks the loop at the command, before the motors (their lag is in the
    plant's response): a 0.1 ms lag changes the margins by under 0.1 deg, 30 ms by 8-12 deg."""
    from quadsym_analysis.discrete import SampledLoop, loop_margins
    m0 = loop_margins(SampledLoop(Params(), "pd"))
    m1 = loop_margins(SampledLoop(_lagged(1e-4), "pd"))
    m30 = loop_margins(SampledLoop(_lagged(0.03), "pd"))
    for a, b, c in zip(m0, m1, m30):
        assert abs(a["phase_margin_deg"] - b["phase_margin_deg"]) < 0.1
        assert 6 < a["phase_margin_deg"] - c["phase_margin_deg"] < 13
