"""Native builds: C source -> shared object in an atomic, verified cache.

The one cache of compiled code; the simulator, the campaign's SIMD kernels, the analysis
evaluators and codegen build through it.  The compiler and its flags are
:mod:`quadsym.toolchain`; calling a compiled CasADi Function is
:mod:`quadsym.native_function`.

Cache
-----
Entries live in ``$QUADSYM_CACHE`` (default ``~/.cache/quadsym``), one directory per
object, ``<stem>_<key>/`` holding ``lib.so``, ``source.c`` and ``meta.json``.

* **Keyed on what determines the code.**  The key hashes a caller-given description of
  the build (e.g. the exponents and Omega_d mode of a controller), the flags, the
  compiler's identity, CasADi's version and the source of the Python packages that build
  the expressions (:func:`quadsym.toolchain.source_version`): a cached build is a load, the CasADi graph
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

Nothing here changes the process's working directory.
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
from pathlib import Path

from .toolchain import (DEFAULT_FLAGS, CompileError, casadi_version, compiler, compiler_identity,
                        compile_source)

#: Bump when the layout of a cache entry or the way objects are built changes.
CACHE_FORMAT = 2


def toolchain_id():
    """What besides the source decides the object: compiler path and version, CasADi version.

    Returns
    -------
    str
        ``"<compiler path> <its first --version line>; casadi <version>; format <n>"``.
    """
    return f"{compiler_identity(compiler())}; casadi {casadi_version()}; format {CACHE_FORMAT}"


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
