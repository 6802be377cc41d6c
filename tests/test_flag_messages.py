"""Messages that name the flag the user gave (issue "every way a run ends", part 6)."""
import subprocess
import sys

import pytest


def _run(*args, cwd):
    return subprocess.run([sys.executable, "-m", "quadsym.cli", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("argv, line", [
    (["simulate", "--rate", "-inf", "--out", "x.csv"],
     "quadsym simulate: error: argument --rate: '-inf' must be a finite number > 0"),
    (["simulate", "--duration", "-Inf", "--out", "x.csv"],
     "quadsym simulate: error: argument --duration: '-Inf' must be a finite number > 0"),
])
def test_minus_inf_is_refused_as_a_value_not_as_an_unknown_option(tmp_path, argv, line):
    res = _run(*argv, cwd=tmp_path)
    assert res.returncode == 2 and res.stderr.strip().splitlines()[-1] == line


def test_too_many_workers_names_workers_not_the_draw_count(tmp_path):
    from quadsym.campaign.memory import WORKER_BYTES, available_bytes
    have = available_bytes()
    assert have is not None, "the memory check reads /proc/meminfo (Linux)"
    workers = have // WORKER_BYTES + 5
    res = _run("campaign", "-n", "10", "--knob", "mass=0.1", "--workers", workers, "--out-dir", "c",
               cwd=tmp_path)
    assert res.returncode == 2
    last = res.stderr.strip().splitlines()[-1]
    assert last.startswith(f"quadsym campaign: error: --workers {workers}: {workers} worker processes need")
    assert "workers fit" in last and not (tmp_path / "c").exists()


@pytest.mark.parametrize("rate", ["0.001", "1e-300"])
def test_a_rate_out_of_its_range_is_named_before_the_rules_that_combine_it(tmp_path, rate):
    """Before: "--rate 0.001" was refused by the filter rule (filter_wn <= 0.2 rate_hz), and
    earlier by a duration rule; the rate itself is out of its plausible range."""
    res = _run("reproduce", "--rate", rate, "--out-dir", "r", cwd=tmp_path)
    assert res.returncode == 2
    assert res.stderr.strip().splitlines()[-1].startswith(
        f"quadsym reproduce: error: --rate {rate} with the defaults: ControllerConfig.rate_hz = "
        f"{float(rate)!r} Hz must be in [1, 1e+06]")
    assert not (tmp_path / "r").exists()
