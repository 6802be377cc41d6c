"""Ctrl-C (issue 9 part 3): every long command, a real SIGINT to a real process.

Each command runs as ``python -m quadsym.cli`` in its own process group over an earlier
output (a set, or a file); it is interrupted while it works, either as a shell's Ctrl-C
does (SIGINT to the whole group) or with SIGINT to the main pid only.  Expected: exit 130
within a few seconds, one line on stderr that says it was interrupted and what was kept,
no traceback, no process of the group left, the earlier output byte for byte as it was,
and no temporary file or folder left beside it.
"""

import signal

import pytest

from interrupt_helpers import (earlier_set, group_alive, interrupt, leftovers, snapshot, start,
                               wait_until_working)

#: command -> (arguments, output flag, output is a folder); each runs for many seconds
LONG = {
    "reproduce": (["reproduce"], "--out-dir", True),
    "lyapunov": (["lyapunov", "--states-per-domain", "200000"], "--out-dir", True),
    "linearize": (["linearize", "--controller", "ft", "--operating-points", "20000", "--duration", "60"],
                  "--out-dir", True),
    "sil": (["sil", "--duration", "100"], "--out", False),
    "simulate": (["simulate", "--integrator", "cvodes", "--duration", "100"], "--out", False),
    "precision": (["precision"], "--out-dir", True),
}
#: the commands whose interrupt is tested elsewhere, or that have no long work to interrupt
ELSEWHERE = {"campaign": "tests/test_campaign_interrupt.py (workers, journal, resume)",
             "export-c": "a few seconds of generation and compilation",
             "params": "instant: reads and writes one parameter file"}


def test_every_command_of_the_parser_is_covered():
    """The command list comes from the parser itself, so a new command cannot go untested."""
    import argparse

    from quadsym.cli import build_parser
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    assert set(sub.choices) == set(LONG) | set(ELSEWHERE)
#: the commands whose interrupt takes over 2.5 s (more set-up before the work): -m slow
SLOW = ("simulate", "lyapunov")


@pytest.mark.parametrize("to_group", [True, False], ids=["process-group", "main-pid-only"])
@pytest.mark.parametrize("command", [pytest.param(c, marks=pytest.mark.slow) if c in SLOW else c
                                     for c in LONG])
def test_interrupt_exits_130_with_one_line_and_keeps_the_earlier_output(tmp_path, command,
                                                                        to_group):
    args, flag, is_dir = LONG[command]
    out = tmp_path / ("out" if is_dir else "out.csv")
    if is_dir:
        before = earlier_set(out)
    else:
        out.write_text("t,x\n0,1\n")
        before = snapshot(out)
    proc = start(args + [flag, str(out)], cwd=tmp_path)
    wait_until_working(proc, cpu_s=1.5)   # into the work (parsing is done in ms)
    rc, seconds, err = interrupt(proc, to_group)
    lines = err.strip().splitlines()
    assert rc == 130, err[-3000:]
    assert seconds < 5.0, seconds
    assert "Traceback" not in err, err[-3000:]
    assert lines[-1].startswith(f"quadsym {command}: interrupted; "), lines[-1]
    assert f"the previous contents of {out} are untouched" in lines[-1]
    assert sum("interrupted" in ln for ln in lines) == 1
    assert group_alive(proc.pid) == []
    assert snapshot(out) == before
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("sig, word", [(signal.SIGTERM, "terminated (SIGTERM)"),
                                       (signal.SIGHUP, "hung up (SIGHUP)")], ids=["TERM", "HUP"])
@pytest.mark.parametrize("to_group", [True, False], ids=["process-group", "main-pid-only"])
@pytest.mark.parametrize("command", ["reproduce", "sil", "linearize"])
def test_sigterm_and_sighup_end_a_command_like_ctrl_c(tmp_path, command, to_group, sig, word):
    """kill, systemd, a batch scheduler or a closed terminal: exit 128 + the signal, one
    line naming it, the earlier output kept, no process and no temporary folder left."""
    args, flag, is_dir = LONG[command]
    out = tmp_path / ("out" if is_dir else "out.csv")
    if is_dir:
        before = earlier_set(out)
    else:
        out.write_text("t,x\n0,1\n")
        before = snapshot(out)
    proc = start(args + [flag, str(out)], cwd=tmp_path)
    wait_until_working(proc, cpu_s=1.5)
    rc, seconds, err = interrupt(proc, to_group, sig=sig)
    lines = err.strip().splitlines()
    assert rc == 128 + sig, err[-3000:]
    assert seconds < 5.0, seconds
    assert "Traceback" not in err, err[-3000:]
    assert lines[-1].startswith(f"quadsym {command}: {word}; "), lines[-1]
    assert group_alive(proc.pid) == []
    assert snapshot(out) == before
    assert leftovers(tmp_path) == []


def test_interrupt_before_any_output_says_nothing_was_written(tmp_path):
    proc = start(["lyapunov", "--out-dir", str(tmp_path / "new")], cwd=tmp_path)
    wait_until_working(proc, cpu_s=1.0)
    rc, seconds, err = interrupt(proc, to_group=True)
    assert rc == 130 and seconds < 5.0 and "Traceback" not in err
    assert err.strip().splitlines()[-1] == (
        f"quadsym lyapunov: interrupted; nothing was written ({tmp_path / 'new'} does not exist)")
    assert not (tmp_path / "new").exists() and leftovers(tmp_path) == []


def test_the_command_loads_no_heavy_module_before_its_interrupt_handling():
    """``quadsym.cli`` imports neither numpy nor CasADi at import time (the package's names
    load on first use), so from the first line of quadsym that runs, a Ctrl-C is handled:
    the window left is the interpreter's own start-up (site, .pth files)."""
    import subprocess
    import sys
    code = ("import sys, signal, quadsym.cli\n"
            "heavy = [m for m in ('numpy', 'casadi', 'matplotlib', 'scipy') if m in sys.modules]\n"
            "print(heavy)\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[]"


SWALLOWED = """
import argparse, os, signal, sys, time
import quadsym.cli as cli
signal.signal(signal.SIGINT, cli._interrupted_while_starting)   # as the command itself does

def swallowing_call(args):
    # what SWIG's argument conversion does with a Ctrl-C inside a CasADi call: the
    # KeyboardInterrupt is cleared and another error raised in its place
    try:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(2.0)
    except KeyboardInterrupt:
        raise {error}("Wrong number or type of arguments for function 'Function_call'.")
    return 0

class Parser:
    def __init__(self, load=None):
        pass

    def parse_args(self, argv):
        return argparse.Namespace(command="linearize", out_dir={out!r}, func=swallowing_call)

cli.build_parser = Parser
sys.exit(cli.main(["linearize"]))
"""


@pytest.mark.parametrize("error", ["NotImplementedError", "ValueError", "TypeError"])
def test_an_interrupt_a_c_extension_turned_into_another_error_is_still_an_interrupt(tmp_path,
                                                                                   error):
    import subprocess
    import sys
    code = SWALLOWED.format(error=error, out=str(tmp_path / "new"))
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert res.returncode == 130, res.stderr
    assert "Traceback" not in res.stderr
    assert res.stderr.strip().splitlines() == [
        f"quadsym linearize: interrupted; nothing was written ({tmp_path / 'new'} does not exist)"]


#: Makes every Thread.start() return 50 ms late, as on a loaded machine.
SLOW_THREAD_START = """
import threading
_start = threading.Thread.start
def _slow_start(self):
    _start(self)
    time.sleep(0.05)
threading.Thread.start = _slow_start
"""


@pytest.mark.parametrize("slow_start", [False, True])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupt_inside_a_weakref_callback_is_not_lost_or_printed(tmp_path, sig, slow_start):
    """A signal whose KeyboardInterrupt is raised inside a callback the garbage collector
    runs (matplotlib's transforms use weakref callbacks) would be "Exception ignored",
    printed with a traceback and lost; quadsym raises it again in the main thread, also when
    starting the thread that does so is slow (a loaded machine: the full suite once lost it)."""
    import subprocess
    import sys
    code = f"""
import os, signal, sys, time, weakref
{SLOW_THREAD_START if slow_start else ""}
from quadsym import interrupts
interrupts.install_handlers()
class Node: pass
def callback(_):
    os.kill(os.getpid(), {int(sig)})    # the signal arrives while the callback runs
    for _ in range(10 ** 5):             # ... and its handler raises here
        pass
n = Node()
ref = weakref.ref(n, callback)
try:
    del n                                # the callback runs now
    time.sleep(2.0)
    print("lost", file=sys.stderr)
except KeyboardInterrupt:
    print("caught", interrupts.received_signal(), file=sys.stderr)
"""
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                         cwd=tmp_path)
    assert res.stderr.strip() == f"caught {int(sig)}", res.stderr


@pytest.mark.slow
def test_a_suite_started_with_sigint_ignored_still_tests_ctrl_c(tmp_path):
    """A non-interactive shell starts background jobs with SIGINT ignored, which their
    children inherit (``python3 -m pytest -q &`` in a script): conftest restores it, so the
    Ctrl-C tests still reach a command that handles it."""
    import subprocess
    import sys
    from pathlib import Path
    test = "tests/test_interrupts.py::test_interrupt_before_any_output_says_nothing_was_written"
    res = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-n", "0", test],
                         cwd=Path(__file__).resolve().parents[1], capture_output=True, text=True,
                         timeout=300, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-2000:]
    assert "1 passed" in res.stdout
