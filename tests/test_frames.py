"""The airframes: the "+" frame of (10) and the "x" frame, against a hand-derived mixer.

The oracle below writes each rotor down by where it is and how it spins (body frame x
forward, y right, z down; lift b w^2 along -z; a rotor spinning counter-clockwise seen
from above pushes the body with +kappa w^2 about z) and sums r x F by hand; it does not
use quadsym.model.
"""
import casadi as ca
import numpy as np
import pytest

from quadsym import Params, Vehicle
from quadsym.model import mixer, mixer_inverse, mixer_matrix
from quadsym.params import FRAME_ARM, FRAMES, ParameterError
from quadsym.theta import CONTROLLER_THETA_NAMES, PLANT_THETA_NAMES, controller_theta, plant_theta

b, kappa, d = 2.9e-5, 1.1e-6, 0.225
a = d / np.sqrt(2)

#: quadsym's rotors 1-4 on each frame: (x, y) in m and spin (+1 CCW, -1 CW from above).
HAND = {
    "plus": [((d, 0), +1), ((0, -d), -1), ((-d, 0), +1), ((0, d), -1)],   # front, left, back, right
    "x": [((a, a), +1), ((a, -a), -1), ((-a, -a), +1), ((-a, a), -1)],    # FR, FL, BL, BR
}


def hand_mixer(frame):
    """[T, tau1, tau2, tau3] per unit w_i^2, column i from rotor i's r x F and its drag."""
    cols = []
    for (x, y), spin in HAND[frame]:
        r, F = np.array([x, y, 0.0]), np.array([0.0, 0.0, -b])
        tau = np.cross(r, F) + np.array([0.0, 0.0, spin * kappa])
        cols.append([b, *tau])
    return np.array(cols).T


def _num(expr):
    return np.array(ca.DM(expr), dtype=float)


@pytest.mark.parametrize("frame", FRAMES)
def test_mixer_matrix_is_the_hand_derived_one(frame):
    M = _num(mixer_matrix(b, kappa, d, FRAME_ARM[frame]))
    np.testing.assert_allclose(M, hand_mixer(frame), rtol=1e-15, atol=1e-22)


def test_x_mixer_by_name():
    """The X frame's rows as a flight stack writes them: roll = a b (-w1 + w2 + w3 - w4)."""
    M = _num(mixer_matrix(b, kappa, d, FRAME_ARM["x"]))
    np.testing.assert_allclose(M[1] / (a * b), [-1, 1, 1, -1], rtol=1e-15)
    np.testing.assert_allclose(M[2] / (a * b), [1, 1, -1, -1], rtol=1e-15)
    np.testing.assert_allclose(M[3] / kappa, [1, -1, 1, -1], rtol=0)


@pytest.mark.parametrize("frame", FRAMES)
def test_the_run_time_arm_gives_the_same_mixer_and_inverse(frame):
    """The compiled loop takes the arm from theta (symbols): same numbers as the constant."""
    cs = ca.SX.sym("cs", 2)
    w = ca.SX.sym("w", 4)
    T, tau = ca.SX.sym("T"), ca.SX.sym("tau", 3)
    f = ca.Function("f", [cs, w, T, tau], [mixer(w, b, kappa, d, (cs[0], cs[1])),
                                           mixer_inverse(T, tau, b, kappa, d, (cs[0], cs[1]))])
    g = ca.Function("g", [w, T, tau], [mixer(w, b, kappa, d, FRAME_ARM[frame]),
                                       mixer_inverse(T, tau, b, kappa, d, FRAME_ARM[frame])])
    rng = np.random.default_rng(1)
    for _ in range(50):
        wv, Tv, tv = rng.uniform(0, 400 ** 2, 4), rng.uniform(0, 10), rng.normal(0, 0.2, 3)
        got = [_num(e).ravel() for e in f(FRAME_ARM[frame], wv, Tv, tv)]
        ref = [_num(e).ravel() for e in g(wv, Tv, tv)]
        if frame == "plus":   # the + frame is bit for bit the structural (10)
            assert all(np.array_equal(x, y) for x, y in zip(got, ref))
        else:
            for x, y in zip(got, ref):
                np.testing.assert_allclose(x, y, rtol=1e-14, atol=1e-12)


@pytest.mark.parametrize("frame", FRAMES)
def test_mixer_inverse_inverts_the_hand_mixer(frame):
    rng = np.random.default_rng(2)
    for _ in range(20):
        T, tau = rng.uniform(1, 10), rng.normal(0, 0.3, 3)
        w_sq = _num(mixer_inverse(T, ca.DM(tau), b, kappa, d, FRAME_ARM[frame])).ravel()
        np.testing.assert_allclose(hand_mixer(frame) @ w_sq, [T, *tau], rtol=1e-12, atol=1e-14)


def test_rotor_table_names_each_rotor():
    rows = Vehicle(frame="x", d=0.25).rotor_table()
    assert [(r["index"], r["position"], r["spin"]) for r in rows] == [
        (1, "front right", "CCW"), (2, "front left", "CW"), (3, "back left", "CCW"),
        (4, "back right", "CW")]
    np.testing.assert_allclose([np.hypot(r["x"], r["y"]) for r in rows], 0.25, rtol=1e-15)
    plus = Vehicle().rotor_table()
    assert [r["position"] for r in plus] == ["front", "left", "back", "right"]
    for (xy, spin), r in zip(HAND["plus"], plus):
        np.testing.assert_allclose((r["x"], r["y"]), xy, atol=1e-17)
        assert r["spin"] == ("CCW" if spin > 0 else "CW")


def test_frame_and_motor_tau_are_validated():
    with pytest.raises(ParameterError, match=r"^Vehicle.frame = 'h' must be one of \('plus', 'x'\)"):
        Vehicle(frame="h")
    with pytest.raises(ParameterError, match=r"^Vehicle.motor_tau = -0.01 s must be >= 0"):
        Vehicle(motor_tau=-0.01)


def test_theta_carries_the_arm():
    v = Vehicle(frame="x")
    p = Params(vehicle=v)
    thc = controller_theta(v, p.gains, p.config)
    thp = plant_theta(v, p.scenario)
    for th, names in ((thc, CONTROLLER_THETA_NAMES), (thp, PLANT_THETA_NAMES)):
        assert th[names.index("arm_cos")] == th[names.index("arm_sin")] == np.sqrt(0.5)
    thc0 = controller_theta(Vehicle(), p.gains, p.config)
    assert (thc0[CONTROLLER_THETA_NAMES.index("arm_cos")], thc0[CONTROLLER_THETA_NAMES.index("arm_sin")]) == (1.0, 0.0)


@pytest.mark.parametrize("controller", ["ft", "pd"])
def test_an_x_frame_flies_section_4(controller):
    """The X-frame vehicle flies the manoeuvre to the set-point with the rotors clipped."""
    from quadsym import simulate
    from dataclasses import replace
    p = Params()
    p = replace(p, vehicle=Vehicle(frame="x"))
    res = simulate(controller, params=p, duration=12.0)
    assert np.all(np.isfinite(res.p))
    np.testing.assert_allclose(res.p[-1], [2.0, 2.0, -3.0], atol=0.01)
    # the hover command is the same speed on all four rotors
    np.testing.assert_allclose(res.w[-1], Vehicle().hover_rotor_speed, rtol=2e-3)
