"""Long campaigns that lose nothing (issue 21, part 2): the journal and ``--resume``.

A campaign is interrupted at a random point (SIGINT to the group, SIGTERM to the main
process only, or kill -9 of the whole group), then the same command with ``--resume``
finishes it: runs.csv is byte for byte that of an uninterrupted run, and summary.json
equal but for the wall time.  Through the CLI in real processes.  Unit tests of the
journal's records: a torn tail or a flipped byte ends the journal at the last intact
record.
"""
import json
import os
import random
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from quadsym.campaign import journal as J

ARGS = ["-n", "1600", "--batch", "8", "--knob", "mass=0.1,attitude=30", "--duration", "20",
        "--seed", "3", "--no-plots", "--quiet"]


def _cmd(out, *extra):
    return [sys.executable, "-m", "quadsym.cli", "campaign", *ARGS, "--out-dir", str(out), *extra]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("resume_ref") / "ref"
    res = subprocess.run(_cmd(out, "--workers", "2"), capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert not J.pending_folder(out).exists()       # removed once the set is in place
    return out


def _kept_batches(out):
    return len(J.read_records(J.pending_folder(out) / "journal.bin")[0])


def _interrupt(out, how, at_batches, workers):
    p = subprocess.Popen(_cmd(out, "--workers", str(workers)), stderr=subprocess.PIPE,
                         text=True, start_new_session=True)
    deadline = time.monotonic() + 300
    while _kept_batches(out) < at_batches:
        assert p.poll() is None, p.stderr.read()
        assert time.monotonic() < deadline
        time.sleep(0.02)
    if how == "SIGINT-group":
        os.killpg(p.pid, signal.SIGINT)
    elif how == "SIGTERM-main":
        os.kill(p.pid, signal.SIGTERM)
    else:
        os.killpg(p.pid, signal.SIGKILL)
    err = p.communicate(timeout=60)[1]
    return p.returncode, err


def _summary(path):
    s = json.loads((path / "summary.json").read_text())
    s.pop("wall_s")
    return s


@pytest.mark.parametrize("how,workers", [("SIGINT-group", 2), ("SIGTERM-main", 1), ("KILL-group", 2)])
def test_an_interrupted_campaign_resumes_to_the_uninterrupted_result(tmp_path, reference, how, workers):
    out = tmp_path / "out"
    at = random.Random(how).randint(3, 60)              # a random point, reproducible
    rc, err = _interrupt(out, how, at, workers)
    if how == "KILL-group":
        assert rc == -signal.SIGKILL
    else:
        assert rc == {"SIGINT-group": 130, "SIGTERM-main": 143}[how], err
        lines = [ln for ln in err.strip().splitlines() if ln.startswith("quadsym campaign:")]
        assert len(lines) == 1, err
        assert "kept" in lines[0] and "--resume" in lines[0] and "Traceback" not in err, err
    kept = _kept_batches(out)
    assert kept >= at and not (out / "runs.csv").exists()
    res = subprocess.run(_cmd(out, "--workers", "2", "--resume"), capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 0, res.stderr
    assert "resuming:" in res.stderr and f"of {kept} batches" in res.stderr, res.stderr
    assert (out / "runs.csv").read_bytes() == (reference / "runs.csv").read_bytes()
    assert _summary(out) == _summary(reference)
    assert not J.pending_folder(out).exists()


def test_resume_with_other_arguments_is_refused_in_one_line(tmp_path):
    out = tmp_path / "out"
    rc, _ = _interrupt(out, "SIGINT-group", 2, 1)
    assert rc == 130
    cmd = _cmd(out, "--workers", "1", "--resume")
    cmd[cmd.index("--seed") + 1] = "4"
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert res.returncode == 2, res.stderr
    assert res.stderr.count("\n") == 1 and "seed" in res.stderr and "differ" in res.stderr, res.stderr
    assert _kept_batches(out) >= 2                  # the journal is kept for the right command


def test_resume_without_a_journal_starts_afresh_and_says_so(tmp_path):
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "quadsym.cli", "campaign", "-n", "4", "--knob", "mass=0.1",
           "--duration", "3", "--workers", "1", "--no-plots", "--quiet", "--out-dir", str(out),
           "--resume"]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and "no interrupted campaign journal" in res.stderr, res.stderr


def _records(path, n=4):
    jr, note = J.Journal.open(path, {"a": 1}, resume=False)
    assert note is None
    for i in range(n):
        draws = {"m": np.arange(2.0) + i}
        jr.append((2 * i, 2 * i + 2), (draws, [(np.full((2, 3), i + 0.5), None),
                                               (np.full((2, 3), np.nan), "boom")]))
    jr.close()
    return J.pending_folder(path) / "journal.bin"


def test_the_records_round_trip_exactly(tmp_path):
    f = _records(tmp_path / "dest")
    recs, good = J.read_records(f)
    assert good == f.stat().st_size and sorted(recs) == [(0, 2), (2, 4), (4, 6), (6, 8)]
    draws, results = recs[(4, 6)]
    assert np.array_equal(draws["m"], [2.0, 3.0])
    assert np.array_equal(results[0][0], np.full((2, 3), 2.5)) and results[0][1] is None
    assert np.isnan(results[1][0]).all() and results[1][1] == "boom"


def test_a_torn_or_corrupt_record_ends_the_journal_there(tmp_path):
    f = _records(tmp_path / "dest")
    data = f.read_bytes()
    f.write_bytes(data[:len(data) - 7])                          # a kill during the last append
    recs, good3 = J.read_records(f)
    assert sorted(recs) == [(0, 2), (2, 4), (4, 6)] and good3 < len(data) - 7
    flipped = bytearray(data)
    flipped[good3 // 2] ^= 0x40                                  # a bit flip in record 2
    f.write_bytes(bytes(flipped))
    recs, _ = J.read_records(f)
    assert len(recs) < 3 and all(k in [(0, 2), (2, 4)] for k in recs)
    # resuming truncates the torn tail and appends after the last intact record
    f.write_bytes(data[:len(data) - 7])
    jr, note = J.Journal.open(tmp_path / "dest", {"a": 1}, resume=True)
    assert sorted(jr.records) == [(0, 2), (2, 4), (4, 6)] and "resuming: 6 draws of 3" in note
    jr.append((6, 8), ({"m": np.zeros(2)}, [(np.zeros((2, 3)), None)] * 2))
    jr.close()
    assert sorted(J.read_records(f)[0]) == [(0, 2), (2, 4), (4, 6), (6, 8)]


def test_a_second_live_run_keeps_no_journal_and_says_so(tmp_path):
    first, _ = J.Journal.open(tmp_path / "dest", {"a": 1}, resume=False)
    second, note = J.Journal.open(tmp_path / "dest", {"a": 1}, resume=False)
    assert second is None and "another campaign is keeping a journal" in note
    first.discard()
    assert not J.pending_folder(tmp_path / "dest").exists()
