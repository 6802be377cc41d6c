"""How the local backend's worker processes are started and stopped (light: imports nothing
heavy, so that the command can start the fork server before it imports numpy and CasADi
itself).

``fork`` while the process has no other thread; beside a thread (the command's interrupt
watchdog, a Dask client's), multiprocessing's fork server, which loads
:data:`FORK_SERVER_PRELOAD` once and forks the workers from it; ``spawn`` off Linux.
"""
import os
import signal
import sys
import threading
import time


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
    with SIGINT blocked from its start, so that an interrupt while it imports is the
    command's alone).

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
    # The server is started with SIGINT blocked: a signal mask survives fork and exec, so a
    # Ctrl-C while it imports stays pending there, and is dropped when the server sets SIGINT
    # to SIG_IGN after its imports (its workers unblock it in _init_worker, once ignored).
    # Only the mask of this thread is changed, never the disposition: setting SIG_IGN here,
    # even with SIGINT blocked, would lose a Ctrl-C that the kernel hands to another thread
    # of this process (numpy's BLAS threads, a progress thread), which does not block it.
    # The resource tracker is started first, since starting it (inside ensure_running)
    # unblocks SIGINT in this thread whatever the mask was.
    from multiprocessing import resource_tracker
    resource_tracker.ensure_running()
    main = threading.current_thread() is threading.main_thread()
    if main:
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, ())    # the mask as it is
    try:
        if main:        # blocked inside the try: an interrupt on its return still restores
            signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        server.ensure_running()
    finally:
        if main:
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


#: s the executor's manager thread is given to end once workers are stopped, before its
#: result pipe is closed under it (:func:`stop_pool`, :class:`HalfResultWatch`).
MANAGER_GRACE_S = 2.0


def _result_writer(ex):
    """This process's copy of a ProcessPoolExecutor's result-pipe write end (or None)."""
    return getattr(getattr(ex, "_result_queue", None), "_writer", None)


def _end_workers(procs):
    """Terminate the live processes of ``procs``, then kill any still alive after 5 s."""
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(5)
        if p.is_alive():
            p.kill()
            p.join(5)


def stop_pool(ex):
    """Terminate a ProcessPoolExecutor's workers now (no waiting for running batches).

    A worker terminated while it was sending a result leaves half a message in the result
    pipe, and the executor's manager thread then waits for the rest forever (so would
    ``shutdown(wait=True)`` and the interpreter's exit, which joins that thread).  So the
    thread is given :data:`MANAGER_GRACE_S`, and if it is still reading, this process's
    own copy of the pipe's write end, the last one once the workers are dead, is closed:
    the thread reads end-of-file, takes the pool as broken and ends.

    Parameters
    ----------
    ex : concurrent.futures.ProcessPoolExecutor
        The pool.
    """
    _end_workers(list((getattr(ex, "_processes", None) or {}).values()))   # the executor's record
    # taken before shutdown, which drops the executor's references to them
    manager, writer = getattr(ex, "_executor_manager_thread", None), _result_writer(ex)
    ex.shutdown(wait=False, cancel_futures=True)
    if manager is None:
        return
    manager.join(MANAGER_GRACE_S)
    if manager.is_alive() and writer is not None:
        writer.close()
        manager.join(5 * MANAGER_GRACE_S)


class HalfResultWatch:
    """Unblocks a pool whose manager thread waits for the rest of a result that a dead
    worker (killed while sending, e.g. by the kernel's OOM killer) will never send: once a
    worker has been dead for :data:`MANAGER_GRACE_S` and the pool is still not marked
    broken, the other workers are stopped and this process's copy of the result pipe's
    write end is closed, so that the manager thread reads end-of-file and fails the pending
    batches with ``BrokenProcessPool`` (which the local backend retries on a fresh pool).

    Parameters
    ----------
    ex : concurrent.futures.ProcessPoolExecutor
        The pool to watch.
    """

    def __init__(self, ex):
        self._ex, self._dead_since, self._writer = ex, None, _result_writer(ex)

    def check(self):
        """Call while no batch came back: close the write end if a worker died unnoticed."""
        procs = list((getattr(self._ex, "_processes", None) or {}).values())
        if self._writer is None or not any(p.exitcode is not None for p in procs):
            return
        now = time.monotonic()
        if self._dead_since is None:
            self._dead_since = now
        elif now - self._dead_since > MANAGER_GRACE_S and not getattr(self._ex, "_broken", False):
            # the pipe holds half a message: the pool is lost.  The other workers hold
            # write ends too, so they are stopped first (their batches are retried)
            _end_workers(procs)
            self._writer.close()
            self._writer = None
