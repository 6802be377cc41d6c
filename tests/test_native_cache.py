"""The compiled-code cache, tried as users use it: real processes at once, corrupted
entries, a read-only or unusable cache (quadsym.native).

Every test runs ``quadsym simulate`` in subprocesses, each with its own fresh cache
directory, and compares the CSV it writes with a reference run.
"""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TMPFS = Path("/dev/shm")


def _env(cache, tmpdir=None):
    env = dict(os.environ, QUADSYM_CACHE=str(cache), PYTHONPATH=str(ROOT))
    if tmpdir is not None:
        env["TMPDIR"] = str(tmpdir)
    return env


def _simulate_cmd(out):
    return [sys.executable, "-m", "quadsym.cli", "simulate", "--duration", "0.5", "--out", str(out)]


def _run(cmd, env, prefix=()):
    return subprocess.run([*prefix, *cmd], env=env, capture_output=True, text=True, timeout=300)


def _entries(cache):
    return sorted(p for p in Path(cache).iterdir() if p.name.startswith("horizon_"))


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """A run on a cache of its own: the CSV every other run must reproduce."""
    d = tmp_path_factory.mktemp("ref")
    res = _run(_simulate_cmd(d / "ref.csv"), _env(d / "cache"))
    assert res.returncode == 0, res.stderr
    return (d / "ref.csv").read_text()


@pytest.mark.slow
def test_concurrent_cold_runs_with_tmpdir_on_another_filesystem(tmp_path, reference):
    """Six `quadsym simulate` at once on an empty cache, TMPDIR on tmpfs, cache on disk."""
    if not TMPFS.is_dir():
        pytest.fail("needs /dev/shm (a RAM filesystem) for TMPDIR on another filesystem")
    cache = tmp_path / "cache"
    tmpdir = Path(os.environ.get("QUADSYM_TEST_TMPFS", TMPFS)) / f"qs-{os.getpid()}-{tmp_path.name}"
    tmpdir.mkdir()
    try:
        assert os.stat(tmpdir).st_dev != os.stat(tmp_path).st_dev
        procs = [subprocess.Popen(_simulate_cmd(tmp_path / f"run{i}.csv"), env=_env(cache, tmpdir),
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                 for i in range(6)]
        results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)
    for rc, err in results:
        assert rc == 0, err
    for i in range(6):
        assert (tmp_path / f"run{i}.csv").read_text() == reference
    assert len(_entries(cache)) == 1
    # no partial build left behind, nothing written to TMPDIR's filesystem for the build
    assert [p.name for p in cache.iterdir() if p.name.startswith(".")] == []


@pytest.mark.parametrize("damage", ["truncated", "garbage", "empty", "no-metadata"])
def test_damaged_cached_object_is_rebuilt_with_one_line(tmp_path, reference, damage):
    cache = tmp_path / "cache"
    assert _run(_simulate_cmd(tmp_path / "a.csv"), _env(cache)).returncode == 0
    (entry,) = _entries(cache)
    lib = entry / "lib.so"
    data = lib.read_bytes()
    if damage == "truncated":
        lib.write_bytes(data[: len(data) // 2])
    elif damage == "garbage":
        lib.write_bytes(os.urandom(len(data)))
    elif damage == "empty":
        lib.write_bytes(b"")
    else:
        (entry / "meta.json").unlink()
    res = _run(_simulate_cmd(tmp_path / "b.csv"), _env(cache))
    assert res.returncode == 0, res.stderr       # no SIGBUS (-7), no traceback
    assert "Traceback" not in res.stderr
    warnings = [ln for ln in res.stderr.splitlines() if "warning" in ln]
    assert len(warnings) == 1 and "rebuilding" in warnings[0], res.stderr
    assert (tmp_path / "b.csv").read_text() == reference
    # the entry is whole again: the next run is silent
    res = _run(_simulate_cmd(tmp_path / "c.csv"), _env(cache))
    assert res.returncode == 0 and "warning" not in res.stderr, res.stderr


def _read_only(path):
    """A command prefix that runs the command with ``path`` read-only (even for root)."""
    if os.geteuid() != 0:
        os.chmod(path, 0o555)
        return ()
    if shutil.which("unshare") is None:
        pytest.fail("running as root without unshare(1): cannot make a read-only directory")
    # a private mount namespace: the read-only bind mount exists for the child only
    return ("unshare", "-m", "sh", "-c",
            f'mount --bind "{path}" "{path}" && mount -o remount,ro,bind "{path}" && exec "$@"',
            "sh")


def test_read_only_empty_cache_falls_back_to_a_private_one(tmp_path, reference):
    cache = tmp_path / "cache"
    cache.mkdir()
    res = _run(_simulate_cmd(tmp_path / "a.csv"), _env(cache), prefix=_read_only(cache))
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr
    warnings = [ln for ln in res.stderr.splitlines() if "warning" in ln]
    assert len(warnings) == 1 and "not usable" in warnings[0] and "private cache" in warnings[0]
    assert (tmp_path / "a.csv").read_text() == reference
    assert list(cache.iterdir()) == []


def test_read_only_cache_still_serves_its_entries(tmp_path, reference):
    cache = tmp_path / "cache"
    assert _run(_simulate_cmd(tmp_path / "a.csv"), _env(cache)).returncode == 0
    res = _run(_simulate_cmd(tmp_path / "b.csv"), _env(cache), prefix=_read_only(cache))
    assert res.returncode == 0 and res.stderr == "", res.stderr
    assert (tmp_path / "b.csv").read_text() == reference


def test_cache_path_that_cannot_be_a_directory(tmp_path, reference):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    res = _run(_simulate_cmd(tmp_path / "a.csv"), _env(blocker / "cache"))
    assert res.returncode == 0, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and "not usable" in res.stderr
    assert (tmp_path / "a.csv").read_text() == reference


def test_concurrent_builders_of_one_object_in_one_process_and_many(tmp_path):
    """native.build from 4 processes x 3 threads on one key: one entry, all loads valid."""
    code = (
        "import sys, threading\n"
        "from quadsym import native\n"
        "src = 'double twice(double x) { return 2 * x; }\\n'\n"
        "out = []\n"
        "def go():\n"
        "    b = native.build('twice', {'k': 1}, lambda: src, ('-O0',))\n"
        "    out.append(b.load().twice)\n"
        "ts = [threading.Thread(target=go) for _ in range(3)]\n"
        "[t.start() for t in ts]; [t.join() for t in ts]\n"
        "import ctypes\n"
        "for f in out:\n"
        "    f.restype, f.argtypes = ctypes.c_double, [ctypes.c_double]\n"
        "    assert f(21.0) == 42.0\n"
        "print(len(out))\n")
    cache = tmp_path / "cache"
    procs = [subprocess.Popen([sys.executable, "-c", code], env=_env(cache), text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE) for _ in range(4)]
    for p in procs:
        assert p.wait(timeout=120) == 0, p.stderr.read()
        assert p.stdout.read().strip() == "3"
    entries = [p for p in cache.iterdir()]
    assert [p.name.split("_")[0] for p in entries] == ["twice"]


def test_nothing_changes_the_working_directory():
    """No module of the packages calls os.chdir (builds are collected in memory)."""
    offenders = [str(p.relative_to(ROOT)) for pkg in ("quadsym", "codegen", "analysis")
                 for p in (ROOT / pkg).rglob("*.py") if "chdir(" in p.read_text()]
    assert offenders == []


def test_the_cache_key_covers_every_module_that_builds_the_loop():
    """Building the closed loop loads only quadsym modules listed in BUILDER_MODULES (whose
    source is in the cache key), so an edit that changes the generated code rebuilds."""
    res = _modules_beyond(
        "from quadsym.horizon import closed_loop_step, horizon_job\n"
        "from quadsym.structure import BUILDER_MODULES\n"
        "from quadsym.params import Params\n"
        "g = Params().gains\n"
        "from quadsym.structure import LoopStructure\n"
        "for law in ('paper', 'hybrid'):\n"
        "    closed_loop_step(LoopStructure(g.exponents(), 'filter', 1e-4, law, 0.1))\n"
        "horizon_job(LoopStructure(g.exponents(), 'filter', 1e-4))['source']()\n",
        "BUILDER_MODULES")
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[]"


def _modules_beyond(build, allowed):
    """Run ``build`` (Python source) in a fresh interpreter; it prints the quadsym modules
    then loaded that the expression ``allowed`` (evaluated after ``build``) does not list."""
    code = ("import sys\n" + build +
            f"allowed = set({allowed})\n"
            "print(sorted(m for m in sys.modules if m.startswith('quadsym') and m != 'quadsym'\n"
            "             and m not in allowed))\n")
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=_env(ROOT / "unused-cache"), timeout=300)


def test_per_thread_values_are_made_once_per_thread_and_key():
    """native_function.PerThread, the one home of per-thread work buffers: a thread reuses its own
    value for a key; another thread gets one of its own."""
    import threading

    from quadsym.native_function import PerThread
    made = []
    per = PerThread(lambda *key: made.append(key) or [key, len(made)])
    a, b = per.get(1), per.get(2)
    empty = per.get()
    assert per.get(1) is a and per.get(2) is b and per.get() is empty
    other = {}
    t = threading.Thread(target=lambda: other.update(v=per.get(1)))
    t.start()
    t.join()
    assert other["v"] == [(1,), 4] and other["v"] is not a
    assert made == [(1,), (2,), (), (1,)]


def test_every_flag_set_is_a_profile_of_native():
    """One place for compiler flags (quadsym.toolchain.PROFILES): each build reads its profile,
    and the loop's flags (part of its cache key) are pinned."""
    from quadsym import horizon, simd, toolchain
    from quadsym_analysis import attitude_interval_c, bench
    from quadsym_codegen import build, cross, fuzz, lint
    P = toolchain.PROFILES
    assert P["loop"] == ("-O3", "-fno-math-errno", "-fno-semantic-interposition")
    reads = [(toolchain.DEFAULT_FLAGS, "plain"), (horizon.COMPILE_FLAGS, "loop"),
             (simd.SIMD_FLAGS, "simd"), (build.STRICT_FLAGS, "strict"),
             (build.FLOAT_FLAGS, "float_warnings"), (build.OPT_FLAGS, "export"),
             (cross.CPU_FLAGS, "embedded"), (cross.SIZE_FLAGS, "embedded_size"),
             (lint.BASE_FLAGS, "lint"), (lint.CONVERSION_FLAGS, "lint_warnings"),
             (lint.REPORT_FLAGS, "lint_report"), (lint.M4_FLAGS, "lint_embedded"),
             (fuzz.SANITIZE, "sanitize"), (bench.FLAGS, "bench"),
             (attitude_interval_c.FLAGS, "interval")]
    assert all(flags is P[name] for flags, name in reads)
    assert {name for _, name in reads} == set(P)


def test_the_campaign_kernel_key_covers_every_module_that_writes_its_c():
    """Writing a campaign kernel's C (FT and PD, every flip, noise and lag terms) loads only
    quadsym modules listed in KERNEL_MODULES, whose source is in its cache key: a cached
    kernel is loaded without building its expression, and an edit that changes the C
    rebuilds it."""
    res = _modules_beyond(
        "import quadsym.campaign.kernel as K\n"
        "from quadsym.campaign.spec import CampaignSpec, FLIPS\n"
        "for flip in FLIPS:\n"
        "    s = CampaignSpec(n=1, knobs={'noise_pos': 0.01, 'motor_lag': 0.01}, flip=flip, kernel='avx2')\n"
        "    for c in s.controllers:\n"
        "        K.kernel_source(s.loop_spec(c))\n",
        "K.KERNEL_MODULES + ('quadsym.campaign', 'quadsym.defaults', 'quadsym.settings')")
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[]"
