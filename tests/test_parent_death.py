"""Processes quadsym starts die with the process that started them, even by ``kill -9``.

A real parent process starts the child the way the command does (the figure process that
``reproduce`` forks, the workers of the native builds), then is killed with SIGKILL,
which it cannot handle; the child must not go on (and write files) re-parented to pid 1.
"""
import os
import signal
import subprocess
import sys
import textwrap
import time

FIGURES = textwrap.dedent("""
    import os, signal, sys, time
    from quadsym.report import BackgroundFigures
    marker = sys.argv[1]
    def task():
        time.sleep(3.0)
        open(marker, "w").write("drawn after the parent died")
    figs = BackgroundFigures([task])
    print(figs.pid, flush=True)
    time.sleep(0.5)
    os.kill(os.getpid(), signal.SIGKILL)
""")


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split(") ")[1][0] != "Z"
    except OSError:
        return False


def test_the_figure_process_dies_with_its_parent(tmp_path):
    marker = tmp_path / "late.png"
    res = subprocess.run([sys.executable, "-c", FIGURES, str(marker)], capture_output=True,
                         text=True, timeout=60, env=dict(os.environ, MPLBACKEND="Agg"))
    assert res.returncode == -signal.SIGKILL, res.stderr
    child = int(res.stdout.split()[0])
    deadline = time.monotonic() + 5
    while _alive(child) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(child)
    time.sleep(3.5)
    assert not marker.exists()


def test_die_with_parent_exits_when_the_parent_is_already_gone():
    code = ("import os; from quadsym.interrupts import die_with_parent; "
            "die_with_parent(os.getppid() + 999999); print('still here')")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert res.returncode == 1 and "still here" not in res.stdout
