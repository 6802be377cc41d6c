"""``quadsym campaign`` as a user runs it: Ctrl-C by a real SIGINT to a real process group
(or to the main process alone), a campaign too large for the machine, a huge campaign that
must show progress at once, and a campaign without any knob -- all through the command
line in a subprocess."""
import signal
import subprocess
import sys

import pytest

from campaign_processes import interrupt_and_check, process_tree, start_cli, wait_for_progress
from quadsym.campaign import CampaignSpec, Criteria
from quadsym.campaign.memory import available_bytes, estimate_bytes

LONG = ["campaign", "-n", "4000", "--duration", "20", "--knob", "mass=0.1,attitude=20", "--no-plots"]


@pytest.mark.parametrize("group", [True, False], ids=["process-group", "main-pid-only"])
@pytest.mark.parametrize("workers", [pytest.param("2", marks=pytest.mark.slow), "1"])
def test_ctrl_c_exits_130_with_one_line_and_leaves_no_process(tmp_path, group, workers):
    out = tmp_path / "out"
    p = start_cli(*LONG, "--workers", workers, "--out-dir", str(out))
    lines, _ = wait_for_progress(p, 2)
    assert " 0/8000" not in lines[1]         # runs were flown before the interrupt
    if workers == "2":                       # the pool's workers exist, and must go
        assert len(process_tree(p.pid) - {p.pid}) >= 2
    line, took, _ = interrupt_and_check(p, group)
    assert took < 10
    assert f"nothing was written to {out}" in line and "/8000 flights" in line
    assert not out.exists()


@pytest.mark.parametrize("sig, word", [(signal.SIGTERM, "terminated (SIGTERM)"),
                                       (signal.SIGHUP, "hung up (SIGHUP)")], ids=["TERM", "HUP"])
def test_sigterm_or_sighup_to_the_main_process_stops_the_workers(tmp_path, sig, word):
    """Only the main process gets the signal (kill PID, a batch scheduler): the pool's
    workers must not outlive it."""
    out = tmp_path / "out"
    p = start_cli(*LONG, "--workers", "2", "--out-dir", str(out))
    wait_for_progress(p, 2)
    assert len(process_tree(p.pid) - {p.pid}) >= 2
    line, took, _ = interrupt_and_check(p, False, sig=sig, word=word)
    assert took < 10
    assert line.startswith(f"quadsym campaign: {word} after ") and not out.exists()


@pytest.mark.slow
def test_ten_million_draws_show_progress_at_once_and_stop_on_ctrl_c(tmp_path):
    """-n 10000000 (about 8 GB, checked against MemAvailable first): a progress line at
    once, one with flown runs within the progress period (``--progress-every``, 2 s here;
    10 s by default), then Ctrl-C."""
    need = estimate_bytes(CampaignSpec(n=10_000_000, knobs={"mass": 0.1}), 2)
    if available_bytes() is not None and need > available_bytes():
        # the machine cannot hold it: then the refusal is what the user must see
        p = subprocess.run([sys.executable, "-m", "quadsym.cli", "campaign", "-n", "10000000",
                            "--knob", "mass=0.1", "--out-dir", str(tmp_path / "o")],
                           capture_output=True, text=True, timeout=60)
        assert p.returncode == 2 and "of memory" in p.stderr and len(p.stderr.splitlines()) == 1
        return
    # the same compiled loop, built (or loaded) first: compile time is not what is measured
    warm = subprocess.run([sys.executable, "-m", "quadsym.cli", "campaign", "-n", "1", "--knob", "mass=0.1",
                           "--workers", "1", "--no-plots", "--quiet", "--out-dir", str(tmp_path / "w")],
                          capture_output=True, text=True, timeout=600)
    assert warm.returncode == 0, warm.stderr
    p = start_cli("campaign", "-n", "10000000", "--knob", "mass=0.1", "--workers", "2",
                  "--no-plots", "--progress-every", "2", "--out-dir", str(tmp_path / "o"))
    first, took = wait_for_progress(p, 1, timeout=30)
    assert took < 15, f"first progress line after {took:.1f} s"   # interpreter start-up included
    second, took2 = wait_for_progress(p, 1, timeout=40)
    assert " 0/20000000" not in second[0]
    assert took2 < 2.0 + 5.0, f"second progress line {took2:.1f} s after the first"
    interrupt_and_check(p, group=True)


@pytest.mark.parametrize("argv, needle, remedy", [
    (["-n", "1000000000", "--knob", "mass=0.1"], "of memory and the machine has",
     "draws fit, or split the campaign by seed"),
    (["-n", "100"], "no --knob > 0 given", "give at least one --knob NAME=VALUE, e.g. --knob mass=0.1"),
    (["-n", "100", "--knob", "mass=0.1", "--scheduler", "tcp://127.0.0.1:9"], "unreachable",
     "tcp://127.0.0.1:9"),
])
def test_refusals_are_one_line_and_exit_2_before_any_work(tmp_path, argv, needle, remedy):
    """Each refusal says what is wrong (needle) and what to do or which value (remedy)."""
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "quadsym.cli", "campaign", *argv, "--out-dir", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    assert needle in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert remedy in p.stderr, p.stderr
    assert not out.exists()


def _peak_rss_kib(n, tmp_path, runs=2):
    """Peak RSS (KiB) of ``quadsym campaign -n n`` on one worker (a short horizon), measured
    by a parent process of its own (RUSAGE_CHILDREN covers that one child only): the
    smallest of ``runs`` runs.  What the campaign needs is in every run; a run can take a few
    MB more on a loaded machine (seen once in the full suite under CI: +5 MB in one run of
    N = 10,500, where alone five pairs of runs grew by 7.6-7.8 MB), never less."""
    peaks = []
    for i in range(runs):
        cmd = [sys.executable, "-m", "quadsym.cli", "campaign", "-n", str(n), "--duration", "0.002",
               "--hold", "0.001", "--knob", "mass=0.1", "--workers", "1", "--no-plots", "--quiet",
               "--out-dir", str(tmp_path / f"m{n}-{i}")]
        code = ("import resource, subprocess, sys; subprocess.run(sys.argv[1:], check=True, "
                "stdout=subprocess.DEVNULL); print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")
        p = subprocess.run([sys.executable, "-c", code, *cmd], capture_output=True, text=True, timeout=300)
        assert p.returncode == 0, p.stderr
        peaks.append(int(p.stdout.split()[-1]))
    return min(peaks)


@pytest.mark.slow
def test_memory_estimate_matches_the_measured_growth(tmp_path):
    """The estimate of the N-dependent memory is within 20 % above / 50 % below the
    growth of the real peak RSS from N = 500 to N = 10,500."""
    spec = lambda n: CampaignSpec(n=n, duration=0.002, criteria=Criteria(hold=0.001), knobs={"mass": 0.1})
    _peak_rss_kib(1, tmp_path, runs=1)      # builds the kernels if the cache has none (CasADi)
    measured = (_peak_rss_kib(10_500, tmp_path) - _peak_rss_kib(500, tmp_path)) * 1024
    estimated = estimate_bytes(spec(10_500)) - estimate_bytes(spec(500))
    assert 0.5 * estimated <= measured <= 1.2 * estimated, (measured, estimated)


def test_available_memory_reads_meminfo(tmp_path):
    f = tmp_path / "meminfo"
    f.write_text("MemTotal:       24000000 kB\nMemFree:  100 kB\nMemAvailable:   1234 kB\n")
    assert available_bytes(str(f)) == 1234 * 1024
    f.write_text("MemTotal: 1 kB\n")
    assert available_bytes(str(f)) is None
    assert available_bytes(str(tmp_path / "missing")) is None


def test_progress_lines_in_a_log_come_per_tenth_and_per_period():
    """Not a terminal: a line at 0, at every tenth of the work, and after ``every`` seconds
    without one; the default period is 10 s; a period that is not > 0 is refused by name."""
    import io
    from quadsym.campaign.progress import EVERY, Progress
    assert EVERY == 10.0 and Progress(1, stream=io.StringIO()).every == EVERY
    out, now = io.StringIO(), [100.0]
    bar = Progress(1000, stream=out, every=0.05, clock=lambda: now[0])    # time as the test says
    now[0] += 0.04
    bar.update(1)                     # neither a tenth nor a period: no line
    assert len(out.getvalue().splitlines()) == 1 and " 0/1000 runs" in out.getvalue()
    bar.update(100)                   # a tenth
    now[0] += 0.049
    bar.update(0)                     # not yet a period after the last line
    now[0] += 0.002
    bar.update(1)                     # a period
    lines = out.getvalue().splitlines()
    assert [ln.split("] ")[1].split()[0] for ln in lines] == ["0/1000", "101/1000", "102/1000"], lines
    for bad in (0, -1.0, True, "10"):
        with pytest.raises(ValueError, match=f"every = {bad!r} must be a number of seconds > 0"):
            Progress(1, stream=io.StringIO(), every=bad)


def test_kill_9_of_the_main_process_leaves_no_worker(tmp_path):
    """SIGKILL cannot be handled: the workers must notice their parent is gone and exit
    (Linux: the parent-death signal) instead of running on, re-parented to pid 1."""
    import os
    import time
    from campaign_processes import alive
    p = start_cli(*LONG, "--workers", "2", "--out-dir", str(tmp_path / "out"))
    wait_for_progress(p, 2)
    tree = process_tree(p.pid) - {p.pid}
    assert len(tree) >= 2
    os.kill(p.pid, signal.SIGKILL)
    p.communicate(timeout=10)
    deadline = time.monotonic() + 5
    while alive(tree) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not alive(tree), f"left behind after kill -9: {alive(tree)}"


def test_beside_a_thread_the_workers_come_from_the_fork_server_and_fly_the_same_runs():
    """The command's interrupt watchdog is a thread, so its pool cannot be forked from it:
    the workers come from multiprocessing's fork server (started before the campaign is
    prepared, its imports done once), and fly what one worker flies."""
    code = """
import threading, time
from quadsym.campaign import CampaignSpec, LocalBackend, run_campaign, backends
assert backends.start_method() == "fork"
threading.Thread(target=time.sleep, args=(30,), daemon=True).start()
assert backends.start_method() == "forkserver"
spec = CampaignSpec(n=8, duration=3.0, batch=4, knobs={"mass": 0.1, "attitude": 20})
b = LocalBackend(2)
b.start(spec)
from multiprocessing import forkserver
server = forkserver._forkserver._forkserver_pid
assert server is not None
two = run_campaign(spec, b, progress=False)
one = run_campaign(spec, LocalBackend(1), progress=False)
for c in spec.controllers:
    assert (two.table[c]["final_pos"] == one.table[c]["final_pos"]).all()
    assert list(two.table[c]["failure"]) == list(one.table[c]["failure"])
print("ok", server)
"""
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("ok ")


def test_ctrl_c_while_the_fork_server_imports_is_one_line(tmp_path):
    """The fork server starts before the campaign is prepared and imports numpy, CasADi and
    the loop for about half a second; a Ctrl-C to the process group then is the command's
    alone (the server blocks SIGINT from its start): one line, exit 130, nothing left."""
    import os
    import time
    from campaign_processes import alive

    def server(pid):
        for p in process_tree(pid) - {pid}:
            try:
                with open(f"/proc/{p}/cmdline", "rb") as fh:
                    if b"multiprocessing.forkserver" in fh.read():
                        return p
            except OSError:
                continue
        return None

    p = start_cli(*LONG, "--workers", "2", "--quiet", "--out-dir", str(tmp_path / "out"))
    deadline = time.monotonic() + 60
    while server(p.pid) is None and p.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    assert server(p.pid) is not None, "no fork server started"
    tree = process_tree(p.pid)
    os.killpg(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert err.startswith("quadsym campaign: interrupted")
    deadline = time.monotonic() + 5
    while alive(tree - {p.pid}) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not alive(tree - {p.pid})


def test_a_ctrl_c_while_the_fork_server_is_started_is_not_lost_beside_a_thread():
    """The command's main thread blocks SIGINT while it starts the fork server (the server
    inherits the mask); the kernel hands a Ctrl-C of that moment to another thread of the
    process (numpy's BLAS threads, the watchdog), so the command's own handler must stay in
    place: the interrupt arrives. The server then ignores SIGINT, and its workers ignore it
    without blocking it (their own Ctrl-C rule, and the subprocesses they start)."""
    code = """
import os, signal, threading, time
from concurrent.futures import ProcessPoolExecutor
import multiprocessing
from quadsym.campaign import backends, pool
server = pool._fork_server()
started = server.ensure_running
def starting_and_interrupted():
    started()
    os.kill(os.getpid(), signal.SIGINT)   # the Ctrl-C, while the server is being started
    time.sleep(0.3)
server.ensure_running = starting_and_interrupted
threading.Thread(target=time.sleep, args=(60,), daemon=True).start()
try:
    pid = pool.start_fork_server()
    time.sleep(2)
    raise SystemExit("the Ctrl-C was lost")
except KeyboardInterrupt:
    pass
server.ensure_running = started
pid = server._forkserver_pid
def bits(pid, field):
    with open(f"/proc/{pid}/status") as fh:
        line = next(l for l in fh if l.startswith(field + ":"))
    return bool(int(line.split()[1], 16) & (1 << (signal.SIGINT - 1)))
deadline = time.monotonic() + 60
while not bits(pid, "SigIgn") and time.monotonic() < deadline:   # its imports done
    time.sleep(0.05)
assert bits(pid, "SigIgn") and bits(pid, "SigBlk"), "the server must ignore SIGINT"
assert not bits(os.getpid(), "SigBlk"), "the command's mask must be back"
with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("forkserver"),
                         initializer=backends._init_worker, initargs=(pid, True, None)) as ex:
    worker = ex.submit(os.getpid).result()   # its initializer has run
    ign, blk = bits(worker, "SigIgn"), bits(worker, "SigBlk")
assert ign and not blk, (ign, blk)
print("ok")
"""
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "ok"
