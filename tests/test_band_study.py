"""Table 1 against the settling definition (quadsym.band_study), on closed-form signals."""
from types import SimpleNamespace

import numpy as np
import pytest

from quadsym import band_study as bs


def _decay(rate, steps=(2.0, 2.0, -3.0), T=20.0, h=1e-3):
    """p_i(t) = d_i (1 - exp(-rate_i t)): |e_i| = |d_i| exp(-rate_i t), settling at
    ln(|d_i| / b) / rate_i for an absolute band b (closed form)."""
    t = np.arange(int(T / h)) * h
    d = np.array(steps)
    rate = np.broadcast_to(np.asarray(rate, float), (3,))
    p = d * (1 - np.exp(-np.outer(t, rate)))
    return SimpleNamespace(t=t, p=p, ref=np.tile(d, (t.size, 1)))


def test_absolute_and_relative_bands_match_the_closed_form():
    runs = {("ft", "filter"): _decay([2.0, 1.5, 1.0]), ("pd", "filter"): _decay(1.0)}
    res = bs.study(runs)
    d = np.array([2.0, 2.0, 3.0])
    for k, b in enumerate(bs.ABSOLUTE_BANDS_M):
        want = np.log(d / b) / np.array([2.0, 1.5, 1.0])
        got = np.array(res["absolute"]["times"]["filter"]["ft"][k])
        assert np.all(np.abs(got - want) <= 1.5e-3)       # one sample
    for k, b in enumerate(bs.RELATIVE_BANDS):
        want = np.log(1 / b) / 1.0                       # relative: independent of the step
        got = np.array(res["relative"]["times"]["filter"]["pd"][k])
        assert np.all(np.abs(got - want) <= 1.5e-3)


def test_headline_reports_the_paper_and_who_wins():
    runs = {("ft", "m"): _decay(2.0), ("pd", "m"): _decay(1.0)}
    h = bs.headline(runs, "m")
    d = np.array([2.0, 2.0, 3.0])
    assert np.allclose(h["ft"], np.log(d / 1e-3) / 2.0, atol=1.5e-3)
    assert np.allclose(h["pd"], np.log(d / 1e-3), atol=1.5e-3)
    assert h["ft_beats_pd_on_every_axis"] is True
    assert np.allclose(h["improve_percent"], 50.0, atol=0.1)
    assert np.isclose(h["relative_difference_to_paper"]["ft"][0],
                      (h["ft"][0] - bs.PAPER_TABLE1["ft"][0]) / bs.PAPER_TABLE1["ft"][0])


def test_a_run_that_never_settles_is_inf_not_a_number():
    slow = _decay(0.01)
    runs = {("ft", "m"): slow, ("pd", "m"): _decay(1.0)}
    h = bs.headline(runs, "m")
    assert all(np.isinf(h["ft"])) and h["improve_percent"] == [None] * 3
    assert h["ft_beats_pd_on_every_axis"] is False


@pytest.mark.slow
def test_reproduce_readings_flag_writes_the_readings(shared_reproduce):
    """`quadsym reproduce --readings` (the session's shared run, a subprocess):
    readings.json/md, ensembles.png, and the section in report.md."""
    import json
    out = shared_reproduce[0]
    r = json.loads((out / "readings.json").read_text())
    assert set(r) >= {"ideal_actuators", "backward_start", "ensembles"}
    assert (out / "ensembles.png").stat().st_size > 1000
    assert "## Readings the paper points to" in (out / "report.md").read_text()
    chaotic = {(e["controller"], e["omega_d"], e["rotor_limits"]) for e in r["ensembles"] if e["chaotic"]}
    assert ("pd", "backward", "clipped") in chaotic and ("ft", "filter", "clipped") not in chaotic
