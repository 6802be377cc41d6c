"""One call computed in a forked child process while the caller goes on with other work.

``Background(fn)`` forks one child (``os.fork``: it shares the caller's memory without
copying it) that calls ``fn()`` and sends its result back pickled through a pipe;
:meth:`Background.result` blocks until the child has ended and returns the value, or
raises :class:`BackgroundError` with the child's traceback (an ``OSError(ENOSPC)`` when the
child met a full device).  Where fork is missing or the machine has one CPU, ``fn`` runs at
:meth:`~Background.result` instead.  As a context manager, leaving the block early (an
error, Ctrl-C) kills the child, so no process outlives the command.  The child restores the
default action of SIGINT, SIGTERM and SIGHUP (it ends at once; the caller's interrupt
handling does the rest) and dies with its parent (:func:`quadsym.interrupts.die_with_parent`).

Used by :class:`quadsym.report.BackgroundFigures` (figures drawn during a run) and by
``quadsym lyapunov`` (the rigorous beta_2 scan beside the sampled checks).
"""
import errno
import os
import pickle
import signal
import sys
import traceback

from .errors import QuadsymError

_OK, _ERR, _FULL = b"O", b"E", b"F"


class BackgroundError(QuadsymError, RuntimeError):
    """The call failed in the child; the message carries its traceback."""


def _read_all(fd):
    chunks = []
    while True:
        data = os.read(fd, 1 << 20)
        if not data:
            return b"".join(chunks)
        chunks.append(data)


class Background:
    """``fn()`` in a forked child; :meth:`result` collects it.

    Parameters
    ----------
    fn : callable
        Called without arguments in the child; its return value must pickle.
    what : str
        Names the work in error messages (e.g. ``"drawing figures"``).
    """

    def __init__(self, fn, what="the background call"):
        self._fn, self._what, self._pid, self._read = fn, what, None, None
        self._done, self._value = False, None
        if not (hasattr(os, "fork") and (os.cpu_count() or 1) > 1):
            return
        sys.stdout.flush()
        sys.stderr.flush()
        r, w = os.pipe()
        parent = os.getpid()
        pid = os.fork()
        if pid == 0:                                      # the child: compute, report, exit
            code = 1
            try:
                os.close(r)
                for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
                    signal.signal(sig, signal.SIG_DFL)
                signal.set_wakeup_fd(-1)
                from .interrupts import die_with_parent
                die_with_parent(parent)                   # no work after the parent died
                payload = _OK + pickle.dumps(fn())
                code = 0
            except BaseException as exc:                  # noqa: BLE001 - sent to the parent
                from .outputs import is_disk_full
                payload = (_FULL if is_disk_full(exc) else _ERR) + traceback.format_exc().encode()[-8000:]
            try:
                view = memoryview(payload)
                while view:
                    view = view[os.write(w, view):]
            except OSError:
                code = 1
            finally:
                os._exit(code)
        os.close(w)
        self._pid, self._read = pid, r

    @property
    def pid(self):
        """The child's pid (None: no child, or it has been collected)."""
        return self._pid

    def result(self):
        """The value of ``fn()`` (computed here if there is no child).

        Returns
        -------
        object
            What ``fn`` returned.

        Raises
        ------
        BackgroundError
            If ``fn`` raised in the child (the message has its traceback).
        OSError
            ENOSPC if the child met a full device.
        """
        if self._done:
            return self._value
        if self._pid is None:
            self._value, self._done = self._fn(), True
            return self._value
        data = _read_all(self._read)
        os.close(self._read)
        _, status = os.waitpid(self._pid, 0)
        self._pid = self._read = None
        if status == 0 and data[:1] == _OK:
            self._value, self._done = pickle.loads(data[1:]), True
            return self._value
        if data[:1] == _FULL:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), self._what)
        detail = data[1:].decode(errors="replace").strip() or f"wait status {status}"
        raise BackgroundError(f"{self._what} in the background failed:\n{detail}")

    def close(self):
        """End the child if it is still running (after an error or an interrupt)."""
        if self._pid is not None:
            try:
                os.kill(self._pid, signal.SIGKILL)
                os.waitpid(self._pid, 0)
            except (ProcessLookupError, ChildProcessError):
                pass
            os.close(self._read)
            self._pid = self._read = None

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        self.close()
        return False
