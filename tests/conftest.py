import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))   # numpy_reference (the independent oracle)

import fcntl
import os
import signal
import subprocess

import pytest

#: The one ``quadsym reproduce`` output set that several test files read (made once a session).
SHARED_REPRODUCE_ARGS = ("reproduce", "--relative-band", "0.02", "--duration", "22", "--readings")


@pytest.fixture(scope="session")
def shared_reproduce(tmp_path_factory, worker_id):
    """``(out_dir, stderr)`` of one ``quadsym reproduce --duration 22 --readings`` run as a user runs it
    (a subprocess), made once for the whole session even under pytest-xdist (the first
    worker to ask makes it under a file lock, the others wait and read it).  Read it; a
    test that changes an output set copies it first."""
    base = tmp_path_factory.getbasetemp()
    root = base if worker_id == "master" else base.parent     # shared by the xdist workers
    out, err_file = root / "shared-reproduce", root / "shared-reproduce.stderr"
    with open(root / "shared-reproduce.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not err_file.exists():
            res = subprocess.run([sys.executable, "-m", "quadsym.cli", *SHARED_REPRODUCE_ARGS,
                                  "--out-dir", str(out)], capture_output=True, text=True,
                                 env=dict(os.environ, MPLBACKEND="Agg"), cwd=root, timeout=1800)
            assert res.returncode == 0, res.stderr[-3000:]
            err_file.write_text(res.stderr)
    return out, err_file.read_text()


import tools  # noqa: E402 - tests/ is on sys.path above


def pytest_configure(config):
    # A suite started in the background of a non-interactive shell has SIGINT ignored
    # (POSIX), and every command it starts would inherit that: its Ctrl-C tests would see
    # the command run on.  A Python handler here is reset to the default at exec, so the
    # commands start as from a terminal (tests/test_interrupts.py runs the suite that way).
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    config.addinivalue_line("markers", "needs(tool): the test needs an external tool of "
                                       "tests/tools.py (skipped without it, failed under CI=true)")
    config.addinivalue_line("markers", "machine(ok, reason): the test needs something of the machine "
                                       "itself (e.g. an x86-64 CPU with AVX2; skipped where ok is "
                                       "false, failed under CI=true, whose machine has it)")
    config.addinivalue_line("markers", "quadsym_missing(reason): set by conftest under CI=true")


def pytest_collection_modifyitems(config, items):
    """A ``needs`` test whose tool is not installed, or a ``machine`` test on a machine
    without what it needs: skipped (reported at the test, with the tool and its install
    command, or the machine's lack), or under CI=true failed in its set-up, before any of
    its fixtures run."""
    for item in items:
        gone = [tools.reason(t) for mark in item.iter_markers("needs") for t in mark.args
                if tools.missing(t)]
        gone += [mark.args[1] for mark in item.iter_markers("machine") if not mark.args[0]]
        if not gone:
            continue
        if tools.in_ci():
            item.add_marker(pytest.mark.quadsym_missing(gone[0]))
        else:
            item.add_marker(pytest.mark.skip(reason=gone[0]))


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item):
    for mark in item.iter_markers("quadsym_missing"):
        pytest.fail(f"CI=true and {mark.args[0]}", pytrace=False)
