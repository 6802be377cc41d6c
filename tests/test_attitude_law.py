"""ControllerConfig.attitude_law: the paper's (29) + (32) and the sign-invariant hybrid law.

Oracles: a plain-numpy path lifting + hysteresis (written from Mayhew, Sanfelice & Teel,
not from quadsym.attitude_law), the paper's law itself fed the representative the hybrid
law must pick, bitwise identity of flights under every flip pattern, the simulator, and
measured failure counts of the paper's law under flips (issue 13).
"""
import subprocess
import sys

import numpy as np
import pytest

from numpy_reference import qmul
from quadsym import Controller, ControllerConfig, ParameterError, Params, Scenario, simulate
from quadsym import layout

from quadsym_analysis import attitude_law_flips as af

ZQ = slice(layout.MEM_NAMES.index("zq0"), layout.MEM_NAMES.index("zq3") + 1)
E = slice(layout.aux_index("e0"), layout.aux_index("e3") + 1)
QT = slice(layout.aux_index("qt0"), layout.aux_index("qt3") + 1)


def conj(q):
    return np.r_[q[0], -q[1:]]


class NumpyHybrid:
    """The hybrid law's error, from the papers: lift to the sign nearest the last sample,
    then a hysteretic sign h with flow set h e0 >= -delta (first sample: h = sign(e0))."""

    def __init__(self, delta):
        self.delta, self.q_prev, self.h = delta, None, None

    def error(self, q_track, q_meas):
        q = q_meas / np.linalg.norm(q_meas)
        if self.q_prev is not None and self.q_prev @ q < 0:
            q = -q                                   # path lifting: continuous in time
        e = qmul(conj(q_track), q)                   # (29) of the lifted quaternion
        if self.h is None:
            self.h = -1.0 if e[0] < 0 else 1.0
        elif self.h * e[0] < -self.delta:
            self.h = -self.h                         # jump
        self.q_prev = q
        return self.h * e, self.h * q


def _flight_states(n, rng, flips):
    """A slowly turning attitude (0.8 rad/s about a random axis, from a random start) with
    position/velocity near the set-point; the measured quaternion's sign flips per ``flips``."""
    axis = rng.standard_normal(3)
    axis /= np.linalg.norm(axis)
    q0 = rng.standard_normal(4)
    q0 /= np.linalg.norm(q0)
    xs = []
    for k in range(n):
        a = 0.8 * k * 0.04                           # 0.8 rad/s, 40 ms a sample
        q = qmul(q0, np.r_[np.cos(a / 2), np.sin(a / 2) * axis])
        s = flips[k]
        xs.append(np.r_[rng.normal(0, 0.1, 6), s * q, rng.normal(0, 0.5, 3)])
    return xs


@pytest.mark.parametrize("law,field,value,rule", [
    ("attitude_law", "attitude_law", "unwound", "must be one of ('paper', 'hybrid')"),
    ("hysteresis_band", "hysteresis_band", 0.0, "must be in (0, 1)"),
    ("hysteresis_band", "hysteresis_band", 1.0, "must be in (0, 1)"),
    ("hysteresis_band", "hysteresis_band", -0.2, "must be in (0, 1)"),
    ("hysteresis_band", "hysteresis_band", float("nan"), "must be finite"),
])
def test_bad_law_or_band_is_rejected_naming_field_value_rule(law, field, value, rule):
    with pytest.raises(ParameterError) as exc:
        ControllerConfig(**{field: value})
    msg = str(exc.value)
    assert f"ControllerConfig.{field} = {value!r}" in msg and rule in msg


@pytest.mark.parametrize("kwargs,msg", [
    (dict(attitude_law="unwound"), "attitude_law = 'unwound' must be one of ('paper', 'hybrid')"),
    (dict(attitude_law="hybrid", hysteresis_band=1.5), "hysteresis_band = 1.5 must be in (0, 1)"),
])
def test_the_builder_rejects_a_bad_law_or_band(kwargs, msg):
    from quadsym.controller import controller_function
    from quadsym.params import Gains
    with pytest.raises(ParameterError) as exc:
        from quadsym.structure import LoopStructure
        controller_function(LoopStructure(Gains().exponents(), "filter", 1e-4, **kwargs))
    assert msg in str(exc.value)


def test_paper_is_the_default_and_leaves_the_hybrid_memory_zero():
    assert ControllerConfig().attitude_law == "paper"
    c = Controller("ft")
    rng = np.random.default_rng(1)
    for x in _flight_states(30, rng, rng.choice([-1.0, 1.0], 30)):
        c.step(x, [0.0, 0.0, 0.0])
        q = x[layout.Q] / np.linalg.norm(x[layout.Q])
        np.testing.assert_allclose(c.aux[E], qmul(conj(c.aux[QT]), q), atol=1e-14)   # (29)
        assert np.all(c.mem[ZQ] == 0.0)


@pytest.mark.parametrize("controller", ["ft", "pd"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_hybrid_error_equals_the_numpy_oracle_under_random_flips(controller, seed):
    rng = np.random.default_rng(seed)
    delta = 0.1
    c = Controller(controller, params=Params(config=ControllerConfig(attitude_law="hybrid",
                                                                     hysteresis_band=delta)))
    oracle = NumpyHybrid(delta)
    n = 400
    jumps = 0
    for x in _flight_states(n, rng, rng.choice([-1.0, 1.0], n)):
        h_before = oracle.h
        c.step(x, [0.0, 0.0, 0.0])
        e, zeta = oracle.error(c.aux[QT], x[layout.Q])
        jumps += h_before is not None and oracle.h != h_before
        np.testing.assert_allclose(c.aux[E], e, atol=1e-14)
        np.testing.assert_allclose(c.mem[ZQ], zeta, atol=1e-14)
    assert jumps >= 2          # the turning attitude crossed the band both ways


def test_hysteresis_switches_only_past_the_band():
    """Rotating about x through half a turn from the identity (q_d = identity at hover):
    h stays +1 while e0 >= -delta and jumps at the first sample with e0 < -delta."""
    delta = 0.3
    c = Controller("pd", omega_d="zero", params=Params(config=ControllerConfig(
        attitude_law="hybrid", hysteresis_band=delta)))
    angles = np.linspace(0.0, 2 * np.pi, 721)
    e0_lifted, used = [], []
    for a in angles:
        x = np.r_[np.zeros(6), np.cos(a / 2), np.sin(a / 2), 0, 0, np.zeros(3)]
        c.step(x, [0.0, 0.0, 0.0])
        qd = c.aux[QT]
        e0_lifted.append(qmul(conj(qd), x[layout.Q])[0])
        used.append(c.aux[E][0])
    e0_lifted, used = np.array(e0_lifted), np.array(used)
    k = int(np.argmax(e0_lifted < -delta))           # the measured path needs no lifting
    assert 0 < k < angles.size - 1
    np.testing.assert_allclose(used[:k], e0_lifted[:k], atol=1e-14)
    np.testing.assert_allclose(used[k:], -e0_lifted[k:], atol=1e-14)
    assert used[k - 1] >= -delta and used.min() >= -delta
    # the band: at a half turn (e0 = 0) the law still pushes back the way it came
    assert abs(angles[k] - 2 * np.arccos(-delta)) <= angles[1] - angles[0] + 1e-12


def test_hybrid_torque_is_the_paper_law_at_the_chosen_representative():
    """w(hybrid, measured +-q) == w(paper, zeta): the hybrid law changes only which of q, -q
    (29) is given; the flips do not change the rotor speeds at all."""
    rng = np.random.default_rng(7)
    hyb = Controller("ft", params=Params(config=ControllerConfig(attitude_law="hybrid")))
    pap = Controller("ft")
    clean = Controller("ft", params=Params(config=ControllerConfig(attitude_law="hybrid")))
    n = 200
    flips = rng.choice([-1.0, 1.0], n)
    for x, s in zip(_flight_states(n, np.random.default_rng(3), np.ones(n)), flips):
        xm = x.copy()
        xm[layout.Q] *= s
        w_h = hyb.step(xm, [0.0, 0.0, 0.0])
        xz = x.copy()
        xz[layout.Q] = hyb.mem[ZQ]
        w_p = pap.step(xz, [0.0, 0.0, 0.0])
        np.testing.assert_allclose(w_h, w_p, rtol=0, atol=1e-9)   # 2.5e-12 of omega_max
        np.testing.assert_array_equal(w_h, clean.step(x, [0.0, 0.0, 0.0]))


@pytest.fixture(scope="module")
def table():
    return {(r["controller"], r["law"], r["pattern"]): r for r in af.campaign()}


@pytest.mark.slow
def test_hybrid_law_converges_from_every_attitude_under_every_flip_pattern(table):
    labels, _ = af.initial_attitudes()
    assert len(labels) == 25 and sum("180" in lab for lab in labels) == 4   # inverted, half-yaw
    for c in ("ft", "pd"):
        for pat in af.PATTERNS:
            r = table[(c, "hybrid", pat)]
            assert r["converged"] == 25 and r["lost"] == 0, (c, pat, r["failed"])


def test_paper_law_failures_under_flips_are_the_measured_counts(table):
    """Measured (docs/attitude_law.md): (converged, lost > 50 m) out of 25 flights."""
    measured = {
        ("ft", "none"): (24, 0), ("ft", "alternate"): (0, 18), ("ft", "resets"): (1, 5),
        ("ft", "random"): (2, 20), ("ft", "canonical"): (25, 0),
        ("pd", "none"): (23, 0), ("pd", "alternate"): (0, 19), ("pd", "resets"): (8, 6),
        ("pd", "random"): (0, 19), ("pd", "canonical"): (25, 0),
    }
    got = {(c, p): (table[(c, "paper", p)]["converged"], table[(c, "paper", p)]["lost"])
           for c, p in measured}
    assert got == measured


@pytest.mark.parametrize("controller", ["ft", "pd"])
def test_hybrid_flights_are_bitwise_identical_under_every_pattern(controller):
    """Negation is exact in floating point, so the lifted quaternion -- and all that
    follows -- is the same number whatever sign the estimator hands out."""
    _, qs = af.initial_attitudes()
    n = int(af.DURATION * af.RATE_HZ)
    F = af.flip_horizon(controller, "hybrid")
    p = Params(config=ControllerConfig(attitude_law="hybrid"))
    from quadsym.theta import controller_theta, plant_theta
    thc = controller_theta(p.vehicle, p.gains_for(controller), p.config)
    thp = plant_theta(p.vehicle, p.scenario)
    t = np.arange(n) / af.RATE_HZ
    for i in (4, 16, 24):   # 180 deg about x, yaw 180 deg, a random attitude
        x0 = np.r_[np.zeros(6), qs[i], np.zeros(3)]
        ys = []
        for pat in af.PATTERNS:
            s, canon = af.flip_signs(pat, n, np.random.default_rng(i))
            ys.append(F(x0, t, s, np.zeros(3), canon, thc, thp))
        for y in ys[1:]:
            np.testing.assert_array_equal(y, ys[0])


def test_flip_harness_agrees_with_the_simulator():
    """The harness with no flips flies what simulate() flies (same builder, plant, rate)."""
    _, qs = af.initial_attitudes()
    for law in ("paper", "hybrid"):
        res = af.fly("ft", law, qs[9], "none")                 # 180 deg about y
        p = Params(config=ControllerConfig(attitude_law=law),
                   scenario=Scenario(q0=tuple(qs[9]), references=((0.0, (0.0, 0.0, 0.0)),)))
        tr = simulate("ft", duration=af.DURATION, params=p)
        d = np.linalg.norm(tr.p, axis=1)
        assert res["max_distance_m"] == pytest.approx(d.max(), rel=1e-9)
        assert res["final_distance_m"] == pytest.approx(d[-1], rel=1e-6, abs=1e-12)


def test_hybrid_equals_paper_on_the_section4_scenario():
    """Where e0 stays above -delta the two laws are the same numbers (section 4, e0(0) > 0)."""
    a = simulate("ft", duration=5.0)
    b = simulate("ft", duration=5.0, params=Params(config=ControllerConfig(attitude_law="hybrid")))
    assert b.meta["attitude_law"] == "hybrid" and a.meta["attitude_law"] == "paper"
    np.testing.assert_allclose(b.p, a.p, rtol=0, atol=1e-12)
    assert np.all(b.aux_column("e0") > -0.1)


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "quadsym.cli", *args], capture_output=True, text=True)


def test_cli_simulate_attitude_law(tmp_path):
    out = tmp_path / "h.csv"
    res = _cli("simulate", "--attitude-law", "hybrid", "--duration", "2", "--out", str(out))
    assert res.returncode == 0, res.stderr
    tab = np.loadtxt(out, delimiter=",", skiprows=1)
    ref = simulate("ft", duration=2.0, params=Params(config=ControllerConfig(attitude_law="hybrid")))
    np.testing.assert_allclose(tab[:, 1:4], ref.p, rtol=1e-8, atol=1e-8)
    bad = _cli("simulate", "--attitude-law", "unwound", "--out", str(tmp_path / "x.csv"))
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1
    assert "--attitude-law" in bad.stderr and "'unwound'" in bad.stderr



def test_flip_key_does_not_depend_on_how_the_module_was_run(monkeypatch):
    """Run as ``python -m quadsym_analysis.attitude_law_flips`` the module's ``__name__`` is
    ``"__main__"``; the build key still names the installed module, so the command loads
    the loop the tests built instead of making a second one."""
    key = af.flip_key("ft", "hybrid", 0.1)
    monkeypatch.setattr(af, "__name__", "__main__")
    assert af.flip_key("ft", "hybrid", 0.1) == key
