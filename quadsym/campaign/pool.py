"""How the local backend's worker processes are started (light: imports nothing heavy, so
that the command can start the fork server before it imports numpy and CasADi itself).

``fork`` while the process has no other thread; beside a thread (the command's interrupt
watchdog, a Dask client's), multiprocessing's fork server, which loads
:data:`FORK_SERVER_PRELOAD` once and forks the workers from it; ``spawn`` off Linux.
"""
import os
import signal
import sys
import threading


#: What a fork server loads before it forks the workers (so that they import nothing).
FORK_SERVER_PRELOAD = ("quadsym.campaign.batches",)


def default_workers():
    """The local workers when none are asked for: every core.

    Returns
    -------
    int
        ``os.cpu_count()``, at least 1.
    """
    return os.cpu_count() or 1


def _fork_server():
    """multiprocessing's one fork server object of this process, or None if the standard
    library no longer has the parts used here (its pid and keep-alive pipe)."""
    try:
        from multiprocessing import forkserver
    except ImportError:
        return None
    server = getattr(forkserver, "_forkserver", None)
    needed = ("_forkserver_pid", "_forkserver_alive_fd", "ensure_running", "set_forkserver_preload")
    return server if server is not None and all(hasattr(server, n) for n in needed) else None


def start_method():
    """The start method of the local workers: ``fork`` while this process has no other
    thread (fast: nothing imported again, the loaded kernel inherited), else
    ``forkserver`` on Linux (a single-threaded server forks them, e.g. beside the
    command's interrupt watchdog or a Dask client's threads), else ``spawn``.

    Returns
    -------
    str
        ``"fork"``, ``"forkserver"`` or ``"spawn"``.
    """
    if not sys.platform.startswith("linux"):
        return "spawn"
    if threading.active_count() == 1:
        return "fork"
    return "forkserver" if _fork_server() is not None else "spawn"


def start_fork_server():
    """Start multiprocessing's fork server (if not running), with
    :data:`FORK_SERVER_PRELOAD`; returns at once (the server imports in its own process,
    ignoring Ctrl-C from its start, so that an interrupt while it imports is the command's
    alone).

    Returns
    -------
    int
        The fork server's pid (the parent of the workers it forks).

    Raises
    ------
    RuntimeError
        This Python's multiprocessing has no fork server of the kind used here (see
        :func:`start_method`, which then picks spawn).
    """
    server = _fork_server()
    if server is None:
        raise RuntimeError("multiprocessing.forkserver has no usable fork server here; use spawn")
    if server._forkserver_pid is None:
        server.set_forkserver_preload(list(FORK_SERVER_PRELOAD))
    # The server is started with SIGINT ignored (a disposition exec keeps), so that a Ctrl-C
    # while it imports is not its to report; here SIGINT is blocked meanwhile (a blocked
    # signal is kept pending even while ignored) and delivered when the handler is back
    main = threading.current_thread() is threading.main_thread()
    if main:
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        handler = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        server.ensure_running()
    finally:
        if main:
            signal.signal(signal.SIGINT, handler)
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)
    return server._forkserver_pid


def start_early(workers, n_batches, method=None):
    """Start the fork server now if the workers will come from one: more than one worker
    with work (``min(workers, n_batches) > 1``: one batch flies in the calling process)
    and start method ``method`` (default :func:`start_method`) ``"forkserver"``.

    Parameters
    ----------
    workers : int
        Worker processes asked for.
    n_batches : int
        Batches of the campaign (tasks to share out).
    method : str, optional
        The start method the pool will use (default :func:`start_method`).

    Returns
    -------
    int or None
        The fork server's pid, or None when nothing was started.
    """
    if min(workers, n_batches) > 1 and (method or start_method()) == "forkserver":
        return start_fork_server()
    return None
