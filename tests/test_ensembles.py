"""Ensembles of one-ulp perturbed runs (quadsym.ensembles) against independent checks:
the perturbation read off the floats' bit patterns, order statistics computed by hand,
divergences recomputed from directly flown members."""
import json
import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from quadsym import Params, Scenario
from quadsym.ensembles import CHAOS_DIVERGENCE_M, COMPONENTS, ensemble, perturbations, spread
from quadsym.params import ParameterError
from quadsym.readings import headline_times
from quadsym.simulation import simulate


def _ulps(a, b):
    """Signed distance in ulps from a to b for floats of one sign (bit patterns)."""
    ia, ib = np.float64(a).view(np.int64), np.float64(b).view(np.int64)
    d = int(ib) - int(ia)
    return d if a >= 0 else -d


def test_each_perturbation_is_exactly_one_ulp_per_component_and_seeded():
    sc = replace(Scenario(), p0=(0.0, 0.5, -1.25))
    members = perturbations(sc, 30, seed=3)
    base = [*sc.p0, *sc.q0]
    patterns = set()
    for pattern, s in members:
        vec = [*s.p0, *s.q0]
        assert list(s.initial_state()[[0, 1, 2, 6, 7, 8, 9]]) == vec
        steps = [_ulps(a, b) for a, b in zip(base, vec)]
        assert steps == list(pattern) and any(steps) and set(steps) <= {-1, 0, 1}
        assert steps[0] == 0                          # p0.x = 0 is never perturbed
        patterns.add(pattern)
    assert len(patterns) == 30                        # distinct members
    assert [p for p, _ in perturbations(sc, 30, seed=3)] == [p for p, _ in members]
    assert [p for p, _ in perturbations(sc, 30, seed=4)] != [p for p, _ in members]
    assert len(COMPONENTS) == 7


def test_perturbations_reject_bad_arguments_and_too_many_members():
    with pytest.raises(ParameterError, match=r"n = 0 must be an integer >= 1"):
        perturbations(Scenario(), 0)
    with pytest.raises(ParameterError, match=r"seed = -1 must be an integer >= 0"):
        perturbations(Scenario(), 2, seed=-1)
    with pytest.raises(ParameterError, match=r"n = 81 one-ulp perturbations were asked for; only"):
        perturbations(Scenario(), 81)     # at most 3^4 - 1 patterns of q0 alone


def _order_stat(sorted_t, q):
    """numpy's 'inverted_cdf' percentile, by its definition: the smallest x with
    F(x) >= q/100, i.e. the ceil(n q / 100)-th smallest."""
    k = max(1, math.ceil(len(sorted_t) * q / 100))
    return sorted_t[k - 1]


@pytest.mark.parametrize("times", [[3.0, 1.0, math.inf, 2.0, 5.0], [4.0, 4.0, 4.0],
                                   [math.inf, math.inf, 1.0, 2.0], [math.inf] * 4,
                                   [0.5, 0.25, 0.125, 1.0, 2.0, 3.0, 7.0, 9.0]])
def test_spread_is_the_order_statistics_computed_by_hand(times):
    s = spread(times)
    t = sorted(times)
    n = len(t)
    med = t[n // 2] if n % 2 else (t[n // 2 - 1] + t[n // 2]) / 2
    assert s["median"] == med and s["min"] == t[0] and s["max"] == t[-1]
    assert s["q25"] == _order_stat(t, 25) and s["q75"] == _order_stat(t, 75)
    assert s["iqr"] == (s["q75"] - s["q25"] if s["q75"] < math.inf else math.inf)
    assert s["fraction_settled"] == sum(x < math.inf for x in times) / n
    assert not any(isinstance(v, float) and math.isnan(v) for v in s.values())


def test_spread_rejects_nan_and_empty():
    with pytest.raises(ParameterError, match="without NaN"):
        spread([1.0, float("nan")])
    with pytest.raises(ParameterError, match="non-empty"):
        spread([])


def test_a_contracting_mode_is_one_number_and_not_chaotic():
    """PD, filter mode: every member settles at the nominal times; the divergence stays at
    rounding level, far below the threshold; statistics are those of the members' times;
    a member flown directly has the reported times and divergence."""
    r = ensemble("pd", "filter", n=4, seed=0)
    assert not r["chaotic"] and r["failed"] == 0
    assert r["divergence_m"]["max"] < 1e-12 < CHAOS_DIVERGENCE_M
    T = np.array([m["times"] for m in r["members"]])
    for seg in range(2):
        for ax in range(3):
            assert r["stats"][seg][ax] == spread(T[:, seg, ax])
            assert r["stats"][seg][ax]["min"] == r["stats"][seg][ax]["max"] == r["nominal"][seg][ax]
    nominal = simulate(controller="pd", omega_d="filter")
    pattern, sc = perturbations(Scenario(), 4, seed=0)[2]
    member = simulate(controller="pd", omega_d="filter", params=Params(scenario=sc))
    m = r["members"][2]
    assert tuple(m["pattern"]) == pattern
    assert m["divergence_m"] == float(np.abs(member.p - nominal.p).max())
    assert m["times"] == headline_times(member)
    delta = max(abs(a - b) for a, b in zip(sc.q0, Scenario().q0))
    assert m["initial_offset"] == delta and 1e-17 < delta < 2.3e-16
    assert m["growth"] == m["divergence_m"] / delta


def test_backward_pd_is_flagged_chaotic():
    """The README's backward-mode PD row: one-ulp neighbours end metres apart."""
    r = ensemble("pd", "backward", n=4, seed=0)
    assert r["chaotic"] and r["divergence_m"]["max"] > 1.0
    assert r["growth"]["max"] > 1e15


def test_ensembles_command_writes_json_with_not_settled_as_null(tmp_path):
    out = tmp_path / "e.json"
    res = subprocess.run([sys.executable, "-m", "quadsym.ensembles", "-n", "3", "--modes", "zero",
                          "--controllers", "pd", "--rotors", "clipped", "--out", str(out)],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    data = json.loads(out.read_text())
    assert [(d["controller"], d["omega_d"], d["rotor_limits"]) for d in data] == [("pd", "zero", "clipped")]
    s = data[0]["stats"][0][0]       # zero mode, PD, x: does not settle within 1 mm
    assert s["fraction_settled"] == 0.0 and s["median"] is None
    assert "| clipped | zero |  | pd | n.s. [n.s.-n.s.] 0%" in res.stdout
