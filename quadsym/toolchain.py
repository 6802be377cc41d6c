"""The C toolchain: the compiler and its identity, the project's compiler flags
(:data:`PROFILES`, their one home), compiling C into a shared object, and the C that CasADi
generates.

Objects are compiled and linked apart (:func:`compile_source`), so that a shared object
compiled with ``-ffast-math`` never carries crtfastmath.o (which would switch the whole
process to flush-to-zero, tests/test_fp_state.py).  The cache of built objects is
:mod:`quadsym.native`.
"""
import hashlib
import os
import shutil
import subprocess
from functools import lru_cache
from pathlib import Path

from .errors import QuadsymError

#: Every compiler flag set of the project, by name (the one place they are written; each
#: build reads its profile, and the flags are part of a cached build's key).
PROFILES = {
    # a plain build of CasADi-generated C (NativeFunction, compile_function)
    "plain": ("-O2",),
    # the compiled closed loop (quadsym.horizon) and the campaign's batch function
    "loop": ("-O3", "-fno-math-errno", "-fno-semantic-interposition"),
    # the campaign's SIMD kernels, plus the kernel's -march (quadsym.simd.KERNEL_MARCH);
    # -fdisable-tree-sincos keeps sin/cos pairs apart (GCC would merge them into a call of
    # sincos, which does not vectorise).  -ffast-math but for -funsafe-math-optimizations
    # itself (its four parts are set back): under it GCC folds sqrt(sqrt(y)), the quarter
    # powers of quadsym.powers.abs_power, into pow(y, 0.25), which only the disabled pass
    # would expand back, so that it was a call of libmvec's vector pow (tests/test_simd.py)
    "simd": ("-O3", "-ffast-math", "-fno-unsafe-math-optimizations", "-fno-signed-zeros",
             "-fno-trapping-math", "-fassociative-math", "-freciprocal-math",
             "-fno-finite-math-only", "-fopenmp-simd", "-fdisable-tree-sincos"),
    # the interval proof of analysis/attitude_interval_c.py: no -ffast-math (it would break
    # the rounding argument), no contraction into FMAs
    "interval": ("-O3", "-march=native", "-fno-fast-math", "-ffp-contract=off"),
    # the timed Lyapunov checks of analysis/bench.py
    "bench": ("-O3", "-march=native", "-ffast-math"),
    # an export's library (codegen/build.py): -fno-semantic-interposition lets gcc inline
    # CasADi's small helpers (casadi_sq, casadi_sign, ...) inside the shared object, as a
    # static firmware link would
    "export": ("-O2", "-fno-semantic-interposition"),
    # the warnings every build of an export is held to (gcc): strict C99, float conversions
    "strict": ("-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror"),
    "float_warnings": ("-Wdouble-promotion", "-Wfloat-conversion", "-Wconversion"),
    # the export under the sanitizers (codegen/fuzz.py), every report fatal
    "sanitize": ("-fsanitize=address,undefined,float-divide-by-zero", "-fno-sanitize-recover=all",
                 "-fno-omit-frame-pointer"),
    # the Cortex-M4F with its single-precision FPU (arm-none-eabi-gcc, codegen/cross.py), and
    # the size-optimised sections its images are linked from (--gc-sections)
    "embedded": ("-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"),
    "embedded_size": ("-Os", "-ffunction-sections", "-fdata-sections"),
    # clang's static checks of an export (codegen/lint.py): the language, the conversion
    # warnings, every diagnostic (not the first 20), and clang's target for the M4F
    "lint": ("-std=c99", "-pedantic"),
    "lint_warnings": ("-Wall", "-Wextra", "-Wconversion", "-Wdouble-promotion"),
    "lint_report": ("-ferror-limit=0", "-fno-color-diagnostics"),
    "lint_embedded": ("--target=thumbv7em-none-eabihf", "-mcpu=cortex-m4", "-mfpu=fpv4-sp-d16",
                      "-mfloat-abi=hard"),
}
#: Flags of a plain build of CasADi-generated C.
DEFAULT_FLAGS = PROFILES["plain"]


class CompileError(QuadsymError, RuntimeError):
    """No compiler, or the compiler or linker failed (the message has its output)."""


def compiler():
    """The C compiler: ``$CC`` (default ``cc``); :class:`CompileError` if it is not found.

    Returns
    -------
    str
        The compiler command (``$CC`` or ``"cc"``).
    """
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        raise CompileError(f"C compiler CC = {cc!r} not found; install gcc (or set CC), "
                           "or pass compiled=False")
    return cc


@lru_cache(maxsize=None)
def compiler_identity(cc):
    """What identifies a compiler in a cached build's key.

    Parameters
    ----------
    cc : str
        The compiler command (as :func:`compiler` returns it).

    Returns
    -------
    str
        ``"<resolved path> <first line of its --version>"`` (``?`` for a compiler that
        prints none).
    """
    try:
        res = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30)
        first = (res.stdout or res.stderr).splitlines()[:1]
    except (OSError, subprocess.SubprocessError):
        first = []
    return f"{shutil.which(cc)} {first[0] if first else '?'}"


@lru_cache(maxsize=None)
def casadi_version():
    """CasADi's version from its install metadata: a cached object is looked up without
    importing CasADi (about 30 ms of a command that only loads compiled code).  Imported
    after all when the CasADi that ``import casadi`` would load is not that distribution's
    (e.g. a build on ``PYTHONPATH`` in front of the installed one).

    Returns
    -------
    str
        The version of the CasADi that ``import casadi`` loads.
    """
    from importlib.metadata import PackageNotFoundError, distribution
    from importlib.util import find_spec
    try:
        dist = distribution("casadi")
        spec = find_spec("casadi")
        if spec is not None and spec.origin and \
                Path(dist.locate_file("casadi/__init__.py")).resolve() == Path(spec.origin).resolve():
            return dist.version
    except PackageNotFoundError:          # not installed as a distribution
        pass
    import casadi
    return casadi.__version__


@lru_cache(maxsize=None)
def source_version(*modules):
    """SHA-256 of the source files of the named modules (a package: all its ``.py`` files).

    The builders' version: an edit of the code that builds the expressions changes the
    keys of :func:`quadsym.native.build`, so a cached object never outlives the code that made it.

    Parameters
    ----------
    *modules : str
        Importable module names (default: ``"quadsym"``, the whole package).

    Returns
    -------
    str
        The hex SHA-256 of the names and contents of their source files.

    Raises
    ------
    ModuleNotFoundError
        A name is not an importable module with a source file.
    """
    from importlib.util import find_spec
    h = hashlib.sha256()
    for name in modules or ("quadsym",):
        spec = find_spec(name)                  # located, not imported (nor CasADi with it)
        if spec is None or not spec.origin or not spec.origin.endswith(".py"):
            raise ModuleNotFoundError(f"source_version: module {name!r} has no Python source file")
        path = Path(spec.origin)
        files = sorted(path.parent.rglob("*.py")) if path.name == "__init__.py" else [path]
        for p in files:
            h.update(name.encode() + b"\0" + p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()


def run_compiler(cmd):
    """Run one compiler/linker command; :class:`CompileError` with its stderr on failure.

    Parameters
    ----------
    cmd : sequence of str or Path
        The command and its arguments (converted to ``str``).

    Returns
    -------
    subprocess.CompletedProcess
        The finished process (text output captured).

    Raises
    ------
    CompileError
        If the command exits with a nonzero status (the message has its stderr's tail).
    """
    res = subprocess.run([str(c) for c in cmd], capture_output=True, text=True)
    if res.returncode != 0:
        raise CompileError(f"{' '.join(map(str, cmd))} failed:\n{res.stderr[-4000:]}")
    return res


def casadi_source(*functions):
    """The generated C of ``functions`` (one file, no header), produced in memory.

    Parameters
    ----------
    *functions : casadi.Function
        The functions to generate, in order.

    Returns
    -------
    str
        The C source.
    """
    import casadi as ca
    cg = ca.CodeGenerator("quadsym_native.c", {"with_header": False})
    for f in functions:
        cg.add(f)
    return cg.dump()


def compile_source(source, flags, libs, out_dir):
    """Compile C ``source`` into ``out_dir/lib.so`` (object and link apart).

    Parameters
    ----------
    source : str or bytes
        The C source, written to ``out_dir/source.c``.
    flags : sequence of str
        Compiler flags (``-fPIC -c`` is added).
    libs : sequence of str
        Linker libraries (e.g. ``("-lm",)``).
    out_dir : str or Path
        An existing directory for ``source.c`` and ``lib.so``.

    Returns
    -------
    pathlib.Path
        ``out_dir/lib.so``.

    Raises
    ------
    CompileError
        If there is no compiler, or compiling or linking fails.
    """
    cc = compiler()
    out_dir = Path(out_dir)
    c, obj, lib = out_dir / "source.c", out_dir / "object.o", out_dir / "lib.so"
    c.write_text(source) if isinstance(source, str) else c.write_bytes(source)
    run_compiler([cc, *flags, "-fPIC", "-c", c, "-o", obj])
    run_compiler([cc, "-shared", obj, "-o", lib, *libs])
    obj.unlink()
    return lib
