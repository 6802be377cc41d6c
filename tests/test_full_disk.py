"""Full disks (issue 21, part 3), on a real small tmpfs in a private mount namespace.

Every command runs as a user runs it, in a subprocess, with its out-dir or its cache on a
tmpfs of a few hundred KB (``unshare --mount --map-root-user``, then ``mount -t tmpfs``):

- not enough free space for the estimated output: refused before any work, exit 2, one
  line naming the out-dir and "no space left", nothing created;
- the device fills while writing (the pre-check turned off with
  ``QUADSYM_SKIP_SPACE_CHECK=1``, or the disk filled by another writer): exit 1, one line,
  no traceback, nothing half-written, an earlier set intact; PNG figures included (PIL's
  own writer used to fail there with ``'_idat' object has no attribute 'fileno'``);
- a campaign finds out at the first batch that does not fit (the journal), not after all
  its flights, keeps what came back, and resumes once there is space;
- a full cache falls back to a private temporary one with a one-line warning.
"""
import hashlib
import os
import subprocess
import sys

import pytest

from tools import UNSHARE

pytestmark = pytest.mark.needs("tmpfs")

PY = sys.executable


def _in_tmpfs(fs, size, script, env=None, timeout=600):
    """Run shell ``script`` with a tmpfs of ``size`` mounted at ``fs`` (a private namespace)."""
    fs.mkdir(exist_ok=True)
    full = f"mount -t tmpfs -o size={size} tmpfs {fs} && cd {fs.parent} && {script}"
    return subprocess.run([*UNSHARE, "sh", "-c", full], capture_output=True, text=True,
                          timeout=timeout, env={**os.environ, **(env or {})})


def _lines(err):
    return [ln for ln in err.strip().splitlines() if ln.strip()]


def _snapshot(d):
    return {p: hashlib.sha256(open(os.path.join(d, p), "rb").read()).hexdigest()
            for p in sorted(os.listdir(d))}


def test_too_little_space_is_refused_before_any_work(tmp_path):
    fs = tmp_path / "fs"
    res = _in_tmpfs(fs, "64k", f"{PY} -m quadsym.cli export-c --out-dir {fs}/e; echo rc=$?; ls -A {fs}")
    err = _lines(res.stderr)
    assert "rc=2" in res.stdout and len(err) == 1, res.stdout + res.stderr
    assert err[0].startswith(f"quadsym export-c: error: out-dir {fs}/e: the export-c outputs need about")
    assert "no space left" in err[0]
    assert res.stdout.strip().splitlines()[-1] == "rc=2"      # ls printed nothing: nothing made


def test_a_set_that_meets_a_full_device_leaves_the_earlier_set_whole(tmp_path):
    """An export fits; the disk is then filled by another writer, and the next export
    meets the full device while writing: one line, exit 1, the first set untouched."""
    fs = tmp_path / "fs"
    snap = tmp_path / "snap.txt"
    listing = (f"{PY} -c \"import os,hashlib; print(sorted((p, hashlib.sha256(open('{fs}/e/'+p,"
               f"'rb').read()).hexdigest()) for p in os.listdir('{fs}/e')))\"")
    script = (f"{PY} -m quadsym.cli export-c --out-dir {fs}/e > /dev/null && {listing} > {snap} && "
              f"avail=$(df -k --output=avail {fs} | tail -1) && "
              f"dd if=/dev/zero of={fs}/filler bs=1k count=$((avail - 60)) 2>/dev/null; "
              f"{PY} -m quadsym.cli export-c --out-dir {fs}/e; echo rc=$?; {listing}; ls -A {fs}")
    res = _in_tmpfs(fs, "400k", script, env={"QUADSYM_SKIP_SPACE_CHECK": "1"})
    out = res.stdout.strip().splitlines()
    err = _lines(res.stderr)
    assert "rc=1" in out, res.stdout + res.stderr
    assert len(err) == 1 and "Traceback" not in res.stderr, res.stderr
    assert err[0] == (f"quadsym export-c: error: out-dir {fs}/e: no space left on its device while "
                      "writing the export-c outputs; nothing was written (an earlier set there is "
                      "kept as it was)")
    assert out[out.index("rc=1") + 1] == snap.read_text().strip()   # the earlier set, whole
    assert sorted(out[out.index("rc=1") + 2:]) == ["e", "filler"]   # no temporary folder left


@pytest.mark.slow
def test_figures_on_a_full_device_give_one_line_not_a_pil_traceback(tmp_path):
    """reproduce draws Figs 3-5 in a forked child with matplotlib/PIL: on a full device
    the child's ENOSPC reaches the parent as one line."""
    fs = tmp_path / "fs"
    res = _in_tmpfs(fs, "900k", f"{PY} -m quadsym.cli reproduce --out-dir {fs}/r; echo rc=$?; ls -A {fs}",
                    env={"QUADSYM_SKIP_SPACE_CHECK": "1"})
    assert res.stdout.strip().splitlines() == ["rc=1"], res.stdout + res.stderr[-3000:]
    last = _lines(res.stderr)[-1]
    assert last.startswith(f"quadsym reproduce: error: out-dir {fs}/r: no space left on its device")
    assert "Traceback" not in res.stderr and "_idat" not in res.stderr, res.stderr[-3000:]


def test_a_campaign_stops_at_the_first_batch_that_does_not_fit_and_resumes(tmp_path):
    fs = tmp_path / "fs"
    ref = tmp_path / "ref"
    args = "-n 1000 --knob mass=0.1 --duration 3 --workers 2 --quiet --no-plots --seed 5"
    done = subprocess.run([PY, "-m", "quadsym.cli", "campaign", *args.split(), "--out-dir", str(ref)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    script = (f"QUADSYM_SKIP_SPACE_CHECK=1 {PY} -m quadsym.cli campaign {args} --out-dir {fs}/c; "
              f"echo rc=$?; mount -o remount,size=8m {fs} && "
              f"{PY} -m quadsym.cli campaign {args} --out-dir {fs}/c --resume; echo rc=$?; "
              f"cmp {fs}/c/runs.csv {ref}/runs.csv && echo same")
    res = _in_tmpfs(fs, "400k", script)
    marks = [w for w in res.stdout.split() if w.startswith("rc=") or w == "same"]
    assert marks == ["rc=1", "rc=0", "same"], res.stdout + res.stderr
    err = _lines(res.stderr)
    assert err[0].startswith(f"quadsym campaign: error: no space left on the device of {fs}/.quadsym-pending-c "
                             "(after "), err
    assert "/2000 flights)" in err[0] and "draws are kept in the journal" in err[0]
    assert err[0].endswith(f"--out-dir {fs}/c --resume") and "Traceback" not in res.stderr
    assert any(ln.startswith("quadsym campaign: resuming: ") for ln in err[1:]), err


def test_a_full_cache_falls_back_to_a_private_one_with_one_warning(tmp_path):
    fs = tmp_path / "fs"
    out = tmp_path / "sim.csv"
    res = _in_tmpfs(fs, "200k", f"{PY} -m quadsym.cli simulate --duration 1 --out {out}",
                    env={"QUADSYM_CACHE": str(fs / "cache")})
    assert res.returncode == 0, res.stderr
    warn = [ln for ln in _lines(res.stderr) if "warning" in ln]
    assert len(warn) == 1 and f"cache {fs}/cache is not usable (full: " in warn[0], res.stderr
    assert "using a private cache" in warn[0] and out.stat().st_size > 0


def test_a_single_output_file_on_a_full_device(tmp_path):
    fs = tmp_path / "fs"
    res = _in_tmpfs(fs, "64k", f"{PY} -m quadsym.cli simulate --duration 2 --out {fs}/sim.csv; "
                               f"echo rc=$?; ls -A {fs}")
    err = _lines(res.stderr)
    assert res.stdout.strip().splitlines() == ["rc=1"], res.stdout + res.stderr
    assert err == [f"quadsym simulate: error: {fs}/sim.csv: no space left on its device; nothing "
                   "was written (an earlier file there is kept as it was)"], res.stderr
