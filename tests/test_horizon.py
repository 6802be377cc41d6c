"""The compiled horizon: the C loop around CasADi's step against CasADi's own mapaccum."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from quadsym import Params, layout
from quadsym.horizon import (COMPILE_FLAGS, MAPACCUM_BASE, NY, closed_loop_step,
                             horizon_function)
from quadsym.native_function import NativeFunction
from quadsym.theta import controller_theta, plant_theta

ROOT = Path(__file__).resolve().parents[1]
P = Params()


def _inputs(controller, n):
    gains = P.gains_for(controller)
    t = np.arange(n) * P.config.h
    return (gains, t, P.scenario.reference_at(t), controller_theta(P.vehicle, gains, P.config),
            plant_theta(P.vehicle, P.scenario))


@pytest.mark.parametrize("controller,mode", [("ft", "filter"), ("pd", "backward"),
                                             ("ft", "exact")])
def test_c_loop_equals_compiled_mapaccum_bit_for_bit(controller, mode):
    """The oracle: the step mapaccum-ed by CasADi, compiled with the same flags (how the
    simulator ran before the C loop)."""
    n = 160
    gains, t, ref, thc, thp = _inputs(controller, n)
    from quadsym.structure import LoopStructure
    st = LoopStructure(gains.exponents(), mode, P.config.exact_floor)
    step, params = closed_loop_step(st)
    F = NativeFunction(step.mapaccum("closed_loop", n, [0, 1], [0, 1], {"base": MAPACCUM_BASE}),
                       flags=COMPILE_FLAGS)
    x0, m0 = P.scenario.initial_state(), np.zeros(layout.NMEM)
    phi = np.array(params(thc, thp)).reshape(-1)
    X_ref, _, Y_ref = F(x0, m0, t, ref, np.tile(phi, (n, 1)))
    X = np.empty((n, layout.NX))
    Y = horizon_function(n, st)(x0, m0, t, ref, thc, thp, X)
    assert Y.shape == (n, NY)
    assert np.array_equal(X, X_ref) and np.array_equal(Y, Y_ref)


def test_one_build_serves_every_duration_and_rate(tmp_path):
    """Two durations and two rates of one structure: one shared object in a fresh cache."""
    code = ("from quadsym import simulate\n"
            "a = simulate(duration=0.5)\n"
            "b = simulate(duration=1.25, rate_hz=500.0)\n"
            "print(len(a.t), len(b.t))\n")
    env = dict(os.environ, QUADSYM_CACHE=str(tmp_path / "cache"))
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         cwd=ROOT, timeout=300)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["500", "625"]
    entries = [p.name for p in (tmp_path / "cache").iterdir() if not p.name.startswith(".")]
    assert len([e for e in entries if e.startswith("horizon_")]) == 1, entries


def test_a_longer_run_continues_a_shorter_one_exactly():
    """The loop carries x and the memory: the first samples of a long run are the short run."""
    gains, t, ref, thc, thp = _inputs("ft", 300)
    from quadsym.structure import LoopStructure
    st = LoopStructure(gains.exponents(), "filter", P.config.exact_floor)
    run = horizon_function(300, st)
    run_short = horizon_function(120, st)
    x0, m0 = P.scenario.initial_state(), np.zeros(layout.NMEM)
    X, Xs = np.empty((300, layout.NX)), np.empty((120, layout.NX))
    Y = run(x0, m0, t, ref, thc, thp, X)
    Ys = run_short(x0, m0, t[:120], ref[:120], thc, thp, Xs)
    assert np.array_equal(X[:120], Xs) and np.array_equal(Y[:120], Ys)


def test_buffers_of_the_wrong_shape_are_refused():
    gains, t, ref, thc, thp = _inputs("ft", 10)
    from quadsym.structure import LoopStructure
    run = horizon_function(10, LoopStructure(gains.exponents(), "filter", P.config.exact_floor))
    x0, m0 = P.scenario.initial_state(), np.zeros(layout.NMEM)
    with pytest.raises(ValueError, match=r"^X must be a C-contiguous float64 array of shape \(10, 13\)$"):
        run(x0, m0, t, ref, thc, thp, np.empty((9, layout.NX)))
    with pytest.raises(ValueError, match=r"^ref must be a C-contiguous float64 array of shape \(10, 3\)$"):
        run(x0, m0, t, ref[:5], thc, thp, np.empty((10, layout.NX)))
