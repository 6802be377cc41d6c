"""Where a campaign's batches run: this machine (:class:`LocalBackend`) or a Dask cluster
(:class:`DaskBackend`).

A backend's ``map(spec, tasks, on_done, draws)`` runs every task ``(key, args)`` of
:func:`quadsym.campaign.batches.tasks` with :func:`quadsym.campaign.batches.fly_batch` and
calls ``on_done(key, result)`` in this process for each, in any order.  It holds only a
few tasks in flight at once (tasks are sampled as they are handed out), and on an
interrupt (KeyboardInterrupt) it stops its work before re-raising: the local pool's
processes are terminated, the Dask futures cancelled.
"""
import itertools
import os
import signal
import sys
import threading
import time

from .batches import batch_keys, failed, fly_batch, message, prebuild
from .pool import (HalfResultWatch, _fork_server, default_workers, start_early, start_fork_server,
                   start_method, stop_pool)
from .spec import CampaignError
from ..defaults import WORKER_TIMEOUT_S
from ..errors import QuadsymError, exception_chain

#: Tasks in flight per worker (enough to keep a worker busy while its next batch is sampled).
IN_FLIGHT_PER_WORKER = 4
#: Seconds between the lines that say a Dask campaign is waiting for workers.
WAITING_EVERY_S = 5.0


class ClusterError(QuadsymError, RuntimeError):
    """The Dask cluster cannot go on: the scheduler was lost, or no worker is there.

    The campaign command ends with this one line and exit code 1; what came back is in
    the journal, for ``--resume``.
    """


def _init_worker(parent_pid=None, forked_by_server=False, environ=None):
    """Pool worker initializer: Ctrl-C is the main process's to handle (it stops the pool),
    SIGTERM/SIGHUP end the worker, and the worker dies with the main process (``kill -9``).

    A worker of the fork server dies with the server (``parent_pid``), and closes its copy
    of the server's keep-alive pipe: the server then ends when the main process does, and
    takes the workers with it.  It also takes the main process's environment of now
    (``environ``): the server's is the one it started with."""
    if forked_by_server:
        server = _fork_server()
        fd = getattr(server, "_forkserver_alive_fd", None)
        if fd is not None:
            try:
                os.close(fd)
            except OSError:
                pass
            server._forkserver_alive_fd = None
    if environ is not None:
        os.environ.clear()
        os.environ.update(environ)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})   # the fork server's mask
    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_DFL)
    if parent_pid is not None:
        from ..interrupts import die_with_parent
        die_with_parent(parent_pid)


class _DeferredInterrupt:
    """Within the block, SIGINT only sets a flag, and :meth:`check` raises
    KeyboardInterrupt at a point where no library is half-way through its own state.

    An interrupt raised inside concurrent.futures' submit/wait (or the Dask client's
    calls) can leave the executor's manager thread unable to finish, and the process
    then hangs at exit; so the backends poll instead (every :data:`POLL` s).  Only when
    SIGINT has Python's default handler and this is the main thread; an interrupt that
    came after the last check is raised on leaving the block.
    """

    def __init__(self):
        self.hit = False
        self._old = None

    def __enter__(self):
        if (threading.current_thread() is threading.main_thread()
                and signal.getsignal(signal.SIGINT) is signal.default_int_handler):
            self._old = signal.signal(signal.SIGINT, self._on_sigint)
        return self

    def _on_sigint(self, signum, frame):
        self.hit = True

    def check(self):
        if self.hit:
            self.hit = False
            raise KeyboardInterrupt

    def __exit__(self, exc_type, exc, tb):
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
        if exc_type is None:
            self.check()
        return False


#: s between checks for an interrupt while waiting for results.
POLL = 0.1


class LocalBackend:
    """This machine: ``workers`` processes (1: in this process), each flying whole batches.

    Parameters
    ----------
    workers : int, optional
        Worker processes (default: all cores); 1 flies in this process.
    start_method : "fork", "spawn" or "forkserver", optional
        multiprocessing's start method (default: :func:`start_method`).

    A worker that dies (e.g. a crash in native code) breaks the pool: the batches left
    are run again on a fresh pool, and if that breaks too, each alone in a pool of its
    own; a batch that kills its worker alone is recorded as ``numerical`` with the
    message, and every other batch completes.  Workers ignore SIGINT: on Ctrl-C this
    process terminates them and re-raises KeyboardInterrupt.
    """

    def __init__(self, workers=None, start_method=None):
        workers = default_workers() if workers is None else workers
        if not (isinstance(workers, int) and not isinstance(workers, bool) and workers >= 1):
            raise CampaignError(f"workers = {workers!r} must be an integer >= 1")
        if start_method not in (None, "fork", "spawn", "forkserver"):
            raise CampaignError(f"start_method = {start_method!r} must be fork, spawn or forkserver")
        self.workers = workers
        self.start_method = start_method

    def start(self, spec):
        """Start what the workers of ``spec`` will come from, before :meth:`map`: the fork
        server, so that it imports while this process prepares the campaign (nothing to
        start for one batch, which flies in this process, or for forked workers).

        Parameters
        ----------
        spec : CampaignSpec
            The campaign (its number of batches).
        """
        start_early(self.workers, len(batch_keys(spec)), self.start_method)

    def describe(self):
        """One line naming this backend (``"local, W worker(s)"``), for the summary.

        Returns
        -------
        str
            ``"local, W worker(s)"``, W the worker processes asked for.
        """
        return f"local, {self.workers} worker(s)"

    def map(self, spec, tasks, on_done, draws=None):
        """Run every task on this machine and report each through ``on_done``.

        The compiled loops are built first (:func:`quadsym.campaign.batches.prebuild`) in
        this process, so the workers load them from the cache.

        Parameters
        ----------
        spec : CampaignSpec
            The campaign (its controllers, for the results of a failed batch).
        tasks : iterable of (tuple, tuple)
            ``((start, end), args of fly_batch)`` per batch
            (:func:`quadsym.campaign.batches.tasks`); consumed lazily.
        on_done : callable
            ``on_done(key, result)``, called in this process for every task, in any
            order, with ``result`` as :func:`quadsym.campaign.batches.fly_batch` returns it
            (or :func:`quadsym.campaign.batches.failed` for a batch that could not run).
        draws : dict, optional
            Constructed draws (arrays (N,)), so that the loops built beforehand include
            the noise and lag terms they ask for; None for sampled draws.

        Raises
        ------
        KeyboardInterrupt
            On Ctrl-C, after the worker processes are terminated.
        """
        prebuild(spec, draws)  # compile once here; workers load the cached shared object
        # never more workers than batches: one batch flies here, without a pool to start
        # (the pool's start is most of a small campaign's fixed cost); results are the same
        # for any worker count
        workers = min(self.workers, len(batch_keys(spec)))
        if workers == 1:
            with _DeferredInterrupt() as guard:
                for key, args in tasks:
                    on_done(key, fly_batch(*args))
                    guard.check()
            return
        import multiprocessing as mp
        from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
        from concurrent.futures.process import BrokenProcessPool
        method = self.start_method or start_method()
        ctx = mp.get_context(method)

        def fly(source, workers):
            """Run the tasks of the iterator ``source`` in a pool; when the pool breaks,
            return the tasks not done (the ones in flight, then the rest of ``source``)."""
            # a worker dies with its parent: this process, or the fork server (which ends
            # when this process does)
            parent = start_fork_server() if method == "forkserver" else os.getpid()
            ex = ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init_worker,
                                     initargs=(parent, method == "forkserver",
                                               dict(os.environ) if method == "forkserver" else None))
            pending = {}
            watch = HalfResultWatch(ex)
            try:
                with _DeferredInterrupt() as guard:
                    limit = IN_FLIGHT_PER_WORKER * workers
                    for key, args in itertools.islice(source, limit):
                        pending[ex.submit(fly_batch, *args)] = (key, args)
                    while pending:
                        done, _ = wait(pending, timeout=POLL, return_when=FIRST_COMPLETED)
                        guard.check()
                        if not done:
                            watch.check()
                        for f in done:
                            key, args = pending[f]
                            try:
                                result = f.result()
                            except BrokenProcessPool:
                                left = [pending[g] for g in pending]
                                ex.shutdown(wait=True, cancel_futures=True)
                                return itertools.chain(left, source)
                            del pending[f]
                            on_done(key, result)
                            for key2, args2 in itertools.islice(source, 1):
                                pending[ex.submit(fly_batch, *args2)] = (key2, args2)
            except BaseException as exc:   # KeyboardInterrupt included: stop the workers first
                if isinstance(exc, KeyboardInterrupt):
                    # stopping the pool on a loaded machine may outlast the watchdog's grace;
                    # it still ends the process if the stop itself hangs
                    from ..interrupts import STOP_POOL_GRACE_S, extend_grace
                    extend_grace(STOP_POOL_GRACE_S)
                stop_pool(ex)
                raise
            ex.shutdown(wait=True)
            return None

        left = fly(iter(tasks), workers)
        if left is not None:  # a worker died: once more on a fresh pool ...
            left = fly(left, workers)
        for key, args in left or ():  # ... then each batch alone, to find the culprit
            if fly(iter([(key, args)]), 1) is not None:
                on_done(key, failed(key, len(spec.controllers), "worker process died (BrokenProcessPool)"))


def _probe(address, timeout):
    """Fail fast on a tcp:// scheduler nobody listens at (Client would retry until timeout)."""
    import socket
    from urllib.parse import urlsplit
    if not isinstance(address, str) or "://" in address and not address.startswith("tcp://"):
        return
    u = urlsplit(address if "://" in address else "tcp://" + address)
    try:
        host, port = u.hostname, u.port
    except ValueError:
        raise CampaignError(f"scheduler address {address!r} is not host:port") from None
    if not host or not port:
        raise CampaignError(f"scheduler address {address!r} must be tcp://HOST:PORT")
    try:
        socket.create_connection((host, port), timeout=timeout).close()
    except OSError as exc:
        raise CampaignError(f"scheduler {address!r} is unreachable: {exc.strerror or exc}") from None


class DaskBackend:
    """A Dask distributed cluster at ``address`` (or an existing ``distributed.Client``).

    Parameters
    ----------
    address : str or distributed.Client
        The scheduler, ``tcp://HOST:PORT`` (as printed by ``dask scheduler``), or a client.
    timeout : float
        Seconds to wait for the scheduler before giving up (s).

    worker_timeout : float
        Seconds to wait while the scheduler has no worker (none joined yet, or all left)
        before :meth:`map` raises :class:`ClusterError` (s).
    say : callable, optional
        ``say(line)`` for the "waiting for workers" lines (default: print to stderr).

    Each worker imports quadsym (the same version as here, with a C compiler: a worker
    builds or loads the campaign kernel into its own ``QUADSYM_CACHE``).  On an interrupt
    the futures in flight are cancelled.  A lost scheduler (killed, or its connection
    gone) raises :class:`ClusterError` at once: the batches it had are not recorded as
    failed runs, since nothing is known about them.
    """

    def __init__(self, address, timeout=5, worker_timeout=WORKER_TIMEOUT_S, say=None):
        self.worker_timeout = float(worker_timeout)
        self.say = say or (lambda line: print(line, file=sys.stderr, flush=True))
        try:
            from distributed import Client
        except ImportError as exc:
            raise CampaignError("--scheduler needs dask[distributed] (pip install 'quadsym[dask]')") from exc
        if isinstance(address, Client):
            self.client, self._own = address, False
        else:
            _probe(address, timeout)
            try:
                self.client = Client(address, timeout=timeout, set_as_default=False)
            except Exception as exc:
                raise CampaignError(f"scheduler {address!r} is unreachable: "
                                    f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}") from None
            self._own = True
        self.address = self.client.scheduler.address

    def describe(self):
        """One line naming this backend (``"dask ADDRESS, W worker(s)"``), for the summary.

        Returns
        -------
        str
            ``"dask ADDRESS, W worker(s)"``: the scheduler's address and the workers
            connected to it now.
        """
        n = len(self.client.scheduler_info().get("workers", {}))
        return f"dask {self.address}, {n} worker(s)"

    def map(self, spec, tasks, on_done, draws=None):
        """Run every task on the Dask cluster and report each through ``on_done``.

        A task that fails on the cluster (a lost worker, an exception) is reported as
        :func:`quadsym.campaign.batches.failed` with the message.

        Parameters
        ----------
        spec : CampaignSpec
            The campaign (its controllers, for the results of a failed batch).
        tasks : iterable of (tuple, tuple)
            ``((start, end), args of fly_batch)`` per batch
            (:func:`quadsym.campaign.batches.tasks`); consumed lazily.
        on_done : callable
            ``on_done(key, result)``, called in this process for every task, in any
            order, with ``result`` as :func:`quadsym.campaign.batches.fly_batch` returns it
            (or :func:`quadsym.campaign.batches.failed` for a batch that could not run).
        draws : dict, optional
            Constructed draws (arrays (N,)), so that the loops built beforehand include
            the noise and lag terms they ask for; None for sampled draws.

        Raises
        ------
        KeyboardInterrupt
            On Ctrl-C, after the futures in flight are cancelled.
        """
        from distributed import as_completed
        source = iter(tasks)
        limit = IN_FLIGHT_PER_WORKER * max(1, self._wait_for_workers(lambda: None))
        futs = {}

        def submit(n):
            for key, args in itertools.islice(source, n):
                f = self.client.submit(fly_batch, *args, pure=False)
                futs[f] = key
                yield f

        # loop= ties as_completed to this client: without it, it looks for a default
        # client, and a client made with set_as_default=False is none ("No clients found")
        try:
            with _DeferredInterrupt() as guard:
                ac = as_completed(list(submit(limit)), loop=self.client.loop, with_results=False)
                last_check = time.monotonic()
                while futs:
                    ready = ac.next_batch(block=False)
                    guard.check()
                    self._check_scheduler()
                    if not ready:
                        if time.monotonic() - last_check > WAITING_EVERY_S:   # workers gone?
                            self._wait_for_workers(guard.check)
                            last_check = time.monotonic()
                        time.sleep(POLL)
                        continue
                    for f in ready:
                        key = futs.pop(f)
                        try:
                            result = f.result()
                        except Exception as exc:  # a lost worker or a task that could not run
                            if self._lost(exc):
                                raise self._lost_error() from None
                            result = failed(key, len(spec.controllers), f"dask task failed: {message(exc)}")
                        on_done(key, result)
                        for g in submit(1):
                            ac.add(g)
        except BaseException as exc:   # KeyboardInterrupt included: cancel what is in flight
            if futs and self.client.status == "running" and not isinstance(exc, ClusterError):
                self.client.cancel(list(futs), force=True)
            if not isinstance(exc, (ClusterError, KeyboardInterrupt)) and self._lost(exc):
                raise self._lost_error() from None
            raise

    def _workers(self):
        return len(self.client.scheduler_info(n_workers=-1).get("workers", {}))

    def _wait_for_workers(self, check):
        """The number of workers, once there is one; with none, a line every few seconds,
        and :class:`ClusterError` after ``worker_timeout`` s.  ``check()`` is called while
        waiting (it raises on an interrupt)."""
        t0 = last = time.monotonic()
        while True:
            self._check_scheduler()
            try:
                n = self._workers()
            except Exception as exc:
                if self._lost(exc):
                    raise self._lost_error() from None
                raise
            if n:
                return n
            waited = time.monotonic() - t0
            if waited >= self.worker_timeout:
                raise ClusterError(f"no Dask worker at the scheduler {self.address} for "
                                   f"{self.worker_timeout:g} s (--worker-timeout; start one with: "
                                   f"dask worker {self.address})")
            if last == t0 or time.monotonic() - last >= WAITING_EVERY_S:
                self.say(f"quadsym campaign: waiting for Dask workers at {self.address} "
                         f"(0 connected, {waited:.0f}/{self.worker_timeout:g} s)")
                last = time.monotonic() + 1e-9
            check()
            time.sleep(min(0.5, self.worker_timeout))

    def _check_scheduler(self):
        if self.client.status not in ("running", "newly-created"):
            raise self._lost_error()

    def _lost(self, exc):
        """Whether ``exc`` means the scheduler (not one task) is gone."""
        from concurrent.futures import CancelledError
        names = {type(e).__name__ for e in exception_chain(exc)}
        return (self.client.status != "running" or "scheduler-connection-lost" in str(exc)
                or bool(names & {"ClosedClientError", "CommClosedError"})) and (
                    isinstance(exc, (CancelledError, OSError))
                    or bool(names & {"ClosedClientError", "CommClosedError", "CancelledError",
                                     "FutureCancelledError", "TimeoutError"}))

    def _lost_error(self):
        return ClusterError(f"lost the Dask scheduler at {self.address}")

    def close(self):
        """Close the client this backend opened (not one it was given); idempotent."""
        if self._own:
            self._own = False
            try:
                self.client.close(timeout=5)
            except Exception:   # a lost scheduler: nothing left to close cleanly
                pass
