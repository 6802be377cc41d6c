import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))   # numpy_reference (the independent oracle)

import fcntl
import os
import subprocess

import pytest

#: The one ``quadsym reproduce`` output set that several test files read (made once a session).
SHARED_REPRODUCE_ARGS = ("reproduce", "--band", "0.02", "--duration", "22", "--readings")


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
