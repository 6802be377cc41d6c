"""Helpers of the interrupt and output-set tests: real commands in real process groups."""
import ctypes
import hashlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

CLI = [sys.executable, "-m", "quadsym.cli"]


def start(args, cwd=None, **kw):
    """``python -m quadsym.cli ARGS`` in its own session and process group."""
    return subprocess.Popen(CLI + list(args), stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True, cwd=cwd,
                            env=dict(os.environ, MPLBACKEND="Agg"), **kw)


def _pipes(pid):
    n = 0
    try:
        fds = os.listdir(f"/proc/{pid}/fd")
    except OSError:
        return 0
    for fd in fds:
        try:
            n += os.readlink(f"/proc/{pid}/fd/{fd}").startswith("pipe:")
        except OSError:
            pass
    return n


def wait_until_main_runs(proc, timeout=60.0):
    """Block until quadsym.cli.main has installed its interrupt watchdog.

    The watchdog's wakeup pipe is the process's third and fourth pipe (stdout and stderr
    are the first two; stdin is /dev/null): from then on a SIGINT is the command's to
    handle, not an interrupt of the interpreter's start-up imports.
    """
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc.poll() is not None:
            raise AssertionError(f"the command ended (rc {proc.returncode}) before it was "
                                 f"interrupted: {proc.stderr.read()[-2000:]}")
        if _pipes(proc.pid) >= 4:
            return
        time.sleep(0.02)
    raise AssertionError("the command's main() did not start")


def cpu_seconds(pid):
    """User + system CPU time (s) that process ``pid`` has used (0 if it is gone)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_bytes()
    except OSError:
        return 0.0
    fields = stat[stat.rfind(b")") + 2:].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def wait_until_working(proc, cpu_s=1.0, timeout=300.0):
    """Block until the command's main process has used ``cpu_s`` seconds of CPU: past its
    start-up and parsing, into the work, however loaded the machine is (CPU time, not wall
    time).  Fails if the command ends first, or after ``timeout`` wall seconds."""
    wait_until_main_runs(proc, timeout)
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc.poll() is not None:
            raise AssertionError(f"the command ended (rc {proc.returncode}) before it was "
                                 f"interrupted: {proc.stderr.read()[-2000:]}")
        if cpu_seconds(proc.pid) >= cpu_s:
            return
        time.sleep(0.02)
    raise AssertionError(f"the command did not use {cpu_s} s of CPU in {timeout} s")


def interrupt(proc, to_group, timeout=30.0, sig=signal.SIGINT):
    """``sig`` (SIGINT: Ctrl-C in a shell) to the process group or to the main pid only.

    Returns (returncode, seconds from the signal to the exit, stderr).
    """
    t0 = time.monotonic()
    if to_group:
        os.killpg(proc.pid, sig)
    else:
        os.kill(proc.pid, sig)
    _, err = proc.communicate(timeout=timeout)
    return proc.returncode, time.monotonic() - t0, err


def group_alive(pgid, wait=3.0):
    """True if a live (non-zombie) process of group ``pgid`` remains after ``wait`` s."""
    end = time.monotonic() + wait
    while True:
        alive = []
        for name in os.listdir("/proc"):
            if not name.isdigit():
                continue
            try:
                stat = Path(f"/proc/{name}/stat").read_bytes()
            except OSError:
                continue
            fields = stat[stat.rfind(b")") + 2:].split()
            if int(fields[2]) == pgid and fields[0] != b"Z":
                alive.append(int(name))
        if not alive or time.monotonic() > end:
            return alive
        time.sleep(0.05)


def snapshot(path):
    """{relative path: sha256} of every file under ``path`` (or of the file itself)."""
    path = Path(path)
    if path.is_file():
        return {path.name: hashlib.sha256(path.read_bytes()).hexdigest()}
    return {str(p.relative_to(path)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(path.rglob("*")) if p.is_file()}


def leftovers(parent):
    """Temporary outputs (folders or files) left in ``parent``."""
    return [p.name for p in Path(parent).iterdir()
            if p.name.startswith(".quadsym-tmp-") or p.name.endswith(".tmp")]


def drop_root_override():
    """preexec_fn: as root, drop CAP_DAC_OVERRIDE/READ_SEARCH so file modes apply to the
    child (root ignores a read-only folder otherwise); a no-op for other users."""
    if os.geteuid() != 0:
        return
    libc = ctypes.CDLL(None, use_errno=True)
    for cap in (1, 2):          # CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH
        if libc.prctl(24, cap, 0, 0, 0) != 0:   # PR_CAPBSET_DROP: gone after exec
            raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP)")


def earlier_set(path, marker="earlier run"):
    """A stand-in earlier output set at ``path`` (a manifest and one file)."""
    path = Path(path)
    path.mkdir(parents=True)
    (path / "manifest.json").write_text('{"command": "earlier", "files": ["old.txt"]}\n')
    (path / "old.txt").write_text(marker + "\n")
    return snapshot(path)
