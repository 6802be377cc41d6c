"""``quadsym campaign --scheduler`` against a real Dask cluster: a scheduler and a worker
started as users start them (``dask scheduler --port P``, ``dask worker tcp://...``, here
``python -m dask`` of this interpreter, whose environment has quadsym installed, as a
worker's must), and the CLI in a subprocess: the same runs.csv as the local backend byte
for byte, Ctrl-C cancels the cluster's tasks, an unreachable address is one line and exit 2.
"""
import os
import signal
import socket
import json
import subprocess
import sys
import time

import pytest

from campaign_processes import interrupt_and_check, start_cli, wait_for_progress
from test_campaign_reference import ARGS, _comparable, assert_same_as_reference



def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for(path, text, proc, timeout):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if text in path.read_text(errors="replace"):
            return
        assert proc.poll() is None, f"{path.name} ended: {path.read_text()[-2000:]}"
        time.sleep(0.2)
    raise AssertionError(f"no {text!r} in {path.name} within {timeout} s: {path.read_text()[-2000:]}")


def _stop(proc, timeout=15):
    """SIGTERM to the process group, SIGKILL after ``timeout`` s (bounded teardown)."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout)
        except ProcessLookupError:
            pass


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """tcp://127.0.0.1:P with one worker process (--nworkers 1 --nthreads 1)."""
    logs = tmp_path_factory.mktemp("dask")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = []
    try:
        slog = logs / "scheduler.log"
        with open(slog, "w") as fh:
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port", str(port),
                 "--no-dashboard"], stdout=fh, stderr=subprocess.STDOUT, start_new_session=True,
                cwd=logs))
        _wait_for(slog, "Scheduler at:", procs[0], 60)
        wlog = logs / "worker.log"
        with open(wlog, "w") as fh:
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "dask", "worker", address, "--nworkers", "1", "--nthreads", "1",
                 "--no-dashboard"], stdout=fh, stderr=subprocess.STDOUT, start_new_session=True,
                cwd=logs))
        _wait_for(wlog, "Registered to:", procs[1], 60)
        yield address
    finally:
        for p in reversed(procs):
            _stop(p)


def _scheduler_tasks(address):
    """Number of tasks the scheduler holds, asked by a client in a process of its own."""
    code = ("import sys; from distributed import Client; c = Client(sys.argv[1], timeout=10); "
            "print(c.run_on_scheduler(lambda dask_scheduler: len(dask_scheduler.tasks))); c.close()")
    p = subprocess.run([sys.executable, "-c", code, address], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    return int(p.stdout.split()[-1])


def test_cluster_writes_the_local_runs_csv_byte_for_byte(cluster, tmp_path):
    p = subprocess.run([sys.executable, "-m", "quadsym.cli", *ARGS, "--kernel", "avx2",
                        "--scheduler", cluster, "--out-dir", str(tmp_path / "dask")],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert f"dask {cluster}, 1 worker(s)" in p.stdout
    assert_same_as_reference(tmp_path / "dask")     # = the local backend's (test_campaign_reference)
    # on this machine, the same bits as the local backend's summary
    p = subprocess.run([sys.executable, "-m", "quadsym.cli", *ARGS, "--kernel", "avx2", "--workers", "1",
                        "--out-dir", str(tmp_path / "local")], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    read = lambda d: json.loads((tmp_path / d / "summary.json").read_text())   # noqa: E731
    assert (tmp_path / "dask" / "runs.csv").read_bytes() == (tmp_path / "local" / "runs.csv").read_bytes()
    assert _comparable(read("dask")) == _comparable(read("local"))


@pytest.mark.parametrize("group", [True, False], ids=["process-group", "main-pid-only"])
@pytest.mark.slow
def test_ctrl_c_cancels_the_cluster_tasks(cluster, tmp_path, group):
    out = tmp_path / "out"
    p = start_cli("campaign", "-n", "4000", "--duration", "20", "--knob", "mass=0.1,attitude=20",
                  "--no-plots", "--scheduler", cluster, "--out-dir", str(out))
    lines, _ = wait_for_progress(p, 2)
    assert " 0/8000" not in lines[1]
    line, took, _ = interrupt_and_check(p, group)
    assert took < 10 and not out.exists()
    deadline = time.monotonic() + 20
    while (n := _scheduler_tasks(cluster)) and time.monotonic() < deadline:
        time.sleep(0.5)
    assert n == 0, f"{n} tasks still on the scheduler"


def test_unreachable_scheduler_is_one_line_and_exit_2(tmp_path):
    port = _free_port()   # nobody listens there
    p = subprocess.run([sys.executable, "-m", "quadsym.cli", "campaign", "-n", "4", "--knob", "mass=0.1",
                        "--scheduler", f"tcp://127.0.0.1:{port}", "--out-dir", str(tmp_path / "o")],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    assert len(p.stderr.strip().splitlines()) == 1 and "unreachable" in p.stderr, p.stderr
