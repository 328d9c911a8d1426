"""The process pools of ``sweep --jobs`` and ``check --jobs``: spawned workers that run
their math libraries on one thread, ignore Ctrl-C, end with their parent, and are
stopped, not waited for, when the parent leaves early.

One BLAS thread.  numpy's OpenBLAS (and an OpenMP or MKL build) starts one thread per
core in every process.  With N worker processes on N cores, each one's BLAS threads
compete with the other workers for the cores and spin while they wait: two concurrent
certifications of the cart-pole example took 7.4 s wall and 7.1 CPU-s each, against
4.4 s and 4.1 CPU-s with one BLAS thread per process (2-core machine, 2026-12-23).  The
matrices of a certificate are small, so one thread loses nothing; the parallelism is the
pool's.  Dask's ``LocalCluster`` does the same for its workers
(``distributed.nanny.pre-spawn-environ``).  OpenBLAS reads its thread count once, when
the library is loaded, so it must be in the worker's environment before the worker
imports numpy: :func:`spawning` sets the variables in this process while tasks are
submitted (a spawning pool starts its workers on submission) and restores them right
after.  A variable the user set is left as it is: their choice wins.

Signals.  Ctrl-C reaches every process of the terminal's process group: the workers are
started with SIGINT ignored (inherited across the spawn), so only this process handles
it, and leaving :func:`worker_pool` by an exception (the KeyboardInterrupt, a broken
pipe, ``SystemExit`` from SIGTERM in the CLI) terminates the workers instead of waiting
for their specs or points.  A worker whose parent died without that (SIGKILL) sees its
parent change and exits within a second.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from typing import Any

__all__ = ["THREAD_VARIABLES", "spawning", "worker_pool"]

#: The environment variables that set the thread count of numpy's BLAS and of OpenMP.
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
#: How often a worker checks that its parent is alive (seconds).
PARENT_POLL_S = 1.0


@contextlib.contextmanager
def spawning() -> Iterator[None]:
    """Processes started inside the block run their math libraries on one thread (each
    of :data:`THREAD_VARIABLES` not set by the user is ``1`` there) and ignore SIGINT.
    Keep the block to the submission of tasks: this process's environment (and, in
    the main thread, its SIGINT handler) are changed for that long."""
    added = [name for name in THREAD_VARIABLES if name not in os.environ]
    for name in added:
        os.environ[name] = "1"
    main = threading.current_thread() is threading.main_thread()
    handler = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        yield
    finally:
        if main:
            signal.signal(signal.SIGINT, handler)
        for name in added:
            os.environ.pop(name, None)


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(PARENT_POLL_S)
        if os.getppid() != parent:  # re-parented: this worker's pool is gone
            os._exit(1)


def _start_worker(parent: int, initializer: Callable[..., Any] | None, initargs: tuple) -> None:
    """Every worker's initializer: watch the parent, then the pool's own initializer."""
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True, name="spikecert-parent-watch").start()
    if initializer is not None:
        initializer(*initargs)


@contextlib.contextmanager
def worker_pool(workers: int, initializer: Callable[..., Any] | None = None,
                initargs: tuple = ()) -> Iterator[ProcessPoolExecutor]:
    """A pool of ``workers`` spawned processes (spawn: no forked copies of this process's
    threads and locks) for the time of the block; submit its tasks inside
    :func:`spawning`.  Leaving the block normally waits for the tasks; leaving it by an
    exception cancels what has not started and terminates the workers."""
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_start_worker, initargs=(os.getpid(), initializer, initargs))
    try:
        yield pool
    except BaseException:
        # concurrent.futures has no public way to stop a running task; its worker
        # processes are the pool's ``_processes`` (CPython 3.8+), read defensively.
        processes = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.terminate()
        for process in processes:
            process.join(PARENT_POLL_S)
        raise
    pool.shutdown(wait=True)
