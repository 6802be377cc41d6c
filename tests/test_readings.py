"""Ideal actuators and the backward-difference start-up (issue 11, section 2), against
independent oracles: the numpy reference's closed loop, a numpy inverse of (10), and
Omega_d differences computed by hand from the controller's own q_d."""
import json
import os
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from numpy_reference import Reference, mixer_matrix, qmul
from quadsym import Params, Scenario, Vehicle
from quadsym.controller import Controller
from quadsym.layout import aux_index
from quadsym.params import ControllerConfig, ParameterError
from quadsym.readings import first_samples, with_readings
from quadsym.horizon import horizon_key
from quadsym.simulation import simulate

V0 = Vehicle()


def test_rotor_limits_and_backward_start_are_validated_fields():
    assert Vehicle().rotor_limits == "clipped" and ControllerConfig().backward_start == "hold"
    with pytest.raises(ParameterError, match=r"Vehicle.rotor_limits = 'reversed' must be one of "
                                             r"\('clipped', 'ideal'\)"):
        Vehicle(rotor_limits="reversed")
    with pytest.raises(ParameterError, match=r"ControllerConfig.backward_start = 1 must be one of "
                                             r"\('hold', 'zero_prev'\)"):
        ControllerConfig(backward_start=1)


def test_both_options_reach_the_compiled_horizons_cache_key():
    from quadsym.structure import LoopStructure
    st = LoopStructure((1.0, 1.0, 1.0, 1.0), "backward", 1e-4)
    base = horizon_key(st)
    assert base["structure"]["rotor_limits"] == "clipped"
    assert base["structure"]["backward_start"] == "hold"
    assert horizon_key(replace(st, rotor_limits="ideal")) != base
    assert horizon_key(replace(st, backward_start="zero_prev")) != base


def test_plant_vehicle_with_other_rotor_limits_is_refused():
    with pytest.raises(ParameterError, match=r"plant_vehicle.rotor_limits = 'ideal' must equal "
                                             r"params.vehicle.rotor_limits = 'clipped'"):
        simulate(duration=0.01, plant_vehicle=replace(V0, rotor_limits="ideal"))


GENTLE = Scenario(q0=(1.0, 0.0, 0.0, 0.0), references=((0.0, (0.3, -0.2, -0.4)),), duration=6.0)


@pytest.mark.parametrize("controller", ["ft", "pd"])
def test_ideal_equals_clipped_when_no_rotor_saturates(controller):
    """Positions to 1e-12 m (both controllers), and every state and rotor speed to 1e-12 for
    PD.  Not bit for bit: in the clipped loop CasADi simplifies the plant's
    sqrt(w^2)^2 to w^2 symbolically, the ideal rotor's ``b w abs(w)`` is rounded once
    (1e-17 rad/s in Omega after one sample).  The finite-time law's slope near e_v = 0
    amplifies that: at t = 0.63 s the FT rotor speeds differ by 1e-3 rad/s while the
    positions agree to 7e-15 m (the SIL's phenomenon, issue 11 section 3)."""
    clipped = simulate(controller=controller, params=Params(scenario=GENTLE))
    ideal = simulate(controller=controller, params=with_readings(Params(scenario=GENTLE), "ideal"))
    # the scenario is gentle: the clipped run never touches a limit
    assert clipped.n_clipped.max() == 0 and 0 < clipped.w.min() and clipped.w.max() < V0.omega_max
    assert ideal.meta["rotor_limits"] == "ideal" and clipped.meta["rotor_limits"] == "clipped"
    assert np.array_equal(clipped.w[0], ideal.w[0]) and np.array_equal(clipped.aux[0], ideal.aux[0])
    assert np.abs(clipped.p - ideal.p).max() <= 1e-12
    if controller == "pd":
        for a, b in ((clipped.v, ideal.v), (clipped.q, ideal.q), (clipped.omega, ideal.omega)):
            assert np.abs(a - b).max() <= 1e-12
        assert np.abs(clipped.w - ideal.w).max() <= 1e-12 * V0.omega_max
    else:
        assert np.abs(clipped.q - ideal.q).max() <= 1e-9
        assert np.abs(clipped.w - ideal.w).max() <= 1e-2


def test_ideal_controller_uses_the_mixer_as_is_with_signed_speeds():
    """A state that asks for a reversed rotor: w = sign(w^2) sqrt(|w^2|) of the numpy
    inverse of (10) from the commanded T_d and torque, the produced T, tau = M (w|w|)."""
    params = with_readings(None, "ideal")
    ctrl = Controller("ft", omega_d="zero", params=params)
    clip = Controller("ft", omega_d="zero")
    state = np.array([0, 0, 0, 0, 0, 0, 0.8, 0.5, -0.3, 0.1, 20.0, -15.0, 10.0])
    state[6:10] /= np.linalg.norm(state[6:10])
    ref = np.array([0.0, 0.0, 0.5])
    w = ctrl.step(state, ref)
    wc = clip.step(state, ref)
    a = ctrl.aux
    M = mixer_matrix(V0.b, V0.kappa, V0.d)
    w_sq = np.linalg.solve(M, np.concatenate([[a[aux_index("T_d")]],
                                              a[aux_index("tau1_cmd"):aux_index("tau3_cmd") + 1]]))
    assert w_sq.min() < 0, "the state was chosen to ask for a reversed rotor"
    np.testing.assert_allclose(w, np.sign(w_sq) * np.sqrt(np.abs(w_sq)), rtol=1e-12)
    produced = a[aux_index("T"):aux_index("tau3") + 1]
    np.testing.assert_allclose(produced, M @ (w * np.abs(w)), rtol=1e-9, atol=1e-12)
    assert a[aux_index("n_clipped")] == 0
    # the clipped controller on the same state: sqrt of w^2 clipped to [0, omega_max^2]
    np.testing.assert_allclose(wc, np.sqrt(np.clip(w_sq, 0, V0.omega_max ** 2)), rtol=1e-12)
    assert clip.aux[aux_index("n_clipped")] == np.sum(w_sq < 0) + np.sum(w_sq > V0.omega_max ** 2)


@pytest.mark.slow
def test_ideal_closed_loop_matches_the_numpy_oracle_through_rotor_reversals():
    """Section 4, filter mode, FT, to 20.5 s (the rotors reverse just after the t = 20 s
    reference step, down to -325 rad/s): the compiled ideal loop against the numpy
    reference with signed rotor speeds and thrust b w|w|."""
    sc = Scenario()
    n = 20500
    xs, ws = Reference(omega_d="filter", wn=15.0, rotors="ideal").simulate(
        sc.initial_state(), lambda t: sc.reference_at(t)[0], n)
    tr = simulate(duration=n * ControllerConfig().h, params=with_readings(None, "ideal"))
    assert ws.min() < -300 and tr.w.min() < -300       # rotors reversed, far past zero
    assert np.abs(xs[:, 0:3] - tr.p).max() < 1e-8
    assert np.abs(xs[:, 6:10] - tr.q).max() < 1e-7
    step = slice(20000, 20100)                           # the reversal, t = 20.0-20.1 s
    assert np.abs(ws[step] - tr.w[step]).max() < 1e-4


def _qd(aux):
    return aux[aux_index("qd0"):aux_index("qd3") + 1]


def test_backward_start_conventions_differ_only_in_the_first_samples_dOmega_d():
    """The same sequence of states through both: Omega_d identical everywhere, dOmega_d
    identical from sample 2 on; at sample 1 'hold' gives 0 and 'zero_prev' Omega_d,1 / h,
    with Omega_d,1 = (2/h) vec(conj(q_d,0) (x) q_d,1) computed here by numpy."""
    states = simulate(duration=0.01, omega_d="backward")
    h = ControllerConfig().h
    out = {}
    for start in ("hold", "zero_prev"):
        ctrl = Controller("ft", omega_d="backward", params=with_readings(None, backward_start=start))
        rows = []
        for k in range(8):
            ctrl.step(np.concatenate([states.p[k], states.v[k], states.q[k], states.omega[k]]),
                      states.ref[k])
            rows.append(ctrl.aux.copy())
        out[start] = np.array(rows)
    hold, zp = out["hold"], out["zero_prev"]
    W, dW = slice(aux_index("Wd1"), aux_index("Wd3") + 1), slice(aux_index("dWd1"), aux_index("dWd3") + 1)
    assert np.array_equal(hold[:, W], zp[:, W])
    q0, q1 = _qd(hold[0]), _qd(hold[1])
    dq = qmul(q0 * np.array([1, -1, -1, -1]), q1)
    omega_1 = (2 / h) * np.sign(dq[0]) * dq[1:]
    np.testing.assert_allclose(hold[1, W], omega_1, rtol=1e-9, atol=1e-12)
    assert np.all(hold[0, W] == 0) and np.all(hold[0, dW] == 0) and np.all(zp[0, dW] == 0)
    assert np.all(hold[1, dW] == 0)
    np.testing.assert_allclose(zp[1, dW], omega_1 / h, rtol=1e-9)
    assert np.array_equal(hold[2:, dW], zp[2:, dW])
    np.testing.assert_allclose(hold[2, dW], (hold[2, W] - hold[1, W]) / h, rtol=1e-12)
    tau = slice(aux_index("tau1_cmd"), aux_index("tau3_cmd") + 1)
    assert not np.array_equal(hold[1, tau], zp[1, tau])
    assert np.array_equal(hold[2:, tau], zp[2:, tau]) and np.array_equal(hold[0, tau], zp[0, tau])


def test_backward_start_in_the_closed_loop_first_samples():
    """Flown: x_0, x_1 equal (the command of sample 0 is the same), dOmega_d,1 as above;
    the default is 'hold', and it is what the numpy reference does."""
    runs = {s: simulate(omega_d="backward", duration=0.01,
                        params=with_readings(None, backward_start=s)) for s in ("hold", "zero_prev")}
    default = simulate(omega_d="backward", duration=0.01)
    assert np.array_equal(default.p, runs["hold"].p) and np.array_equal(default.aux, runs["hold"].aux)
    f = {s: first_samples(tr, 3) for s, tr in runs.items()}
    h = ControllerConfig().h
    assert np.array_equal(runs["hold"].p[:2], runs["zero_prev"].p[:2])
    assert f["hold"]["dOmega_d"][1] == [0.0, 0.0, 0.0]
    np.testing.assert_allclose(f["zero_prev"]["dOmega_d"][1], np.array(f["zero_prev"]["Omega_d"][1]) / h,
                               rtol=1e-12)
    sc = Scenario()
    xs, ws = Reference(omega_d="backward", wn=15.0).simulate(
        sc.initial_state(), lambda t: sc.reference_at(t)[0], 10)
    assert np.abs(xs[:, 0:3] - runs["hold"].p).max() < 1e-12
    assert np.abs(ws - runs["hold"].w).max() < 1e-6


def test_the_c_export_rejects_both_readings(tmp_path):
    from codegen.export import ExportError, export_c
    with pytest.raises(ExportError, match=r"params.vehicle.rotor_limits = 'ideal' is not exported"):
        export_c(tmp_path / "a", params=with_readings(None, "ideal"), vectors=False)
    with pytest.raises(ExportError, match=r"params.config.backward_start = 'zero_prev' is not exported"):
        export_c(tmp_path / "b", omega_d="backward", params=with_readings(None, backward_start="zero_prev"),
                 vectors=False)
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_readings_command_writes_what_it_prints(tmp_path):
    out = tmp_path / "r.json"
    res = subprocess.run([sys.executable, "-m", "quadsym.readings", "--controllers", "pd",
                          "--modes", "filter", "--out", str(out)], capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 0, res.stderr
    data = json.loads(out.read_text())
    ideal = data["ideal_actuators"]["filter"]["pd"]
    tr = simulate(controller="pd", params=with_readings(None, "ideal"))
    assert ideal["ideal"]["rotors"]["w_min"] == float(tr.w.min()) < 0
    assert ideal["clipped"]["rotors"]["clipped_samples"] == int(np.count_nonzero(simulate(controller="pd").n_clipped))
    assert "| filter | pd | ideal |" in res.stdout and "| pd | zero_prev |" in res.stdout
    assert data["backward_start"]["pd"]["hold"]["first"]["dOmega_d"][1] == [0.0, 0.0, 0.0]


def test_prebuild_compiles_one_horizon_per_reading_in_a_fresh_cache(tmp_path):
    """Through a real process with its own cache: the four combinations of the two options
    are four builds (none shares another's compiled code), and a second prebuild, like
    simulate(), finds them all."""
    code = (
        "from quadsym.simulation import prebuild, simulate\n"
        "from quadsym.readings import with_readings\n"
        "runs = [dict(omega_d='backward', duration=0.01, params=with_readings(None, r, s))\n"
        "        for r in ('clipped', 'ideal') for s in ('hold', 'zero_prev')]\n"
        "print(prebuild(runs, workers=1), prebuild(runs, workers=1))\n"
        "print(simulate(**runs[3]).meta['rotor_limits'], simulate(**runs[3]).meta['backward_start'])\n")
    env = {**os.environ, "QUADSYM_CACHE": str(tmp_path / "cache")}
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         timeout=600)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["4", "0", "ideal", "zero_prev"]
