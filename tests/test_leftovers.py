"""Leftovers of runs killed with kill -9: a later run clears them, never a live run's.

Through the user's path: a real ``quadsym lyapunov`` killed with SIGKILL while it builds
its output set, then another command run beside it.
"""
import os
import signal
import subprocess
import sys
import time

from interrupt_helpers import start, wait_until_working
from quadsym import leftovers


def _run(*args, cwd):
    return subprocess.run([sys.executable, "-m", "quadsym.cli", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def test_a_later_run_clears_what_a_killed_run_left_and_says_so(tmp_path):
    proc = start(["lyapunov", "--out-dir", str(tmp_path / "o")], cwd=tmp_path)
    wait_until_working(proc, cpu_s=1.5)
    deadline = time.monotonic() + 30
    while not list(tmp_path.glob(".quadsym-tmp-o-*")) and time.monotonic() < deadline:
        time.sleep(0.1)
    left = [p.name for p in tmp_path.glob(".quadsym-tmp-o-*")]
    assert len(left) == 1
    os.killpg(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=10)
    assert (tmp_path / left[0]).exists()            # kill -9 leaves it
    alive = tmp_path / f".quadsym-tmp-x-{leftovers.owner_tag()}-live1234"   # this process: alive
    alive.mkdir()
    untagged = tmp_path / ".quadsym-tmp-y-abcd1234"                          # no owner: kept
    untagged.mkdir()
    res = _run("export-c", "--out-dir", tmp_path / "c", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert not (tmp_path / left[0]).exists()
    assert alive.exists() and untagged.exists()
    assert res.stderr.splitlines()[0] == (
        f"quadsym: cleared 1 leftover of ended runs in {tmp_path}: {left[0]}")


def test_owner_alive_tells_a_reused_pid_from_the_owner(tmp_path):
    p = subprocess.Popen(["sleep", "30"])
    start = leftovers._start_time(p.pid)
    name = f".build-x-p{p.pid}s{start}-abcd"
    assert leftovers.owner_alive(name) is True
    assert leftovers.owner_alive(f".build-x-p{p.pid}s{start + 1}-abcd") is False   # another process
    p.kill()
    p.wait()
    assert leftovers.owner_alive(name) is False
    assert leftovers.owner_alive(".build-x-abcd") is None
    (tmp_path / name).mkdir()
    (tmp_path / name / "partial.c").write_text("int x;")
    assert leftovers.clear_dead(tmp_path, (".build-",), announce=False) == [name]
    assert not (tmp_path / name).exists()
