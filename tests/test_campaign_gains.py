"""A campaign flies other gains (CampaignSpec.gains, ``quadsym campaign --beta-1/--beta-2``):
they reach theta_c and the compiled loop (the nominal draw against ``simulate()`` with the
same gains), are recorded in summary.json, summary.md and the manifest, and bad values are
refused with exit code 2 and one line before any work."""
import csv
import json
import re
import subprocess
import sys
from dataclasses import asdict

import numpy as np
import pytest

from quadsym import campaign as C
from quadsym.params import ControllerConfig, Gains, Params, Vehicle
from quadsym.simulation import simulate
from quadsym.theta import CONTROLLER_THETA_NAMES, controller_theta

#: The smallest beta_2 the attitude inequalities hold for (the scan's bisection end, exact in binary).
B2 = 9.6875
IB2 = CONTROLLER_THETA_NAMES.index("beta_2")


def run_cli(*args, timeout=300):
    """``python -m quadsym.cli ARGS`` in a subprocess: (returncode, stdout, stderr)."""
    p = subprocess.run([sys.executable, "-m", "quadsym.cli", *args], capture_output=True,
                       text=True, timeout=timeout)
    return p.returncode, p.stdout, p.stderr


def test_default_gains_are_the_papers_and_theta_c_is_unchanged():
    spec = C.CampaignSpec()
    assert spec.gains == Gains()
    for c, g in (("ft", Gains()), ("pd", Params().gains_for("pd"))):
        assert spec.theta_c(c).tolist() == controller_theta(Vehicle(), g, ControllerConfig()).tolist()


def test_other_gains_reach_the_loop_as_simulate_flies_them():
    """The nominal draw of a campaign with beta_2 = 9.6875 is simulate()'s flight with those
    gains (FT, and PD with the same beta_2), and not the flight with the paper's beta_2."""
    g = Gains(beta_2=B2)
    spec = C.CampaignSpec(n=1, duration=6.0, batch=4, segment=500, kernel="scalar", gains=g)
    assert spec.theta_c("ft")[IB2] == spec.theta_c("pd")[IB2] == B2
    res = C.run_campaign(spec, C.LocalBackend(1), progress=False)
    for c in ("ft", "pd"):
        want = simulate(controller=c, duration=6.0, params=Params(gains=g)).meta["x_final"][:3]
        paper = simulate(controller=c, duration=6.0).meta["x_final"][:3]
        got = res.table[c]["final_pos"][0]
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-13)
        assert np.max(np.abs(got - paper)) > 1e3 * np.max(np.abs(got - want)) + 1e-9


@pytest.mark.parametrize("kw, needle", [
    (dict(gains=5), "gains = 5 must be a quadsym.Gains"),
    (dict(gains=Gains.pd()), "gains: Params.gains are the PD exponents"),
    (dict(gains=Gains(K_p=(4.2, 4.5, 6.1))), "gains: Params: K_pz + K_dz = 9.9 must be < g = 9.81"),
])
def test_bad_gains_are_refused_naming_the_field(kw, needle):
    with pytest.raises(C.CampaignError, match=re.escape(needle)):
        C.CampaignSpec(**kw)
    assert C.CampaignSpec(gains=Gains.pd(), controllers=("pd",)).theta_c("pd")[IB2] == 5.0


ARGS = ("campaign", "-n", "8", "--seed", "3", "--duration", "6", "--knob", "motor_lag=0.05,loe=0.2",
        "--workers", "1", "--no-plots", "--quiet")


def _read(out):
    with open(out / "runs.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    return (rows, json.loads((out / "summary.json").read_text()),
            json.loads((out / "manifest.json").read_text()), (out / "summary.md").read_text())


def test_cli_beta_2_changes_theta_c_and_is_recorded(tmp_path):
    assert run_cli(*ARGS, "--out-dir", str(tmp_path / "paper"))[0] == 0
    rc, out, err = run_cli(*ARGS, "--beta-2", str(B2), "--out-dir", str(tmp_path / "b2"))
    assert rc == 0, err
    rows0, s0, m0, md0 = _read(tmp_path / "paper")
    rows, s, m, md = _read(tmp_path / "b2")
    # recorded: the spec's gains, each controller's theta_c, the manifest, the report
    assert s["spec"]["gains"] == json.loads(json.dumps(asdict(Gains(beta_2=B2))))
    assert s0["spec"]["gains"]["beta_2"] == 5.0 and m0["arguments"]["beta_2"] == 5.0
    for c in ("ft", "pd"):
        assert s["theta_c"][c]["beta_2"] == B2 and s0["theta_c"][c]["beta_2"] == 5.0
        assert {k: v for k, v in s["theta_c"][c].items() if k != "beta_2"} == \
               {k: v for k, v in s0["theta_c"][c].items() if k != "beta_2"}
    assert m["arguments"]["beta_2"] == B2 and m["arguments"]["beta_1"] == 6.0
    assert f"beta_2 = {B2:g}" in md and "beta_2 = 5;" in md0
    # flown: the same draws, other flights (every run's final position moves)
    draw_cols = C.DRAW_NAMES
    assert [[r[k] for k in draw_cols] for r in rows] == [[r[k] for k in draw_cols] for r in rows0]
    assert all(r["final_x"] != r0["final_x"] for r, r0 in zip(rows, rows0))


@pytest.mark.parametrize("argv, needle", [
    (["--beta-2", "-1"], "--beta-2: Gains.beta_2 = -1.0 must be > 0"),
    (["--beta-2", "nan"], "--beta-2: Gains.beta_2 = nan must be finite"),
    (["--beta-1", "0", "--beta-2", "9"], "--beta-1: Gains.beta_1 = 0.0 must be > 0"),
    (["--beta-2", "five"], "argument --beta-2: invalid float value: 'five'"),
])
def test_cli_bad_gain_exits_2_with_one_line(argv, needle, tmp_path):
    out = tmp_path / "out"
    rc, stdout, err = run_cli(*ARGS, *argv, "--out-dir", str(out))
    assert rc == 2 and needle in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()
