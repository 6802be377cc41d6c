"""Helpers of the campaign tests that drive real processes: the CLI in a subprocess,
interrupts by real signals, and the processes left behind (read from /proc)."""
import os
import signal
import subprocess
import sys
import time

#: A progress line of ``quadsym campaign`` on stderr.
PROGRESS_PREFIX = "campaign ["


def start_cli(*args, env=None):
    """``python -m quadsym.cli ARGS`` in its own session (process group = its pid)."""
    # -X faulthandler: a process that hangs is made to print its threads' stacks (SIGABRT)
    return subprocess.Popen([sys.executable, "-X", "faulthandler", "-m", "quadsym.cli", *args],
                            stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True, env=env)


def wait_for_progress(p, lines=2, timeout=120):
    """Read ``lines`` progress lines of ``p``'s stderr (the second one shows flown runs);
    return them and the seconds it took.  Fails if ``p`` ends or prints something else."""
    t0 = time.monotonic()
    got = []
    while len(got) < lines:
        assert time.monotonic() - t0 < timeout, f"no progress within {timeout} s: {got}"
        line = p.stderr.readline()
        assert line, f"process ended (rc {p.poll()}) before {lines} progress lines: {got}"
        assert line.startswith(PROGRESS_PREFIX), f"not a progress line: {line!r}"
        got.append(line.rstrip("\n"))
    return got, time.monotonic() - t0


def _stat(pid):
    with open(f"/proc/{pid}/stat") as fh:
        fields = fh.read().rsplit(")", 1)[1].split()
    return int(fields[1]), int(fields[2])   # ppid, pgrp


def process_tree(root):
    """Pids in the process group ``root`` or descending from ``root`` (from /proc)."""
    parent, group = {}, set()
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                ppid, pgrp = _stat(int(d))
            except (OSError, ValueError, IndexError):
                continue
            parent[int(d)] = ppid
            if pgrp == root:
                group.add(int(d))
    out = set(group)
    changed = True
    while changed:
        changed = False
        for pid, ppid in parent.items():
            if pid not in out and (ppid == root or ppid in out):
                out.add(pid)
                changed = True
    return out


def alive(pids):
    """The pids of ``pids`` that still run (zombies count as gone)."""
    left = []
    for pid in pids:
        try:
            with open(f"/proc/{pid}/stat") as fh:
                state = fh.read().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            left.append(pid)
    return left


def interrupt_and_check(p, group, timeout=15, sig=signal.SIGINT, word="interrupted"):
    """Send ``sig`` (SIGINT) to ``p``'s process group (``group``) or to ``p`` alone; require
    exit 128 + sig within ``timeout`` s, one line on stderr after the progress lines, naming
    the signal (``word``) and what was kept, no traceback, and no process of its tree left.
    Returns that line."""
    tree = process_tree(p.pid) - {p.pid}
    t0 = time.monotonic()
    if group:
        os.killpg(p.pid, sig)
    else:
        os.kill(p.pid, sig)
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.kill(p.pid, signal.SIGABRT)       # faulthandler prints where it hangs
        try:
            _, err = p.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            err = ""
        os.killpg(p.pid, signal.SIGKILL)
        p.communicate()
        raise AssertionError(f"still running {timeout} s after SIGINT; stacks:\n{err[-6000:]}")
    took = time.monotonic() - t0
    assert p.returncode == 128 + sig, (p.returncode, err)
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith(PROGRESS_PREFIX)]
    assert len(lines) == 1, err
    assert word in lines[0] and "nothing was written" in lines[0], lines[0]
    deadline = time.monotonic() + 5
    while alive(tree) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not alive(tree), f"left behind: {alive(tree)} of {sorted(tree)}"
    assert not alive(process_tree(p.pid) - {p.pid})
    return lines[0], took, tree
