"""The process pools of ``sweep --jobs`` and ``check --jobs``: spawned workers whose math
libraries run one thread each.

Why.  numpy's OpenBLAS (and an OpenMP or MKL build) starts one thread per core in every
process.  With N worker processes on N cores, each one's BLAS threads compete with the
other workers for the cores and spin while they wait: two concurrent certifications of
the cart-pole example took 7.4 s wall and 7.1 CPU-s each, against 4.4 s and 4.1 CPU-s
with one BLAS thread per process (2-core machine, 2026-12-23).  The matrices of a
certificate are small, so one thread loses nothing; the parallelism is the pool's.
Dask's ``LocalCluster`` does the same for its workers (``distributed.nanny.pre-spawn-environ``).

How.  OpenBLAS reads its thread count once, when the library is loaded, so it must be
in the worker's environment before the worker imports numpy: the variables are set in
this process while the pool's workers are spawned (:func:`worker_pool`; a spawning pool
starts its workers when tasks are submitted) and restored afterwards.  A variable the
user set is left as it is: their choice wins.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from typing import Any

__all__ = ["THREAD_VARIABLES", "single_threaded_children", "worker_pool"]

#: The environment variables that set the thread count of numpy's BLAS and of OpenMP.
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextlib.contextmanager
def single_threaded_children() -> Iterator[None]:
    """Processes started inside the block run their math libraries on one thread (each
    of :data:`THREAD_VARIABLES` not set by the user is ``1`` there)."""
    added = [name for name in THREAD_VARIABLES if name not in os.environ]
    for name in added:
        os.environ[name] = "1"
    try:
        yield
    finally:
        for name in added:
            os.environ.pop(name, None)


@contextlib.contextmanager
def worker_pool(workers: int, initializer: Callable[..., Any] | None = None,
                initargs: tuple = ()) -> Iterator[ProcessPoolExecutor]:
    """A pool of ``workers`` spawned processes (spawn: no forked copies of this process's
    threads and locks) for the time of the block; submit every task inside it, so every
    worker starts single-threaded (:func:`single_threaded_children`).  Leaving the block
    cancels what has not started and waits for the rest."""
    with single_threaded_children():
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                   initializer=initializer, initargs=initargs)
        try:
            yield pool
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
