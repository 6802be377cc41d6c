"""Ctrl-C ends a command within seconds, even inside a long compiled call.

Python raises KeyboardInterrupt only between bytecodes of the main thread, so a SIGINT
that arrives while the main thread is inside one long CasADi call (a whole flight in
one ``mapaccum`` evaluation, an IPOPT solve) would wait for that call to end (a minute
for ``simulate --integrator cvodes --duration 100``).  :class:`Watchdog` closes that gap:
the interpreter's C-level signal handler writes the signal number to a wakeup pipe
(:func:`signal.set_wakeup_fd`), a daemon thread reads it, and if the main thread has not
finished its own KeyboardInterrupt handling ``grace`` seconds later the watchdog does the
same from its thread: removes every output still being built
(:func:`quadsym.outputs.abort_open`), ends the child processes of this process, prints
the one line, and ends the process with exit code 130 (:func:`os._exit`, since the main
thread cannot be unwound from inside C).
"""
import os
import signal
import sys
import threading
import time

from .validation import ParameterError

#: Seconds the watchdog waits for a command stopping its pool of workers (extend_grace).
STOP_POOL_GRACE_S = 6.0
#: Exit code of an interrupted command (128 + SIGINT, as a shell reports it).
EXIT_INTERRUPTED = 130
#: The signals that end a command the way Ctrl-C does: SIGINT (Ctrl-C), SIGTERM (``kill``,
#: systemd, a batch scheduler, a CI timeout) and SIGHUP (the terminal closed).  Each gives
#: the one line, the clean-up and the exit code 128 + its number.
ENDING_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: What the one line says for each.
SIGNAL_WORDS = {signal.SIGINT: "interrupted", signal.SIGTERM: "terminated (SIGTERM)",
                signal.SIGHUP: "hung up (SIGHUP)"}
#: The first ending signal this process received (None: none yet).
_RECEIVED = [None]


def note_signal(signum):
    """Record the first ending signal (later ones do not change the exit code).

    Parameters
    ----------
    signum : int
        One of :data:`ENDING_SIGNALS`.
    """
    if _RECEIVED[0] is None:
        _RECEIVED[0] = int(signum)


def received_signal():
    """The first ending signal received (SIGINT if none was recorded).

    Returns
    -------
    int
        The signal number.
    """
    return signal.SIGINT if _RECEIVED[0] is None else _RECEIVED[0]


def exit_code():
    """128 + the ending signal's number: 130 for SIGINT, 143 for SIGTERM, 129 for SIGHUP.

    Returns
    -------
    int
        The exit code of an ended command.
    """
    return 128 + int(received_signal())


def what_happened():
    """The word of the one line: "interrupted", "terminated (SIGTERM)" or "hung up (SIGHUP)".

    Returns
    -------
    str
        The word for :func:`received_signal`.
    """
    return SIGNAL_WORDS.get(signal.Signals(received_signal()), "interrupted")


def raise_interrupt(signum, frame):
    """Signal handler: record ``signum`` and raise KeyboardInterrupt (the Ctrl-C path).

    Parameters
    ----------
    signum : int
        The signal received.
    frame : frame or None
        The interrupted frame (unused).
    """
    note_signal(signum)
    raise KeyboardInterrupt


def install_handlers():
    """Make SIGINT, SIGTERM and SIGHUP raise KeyboardInterrupt in the main thread
    (:func:`raise_interrupt`); a no-op outside the main thread.  Signals set to be ignored
    (``nohup``) stay ignored.  An interrupt that lands inside a finalizer or a weakref
    callback (where Python would print "Exception ignored" and drop it) is raised again in
    the main thread (:func:`redeliver_unraisable_interrupt`)."""
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in ENDING_SIGNALS:
        if signal.getsignal(sig) is not signal.SIG_IGN:
            signal.signal(sig, raise_interrupt)
    if sys.unraisablehook is not redeliver_unraisable_interrupt:
        global _PREVIOUS_UNRAISABLEHOOK
        _PREVIOUS_UNRAISABLEHOOK = sys.unraisablehook
        sys.unraisablehook = redeliver_unraisable_interrupt


#: The hook :func:`redeliver_unraisable_interrupt` hands every other unraisable error to.
_PREVIOUS_UNRAISABLEHOOK = sys.__unraisablehook__


def redeliver_unraisable_interrupt(unraisable):
    """``sys.unraisablehook``: a KeyboardInterrupt raised where Python cannot propagate it
    (a ``__del__``, a weakref callback run by the garbage collector, e.g. matplotlib's
    transforms) is not printed as "Exception ignored" and lost: the signal is delivered
    again to the main thread (``_thread.interrupt_main``, from a helper thread 10 ms later, once
    this hook has returned), which then ends the command the usual way.  Any other unraisable error goes to the previous hook.

    Parameters
    ----------
    unraisable : object
        What Python passes (``exc_type``, ``exc_value``, ``exc_traceback``, ``object``, ...).
    """
    if unraisable.exc_type is not None and issubclass(unraisable.exc_type, KeyboardInterrupt):
        import _thread
        sig, started = received_signal(), threading.Event()

        def again():
            # counted from the end of Thread.start(), not from the helper's own start: on a
            # loaded machine start() can take longer than the delay, and the interrupt would
            # land in this hook (printed as "Exception ignored in sys.unraisablehook" and lost)
            started.wait()
            time.sleep(0.01)            # after this hook has returned to the main thread's code
            _thread.interrupt_main(sig)
        try:
            threading.Thread(target=again, name="quadsym-redeliver-interrupt", daemon=True).start()
        finally:
            started.set()
        return
    _PREVIOUS_UNRAISABLEHOOK(unraisable)


#: prctl option of Linux: the signal a process gets when its parent thread exits.
_PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid):
    """End this process when ``parent_pid`` dies, even by ``kill -9`` (worker processes).

    On Linux the kernel sends SIGKILL when the parent exits (``prctl(PR_SET_PDEATHSIG)``);
    then, since the parent may have died before that call, this process exits at once if
    its parent is no longer ``parent_pid``.  Elsewhere only the second check is made.

    Parameters
    ----------
    parent_pid : int
        The pid of the process that started this one (read before the fork or spawn; a
        fork server's worker passes the server's pid).
    """
    if sys.platform.startswith("linux"):
        try:
            import ctypes
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent_pid:
        os._exit(1)


def _processes():
    """(pid, ppid, pgrp) of every process, from /proc (empty where /proc is missing)."""
    out = []
    try:
        names = os.listdir("/proc")
    except OSError:
        return out
    for name in names:
        if not name.isdigit():
            continue
        try:
            with open(f"/proc/{name}/stat", "rb") as fh:
                stat = fh.read()
        except OSError:
            continue
        fields = stat[stat.rfind(b")") + 2:].split()
        if len(fields) > 2 and fields[0] != b"Z":
            out.append((int(name), int(fields[1]), int(fields[2])))
    return out


def leftover_processes():
    """Live processes this one would leave behind: its children and, when it leads its
    process group (a shell job), the other members of the group (compilers' children).

    Returns
    -------
    list of int
        Their pids, sorted.
    """
    me, pg = os.getpid(), os.getpgrp()
    return sorted(pid for pid, ppid, pgrp in _processes()
                  if pid != me and (ppid == me or (pg == me and pgrp == pg)))


def _reap():
    while True:
        try:
            pid, _ = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return


def end_children(timeout=2.0):
    """End the processes :func:`leftover_processes` lists: SIGTERM, then SIGKILL after
    ``timeout`` s; reaps its own children.  Returns the pids that were signalled.

    Parameters
    ----------
    timeout : float
        Seconds to wait after SIGTERM (and again after SIGKILL) for the processes to end, s.

    Returns
    -------
    list of int
        The pids that were signalled.
    """
    import multiprocessing
    import time
    for p in multiprocessing.active_children():
        p.terminate()
    kids = leftover_processes()
    for sig in (signal.SIGTERM, signal.SIGKILL):
        for k in kids:
            try:
                os.kill(k, sig)
            except ProcessLookupError:
                pass
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            _reap()
            if not set(kids) & set(leftover_processes()):
                return kids
            time.sleep(0.02)
    _reap()
    return kids


#: The running :class:`Watchdog` of this process (None before one starts).
_CURRENT = None


def extend_grace(seconds):
    """Give the main thread ``seconds`` more, from now, to end the command itself after an
    ending signal (a pool of workers being stopped on a loaded machine).  The watchdog
    still ends the process if that runs out, so a stuck clean-up never hangs the command.

    Parameters
    ----------
    seconds : float
        Seconds from now, > 0.
    """
    w = _CURRENT
    if w is not None and not w.finished.is_set():
        w._deadline = max(w._deadline, time.monotonic() + float(seconds))


def handling_interrupt():
    """The main thread has caught the KeyboardInterrupt and ends the command itself.

    A command whose own clean-up after Ctrl-C may take longer than the watchdog's grace
    (stopping a pool of worker processes on a loaded machine) calls this first: the
    watchdog then stands down instead of ending the process with the generic line.

    Returns
    -------
    bool
        True if the main thread now ends the command; False if there is no watchdog, or
        it has already begun to end the process (it then exits shortly).
    """
    w = _CURRENT
    if w is None or w.finished.is_set() or not w._claim.acquire(blocking=False):
        return False
    w._main_claimed = True
    return True


#: The one line the running command gave for its interrupt (:func:`on_interrupt`).
_COMMAND_LINE = [None]


class on_interrupt:
    """A block after whose interrupt the command cleans up itself, on the one ending path.

    If the block ends with the KeyboardInterrupt of an ending signal: further signals are
    ignored, the watchdog stands down (:func:`handling_interrupt`: stopping a pool of
    workers may outlast its grace), ``clean_up()`` runs and returns the command's one line
    (:func:`command_line`), and the interrupt propagates to :func:`quadsym.cli.main`, which
    removes the open output set, ends the children, prints that line and exits with
    :func:`exit_code`, as it does for every command.

    Parameters
    ----------
    clean_up : callable
        ``clean_up() -> str``: stops what the command started and returns its line.
    """

    def __init__(self, clean_up):
        self.clean_up = clean_up

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None or not issubclass(exc_type, KeyboardInterrupt):
            return False
        if threading.current_thread() is threading.main_thread():
            for sig in ENDING_SIGNALS:          # a second signal must not cut the clean-up
                signal.signal(sig, signal.SIG_IGN)
        handling_interrupt()
        _COMMAND_LINE[0] = self.clean_up()
        return False                            # the interrupt goes on to quadsym.cli.main


def command_line():
    """The line the running command gave for its interrupt (:class:`on_interrupt`), or None.

    Returns
    -------
    str or None
        The line, or None if the command left it to the generic one.
    """
    return _COMMAND_LINE[0]


class Watchdog:
    """Exit with :func:`exit_code` ``grace`` s after an ending signal unless :meth:`finish`\\ ed.

    Parameters
    ----------
    line : callable
        Returns the one line to print to stderr (called after the outputs are removed).
    grace : float
        Seconds the main thread gets to handle the KeyboardInterrupt itself, > 0.
    """

    def __init__(self, line, grace=1.5):
        if not grace > 0:
            raise ParameterError(f"grace = {grace!r} s must be > 0")
        self.line = line
        self.grace = grace
        self.finished = threading.Event()
        self.interrupted = threading.Event()    # a SIGINT has arrived
        self._claim = threading.Lock()      # whoever holds it ends the command
        self._main_claimed = False          # the main thread holds it (handling_interrupt)
        self._old_fd = None
        self._pipe = None
        self._deadline = float("inf")

    def start(self):
        """Install the wakeup pipe; a no-op outside the main thread.  Returns self.

        Returns
        -------
        Watchdog
            This watchdog.
        """
        if threading.current_thread() is not threading.main_thread():
            return self
        _COMMAND_LINE[0] = None             # a new command: no line of an earlier one
        r, w = os.pipe()
        os.set_blocking(w, False)
        try:
            self._old_fd = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
        except ValueError:
            os.close(r)
            os.close(w)
            return self
        self._pipe = (r, w)
        global _CURRENT
        _CURRENT = self
        threading.Thread(target=self._watch, name="quadsym-interrupt-watchdog",
                         daemon=True).start()
        return self

    def _watch(self):
        r = self._pipe[0]
        try:
            while not self.finished.is_set():
                data = os.read(r, 64)
                if not data:
                    return
                got = [sig for sig in ENDING_SIGNALS if sig in data]
                if got:
                    note_signal(got[0])
                    self._deadline = time.monotonic() + self.grace
                    self.interrupted.set()
                    while not self.finished.wait(0.05):
                        if time.monotonic() >= self._deadline:    # extend_grace may move it
                            self._exit_now()
                            break
        except OSError:
            return
        finally:
            os.close(r)

    def interrupt_seen(self, timeout=0.25):
        """Whether a SIGINT has arrived (waiting up to ``timeout`` s for the watchdog to read
        it): an exception that a C extension raised in place of the KeyboardInterrupt it
        swallowed (SWIG's "wrong number or type of arguments") is then the interrupt.

        Parameters
        ----------
        timeout : float
            Longest wait for the watchdog thread to read the signal, s.

        Returns
        -------
        bool
            True if a SIGINT has arrived.
        """
        return self._pipe is not None and self.interrupted.wait(timeout)

    def _exit_now(self):
        if not self._claim.acquire(blocking=False):
            return                          # the main thread is ending the command itself
        from .outputs import abort_open
        abort_open()
        end_children()
        try:
            sys.stderr.write(self.line() + "\n")
            sys.stderr.flush()
        finally:
            os._exit(exit_code())

    def finish(self):
        """The main thread is done (normally or after handling the interrupt itself).

        If the watchdog has already begun to end the process, wait for it to do so.
        """
        if not self.finished.is_set() and not self._main_claimed \
                and not self._claim.acquire(timeout=10.0):
            threading.Event().wait(10.0)    # the watchdog calls os._exit meanwhile
        self.finished.set()
        if self._pipe is not None:
            signal.set_wakeup_fd(self._old_fd if self._old_fd is not None else -1)
            w = self._pipe[1]
            self._pipe = None
            try:
                os.write(w, b"\0")          # wake the thread so it sees `finished`
            except OSError:
                pass
            os.close(w)
