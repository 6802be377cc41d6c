"""codegen/c/qs_math.h: build and run its check program (codegen/c/qs_math_check.c).

The check program tests qs_exp/qs_log/qs_expf/qs_logf on millions of random inputs and
on the special values, and exits non-zero on any failure; here we also read its
"MAXULP double/float" lines and hold them to 1 ulp.  It is built with the project's
strict flags plus the float-conversion warnings, at -O2 (the library flags), and in
quick mode also at -O3 without FMA contraction and, where the CPU has FMA, with
contraction into FMA, since the header must be right both ways.  Timings are printed
(pytest -s shows them) but never asserted.
"""
import re
import shutil
import subprocess
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parent.parent / "codegen" / "c" / "qs_math_check.c"
FLAGS = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror",
         "-Wdouble-promotion", "-Wfloat-conversion", "-Wconversion"]
CC = shutil.which("cc") or shutil.which("gcc")

pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler (cc or gcc) on PATH")


def _cpu_has_fma():
    try:
        return " fma " in Path("/proc/cpuinfo").read_text().replace("\n", " ") + " "
    except OSError:
        return False


def _build_and_run(tmp_path, name, extra, args):
    exe = tmp_path / name
    cmd = [CC, *FLAGS, *extra, str(SRC), "-o", str(exe), "-lm"]
    built = subprocess.run(cmd, capture_output=True, text=True)
    assert built.returncode == 0, f"{' '.join(cmd)}\n{built.stdout}{built.stderr}"
    ran = subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=120)
    print(f"--- {' '.join(extra)} {' '.join(args)}\n{ran.stdout}{ran.stderr}")
    return ran


def _max_ulp(out, kind):
    m = re.search(rf"^MAXULP {kind} ([0-9.]+)$", out, re.M)
    assert m, f"no 'MAXULP {kind}' line in output"
    return float(m.group(1))


def _check(ran):
    out = ran.stdout
    assert re.search(r"^SPECIAL failures=0$", out, re.M), "special-value failures"
    assert _max_ulp(out, "double") <= 1.0
    assert _max_ulp(out, "float") <= 1.0
    assert "RESULT PASS" in out
    assert ran.returncode == 0


def test_qs_math_O2_full(tmp_path):
    ran = _build_and_run(tmp_path, "qs_math_check", ["-O2"], [])
    _check(ran)
    # the tables-and-compensation design gets well under the 1 ulp bound
    assert _max_ulp(ran.stdout, "double") < 0.6
    assert _max_ulp(ran.stdout, "float") < 0.6
    assert re.search(r"^MONO double exp .* violations=0$", ran.stdout, re.M)


@pytest.mark.parametrize("extra", [
    ["-O3", "-ffp-contract=off"],
    ["-O2", "-mfma", "-ffp-contract=fast"],
], ids=["O3-nocontract", "O2-fma-contract"])
def test_qs_math_variants(tmp_path, extra):
    if "-mfma" in extra and not _cpu_has_fma():
        pytest.skip("CPU without FMA: cannot run an -mfma build")
    ran = _build_and_run(tmp_path, "qs_math_check_v", extra, ["--quick", "--no-bench"])
    _check(ran)
