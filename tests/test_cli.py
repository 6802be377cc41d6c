"""The quadsym command: CSV output, reproduce outputs, one-line errors with exit code 2."""
import csv
import json
import re
import subprocess
import sys

import numpy as np
import pytest

from quadsym.cli import main
from quadsym.simulation import CSV_COLUMNS


def run(*args):
    return subprocess.run([sys.executable, "-m", "quadsym.cli", *args], capture_output=True, text=True)


def test_simulate_writes_csv(tmp_path):
    out = tmp_path / "pd.csv"
    assert main(["simulate", "--controller", "pd", "--disturbance", "accel", "--duration", "2",
                 "--rate", "500", "--omega-d", "zero", "--out", str(out)]) == 0
    rows = list(csv.reader(open(out)))
    assert tuple(rows[0]) == CSV_COLUMNS and len(rows) == 1001
    assert float(rows[2][0]) == pytest.approx(0.002)


@pytest.mark.parametrize("args,needle", [
    (["simulate", "--controller", "lqr", "--out", "x.csv"], "invalid choice: 'lqr'"),
    (["simulate", "--duration", "-3", "--out", "x.csv"], "'-3' must be a finite number > 0"),
    (["simulate", "--rate", "abc", "--out", "x.csv"], "'abc' is not a number"),
    (["simulate"], "the following arguments are required: --out"),
    (["simulate", "--rate", "20", "--out", "x.csv"], "filter_wn = 15.0 rad/s must be <= 0.2 rate_hz"),
    (["reproduce", "--out-dir", "d", "--relative-band", "0"], "'0' must be a finite number > 0"),
    (["reproduce", "--out-dir", "d", "--relative-band", "1"], "band = 1.0 must be in (0, 1)"),
    (["reproduce", "--out-dir", "d", "--duration", "10"], "must be > 10 s"),
    (["reproduce", "--out-dir", "d", "--rate", "100"], "must be >= 250 Hz"),
    (["simulate", "--duration", "1", "--out", "no/such/dir/x.csv"], "does not exist"),
    (["fly"], "invalid choice: 'fly'"),
])
def test_bad_flags_give_one_line_and_exit_2(args, needle, tmp_path):
    res = subprocess.run([sys.executable, "-m", "quadsym.cli", *args], capture_output=True,
                         text=True, cwd=tmp_path)
    assert res.returncode == 2
    last = res.stderr.strip().splitlines()[-1]
    assert needle in last, res.stderr


#: A ``quadsym simulate`` whose handler raises ``error`` (a subprocess runs it as the command).
_RAISING = ("import sys\n"
            "import quadsym.flight_commands as f\n"
            "from quadsym import ParameterError, UsageError\n"
            "def handler(args):\n    raise {error}\n"
            "f._simulate = handler\n"
            "from quadsym.cli import main\n"
            "sys.exit(main(['simulate', '--out', 'x.csv']))\n")


@pytest.mark.parametrize("error,code,one_line", [
    ("ValueError('a bug: shapes (3,) and (4,)')", 1, False),
    ("KeyError('a bug')", 1, False),
    ("ParameterError('Vehicle.m = -1 must be > 0')", 2, True),
    ("UsageError('--factors: x must be one of a, b')", 2, True),
])
def test_a_plain_valueerror_is_a_bug_with_its_traceback_not_a_usage_error(tmp_path, error, code, one_line):
    """Only errors quadsym raises on purpose (QuadsymError) are one line with exit code 2;
    a plain ValueError from a bug keeps its traceback and exits with 1."""
    res = subprocess.run([sys.executable, "-c", _RAISING.format(error=error)], capture_output=True,
                         text=True, cwd=tmp_path, timeout=120)
    assert res.returncode == code, res.stderr
    lines = res.stderr.strip().splitlines()
    if one_line:
        assert len(lines) == 1 and lines[0].startswith("quadsym simulate: error: "), res.stderr
    else:
        assert lines[0].startswith("Traceback") and lines[-1].startswith(error.split("(")[0] + ":"), res.stderr
    assert not (tmp_path / "x.csv").exists()


@pytest.mark.slow
def test_reproduce_writes_tables_figures_and_json(shared_reproduce):
    tmp_path, stderr = shared_reproduce       # `quadsym reproduce --duration 22`, a subprocess
    for name in ("table1.md", "table1.json", "omega_d_modes.md", "disturbance.json", "summary.json",
                 "filter_scan.md", "report.md", "convergence_log.png"):
        assert (tmp_path / name).stat().st_size > 0
    for case in ("none", "accel", "torque"):
        for stem in ("fig3_position", "fig4_attitude", "fig5_torque"):
            assert (tmp_path / f"{stem}_{case}.png").read_bytes()[:4] == b"\x89PNG"
    t1 = json.loads((tmp_path / "table1.json").read_text())
    assert t1["paper"]["ft"] == [3.524, 3.931, 4.519]
    ft, pd = np.array(t1["measured"]["ft"]), np.array(t1["measured"]["pd"])
    assert np.all(ft < pd) and np.all(ft > 1.0) and np.all(pd < 6.0)
    assert re.search(r"\[(\d+)/\1\] simulate", stderr)   # progress lines, to the last run
