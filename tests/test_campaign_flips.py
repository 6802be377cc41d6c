"""The campaign flies the attitude law (issue 13) and the measured quaternion's sign
patterns: the loop feeds the controller exactly s_k c_k q_k (checked against the Python
controller fed the signed state), the reset time comes from a spare uniform, the command
line carries --attitude-law and --flip, and the hybrid law survives what the paper's does not."""
import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from quadsym import campaign as C
from quadsym import layout
from quadsym.campaign import loop as F, loop_spec, vectors as V
from quadsym.campaign import sampling
from quadsym.controller import Controller
from quadsym.theta import controller_theta
from quadsym.simulation import simulate


def _fed_signs(flip, q, t, t_flip):
    """s_k c_k of the module docstring, in numpy, for the quaternions q (n, 4) at times t."""
    k = np.arange(len(t))
    if flip == "alternate":
        return np.where(k % 2 == 1, -1.0, 1.0)
    if flip == "reset":
        return np.where(t >= t_flip, -1.0, 1.0)
    if flip == "canonical":
        return np.where(q[:, 0] < 0, -1.0, 1.0)
    return np.ones(len(t))


@pytest.mark.parametrize("law", ["paper", "hybrid"])
@pytest.mark.parametrize("flip", ["alternate", "reset", "canonical"])
def test_the_loop_feeds_the_controller_the_flipped_quaternion(flip, law):
    """Along the campaign loop's own trajectory, its rotor commands are those of
    quadsym.Controller (same law) stepped on the state with q replaced by s_k c_k q_k."""
    spec = C.CampaignSpec(n=8, seed=3, duration=0.4, knobs={"attitude": 180.0}, flip=flip,
                          attitude_law=law, criteria=C.Criteria(hold=0.1), kernel="scalar")
    draws = C.sample_draws(spec)
    i = int(np.argmax(draws["q0"] < 0))          # a draw that starts with q0 < 0
    assert draws["q0"][i] < 0
    acc0, run = sampling.run_vectors(spec, draws)
    if flip == "reset":
        assert run[i, V.RUN_PARAM_NAMES.index("t_flip")] == draws["t_flip"][i]
        run[i, V.RUN_PARAM_NAMES.index("t_flip")] = 0.1503   # mid-run, between samples
    p = spec.params()
    thc = controller_theta(p.vehicle, p.gains_for("ft"), p.config)
    n = spec.n_samples
    _, Y = F.trajectory_function(spec.loop_spec("ft"), n)(acc0[i], run[i], thc, sampling.criteria_vector(spec))
    Y = np.array(Y).T
    X, W = Y[:, :layout.NX], Y[:, layout.NX:]
    t = np.arange(n) * spec.h
    s = _fed_signs(flip, X[:, layout.Q], t, 0.1503)
    assert (s < 0).any() and (flip == "canonical" or (s > 0).any())   # the pattern acts in this run
    ctrl = Controller("ft", params=p)
    ref = [draws[k][i] for k in ("xd", "yd", "zd")]
    for k in range(n):
        x_fed = X[k].copy()
        x_fed[layout.Q] *= s[k]
        np.testing.assert_allclose(W[k], ctrl.step(x_fed, ref), rtol=1e-12, err_msg=f"sample {k}")


def test_reset_time_is_a_spare_uniform_and_leaves_the_other_draws_alone():
    knobs = {"mass": 0.2, "attitude": 90.0, "delay": 0.5, "noise_rate": 0.01}
    a = C.sample_draws(C.CampaignSpec(n=6, seed=5, duration=8.0, knobs=knobs))
    b = C.sample_draws(C.CampaignSpec(n=6, seed=5, duration=8.0, knobs=knobs, flip="reset"))
    assert set(b) == set(a) | {"t_flip"} and "t_flip" not in a
    for k in C.DRAW_NAMES:
        np.testing.assert_array_equal(a[k], b[k])
    for i in range(6):  # by hand: the 36th uniform of run i's stream, times the duration
        u = np.random.default_rng(np.random.SeedSequence([5, i])).random(40)
        assert b["t_flip"][i] == 8.0 * u[35]
    assert np.all((0 <= b["t_flip"]) & (b["t_flip"] < 8.0)) and np.unique(b["t_flip"]).size == 6


def test_the_attitude_law_is_flown_and_the_nominal_hybrid_run_is_simulate():
    """LoopSpec carries the law: a nominal hybrid-law draw ends where simulate() with the
    hybrid law ends (scalar kernel).  To 1e-9 m, not bit for bit: the campaign plant clips
    again what reaches it (tests/test_campaign.py, sample by sample), and FT's sig^a
    amplifies that rounding; that the law in the loop is the hybrid one (not merely equal
    to the paper's when e0 > 0) is shown under flips above."""
    spec = C.CampaignSpec(n=1, duration=3.0, attitude_law="hybrid", kernel="scalar",
                          criteria=C.Criteria(hold=0.5))
    assert spec.loop_spec("ft").structure.attitude_law == "hybrid"
    assert spec.loop_spec("ft").structure.hysteresis_band == spec.params().config.hysteresis_band
    res = C.run_campaign(spec, C.LocalBackend(1), progress=False)
    for c in ("ft", "pd"):
        tr = simulate(controller=c, duration=3.0, params=spec.params())
        assert tr.meta["attitude_law"] == "hybrid"
        np.testing.assert_allclose(res.table[c]["final_pos"][0], tr.meta["x_final"][:3], rtol=0, atol=1e-9)


@pytest.mark.parametrize("kw, needle", [
    (dict(flip="sometimes"), "flip = 'sometimes' must be one of ('none', 'alternate', 'reset', 'canonical')"),
    (dict(attitude_law="smooth"), "attitude_law = 'smooth' must be one of ('paper', 'hybrid')"),
])
def test_bad_flip_or_law_is_refused_naming_it(kw, needle):
    with pytest.raises(C.CampaignError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        C.CampaignSpec(**kw)


def test_a_loop_spec_with_an_unknown_flip_is_refused():
    from quadsym.structure import LoopStructure
    ls = loop_spec.LoopSpec(LoopStructure((1.0, 1.0, 1.0, 1.0)), flip="often")
    with pytest.raises(ValueError, match=r"LoopSpec.flip = 'often' must be one of \('none'"):
        F.campaign_step(ls)


def _cli(*args):
    p = subprocess.run([sys.executable, "-m", "quadsym.cli", "campaign", *args], capture_output=True,
                       text=True, timeout=600)
    return p.returncode, p.stdout, p.stderr


@pytest.mark.parametrize("flag, value", [("--flip", "bogus"), ("--attitude-law", "bogus")])
def test_cli_refuses_a_bad_flip_or_law_with_exit_2(tmp_path, flag, value):
    rc, out, err = _cli("-n", "2", "--knob", "attitude=10", flag, value, "--out-dir", str(tmp_path))
    assert rc == 2 and flag in err and "bogus" in err and not any(tmp_path.iterdir())


@pytest.mark.slow
def test_cli_hybrid_law_ignores_alternate_flips_that_defeat_the_paper_law(tmp_path):
    """Issue 13 at small scale through the command line, from uniformly random attitudes:
    with -q fed on odd samples the hybrid law's runs end as they do unflipped (the same
    outcome, run by run), while the paper's law loses runs it converges in unflipped."""
    out = {}
    for law in ("paper", "hybrid"):
        for flip in ("none", "alternate"):
            d = tmp_path / f"{law}_{flip}"
            rc, _, err = _cli("-n", "8", "--seed", "1", "--duration", "10", "--knob", "attitude=180",
                              "--flip", flip, "--attitude-law", law, "--workers", "1",
                              "--no-plots", "--quiet", "--out-dir", str(d))
            assert rc == 0, err
            s = json.loads((d / "summary.json").read_text())
            assert (s["spec"]["attitude_law"], s["spec"]["flip"]) == (law, flip)
            with open(d / "runs.csv") as fh:
                rows = list(csv.DictReader(fh))
            assert "t_flip" not in rows[0]
            out[law, flip] = [(r["controller"], r["draw"], r["converged"], r["failure"]) for r in rows]
    assert out["hybrid", "alternate"] == out["hybrid", "none"]
    assert sum(r[2] == "1" for r in out["hybrid", "none"]) >= 15
    for c in ("ft", "pd"):
        conv = {f: sum(r[2] == "1" for r in out["paper", f] if r[0] == c) for f in ("none", "alternate")}
        assert conv["none"] >= 4 and conv["alternate"] <= 1, (c, conv)


def test_cli_reset_writes_the_flip_time_per_run(tmp_path):
    rc, _, err = _cli("-n", "4", "--seed", "2", "--duration", "4", "--hold", "1", "--knob", "attitude=45",
                      "--flip", "reset", "--workers", "1", "--no-plots", "--quiet", "--out-dir", str(tmp_path))
    assert rc == 0, err
    with open(tmp_path / "runs.csv") as fh:
        rows = list(csv.DictReader(fh))
    spec = C.CampaignSpec(n=4, seed=2, duration=4.0, knobs={"attitude": 45.0}, flip="reset",
                          criteria=C.Criteria(hold=1.0))
    want = C.sample_draws(spec)["t_flip"]
    got = [float(r["t_flip"]) for r in rows if r["controller"] == "ft"]
    np.testing.assert_allclose(got, want, rtol=1e-9)


def test_one_home_names_every_sign_pattern():
    """The campaign's --flip values and the flip study's patterns are names of one table,
    quadsym.structure.SIGN_PATTERNS, where 'reset' (once) and 'resets' (repeatedly) are
    two described patterns, not two spellings of one."""
    from quadsym.campaign.spec import FLIPS
    from quadsym.structure import SIGN_PATTERNS
    from quadsym_analysis.attitude_law_flips import PATTERNS
    assert set(FLIPS) <= set(SIGN_PATTERNS) and set(PATTERNS) <= set(SIGN_PATTERNS)
    assert "once" in SIGN_PATTERNS["reset"] or "one " in SIGN_PATTERNS["reset"]
    assert "several" in SIGN_PATTERNS["resets"]
