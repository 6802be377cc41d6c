"""Dask faults (issue 21, part 4), with real ``dask scheduler`` / ``dask worker`` processes.

- A scheduler with no workers: the campaign says it waits (every few seconds) and ends
  after ``--worker-timeout`` with one line and exit code 1, instead of waiting forever.
- The scheduler killed mid-run (SIGKILL or SIGTERM): one line naming the scheduler and how
  many flights were done, exit 1 at once, no dask ERROR lines or tracebacks, and the
  completed batches kept in the journal; ``--resume`` (here on the local backend) then
  writes the uninterrupted run's runs.csv byte for byte.  Before, the batches in flight
  were recorded as failed runs.
- A worker killed mid-run, one under a nanny (restarted) and one without: the campaign
  still writes the local backend's runs.csv byte for byte.
"""
import os
import signal
import subprocess
import sys
import time

import pytest

from quadsym.campaign import journal as J
from test_campaign_cluster import _free_port, _stop, _wait_for

pytestmark = pytest.mark.slow

ARGS = ["-n", "3000", "--batch", "8", "--knob", "mass=0.1,attitude=30", "--duration", "20",
        "--seed", "11", "--no-plots", "--quiet"]


def _cli(*argv):
    return [sys.executable, "-m", "quadsym.cli", "campaign", *argv]


def _scheduler(logs, port):
    log = logs / f"scheduler-{port}.log"
    with open(log, "w") as fh:
        p = subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1",
                              "--port", str(port), "--no-dashboard"], stdout=fh,
                             stderr=subprocess.STDOUT, start_new_session=True, cwd=logs)
    _wait_for(log, "Scheduler at:", p, 60)
    return p


def _worker(logs, address, name, nanny=True):
    log = logs / f"worker-{name}.log"
    with open(log, "w") as fh:
        p = subprocess.Popen([sys.executable, "-m", "dask", "worker", address, "--nthreads", "1",
                              "--no-dashboard", "--name", name] + ([] if nanny else ["--no-nanny"]),
                             stdout=fh, stderr=subprocess.STDOUT, start_new_session=True, cwd=logs)
    _wait_for(log, "Registered to:", p, 60)
    return p


def _children(pid):
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as fh:
            return [int(c) for c in fh.read().split()]
    except OSError:
        return []


def _kept(out):
    return len(J.read_records(J.pending_folder(out) / "journal.bin")[0])


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("faults_ref") / "ref"
    res = subprocess.run(_cli(*ARGS, "--workers", "2", "--out-dir", str(out)), capture_output=True,
                         text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    return out / "runs.csv"


def test_no_workers_waits_with_a_line_then_ends_after_the_timeout(tmp_path):
    port = _free_port()
    sched = _scheduler(tmp_path, port)
    try:
        t0 = time.monotonic()
        res = subprocess.run(_cli("-n", "20", "--knob", "mass=0.1", "--quiet", "--no-plots",
                                  "--scheduler", f"tcp://127.0.0.1:{port}", "--worker-timeout", "6",
                                  "--out-dir", str(tmp_path / "o")),
                             capture_output=True, text=True, timeout=120)
        took = time.monotonic() - t0
    finally:
        _stop(sched)
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 1, res.stderr
    assert 6 <= took < 30 and "Traceback" not in res.stderr
    waiting = [ln for ln in lines if "waiting for Dask workers" in ln]
    assert len(waiting) >= 2 and "(0 connected, 0/6 s)" in waiting[0], res.stderr
    assert lines[-1].startswith(f"quadsym campaign: no Dask worker at the scheduler "
                                f"tcp://127.0.0.1:{port} for 6 s (--worker-timeout; start one with: "
                                f"dask worker tcp://127.0.0.1:{port}), after 0/40 flights"), lines[-1]
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM], ids=["KILL", "TERM"])
def test_a_lost_scheduler_is_one_line_and_the_kept_batches_resume(tmp_path, reference, sig):
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    sched = _scheduler(tmp_path, port)
    work = _worker(tmp_path, address, "w")
    out = tmp_path / "out"
    try:
        p = subprocess.Popen(_cli(*ARGS, "--scheduler", address, "--out-dir", str(out)),
                             stderr=subprocess.PIPE, text=True, start_new_session=True)
        deadline = time.monotonic() + 300
        while _kept(out) < 20:
            assert p.poll() is None and time.monotonic() < deadline, p.stderr.read()
            time.sleep(0.05)
        os.killpg(sched.pid, sig)
        t0 = time.monotonic()
        err = p.communicate(timeout=60)[1]
        took = time.monotonic() - t0
    finally:
        _stop(work)
        _stop(sched)
    assert p.returncode == 1, err
    assert took < 15 and "Traceback" not in err and "ERROR" not in err, err
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith(f"quadsym campaign: lost the Dask scheduler at {address}, after "), lines
    assert "/6000 flights; nothing was written to" in lines[0] and "kept in the journal" in lines[0]
    assert lines[0].endswith("--resume"), lines[0]
    kept = _kept(out)
    res = subprocess.run(_cli(*ARGS, "--workers", "2", "--out-dir", str(out), "--resume"),
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert f"of {kept} batches from the journal" in res.stderr
    assert (out / "runs.csv").read_bytes() == reference.read_bytes()


def test_killed_workers_with_and_without_a_nanny_change_nothing(tmp_path, reference):
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    sched = _scheduler(tmp_path, port)
    nanny = _worker(tmp_path, address, "nanny", nanny=True)
    bare = _worker(tmp_path, address, "bare", nanny=False)
    out = tmp_path / "out"
    try:
        p = subprocess.Popen(_cli(*ARGS, "--scheduler", address, "--out-dir", str(out)),
                             stderr=subprocess.PIPE, text=True, start_new_session=True)
        deadline = time.monotonic() + 300
        while _kept(out) < 15:
            assert p.poll() is None and time.monotonic() < deadline, p.stderr.read()
            time.sleep(0.05)
        (child,) = _children(nanny.pid)
        os.kill(child, signal.SIGKILL)      # the nanny restarts it
        while _kept(out) < 60:
            assert p.poll() is None and time.monotonic() < deadline, p.stderr.read()
            time.sleep(0.05)
        os.killpg(bare.pid, signal.SIGKILL)  # gone for good: its tasks go to the other
        err = p.communicate(timeout=600)[1]
    finally:
        for proc in (bare, nanny, sched):
            _stop(proc)
    assert p.returncode == 0, err
    assert (out / "runs.csv").read_bytes() == reference.read_bytes()
