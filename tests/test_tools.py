"""The ``needs`` marker of tests/tools.py, as a user's pytest run meets it: a missing tool
skips with one line naming it and its install command; under CI=true it fails.  Likewise the
``machine`` marker (a test that needs something of the machine itself, e.g. AVX2)."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import tools

HERE = Path(__file__).parent


def _run(tmp_path, env_ci, mark="needs('valgrind')"):
    for name in ("conftest.py", "tools.py"):
        shutil.copy(HERE / name, tmp_path / name)
    (tmp_path / "test_needs.py").write_text(
        f"import pytest\n\n@pytest.mark.{mark}\ndef test_x():\n    assert True is not False\n")
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    env["PATH"] = str(tmp_path / "empty-bin")     # no valgrind (nor anything else) on PATH
    if env_ci:
        env["CI"] = "true"
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-rs", "-p", "no:xdist",
                           "-p", "no:cacheprovider", "-o", "addopts=", str(tmp_path / "test_needs.py")],
                          capture_output=True, text=True, cwd=tmp_path, env=env, timeout=120)


def test_a_missing_tool_skips_with_its_install_command(tmp_path):
    res = _run(tmp_path, env_ci=False)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "1 skipped" in res.stdout
    assert "valgrind not installed" in res.stdout and "apt-get install valgrind" in res.stdout
    assert "test_needs.py:3" in res.stdout          # reported at the test, not in conftest


def test_a_missing_tool_fails_under_ci(tmp_path):
    res = _run(tmp_path, env_ci=True)
    assert res.returncode == 1, res.stdout + res.stderr
    assert "1 error" in res.stdout and "CI=true and valgrind not installed" in res.stdout


@pytest.mark.parametrize("ok", [False, True])
def test_a_machine_without_what_a_test_needs_skips_and_fails_under_ci(tmp_path, ok):
    mark = f"machine({ok}, 'this CPU runs no SIMD kernel')"
    res = _run(tmp_path, env_ci=False, mark=mark)
    assert res.returncode == 0, res.stdout + res.stderr
    assert ("1 passed" if ok else "1 skipped") in res.stdout
    if not ok:
        assert "this CPU runs no SIMD kernel" in res.stdout and "test_needs.py:3" in res.stdout
    res = _run(tmp_path, env_ci=True, mark=mark)
    assert res.returncode == (0 if ok else 1), res.stdout + res.stderr
    if not ok:
        assert "1 error" in res.stdout and "CI=true and this CPU runs no SIMD kernel" in res.stdout


def test_every_tool_has_programs_a_use_and_an_install_command():
    for name, (progs, use, hint) in tools.TOOLS.items():
        assert progs and use and hint.startswith("apt-get install "), name
    with pytest.raises(KeyError, match="is not one of"):
        tools.missing("no-such-tool")
