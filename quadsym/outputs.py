"""Output sets that are one consistent set or nothing.

A command that writes a folder of results (``reproduce``, ``lyapunov``, ``linearize``,
``export-c``, the campaign) opens an :class:`OutputSet` on its ``--out-dir`` **before any
work**, writes every file into ``out.path`` (a fresh temporary folder *beside* the
destination, so on the same filesystem), and the set is moved into place only when the
``with`` block ends without an exception, with a ``manifest.json`` recording what produced
it (command, arguments, package version, seed, time, file list)::

    with OutputSet(out_dir, "reproduce", dict(band=0.02), seed=None) as out:
        write_json(out.path / "table1.json", ...)

Policy for an existing destination (chosen so that no flag is needed and no user file is
ever lost):

- missing, or an empty folder: the set is moved there;
- a folder holding an earlier output set (it has ``manifest.json``, or the command's own
  manifest name, see :class:`OutputSet`): **replaced whole**.
  The new set is swapped in atomically (Linux ``renameat2(RENAME_EXCHANGE)``; elsewhere two
  renames), then the old set is deleted.  A reader sees the old set or the new one, never a
  mixture, and a failed or interrupted run leaves the old set untouched (the temporary
  folder is removed).  Two commands writing into one folder end with the complete set of
  whichever finished last (swaps are serialised by a lock on the parent folder);
- a non-empty folder without the manifest (user files, or another tool's): **refused** with
  an error (exit code 2) before any work, since replacing it would delete files quadsym did
  not write; the user picks another folder or empties it;
- a file, a read-only folder, or a parent folder where nothing can be created: refused
  before any work (exit 2, one line).

Single files (``simulate --out FILE``, ``sil --out FILE``) use :func:`atomic_file`: the
data go to a temporary file beside the target, moved over it with :func:`os.replace`.
"""
import contextlib
import ctypes
import errno
import fcntl
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path

from . import __version__
from .errors import QuadsymError, exception_chain

MANIFEST = "manifest.json"
_TMP_PREFIX = ".quadsym-tmp-"

#: The output destinations of this process and their state ("open", "aborted",
#: "committed"), in order: what ``quadsym.cli.main`` reports after an interrupt.
HISTORY = []

#: Held while a set or file is moved into place, and while an interrupt removes what is
#: still open (quadsym.interrupts), so the two never interleave.
_LOCK = threading.RLock()
#: Temporary folders and files not yet moved into place: id -> path.
_OPEN = {}


def abort_open():
    """Remove every temporary output of this process not yet moved into place.

    Called on an interrupt (quadsym.interrupts) from any thread; destinations are left as
    they were.  Returns the number of temporary outputs removed.

    Returns
    -------
    int
        The number of temporary folders and files removed.
    """
    with _LOCK:
        items = list(_OPEN.items())
        _OPEN.clear()
        for _, path in items:
            if Path(path).is_dir():
                shutil.rmtree(path, ignore_errors=True)
            else:
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(path)
        return len(items)


class OutputError(QuadsymError, ValueError):
    """A destination that cannot receive an output set (the CLI exits with code 2)."""


class DiskFullError(QuadsymError, RuntimeError):
    """No space was left on the device while writing (the CLI exits with code 1, one line).

    Raised instead of the ``OSError`` (ENOSPC, EDQUOT) of a write into an output set, a
    single output file or a campaign journal, after the partial output was removed.
    """


#: errno values of a full device (no space, or the user's quota exhausted).
DISK_FULL = (errno.ENOSPC, errno.EDQUOT)

#: Estimated size (B) of each command's output set with its default arguments, checked
#: against the free space before any work: about 2.5 times what the defaults write
#: (measured: reproduce 1.5 MB, lyapunov 1.2 MB, precision 0.93 MB, linearize 0.16 MB,
#: export-c 0.13 MB).  The campaign passes its own estimate (it grows with N).
ESTIMATED_BYTES = {"reproduce": 4_000_000, "lyapunov": 3_000_000, "precision": 2_500_000,
                   "linearize": 500_000, "export-c": 500_000}

#: Set to 1 to skip the free-space check before the work (the write path is then what
#: meets a full disk; used by the tests of that path).
SKIP_SPACE_CHECK_ENV = "QUADSYM_SKIP_SPACE_CHECK"


def is_disk_full(exc):
    """Whether ``exc`` (or what caused it) is a full device's OSError.

    Parameters
    ----------
    exc : BaseException
        The exception.

    Returns
    -------
    bool
        True for an ``OSError`` with errno ENOSPC or EDQUOT in its chain.
    """
    return any(isinstance(e, OSError) and e.errno in DISK_FULL for e in exception_chain(exc))


def _size(n):
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if n >= scale or unit == "MB":
            return f"{n / scale:.3g} {unit}"


def check_free_space(dest, need_bytes, what="the outputs"):
    """Raise :class:`OutputError` unless the filesystem of ``dest`` has ``need_bytes`` free.

    Parameters
    ----------
    dest : str or Path
        The destination (its nearest existing ancestor's filesystem is checked).
    need_bytes : int
        The estimated size of what will be written (bytes).
    what : str
        What needs the space, for the message.

    Raises
    ------
    OutputError
        If the filesystem has less free space than ``need_bytes`` (and the check is not
        turned off by ``QUADSYM_SKIP_SPACE_CHECK=1``).
    """
    if os.environ.get(SKIP_SPACE_CHECK_ENV, "") == "1" or not need_bytes:
        return
    here = Path(dest)
    while not here.exists() and here != here.parent:
        here = here.parent
    try:
        free = shutil.disk_usage(here).free
    except OSError:
        return
    if free < need_bytes:
        raise OutputError(f"out-dir {dest}: {what} need about {_size(need_bytes)} and its "
                          f"filesystem has {_size(free)} free (no space left); free some space "
                          "or choose another folder")


@contextlib.contextmanager
def _swap_lock(folder):
    """Hold the lock that serialises swaps into ``folder`` (an flock on the folder itself)."""
    fd = os.open(folder, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)          # closing the descriptor releases the lock


def check_destination(dest, manifest=MANIFEST, _locked=False):
    """Raise :class:`OutputError` unless an output set can be moved to ``dest`` (module doc).

    Returns the absolute destination path.  Creates missing parent folders.

    Parameters
    ----------
    dest : str or Path
        The destination folder (``--out-dir``).
    manifest : str
        File name of the manifest that marks an earlier quadsym output set (besides
        ``manifest.json``).
    _locked : bool
        Internal: the caller holds the swap lock of the parent (do not take it again).

    Returns
    -------
    pathlib.Path
        The absolute destination path.

    Raises
    ------
    OutputError
        If ``dest`` is a file, read-only, a non-empty folder without a manifest, the
        current folder or one that contains it, or its parent cannot be created or written.
    """
    given = dest
    # resolved once, before any work: ".." and symlinks are followed, so a link to a folder
    # is written through (the set lands in its target, the link stays a link)
    dest = Path(os.path.realpath(Path(dest).expanduser()))
    cwd = Path(os.path.realpath(os.getcwd()))
    if dest == cwd or dest in cwd.parents:
        raise OutputError(f"out-dir {given}: is {'the current folder' if dest == cwd else 'a folder that contains the current folder'} "
                          f"({dest}); a new set replaces its destination whole, so choose "
                          "another folder")
    if dest.exists() or dest.is_symlink():
        if not dest.is_dir():
            raise OutputError(f"out-dir {dest}: exists and is not a folder")
        if not os.access(dest, os.W_OK | os.X_OK):
            raise OutputError(f"out-dir {dest}: folder is not writable (read-only)")
        if _locked or not os.access(dest.parent, os.R_OK):
            entries = os.listdir(dest)
        else:
            # another process may be swapping a set in: read the folder under the swap lock,
            # or the listing may catch the previous set while it is being deleted
            with _swap_lock(dest.parent):
                entries = os.listdir(dest)
        if entries and not {manifest, MANIFEST} & set(entries):
            raise OutputError(f"out-dir {dest}: folder is not empty and holds no quadsym output "
                              f"set ({manifest} missing); choose a new or empty folder")
    parent = dest.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"out-dir {dest}: cannot create its parent folder "
                          f"({exc.strerror})") from None
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"out-dir {dest}: parent folder {parent} is not writable")
    return dest


def check_output_set(dest, command):
    """:func:`check_destination` and :func:`check_free_space` of ``command``'s estimate
    (:data:`ESTIMATED_BYTES`): what :class:`OutputSet` checks, for a command that checks
    before its imports and opens the set later.

    Parameters
    ----------
    dest : str or Path
        The destination folder (``--out-dir``).
    command : str
        The command (a key of :data:`ESTIMATED_BYTES`).

    Returns
    -------
    pathlib.Path
        The absolute destination path.

    Raises
    ------
    OutputError
        As :func:`check_destination` and :func:`check_free_space`.
    """
    dest = check_destination(dest)
    check_free_space(dest, ESTIMATED_BYTES.get(command), f"the {command} outputs")
    return dest


_libc = None


def _exchange(a, b):
    """Atomically swap the two paths (Linux renameat2 RENAME_EXCHANGE); False if unsupported."""
    global _libc
    if not sys.platform.startswith("linux"):
        return False
    if _libc is None:
        _libc = ctypes.CDLL(None, use_errno=True)
    fn = getattr(_libc, "renameat2", None)
    if fn is None:
        return False
    AT_FDCWD, RENAME_EXCHANGE = -100, 2
    if fn(AT_FDCWD, os.fsencode(a), AT_FDCWD, os.fsencode(b), RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(b))


@contextlib.contextmanager
def _signals_deferred():
    """Defer SIGINT (Ctrl-C) while a set is swapped in: its KeyboardInterrupt is raised
    after the block, once the outcome (old set or new set) is recorded.  Main thread only
    (elsewhere Python raises no KeyboardInterrupt)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = []
    old = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
    if caught and callable(old):
        old(signal.SIGINT, None)        # the default handler raises KeyboardInterrupt


class OutputSet:
    """A folder of outputs built beside ``dest`` and moved into place whole (module doc).

    Parameters
    ----------
    dest : str or Path
        The destination folder (``--out-dir``).
    command : str
        The command name recorded in the manifest (e.g. ``"reproduce"``).
    arguments : dict
        The arguments recorded in the manifest (JSON-able values; callables such as
        argparse's ``func`` are left out, so ``vars(args)`` can be passed as it is).
    seed : int, optional
        The random seed, recorded (None for deterministic commands).
    manifest : str
        File name of the manifest (``manifest.json``; ``export-c`` writes its own
        ``manifest.json`` of the generated code, so it passes another name).
    estimate : int, optional
        The set's estimated size (bytes), checked against the free space of the
        destination's filesystem now, before any work (:func:`check_free_space`);
        default :data:`ESTIMATED_BYTES` of ``command``.

    A write that meets a full device (ENOSPC, EDQUOT) inside the ``with`` block, or while
    the manifest is written, removes the temporary folder and raises
    :class:`DiskFullError` (one line naming the destination); an earlier set there is
    kept as it was.
    """

    def __init__(self, dest, command, arguments=None, seed=None, manifest=MANIFEST,
                 estimate=None):
        self.dest = check_destination(dest, manifest)
        check_free_space(self.dest, ESTIMATED_BYTES.get(command) if estimate is None else estimate,
                         f"the {command} outputs")
        self.command = command
        self.arguments = {k: v for k, v in dict(arguments or {}).items() if not callable(v)}
        self.seed = seed
        self.manifest_name = manifest
        self.path = None
        self.state = "new"

    def _set_state(self, state):
        self.state = state
        HISTORY.append((str(self.dest), state))

    def open(self):
        """Create the temporary folder beside the destination (``self.path``).

        Returns
        -------
        OutputSet
            This set, open.

        Raises
        ------
        OutputError
            If no folder can be created beside the destination.
        """
        with _signals_deferred():       # created and registered, or neither
            from .leftovers import clear_dead, owner_tag
            clear_dead(self.dest.parent, (_TMP_PREFIX,))     # of runs killed by kill -9
            try:
                self.path = Path(tempfile.mkdtemp(
                    prefix=f"{_TMP_PREFIX}{self.dest.name}-{owner_tag()}-", dir=self.dest.parent))
            except OSError as exc:
                raise OutputError(f"out-dir {self.dest}: cannot create a folder beside it "
                                  f"({exc.strerror})") from None
            _OPEN[id(self)] = self.path
            self._set_state("open")
        return self

    def __enter__(self):
        try:
            return self.open()
        except BaseException:     # a Ctrl-C deferred during open() is raised as it ends,
            self.abort()          # where __exit__ will not run: remove the folder here
            raise

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            try:
                self.commit()
            except BaseException as err:
                self.abort()
                if is_disk_full(err):
                    raise self._disk_full() from None
                raise
        else:
            self.abort()
            if is_disk_full(exc):
                raise self._disk_full() from None
        return False

    def _disk_full(self):
        return DiskFullError(f"out-dir {self.dest}: no space left on its device while writing "
                             f"the {self.command} outputs; nothing was written (an earlier set "
                             "there is kept as it was)")

    def abort(self):
        """Remove the temporary folder; the destination is left as it was."""
        with _signals_deferred(), _LOCK:
            _OPEN.pop(id(self), None)
            if self.path is not None:
                shutil.rmtree(self.path, ignore_errors=True)
                self.path = None
                self._set_state("aborted")

    def manifest(self):
        """The manifest record of the set as it is now.

        Returns
        -------
        dict
            ``command``, ``arguments``, ``version``, ``seed``, ``time`` (ISO 8601) and
            ``files`` (the paths relative to the set, sorted, without the manifest).
        """
        files = sorted(str(p.relative_to(self.path)) for p in self.path.rglob("*")
                       if p.is_file() and p.name != self.manifest_name)
        return dict(command=self.command, arguments=self.arguments, version=__version__,
                    seed=self.seed, time=time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                    files=files)

    def commit(self):
        """Write the manifest and move the set into place (replacing an earlier set whole).

        Returns
        -------
        pathlib.Path
            The destination folder.
        """
        from .report import json_text
        (self.path / self.manifest_name).write_text(json_text(self.manifest()))
        os.chmod(self.path, 0o777 & ~_umask())
        with _signals_deferred(), _LOCK:
            if id(self) not in _OPEN:     # removed by an interrupt meanwhile
                raise KeyboardInterrupt
            with _swap_lock(self.dest.parent):
                check_destination(self.dest, self.manifest_name, _locked=True)   # still ours?
                old = self._swap_in()
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
            _OPEN.pop(id(self), None)
            self.path = None
            self._set_state("committed")
        return self.dest

    def _swap_in(self):
        """Move self.path to self.dest; return where the previous set now is (or None)."""
        if not self.dest.exists():
            os.rename(self.path, self.dest)
            return None
        if _exchange(self.path, self.dest):
            return self.path          # the old set is now at the temporary name
        from .leftovers import owner_tag
        old = Path(tempfile.mkdtemp(prefix=f"{_TMP_PREFIX}old-{owner_tag()}-", dir=self.dest.parent))
        os.rmdir(old)
        os.rename(self.dest, old)
        os.rename(self.path, self.dest)
        return old


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


def check_file_destination(path):
    """Raise :class:`OutputError` unless ``path`` can be written (parent exists, writable).

    Parameters
    ----------
    path : str or Path
        The file to be written.

    Returns
    -------
    pathlib.Path
        The absolute path.

    Raises
    ------
    OutputError
        If ``path`` is a folder or a read-only file, or its folder is missing or read-only.
    """
    path = Path(os.path.realpath(Path(path).expanduser()))    # a link is written through
    if path.is_dir():
        raise OutputError(f"{path}: is a folder, not a file")
    parent = path.parent
    if parent.exists() and not parent.is_dir():
        raise OutputError(f"{path}: {parent} is a file, not a directory")
    if not parent.is_dir():
        raise OutputError(f"{path}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{path}: directory {parent} is not writable")
    if path.exists() and not os.access(path, os.W_OK):
        raise OutputError(f"{path}: file is read-only")
    return path


@contextlib.contextmanager
def atomic_file(path):
    """Yield a temporary path beside ``path``; on success it replaces ``path`` (os.replace).

    On an exception (or an interrupt) the temporary file is removed and ``path`` is left
    as it was.

    Parameters
    ----------
    path : str or Path
        The file to be written (checked by :func:`check_file_destination`).

    Yields
    ------
    pathlib.Path
        The temporary file to write, beside ``path``.
    """
    path = check_file_destination(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    key = ("file", tmp)
    _OPEN[key] = tmp
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        with _signals_deferred(), _LOCK:
            if _OPEN.pop(key, None) is None:      # removed by an interrupt meanwhile
                raise KeyboardInterrupt
            os.replace(tmp, path)
            HISTORY.append((str(path), "committed"))
    except BaseException as exc:
        with _LOCK:
            _OPEN.pop(key, None)
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
        if is_disk_full(exc):
            raise DiskFullError(f"{path}: no space left on its device; nothing was written "
                                "(an earlier file there is kept as it was)") from None
        raise
