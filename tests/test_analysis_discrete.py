"""The sampled closed loop linearized at hover (quadsym_analysis.discrete) against independent oracles."""
from dataclasses import replace

import control
import numpy as np
import pytest

import quadsym
from quadsym_analysis import discrete as dl
from quadsym_analysis import linearize as lz
from quadsym.params import Params, Scenario


@pytest.fixture(scope="module", params=["filter", "backward", "exact"])
def loop(request):
    return dl.SampledLoop(controller="pd", omega_d=request.param)


def test_jacobian_equals_central_differences_of_the_one_period_map(loop):
    A, K = loop.matrices()
    n = len(loop.state_names)

    def central(eps):
        A_fd, K_fd = np.zeros((n, n)), np.zeros((4, n))
        for i in range(n):
            d = np.zeros(n)
            d[i] = eps
            sp, wp = (np.array(v).ravel() for v in loop.map(d))
            sm, wm = (np.array(v).ravel() for v in loop.map(-d))
            A_fd[:, i], K_fd[:, i] = (sp - sm) / (2 * eps), (wp - wm) / (2 * eps)
        return A_fd, K_fd
    # a small step: the backward differences' 1/h^2 gains clip a rotor already at 1e-5
    A_fd, K_fd = central(1e-8)
    assert np.max(np.abs(A - A_fd)) < 1e-6 * max(1.0, np.max(np.abs(A)))
    assert np.max(np.abs(K - K_fd)) < 1e-6 * max(1.0, np.max(np.abs(K)))


def test_hover_is_a_fixed_point_in_minimal_coordinates(loop):
    s_next, w = (np.array(v).ravel() for v in loop.map(np.zeros(len(loop.state_names))))
    assert np.max(np.abs(s_next)) < 1e-12
    wh = loop.params.vehicle.hover_rotor_speed
    assert np.allclose(w, wh, rtol=1e-12)


def test_memory_states_only_where_the_memory_feeds_back(loop):
    n = 18 if loop.omega_d in dl.MODES_WITH_MEMORY else 12
    assert len(loop.state_names) == n == loop.matrices()[0].shape[0]


def _z_channel(loop):
    A, _ = loop.matrices()
    iz, ivz = loop.state_names.index("z"), loop.state_names.index("vz")
    others = [i for i in range(A.shape[0]) if i not in (iz, ivz)]
    # the altitude channel is decoupled at hover (the attitude filter does not touch it)
    assert np.max(np.abs(A[np.ix_([iz, ivz], others)])) < 1e-12
    assert np.max(np.abs(A[np.ix_(others, [iz, ivz])])) < 1e-12
    return np.linalg.eigvals(A[np.ix_([iz, ivz], [iz, ivz])]), np.linalg.eigvals(A)


def test_z_channel_eigenvalues_are_exp_sh_to_first_order_in_h():
    """Discrete PD altitude poles vs exp(s h) of s^2 + K_dz s + K_pz (hand oracle)."""
    g = Params().gains_for("pd")
    s = np.sort_complex(np.roots([1.0, g.K_d[2], g.K_p[2]]))
    errors = []
    for rate in (250.0, 500.0, 1000.0, 2000.0):
        loop = dl.SampledLoop(controller="pd", omega_d="filter", rate_hz=rate)
        zc, zall = _z_channel(loop)
        for v in zc:                      # they are eigenvalues of the whole loop
            assert np.min(np.abs(zall - v)) < 1e-9
        s_eq = np.sort_complex(np.log(zc) * rate)
        errors.append(np.max(np.abs(s_eq - s)))
        # first order in h: |log(z)/h - s| <= |s|^2 h (the ZOH's one-sample hold)
        assert errors[-1] <= np.max(np.abs(s)) ** 2 / rate
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 1.7) & (ratios < 2.3)), ratios   # halves with h


def test_discrete_margins_tend_to_the_continuous_exact_mode_margins():
    cont = lz.pd_analysis(Params())["loops"]
    disc = dl.loop_margins(dl.SampledLoop(controller="pd", omega_d="exact", rate_hz=4000.0))
    for c, d in zip(cont, disc):
        assert c["channel"] == d["channel"]
        assert abs(c["phase_margin_deg"] - d["phase_margin_deg"]) < 0.5
        assert abs(c["gain_crossover_rad_s"] - d["gain_crossover_rad_s"]) < 0.01
        if np.isfinite(c["gain_margin"]):
            assert abs(c["gain_margin"] - d["gain_margin"]) < 0.01
        assert isinstance(d["ss"], control.StateSpace) and d["ss"].dt == 1 / 4000.0


def test_python_control_objects_are_discrete_with_named_states():
    block, obj = dl.discrete_report(omega_d="filter", rates_hz=(100.0, 1000.0))
    cl = obj["closed_loop"]
    assert isinstance(cl, control.StateSpace) and cl.dt == 1e-3
    assert list(cl.state_labels) == block["state_names"]
    cont, disc = obj["plant"], obj["plant_zoh"]
    assert cont.dt == 0 and disc.dt == 1e-3
    assert list(disc.input_labels) == ["w1", "w2", "w3", "w4"]
    # the plant's ZOH period map is exp(A h) to RK4 accuracy (closed-form oracle)
    from scipy.linalg import expm
    assert np.max(np.abs(disc.A - expm(cont.A * 1e-3))) < 1e-12
    assert set(block) >= {"rate_hz", "omega_d_mode", "state_names", "eigenvalues_z",
                          "spectral_radius", "continuous_equivalent", "stable", "rate_scan"}
    assert block["stable"] is True and block["spectral_radius"] < 1
    z = np.array([complex(*p) for p in block["eigenvalues_z"]])
    s = np.array([complex(*p) for p in block["continuous_equivalent"]])
    assert np.allclose(np.exp(s * 1e-3), z, rtol=0, atol=1e-12)


def test_rate_scan_skips_rates_the_filter_forbids_and_finds_the_lowest_stable():
    rows, lowest = dl.rate_scan(omega_d="filter", rates_hz=(50.0, 80.0, 1000.0))
    assert rows[0]["spectral_radius"] is None and "filter_wn" in rows[0]["skipped"]
    assert rows[1]["spectral_radius"] < 1 and rows[2]["spectral_radius"] < 1
    assert lowest == 80.0


def test_zero_feedforward_pd_loop_is_unstable_at_hover_and_the_simulator_agrees():
    """A finding: with Omega_d = dOmega_d = 0 the PD loop has an unstable pair at hover."""
    loop = dl.SampledLoop(controller="pd", omega_d="zero")
    z = loop.eigenvalues()
    worst = z[np.argmax(np.abs(z))]
    growth = np.log(abs(worst)) / loop.h          # 1/s
    assert 0.05 < growth < 1.0
    p = Params()
    sc = Scenario(p0=(0.01, 0.0, 0.0), q0=(1.0, 0.0, 0.0, 0.0), references=((0.0, (0.0, 0.0, 0.0)),))
    tr = quadsym.simulate("pd", omega_d="zero", duration=20.0, params=replace(p, scenario=sc))
    e10, e20 = np.abs(tr.p[10000, 0]), np.max(np.abs(tr.p[19000:20000, 0]))
    assert e20 > 1.2 * 0.01            # the 1 cm offset grows instead of decaying
    assert e10 > 0.01


def test_finite_time_loop_has_no_finite_jacobian_and_says_so():
    loop = dl.SampledLoop(controller="ft", omega_d="filter")
    with pytest.raises(quadsym.ParameterError, match="unbounded slope"):
        loop.matrices()


def test_cli_linearize_writes_the_discrete_block_for_the_chosen_mode(tmp_path):
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    env = dict(os.environ, PYTHONPATH=str(root))
    res = subprocess.run([sys.executable, "-m", "quadsym.cli", "linearize", "--out-dir",
                          str(tmp_path / "o"), "--controller", "pd", "--omega-d", "backward",
                          "--no-plots"], capture_output=True, text=True, env=env, timeout=600)
    assert res.returncode == 0, res.stderr
    d = json.loads((tmp_path / "o" / "linearize.json").read_text())["discrete"]
    assert d["omega_d_mode"] == "backward" and d["rate_hz"] == 1000.0
    assert set(d) >= {"rate_hz", "omega_d_mode", "state_names", "eigenvalues_z", "spectral_radius",
                      "continuous_equivalent", "stable", "rate_scan"}
    assert all(set(r) >= {"rate_hz", "spectral_radius"} for r in d["rate_scan"])
    assert d["stable"] and 2.0 < d["lowest_stable_rate_hz"] <= 50.0
    assert "The PD loop as flown: discrete time" in (tmp_path / "o" / "linearize.md").read_text()


def test_the_stability_boundary_is_bisected_and_says_what_binds():
    """Filter mode: the rule filter_wn h <= 0.2 binds at 75 Hz (stable there: it is accepted,
    0.2 exactly); backward: the loop's own boundary, radius >= 1 below and < 1 above."""
    import numpy as np
    from quadsym import ControllerConfig
    assert ControllerConfig(rate_hz=75.0).filter_wn / 75.0 == 0.2        # accepted at 0.2
    b = dl.stability_boundary(None, "pd", "filter")
    assert b["rate_hz"] == 75.0 and b["binds"].startswith("filter validity rule")
    assert b["spectral_radius"] < 1
    b = dl.stability_boundary(None, "pd", "backward")
    assert b["binds"] == "loop stability" and b["rate_hz"] - b["unstable_below_hz"] <= 0.1
    rho = lambda r: np.abs(dl.SampledLoop(None, "pd", "backward", rate_hz=r).eigenvalues()).max()  # noqa: E731
    assert rho(b["unstable_below_hz"]) >= 1 > rho(b["rate_hz"])
    none = dl.stability_boundary(None, "pd", "zero", rows=[dict(rate_hz=1000.0, spectral_radius=1.0002)])
    assert none["rate_hz"] is None


def test_discrete_eigenvalues_print_with_one_sign():
    from quadsym_analysis.linearize_report import _z
    assert _z([1.0001937, 0.003315]) == "1 + 0.0001937 + 0.003315j"
    assert _z([0.99, -0.5]) == "1 - 0.01 - 0.5j"


def test_the_lowest_stable_rate_is_one_number_in_linearize_the_readme_and_the_notes(tmp_path):
    """`quadsym linearize` (through the CLI), the README and docs/paper_notes.md quote the
    same lowest stable rate of the PD loop with the command filter."""
    import json
    import re
    import subprocess
    import sys
    from pathlib import Path
    res = subprocess.run([sys.executable, "-m", "quadsym.cli", "linearize", "--controller", "pd",
                          "--out-dir", str(tmp_path / "lin")], capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 0, res.stderr
    d = json.loads((tmp_path / "lin" / "linearize.json").read_text())
    found = [v for k, v in _walk(d) if k == "stability_boundary" and isinstance(v, dict)]
    assert found, "linearize.json has no stability_boundary"
    rate = found[0]["rate_hz"]
    root = Path(__file__).resolve().parents[1]
    readme = " ".join((root / "README.md").read_text().split())
    notes = " ".join((root / "docs" / "paper_notes.md").read_text().split())
    assert f"stable down to {rate:g} Hz" in readme
    assert f"{rate:g} Hz, the lowest rate the filter allows" in notes
    assert not re.search(r"\b80 Hz \(the lowest rate", notes)


def _walk(d):
    if isinstance(d, dict):
        for k, v in d.items():
            yield k, v
            yield from _walk(v)
    elif isinstance(d, list):
        for v in d:
            yield from _walk(v)
