"""Output sets are one consistent set or nothing (issue 9 part 4), through the user's path."""
import json
import os
import re
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from interrupt_helpers import (CLI, drop_root_override, earlier_set, interrupt, leftovers,
                               snapshot, start)
from quadsym.outputs import OutputError, OutputSet, atomic_file


def run(args, cwd, **kw):
    return subprocess.run(CLI + list(args), capture_output=True, text=True, cwd=cwd,
                          env=dict(os.environ, MPLBACKEND="Agg"), **kw)


@pytest.fixture(scope="module")
def band_002_run(shared_reproduce):
    """One earlier ``reproduce --band 0.02`` output set (the session's shared run, copied by
    each test)."""
    return shared_reproduce[0]


@pytest.mark.slow
@pytest.mark.parametrize("to_group", [True, False], ids=["process-group", "main-pid-only"])
def test_interrupted_reproduce_leaves_the_earlier_band_run_whole(tmp_path, band_002_run, to_group):
    import shutil
    out = tmp_path / "section4"
    shutil.copytree(band_002_run, out)
    before = snapshot(out)
    assert json.loads((out / "manifest.json").read_text())["arguments"]["band"] == 0.02
    proc = start(["reproduce", "--relative-band", "0.05", "--duration", "22", "--out-dir", str(out)],
                 cwd=tmp_path)
    # interrupt once the new table1, omega_d_modes, disturbance, filter_scan .md/.json are written
    # (into the set being built): the moment issue 9 saw them mixed with the old set
    for line in proc.stderr:
        if line.startswith("plotting"):
            break
    else:
        raise AssertionError(f"no plotting progress line; rc {proc.wait()}")
    building = [p for p in tmp_path.glob(".quadsym-tmp-section4-*") if (p / "table1.json").exists()]
    assert len(building) == 1      # the new run's table1.json exists, in the set being built
    rc, seconds, err = interrupt(proc, to_group)
    assert rc == 130 and seconds < 5.0 and "Traceback" not in err, err[-2000:]
    assert err.strip().splitlines()[-1] == (
        f"quadsym reproduce: interrupted; the previous contents of {out} are untouched, "
        "nothing of this run was kept")
    assert snapshot(out) == before
    assert json.loads((out / "table1.json").read_text())["relative_band"]["band"] == 0.02
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("args", [
    ["reproduce"],
    ["lyapunov", "--states-per-domain", "2000"],
    ["linearize", "--controller", "pd"],
], ids=lambda a: a[0])
@pytest.mark.parametrize("where", ["out-dir-read-only", "parent-read-only"])
def test_read_only_destination_fails_fast_with_one_line(tmp_path, args, where):
    parent = tmp_path / "p"
    if where == "out-dir-read-only":
        out = parent / "ro"
        before = earlier_set(out)
        os.chmod(out, 0o555)
    else:
        out = parent / "new"
        parent.mkdir()
        before = None
    os.chmod(parent, 0o555 if where == "parent-read-only" else 0o755)
    try:
        t0 = time.monotonic()
        res = subprocess.run(CLI + args + ["--out-dir", str(out)], capture_output=True, text=True,
                             cwd=tmp_path, preexec_fn=drop_root_override)
        seconds = time.monotonic() - t0
    finally:
        os.chmod(parent, 0o755)
        if out.exists():
            os.chmod(out, 0o755)
    assert res.returncode == 2, res.stderr
    assert seconds < 2.0, seconds
    assert res.stderr.count("\n") == 1, res.stderr
    assert re.match(rf"quadsym {args[0]}: error: out-dir {re.escape(str(out))}: .*not writable",
                    res.stderr), res.stderr
    if before is not None:
        assert snapshot(out) == before
    else:
        assert not out.exists()


def test_simulate_into_a_read_only_folder_fails_fast(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o555)
    t0 = time.monotonic()
    res = subprocess.run(CLI + ["simulate", "--out", str(ro / "x.csv")], capture_output=True,
                         text=True, preexec_fn=drop_root_override)
    os.chmod(ro, 0o755)
    assert res.returncode == 2 and time.monotonic() - t0 < 2.0
    assert res.stderr.strip().endswith(f"directory {ro} is not writable")
    assert res.stderr.count("\n") == 1


def test_a_folder_of_user_files_is_refused_and_kept(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("my notes\n")
    res = run(["linearize", "--controller", "pd", "--out-dir", str(out)], tmp_path)
    assert res.returncode == 2 and res.stderr.count("\n") == 1
    assert "holds no quadsym output set (manifest.json missing)" in res.stderr
    assert [p.name for p in out.iterdir()] == ["notes.txt"]


@pytest.mark.slow
def test_pd_then_ft_into_one_folder_leaves_only_the_ft_set(tmp_path):
    out = tmp_path / "lin"
    assert run(["linearize", "--controller", "pd", "--duration", "3", "--out-dir", str(out)],
               tmp_path).returncode == 0
    assert (out / "poles_pd.png").exists()
    res = run(["linearize", "--controller", "ft", "--duration", "3", "--operating-points", "20",
               "--out-dir", str(out)], tmp_path)
    assert res.returncode == 0, res.stderr
    names = sorted(p.name for p in out.iterdir())
    assert names == ["linearize.json", "linearize.md", "manifest.json", "poles_ft.png"]
    m = json.loads((out / "manifest.json").read_text())
    assert m["command"] == "linearize" and m["arguments"]["controller"] == "ft"
    assert m["files"] == ["linearize.json", "linearize.md", "poles_ft.png"]
    assert json.loads((out / "linearize.json").read_text())["controller"] == "ft"
    assert leftovers(tmp_path) == []


@pytest.mark.slow
def test_two_commands_at_once_into_one_folder_never_mix(tmp_path):
    out = tmp_path / "lin"
    procs = [start(["linearize", "--controller", c, "--duration", "3", "--operating-points", "20",
                    "--out-dir", str(out)], cwd=tmp_path) for c in ("pd", "ft")]
    for p in procs:
        _, err = p.communicate(timeout=600)
        assert p.returncode == 0, err[-2000:]
    m = json.loads((out / "manifest.json").read_text())
    present = sorted(p.name for p in out.iterdir() if p.name != "manifest.json")
    assert present == m["files"]
    c = m["arguments"]["controller"]
    assert json.loads((out / "linearize.json").read_text())["controller"] == c
    assert set(present) == ({"linearize.json", "linearize.md"}
                            | ({"poles_pd.png", "bode_pd.png", "step_pd.png", "disturbance_pd.png"} if c == "pd"
                               else {"poles_ft.png"}))
    assert leftovers(tmp_path) == []


WRITER = textwrap.dedent("""
    import sys, time
    from quadsym.outputs import OutputSet
    who, dest, rounds = sys.argv[1], sys.argv[2], int(sys.argv[3])
    for r in range(rounds):
        with OutputSet(dest, "stress", dict(who=who, round=r)) as out:
            for k in range(20):
                (out.path / f"{who}_{k}.txt").write_text(f"{who} {r}\\n")
                time.sleep(0.001)
""")


def test_many_processes_replacing_one_set_never_mix(tmp_path):
    """Six real processes, 15 sets each, into one folder; a reader checks it throughout."""
    dest = tmp_path / "set"
    procs = [subprocess.Popen([sys.executable, "-c", WRITER, f"w{i}", str(dest), "15"],
                              stderr=subprocess.PIPE, text=True) for i in range(6)]
    checked = 0
    while any(p.poll() is None for p in procs):
        try:
            m = json.loads((dest / "manifest.json").read_text())
            names = sorted(os.listdir(dest))
        except FileNotFoundError:
            time.sleep(0.001)
            continue          # between two renames (no exchange syscall): nothing, not a mix
        who = m["arguments"]["who"]
        if names != sorted(m["files"] + ["manifest.json"]):
            # the folder was swapped between the two reads: it must then be another whole set
            m2 = json.loads((dest / "manifest.json").read_text())
            assert m2["arguments"]["who"] != who or m2["arguments"]["round"] != m["arguments"]["round"]
            continue
        assert all(n.startswith(who + "_") for n in m["files"])
        checked += 1
        time.sleep(0.001)     # poll, do not spin: the writers need the two cores
    for p in procs:
        assert p.returncode == 0, p.stderr.read()
    m = json.loads((dest / "manifest.json").read_text())
    assert sorted(os.listdir(dest)) == sorted(m["files"] + ["manifest.json"])
    assert len(m["files"]) == 20 and m["version"] and m["time"]
    assert leftovers(tmp_path) == []
    assert checked > 0


def test_output_set_in_process_commit_abort_and_policy(tmp_path):
    dest = tmp_path / "d"
    with OutputSet(dest, "t", dict(a=1), seed=7) as out:
        (out.path / "x.txt").write_text("1")
        assert not dest.exists()                     # nothing visible before completion
    m = json.loads((dest / "manifest.json").read_text())
    assert (m["command"], m["arguments"], m["seed"], m["files"]) == ("t", {"a": 1}, 7, ["x.txt"])
    with pytest.raises(RuntimeError):
        with OutputSet(dest, "t", dict(a=2)) as out:
            (out.path / "y.txt").write_text("2")
            raise RuntimeError("a failed run")
    assert sorted(os.listdir(dest)) == ["manifest.json", "x.txt"]
    (tmp_path / "file").write_text("")
    with pytest.raises(OutputError, match="exists and is not a folder"):
        OutputSet(tmp_path / "file", "t")
    assert leftovers(tmp_path) == []


def test_atomic_file_replaces_whole_or_keeps_the_old(tmp_path):
    target = tmp_path / "a.csv"
    target.write_text("old\n")
    with pytest.raises(KeyboardInterrupt):
        with atomic_file(target) as tmp:
            Path(tmp).write_text("half")
            raise KeyboardInterrupt
    assert target.read_text() == "old\n" and leftovers(tmp_path) == []
    with atomic_file(target) as tmp:
        Path(tmp).write_text("new\n")
    assert target.read_text() == "new\n" and leftovers(tmp_path) == []
    with pytest.raises(OutputError, match="does not exist"):
        with atomic_file(tmp_path / "no" / "x.csv"):
            pass


@pytest.mark.slow
def test_sigint_at_any_moment_of_a_swap_leaves_one_whole_set(tmp_path):
    """20 SIGINTs at random moments into a process that replaces a 300-file set in a loop
    (so many land inside a swap and the deletion of the old set): afterwards the folder
    is always one whole set, and no temporary folder is left."""
    import random
    import signal
    dest = tmp_path / "set"
    script = (WRITER.replace("range(20)", "range(300)").replace("time.sleep(0.001)", "pass")
              .replace("for r in range(rounds):", "print('ready', flush=True)\nfor r in range(rounds):"))
    rng = random.Random(4)
    for k in range(20):
        p = subprocess.Popen([sys.executable, "-c", script, f"w{k}", str(dest), "1000"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert p.stdout.readline() == "ready\n"       # imported and about to write sets
        time.sleep(rng.uniform(0, 0.7))               # a random moment of its work
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=60)
        assert p.returncode != 0 and "KeyboardInterrupt" in err
        if not dest.exists():
            continue
        m = json.loads((dest / "manifest.json").read_text())
        assert sorted(os.listdir(dest)) == sorted(m["files"] + ["manifest.json"])
        who, rnd = m["arguments"]["who"], m["arguments"]["round"]
        assert len(m["files"]) == 300
        assert {(dest / f).read_text() for f in m["files"]} == {f"{who} {rnd}\n"}
        assert leftovers(tmp_path) == []
