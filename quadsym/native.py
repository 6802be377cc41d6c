"""Native builds: C source -> shared object in an atomic, verified cache -> loaded.

The one module that finds the compiler, hashes, caches and loads compiled code; the
simulator, the campaign's SIMD kernels, the analysis evaluators and codegen use it.

Cache
-----
Entries live in ``$QUADSYM_CACHE`` (default ``~/.cache/quadsym``), one directory per
object, ``<stem>_<key>/`` holding ``lib.so``, ``source.c`` and ``meta.json``.

* **Keyed on what determines the code.**  The key hashes a caller-given description of
  the build (e.g. the exponents and Omega_d mode of a controller), the flags, the
  compiler's identity, CasADi's version and the source of the Python packages that build
  the expressions (:func:`source_version`): a cached build is a load, the CasADi graph
  and its C are produced only on a miss (:func:`build` takes the source as a callable).
* **Published atomically.**  A build is compiled inside a fresh directory next to its
  final name (same filesystem: never a temporary directory elsewhere) and renamed into
  place; concurrent builders of one object never see each other's partial files, and
  the first rename wins.
* **Verified before it is loaded.**  ``meta.json`` records the size and SHA-256 of
  ``lib.so`` (and of the generated C); an entry that does not match (truncated, garbage,
  missing metadata) is never loaded: it is rebuilt, with a one-line warning.
* **An unusable cache falls back** to a private temporary one (one-line warning); a
  read-only cache still serves the entries it holds.

Nothing here changes the process's working directory.  Objects are compiled and linked
apart, so that a shared object compiled with ``-ffast-math`` never carries crtfastmath.o
(which would switch the whole process to flush-to-zero, tests/test_fp_state.py).
"""
import ctypes
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
from functools import lru_cache
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from .errors import QuadsymError

#: Bump when the layout of a cache entry or the way objects are built changes.
CACHE_FORMAT = 2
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


# --------------------------------------------------------------------------- toolchain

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
def _compiler_identity(cc):
    try:
        res = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30)
        first = (res.stdout or res.stderr).splitlines()[:1]
    except (OSError, subprocess.SubprocessError):
        first = []
    return f"{shutil.which(cc)} {first[0] if first else '?'}"


def toolchain_id():
    """What besides the source decides the object: compiler path and version, CasADi version.

    Returns
    -------
    str
        ``"<compiler path> <its first --version line>; casadi <version>; format <n>"``.
    """
    return f"{_compiler_identity(compiler())}; casadi {_casadi_version()}; format {CACHE_FORMAT}"


@lru_cache(maxsize=None)
def _casadi_version():
    """CasADi's version from its install metadata: a cached object is looked up without
    importing CasADi (about 30 ms of a command that only loads compiled code).  Imported
    after all when the CasADi that ``import casadi`` would load is not that distribution's
    (e.g. a build on ``PYTHONPATH`` in front of the installed one)."""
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
    keys of :func:`build`, so a cached object never outlives the code that made it.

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


# --------------------------------------------------------------------------- the cache

_warned = set()
_lock = threading.Lock()
_fallback = []


def _warn(msg):
    with _lock:
        if msg in _warned:
            return
        _warned.add(msg)
    print(f"quadsym: warning: {msg}", file=sys.stderr, flush=True)


def primary_cache():
    """The configured cache directory (``$QUADSYM_CACHE`` or ``~/.cache/quadsym``).

    Returns
    -------
    pathlib.Path
        The directory (not created, not checked).
    """
    env = os.environ.get("QUADSYM_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "quadsym"


def _fallback_cache():
    with _lock:
        if not _fallback:
            _fallback.append(Path(tempfile.mkdtemp(prefix="quadsym-cache-")))
        return _fallback[0]


#: Free space (B) below which a cache counts as full: a build writes a few MB of C source,
#: object and library before it is published.
CACHE_MIN_FREE = 64 * 2 ** 20


def _usable(d):
    """Whether new entries can be written to directory ``d`` (creating it if needed)."""
    try:
        d.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=d, prefix=".probe-")
        os.close(fd)
        os.unlink(probe)
        free = shutil.disk_usage(d).free
    except OSError as exc:
        return False, exc.strerror or str(exc)
    if free < CACHE_MIN_FREE:
        return False, (f"full: {free / 2 ** 20:.3g} MiB free, a build needs "
                       f"{CACHE_MIN_FREE // 2 ** 20} MiB")
    return True, ""


def _disk_full(exc):
    """Whether a build failed because its device is full (an OSError, or the compiler's)."""
    from .outputs import is_disk_full
    return is_disk_full(exc) or (isinstance(exc, CompileError)
                                 and "No space left on device" in str(exc))


def cache_dir():
    """The directory new builds go to: the configured cache, or a private fallback.

    Returns
    -------
    pathlib.Path
        A writable directory (the fallback, with a one-line warning, if the configured
        one is not usable).
    """
    d = primary_cache()
    ok, why = _usable(d)
    if ok:
        return d
    fb = _fallback_cache()
    _warn(f"cache {d} is not usable ({why}); using a private cache {fb} for this run")
    return fb


def _sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _verified_meta(entry):
    """``meta`` if ``entry`` is a complete, intact build; None if absent; str if corrupt."""
    if not entry.is_dir():
        return None
    try:
        meta = json.loads((entry / "meta.json").read_text())
        lib = entry / "lib.so"
        size = lib.stat().st_size
    except (OSError, ValueError) as exc:
        return f"unreadable ({exc.__class__.__name__})"
    if not isinstance(meta, dict) or meta.get("format") != CACHE_FORMAT:
        return "of another format"
    if size != meta.get("size"):
        return f"of {size} bytes, recorded {meta.get('size')}"
    if _sha256(lib) != meta.get("sha256"):
        return "whose hash does not match its record"
    return meta


class Build:
    """A verified cache entry: ``path`` (the shared object) and its ``meta`` record.

    Parameters
    ----------
    entry : pathlib.Path
        The entry's directory (``<stem>_<key>/`` holding ``lib.so``).
    meta : dict
        Its verified ``meta.json`` record.
    """

    def __init__(self, entry, meta):
        self.entry, self.meta, self.path = entry, meta, entry / "lib.so"

    def load(self):
        """Load the shared object into the process.

        Returns
        -------
        ctypes.CDLL
            The loaded library.
        """
        return ctypes.CDLL(str(self.path))


def _key(stem, key, flags, libs):
    text = json.dumps({"stem": stem, "key": key, "flags": list(flags), "libs": list(libs),
                       "toolchain": toolchain_id()}, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def lookup(stem, key, flags=DEFAULT_FLAGS, libs=("-lm",)):
    """The verified entry for this build, or None (a corrupt entry is reported and skipped).

    Parameters
    ----------
    stem : str
        File name stem of the entry (e.g. the CasADi Function's name).
    key : object
        JSON-able description of what determines the code (as given to :func:`build`).
    flags : sequence of str
        Compiler flags of the build.
    libs : sequence of str
        Linker libraries of the build.

    Returns
    -------
    Build or None
        The entry in the configured or fallback cache, or None if there is none intact.
    """
    name = f"{stem}_{_key(stem, key, flags, libs)}"
    for d in [primary_cache()] + list(_fallback):
        meta = _verified_meta(d / name)
        if isinstance(meta, dict):
            return Build(d / name, meta)
        if isinstance(meta, str):
            _warn(f"cached object {d / name / 'lib.so'} is {meta}: rebuilding it")
    return None


def _publish(tmp, final):
    """Rename build directory ``tmp`` to ``final``; a valid entry already there wins."""
    for _ in range(5):
        try:
            os.rename(tmp, final)
            return final
        except OSError:
            meta = _verified_meta(final)
            if isinstance(meta, dict):          # a concurrent builder got there first
                shutil.rmtree(tmp, ignore_errors=True)
                return final
            if meta is None:                    # vanished meanwhile: try again
                continue
            from .leftovers import owner_tag
            trash = Path(tempfile.mkdtemp(dir=final.parent, prefix=f".trash-{owner_tag()}-"))
            try:                                # corrupt: move it aside, then retry
                os.rename(final, trash / "old")
            except OSError:
                pass
            shutil.rmtree(trash, ignore_errors=True)
    raise CompileError(f"could not publish {tmp} as {final}")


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


def build(stem, key, source, flags=DEFAULT_FLAGS, libs=("-lm",), meta=None):
    """The cached, verified shared object for ``key``; compiled only on a miss.

    ``key`` (JSON-able) describes everything that determines the generated code besides
    the flags and the toolchain; ``source`` is the C text, or a callable returning it
    (called only on a miss, so a cached build costs a load); ``meta`` (a dict, or a
    callable returning one, also only on a miss) is recorded in the entry.

    Parameters
    ----------
    stem : str
        File name stem of the entry (e.g. the CasADi Function's name).
    key : object
        JSON-able description of what determines the code besides flags and toolchain.
    source : str or bytes or callable
        The C source, or a callable returning it (called only on a miss).
    flags : sequence of str
        Compiler flags.
    libs : sequence of str
        Linker libraries.
    meta : dict or callable, optional
        Extra fields for the entry's ``meta.json``, or a callable returning them (only on
        a miss).

    Returns
    -------
    Build
        The verified entry.

    Raises
    ------
    CompileError
        If compiling fails, or the entry cannot be published or verified.
    """
    hit = lookup(stem, key, flags, libs)
    if hit is not None:
        return hit
    src = source() if callable(source) else source
    extra = meta() if callable(meta) else (meta or {})
    cache = cache_dir()
    try:
        final = _build_in(cache, stem, key, src, flags, libs, extra)
    except (OSError, CompileError) as exc:
        if not _disk_full(exc) or (_fallback and cache == _fallback[0]):
            raise
        fb = _fallback_cache()      # the cache filled up during the build: once more there
        _warn(f"cache {cache} is full (no space left on device); using a private cache {fb} "
              "for this run")
        final = _build_in(fb, stem, key, src, flags, libs, extra)
    meta_ = _verified_meta(final)
    if not isinstance(meta_, dict):
        raise CompileError(f"cache entry {final} failed verification right after its build")
    return Build(final, meta_)


def _build_in(cache, stem, key, src, flags, libs, extra):
    """Compile ``src`` into a new entry of ``cache`` and publish it; its final path."""
    final = cache / f"{stem}_{_key(stem, key, flags, libs)}"
    from .leftovers import clear_dead, owner_tag
    clear_dead(cache, (".build-", ".trash-"))       # of builds killed by kill -9
    tmp = Path(tempfile.mkdtemp(dir=cache, prefix=f".build-{stem}-{owner_tag()}-"))
    os.chmod(tmp, 0o755)
    try:
        lib = compile_source(src, flags, libs, tmp)
        data = src.encode() if isinstance(src, str) else src
        record = dict(extra, format=CACHE_FORMAT, stem=stem, key=key, flags=list(flags),
                      libs=list(libs), toolchain=toolchain_id(),
                      source_sha256=hashlib.sha256(data).hexdigest(),
                      size=lib.stat().st_size, sha256=_sha256(lib))
        (tmp / "meta.json").write_text(json.dumps(record, indent=1, default=repr))
        return _publish(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _job_of(spec):
    import importlib
    path, kwargs = spec
    module, name = path.split(":")
    kwargs = {k: tuple(v) if isinstance(v, list) else v for k, v in kwargs.items()}
    return getattr(importlib.import_module(module), name)(**kwargs)


def build_parallel(specs, workers=None):
    """Make the missing builds of ``specs`` in ``workers`` processes (default: CPU count).

    A spec is ``("module:function", kwargs)`` (JSON-able kwargs) naming a function that
    returns the keyword arguments of :func:`build`, so that a fresh process can make the
    job: CasADi holds the interpreter while it builds a graph, so builds run side by side
    only in separate processes (:func:`_worker`, run with this process's
    ``sys.path``).  Builds already cached cost a lookup.  Returns the number that were
    missing.  On an interrupt or a failure the worker processes are ended.

    Parameters
    ----------
    specs : sequence of tuple
        ``("module:function", kwargs)`` pairs, each naming a function that returns the
        keyword arguments of :func:`build`.
    workers : int, optional
        Number of worker processes (default: the CPU count; at most the number missing).

    Returns
    -------
    int
        The number of builds that were missing (and were made).

    Raises
    ------
    CompileError
        If a worker's build fails.
    """
    missing = []
    for spec in specs:
        j = _job_of(spec)
        if lookup(j["stem"], j["key"], j.get("flags", DEFAULT_FLAGS),
                  j.get("libs", ("-lm",))) is None and spec not in missing:
            missing.append(spec)
    workers = min(workers or os.cpu_count() or 1, len(missing))
    if workers <= 1:
        for spec in missing:
            build(**_job_of(spec))
        return len(missing)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p),
               QUADSYM_PARENT_PID=str(os.getpid()))
    chunks = [missing[i::workers] for i in range(workers)]
    cmd = [sys.executable, "-c", "from quadsym.native import _worker; _worker()"]
    procs = [subprocess.Popen(cmd, stdin=subprocess.PIPE,
                              stderr=subprocess.PIPE, env=env, text=True) for _ in chunks]
    try:
        errors = []
        for proc, chunk in zip(procs, chunks):
            proc.stdin.write(json.dumps(chunk))
            proc.stdin.close()
        for proc in procs:
            err = proc.stderr.read()
            if proc.wait() != 0:
                errors.append(err.strip().splitlines()[-1] if err.strip() else f"rc {proc.returncode}")
            elif err:
                sys.stderr.write(err)
        if errors:
            raise CompileError(f"parallel build failed: {errors[0]}")
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.terminate()
        for proc in procs:
            try:
                proc.wait(5)
            except subprocess.TimeoutExpired:
                proc.kill()
    return len(missing)


def _worker():
    """The worker of :func:`build_parallel`: build the specs (a JSON list) read from stdin."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_DFL)      # the parent reports an interrupt
    parent = os.environ.get("QUADSYM_PARENT_PID")
    if parent:                                        # and it dies with the parent (kill -9)
        from .interrupts import die_with_parent
        die_with_parent(int(parent))
    for spec in json.loads(sys.stdin.read()):
        build(**_job_of(spec))


# --------------------------------------------------------------------------- loading

def signature(f):
    """What :class:`NativeFunction` needs of a CasADi Function to call its compiled code.

    Parameters
    ----------
    f : casadi.Function
        A function with dense inputs.

    Returns
    -------
    dict
        ``name``, the work-vector sizes (``sz_arg``, ``sz_res``, ``sz_iw``, ``sz_w``), the
        input and output names, and their shapes as ``[cols, rows]``.

    Raises
    ------
    CompileError
        If an input is not dense.
    """
    for i in range(f.n_in()):
        if not f.sparsity_in(i).is_dense():
            raise CompileError(f"input {f.name_in(i)} of {f.name()} is not dense")
    return dict(name=f.name(), sz_arg=f.sz_arg(), sz_res=f.sz_res(), sz_iw=f.sz_iw(),
                sz_w=f.sz_w(), names_in=f.name_in(), names_out=f.name_out(),
                shapes_in=[[f.size2_in(i), f.size1_in(i)] for i in range(f.n_in())],
                shapes_out=[[f.size2_out(i), f.size1_out(i)] for i in range(f.n_out())])


def compile_function(f, flags=DEFAULT_FLAGS):
    """A ``casadi.external`` Function equivalent to ``f``, compiled with ``flags`` (cached).

    Parameters
    ----------
    f : casadi.Function
        The function to compile (keyed on its generated C).
    flags : sequence of str
        Compiler flags.

    Returns
    -------
    casadi.Function
        The compiled equivalent, loaded with ``casadi.external``.
    """
    code = casadi_source(f)
    b = build(f.name(), {"source_sha256": hashlib.sha256(code.encode()).hexdigest()}, code, flags)
    import casadi as ca
    return ca.external(f.name(), str(b.path))


class PerThread:
    """Values made once per calling thread and key: the one home of per-thread work buffers.

    A compiled function's work vectors (``iw``, ``w``, the argument pointers) must not be
    shared by threads that call it at the same time; ``PerThread(make).get(*key)`` returns
    this thread's value for ``key``, calling ``make(*key)`` the first time (so objects that
    own such buffers may themselves be shared, or made once per thread).

    Parameters
    ----------
    make : callable
        ``make(*key)`` -> the value of one thread for ``key``.
    """

    def __init__(self, make):
        self._make = make
        self._local = threading.local()

    def get(self, *key):
        """This thread's value for ``key`` (made on first use).

        Parameters
        ----------
        *key : hashable
            What the value depends on besides the thread (none for one value per thread).

        Returns
        -------
        object
            ``make(*key)``, made once in this thread.
        """
        values = getattr(self._local, "values", None)
        if values is None:
            values = self._local.values = {}
        if key not in values:
            values[key] = self._make(*key)
        return values[key]


class NativeFunction:
    """Call a compiled CasADi Function through ctypes with numpy buffers (no copies).

    ``NativeFunction(f, flags)`` keys the cache on ``f``'s generated C.  The standard CasADi
    C API (``name(arg, res, iw, w, mem)``) is called with
    preallocated work vectors, one set per calling thread (so threads may share the
    object).  Inputs and outputs are dense; a (rows x cols) CasADi matrix is column-major,
    i.e. a numpy array of shape (cols, rows) in C order, which :meth:`__call__` takes and
    returns.

    Parameters
    ----------
    f : casadi.Function
        The function to compile and call (dense inputs).
    flags : sequence of str
        Compiler flags (default :data:`DEFAULT_FLAGS`).
    """

    def __init__(self, f, flags=DEFAULT_FLAGS):
        code = casadi_source(f)
        _build = build(f.name(), {"source_sha256": hashlib.sha256(code.encode()).hexdigest()},
                       code, flags, meta={"signature": signature(f)})
        sig = _build.meta["signature"]
        self.name = sig["name"]
        self.path = str(_build.path)
        self._sig = sig
        self._lib = _build.load()
        self._fn = getattr(self._lib, self.name)
        self._fn.restype = ctypes.c_int
        self._fn.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_int]
        self._buffers = PerThread(self._new_buffers)
        self._in_shapes = [tuple(s) for s in sig["shapes_in"]]
        self._out_shapes = [tuple(s) for s in sig["shapes_out"]]

    def _new_buffers(self):
        s = self._sig
        return SimpleNamespace(iw=np.zeros(max(1, s["sz_iw"]), dtype=np.int64),
                               w=np.zeros(max(1, s["sz_w"]), dtype=np.float64),
                               arg=(ctypes.c_void_p * max(1, s["sz_arg"]))(),
                               res=(ctypes.c_void_p * max(1, s["sz_res"]))())

    def __call__(self, *args, out=None):
        """Evaluate; ``out`` may give, per output, a preallocated C-contiguous float64 array
        of the output's shape to write into (None: allocate).

        Parameters
        ----------
        *args : array_like
            One value per input, of the input's size (shape (cols, rows) in C order).
        out : sequence of numpy.ndarray or None, optional
            Per output, a preallocated C-contiguous float64 array of its shape, or None.

        Returns
        -------
        list of numpy.ndarray
            The outputs, shape (cols, rows) each.
        """
        if len(args) != len(self._in_shapes):
            raise ValueError(f"{self.name} takes {len(self._in_shapes)} inputs, got {len(args)}")
        buf = self._buffers.get()
        keep = []
        for i, (a, shp) in enumerate(zip(args, self._in_shapes)):
            a = np.ascontiguousarray(a, dtype=np.float64)
            if a.size != shp[0] * shp[1]:
                raise ValueError(f"input {self._sig['names_in'][i]} has {a.size} values, "
                                 f"expected {shp[1]}x{shp[0]}")
            keep.append(a)
            buf.arg[i] = a.ctypes.data
        outs = [np.empty(shp) for shp in self._out_shapes] if out is None else list(out)
        for i, (o, shp) in enumerate(zip(outs, self._out_shapes)):
            if o is None:
                outs[i] = np.empty(shp)
            elif o.shape != shp or o.dtype != np.float64 or not o.flags.c_contiguous:
                raise ValueError(f"out[{i}] must be a C-contiguous float64 array of shape {shp}")
        for i, o in enumerate(outs):
            buf.res[i] = o.ctypes.data
        flag = self._fn(ctypes.addressof(buf.arg), ctypes.addressof(buf.res),
                        buf.iw.ctypes.data, buf.w.ctypes.data, 0)
        if flag != 0:
            raise RuntimeError(f"{self.name} returned {flag}")
        return outs
