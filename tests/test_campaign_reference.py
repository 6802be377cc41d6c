"""The campaign subpackage writes what the one-module campaign wrote: runs.csv byte for
byte (and summary.json but for wall time, backend and the spec's later options
attitude_law/flip/gains and its theta_c, which must be at their defaults) against tests/data/campaign_reference,
produced by the code before the refactor (see its README.md), through the command line."""
import json
import subprocess
import sys
from dataclasses import asdict
from pathlib import Path

import pytest

from quadsym.campaign.kernel import resolve_kernel
from quadsym.params import ControllerConfig, Gains, Params, Vehicle
from quadsym.theta import CONTROLLER_THETA_NAMES, controller_theta

REF = Path(__file__).parent / "data" / "campaign_reference"
KNOBS = ("mass=0.1,inertia=0.1,attitude=30,position=0.5,motor_lag=0.005,loe=0.05,"
         "noise_pos=0.001,noise_rate=0.002,delay=0.3")
#: The reference command (tests/data/campaign_reference/README.md), without --workers/--kernel/--out-dir.
ARGS = ["campaign", "-n", "10", "--seed", "7", "--duration", "10", "--knob", KNOBS,
        "--batch", "4", "--no-plots", "--quiet"]


def run_cli(*args, timeout=600):
    """``python -m quadsym.cli ARGS`` in a subprocess: (returncode, stdout, stderr)."""
    p = subprocess.run([sys.executable, "-m", "quadsym.cli", *args], capture_output=True,
                       text=True, timeout=timeout)
    return p.returncode, p.stdout, p.stderr


#: What the project promises across CPUs (docs/campaigns.md, "Determinism"): runs.csv
#: (10 significant digits) byte for byte; summary.json's floats to this relative tolerance.
#: The flights are float64 with fast-math SIMD and glibc's libm/libmvec, whose last bits
#: may differ from one CPU model (or glibc) to another: 2e-15 relative has been seen
#: between two x86-64 machines with AVX-512 running the same avx2 kernel.
CROSS_CPU_RTOL = 1e-9


def _comparable(summary):
    """summary.json less what differs between runs by design (wall time, backend, kernel name)."""
    d = json.loads(json.dumps(summary))
    for k in ("wall_s", "backend", "kernel", "machine"):
        d.pop(k, None)
    d["spec"].pop("kernel")
    return d


def assert_same_as_reference(out_dir, kernel="avx2"):
    """runs.csv byte for byte; summary.json equal to :data:`CROSS_CPU_RTOL` but for wall
    time and backend.  The reference was written on another machine (its CPU is recorded
    in ``cpu.json`` beside it), so the full-precision floats of the summary are compared
    with the cross-CPU tolerance, whatever the kernel; bit identity on one machine is
    :func:`test_one_machine_writes_the_same_summary_bit_for_bit`'s."""
    assert (Path(out_dir) / "runs.csv").read_bytes() == (REF / "runs.csv").read_bytes()
    got = json.loads((Path(out_dir) / "summary.json").read_text())
    want = json.loads((REF / "summary.json").read_text())
    # options added after the reference was written: present in the spec, at their defaults
    assert (got["spec"].pop("attitude_law"), got["spec"].pop("flip")) == ("paper", "none")
    # the gains flown (added later): the paper's, in the spec and in each controller's theta_c
    assert got["spec"].pop("gains") == json.loads(json.dumps(asdict(Gains())))
    theta = got.pop("theta_c")
    for c, gains in (("ft", Gains()), ("pd", Params().gains_for("pd"))):
        want_theta = controller_theta(Vehicle(), gains, ControllerConfig())
        assert list(theta[c]) == list(CONTROLLER_THETA_NAMES)
        assert list(theta[c].values()) == want_theta.tolist()
    assert got["spec"]["kernel"] == kernel and got["kernel"] == resolve_kernel(kernel)
    assert _comparable(got) == _approx(_comparable(want))


def _approx(x):
    if isinstance(x, dict):
        return {k: _approx(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_approx(v) for v in x]
    if isinstance(x, float):
        return pytest.approx(x, rel=CROSS_CPU_RTOL, abs=1e-12)
    return x


def test_the_tolerance_sees_a_real_difference():
    """The comparison can fail: a summary float moved by 1e-6 relative is not the reference."""
    want = json.loads((REF / "summary.json").read_text())
    got = json.loads(json.dumps(want))
    assert _comparable(got) == _approx(_comparable(want))
    got["controllers"]["ft"]["res_norm_p90_m"] *= 1 + 1e-6
    assert _comparable(got) != _approx(_comparable(want))
    got["controllers"]["ft"]["res_norm_p90_m"] = want["controllers"]["ft"]["res_norm_p90_m"] * (1 + 2e-15)
    assert _comparable(got) == _approx(_comparable(want))    # the AVX-512 vs AVX2 difference


def test_the_reference_records_its_cpu():
    cpu = json.loads((REF / "cpu.json").read_text())
    assert cpu["arch"] == "x86_64" and "avx512f" in cpu["features"] and cpu["kernel"] == "avx2"


@pytest.mark.parametrize("workers, kernel", [("1", "avx2"), ("2", "avx2"), ("1", "scalar"), ("2", "auto")])
def test_runs_csv_is_the_reference_byte_for_byte(tmp_path, workers, kernel):
    rc, out, err = run_cli(*ARGS, "--workers", workers, "--kernel", kernel, "--out-dir", str(tmp_path))
    assert rc == 0, err
    assert_same_as_reference(tmp_path, kernel)


def test_one_machine_writes_the_same_summary_bit_for_bit(tmp_path):
    """On one machine and one kernel, the worker count changes nothing: summary.json's
    floats are the same bits (wall time and backend aside), and it names the machine."""
    got = {}
    for workers in ("1", "2"):
        rc, out, err = run_cli(*ARGS, "--workers", workers, "--kernel", "avx2",
                               "--out-dir", str(tmp_path / workers))
        assert rc == 0, err
        got[workers] = json.loads((tmp_path / workers / "summary.json").read_text())
    assert got["1"]["backend"] != got["2"]["backend"]
    assert _comparable(got["1"]) == _comparable(got["2"])       # exact, not approx
    from quadsym.campaign.statistics import machine_json
    assert got["1"]["machine"] == machine_json() and "arch" in got["1"]["machine"]


def test_the_reference_is_not_trivial():
    """The reference exercises the knobs: draws differ, some runs converge and some do not."""
    rows = (REF / "runs.csv").read_text().splitlines()
    header = rows[0].split(",")
    body = [r.split(",") for r in rows[1:]]
    assert len(body) == 20
    col = {n: [r[header.index(n)] for r in body] for n in ("m", "tau_m", "delay", "failure")}
    assert len(set(col["m"])) == 10 and len(set(col["tau_m"])) == 10
    assert set(col["delay"]) == {"0", "1"}
    assert "none" in col["failure"] and len(set(col["failure"])) >= 2
