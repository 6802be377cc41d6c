"""Stopping the local pool ends even when a worker died half-way through sending a result.

A worker terminated (or killed) while it writes its result leaves half a message in the
executor's result pipe; CPython's manager thread then waits for the rest forever, and with
it ``shutdown(wait=True)`` and the interpreter's exit.  That hung a campaign whose journal
hit a full disk (tests/test_full_disk.py, under load).  Here a real worker writes half a
message and waits; ``pool.stop_pool`` must return, and the manager thread end.
"""
import gc
import multiprocessing as mp
import os
import struct
import threading
import time
from concurrent.futures import ProcessPoolExecutor

from quadsym.campaign import pool


def half_sent():
    """In a worker: begin a 1 MB result message on the result pipe, then never finish it."""
    from multiprocessing.queues import SimpleQueue
    for q in (o for o in gc.get_objects() if isinstance(o, SimpleQueue)):
        os.write(q._writer.fileno(), struct.pack("!i", 1 << 20) + b"half a result")
    time.sleep(120)


def test_stopping_the_pool_ends_when_a_worker_left_half_a_result(monkeypatch):
    monkeypatch.setattr(pool, "MANAGER_GRACE_S", 0.5)
    ex = ProcessPoolExecutor(2, mp_context=mp.get_context("fork"))
    ex.submit(time.sleep, 0).result()                  # the pool is up
    ex.submit(half_sent)
    time.sleep(1.0)                                    # the half message is in the pipe
    manager = ex._executor_manager_thread
    stopper = threading.Thread(target=pool.stop_pool, args=(ex,), daemon=True)
    t0 = time.monotonic()
    stopper.start()
    stopper.join(30)
    assert not stopper.is_alive(), "stop_pool hung on a half-sent result"
    assert time.monotonic() - t0 < 10
    manager.join(10)
    assert not manager.is_alive()                      # nothing left for the exit to wait on


def half_sent_then_dead():
    """In a worker: begin a result message, then die (as the OOM killer would kill it)."""
    from multiprocessing.queues import SimpleQueue
    for q in (o for o in gc.get_objects() if isinstance(o, SimpleQueue)):
        os.write(q._writer.fileno(), struct.pack("!i", 1 << 20) + b"half a result")
    os._exit(1)


def test_a_worker_dead_half_way_through_a_result_breaks_the_pool_instead_of_hanging(monkeypatch):
    """The backend's poll loop: without the watch the future never completes (the manager
    thread waits for the rest of the message); with it, the pool is reported broken, which
    LocalBackend.map answers by flying the batches again on a fresh pool."""
    from concurrent.futures import FIRST_COMPLETED, wait
    from concurrent.futures.process import BrokenProcessPool
    monkeypatch.setattr(pool, "MANAGER_GRACE_S", 0.5)
    ex = ProcessPoolExecutor(2, mp_context=mp.get_context("fork"))
    ex.submit(time.sleep, 0).result()
    watch = pool.HalfResultWatch(ex)
    future = ex.submit(half_sent_then_dead)
    other = ex.submit(time.sleep, 60)                    # a live worker, holding a write end
    deadline = time.monotonic() + 30
    while not future.done() and time.monotonic() < deadline:
        done, _ = wait([future], timeout=0.1, return_when=FIRST_COMPLETED)
        if not done:
            watch.check()
    assert future.done(), "the pool hung on a dead worker's half-sent result"
    for f in (future, other):
        try:
            f.result(timeout=10)
            raise AssertionError("a batch of the lost pool came back")
        except BrokenProcessPool:
            pass
    ex.shutdown(wait=True)
