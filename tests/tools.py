"""The external tools some tests need, beyond Python and gcc: one home, one rule.

``@pytest.mark.needs("clang")`` (or ``pytestmark = pytest.mark.needs(...)``) marks a test
that needs one of :data:`TOOLS`.  On a machine without it the test is skipped with one
line naming the tool and how to install it; under ``CI=true`` a missing tool is a failure,
so CI (whose ``.ci/run`` installs them all) still proves every check.  The hook lives in
``conftest.py``.  A plain ``python3 -m pytest -q`` with only Python and gcc still runs
everything else: the model, both controllers, the simulator, the analysis, the C export
compiled and run with gcc against the Python reference.

``@pytest.mark.machine(ok, reason)`` is the same rule for what the machine itself must have
(an x86-64 CPU with AVX2 for the SIMD kernels' tests): skipped with ``reason`` where ``ok``
is false, failed under ``CI=true`` (CI's machine has it).
"""
import functools
import os
import shutil
import subprocess
import tempfile

#: newlib's headers (Debian's libnewlib-arm-none-eabi), which the M4F builds include
NEWLIB_MATH_H = "/usr/lib/arm-none-eabi/include/math.h"
#: tool -> (programs (or absolute paths of files) it needs on PATH, what the tests use it for, how to install it)
TOOLS = {
    "clang": (("clang",), "the C export's conversion-warning lint",
              "apt-get install clang"),
    "arm-none-eabi": (("arm-none-eabi-gcc", "arm-none-eabi-size", "arm-none-eabi-nm",
                       NEWLIB_MATH_H),
                      "the Cortex-M4F cross-compilation and its flash/RAM figures",
                      "apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi"),
    "qemu-system-arm": (("qemu-system-arm", "arm-none-eabi-gcc"),
                        "running the exported controller on an emulated Cortex-M4F",
                        "apt-get install qemu-system-arm gcc-arm-none-eabi libnewlib-arm-none-eabi"),
    "make": (("make",), "the C test program's Makefile (codegen/ctest)", "apt-get install make"),
    "valgrind": (("valgrind",), "the C test program under valgrind's memcheck",
                 "apt-get install valgrind"),
    # a small tmpfs in a private mount namespace (util-linux's unshare), probed
    "tmpfs": (("unshare",), "full-disk tests on a small tmpfs in a private mount namespace",
              "apt-get install util-linux (and a kernel that allows unprivileged user "
              "namespaces, or root)"),
    # not a program: the C compiler's sanitizer runtimes (libasan, libubsan), probed
    "sanitizers": (("cc",), "the C controller's fuzz harness under ASan/UBSan",
                   "apt-get install gcc (Debian's gcc brings libasan and libubsan)"),
}


def in_ci():
    """True when the environment says CI (``CI=true``, as the CI runner sets it)."""
    return os.environ.get("CI", "").strip().lower() in ("1", "true", "yes")


def missing(tool):
    """The programs of ``tool`` that are not on PATH (empty when it is usable)."""
    if tool not in TOOLS:
        raise KeyError(f"tool = {tool!r} is not one of {sorted(TOOLS)} (tests/tools.py)")
    if tool == "sanitizers":
        return [] if _sanitizers_link() else ["the sanitizer runtimes (libasan, libubsan)"]
    if tool == "tmpfs" and shutil.which("unshare") and not _tmpfs_mounts():
        return ["a tmpfs mount in a private namespace (unshare --mount --map-root-user)"]
    return [p for p in TOOLS[tool][0]
            if (not os.path.exists(p) if os.path.isabs(p) else shutil.which(p) is None)]


#: The prefix of a shell command that runs in a private mount namespace (as its root).
UNSHARE = ("unshare", "--mount", "--map-root-user")


@functools.lru_cache(maxsize=None)
def _tmpfs_mounts():
    """True when a tmpfs can be mounted in a private mount namespace here."""
    with tempfile.TemporaryDirectory() as tmp:
        try:
            res = subprocess.run([*UNSHARE, "sh", "-c", f"mount -t tmpfs -o size=64k tmpfs {tmp}"],
                                 capture_output=True, timeout=60)
        except (OSError, subprocess.SubprocessError):
            return False
        return res.returncode == 0


@functools.lru_cache(maxsize=None)
def _sanitizers_link():
    """True when ``$CC`` (default cc) builds and runs a program under ASan and UBSan."""
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        return False
    with tempfile.TemporaryDirectory() as tmp:
        src, exe = os.path.join(tmp, "probe.c"), os.path.join(tmp, "probe")
        with open(src, "w") as fh:
            fh.write("int main(void) { return 0; }\n")
        try:
            build = subprocess.run([cc, "-fsanitize=address,undefined", src, "-o", exe],
                                   capture_output=True, timeout=60)
            return build.returncode == 0 and subprocess.run([exe], timeout=60).returncode == 0
        except (OSError, subprocess.SubprocessError):
            return False


def reason(tool):
    """One line: what is missing, what it is for, how to install it."""
    progs, use, hint = TOOLS[tool]
    return f"{', '.join(missing(tool)) or tool} not installed ({use}; {hint}; .ci/run installs it)"
