"""The worker processes of ``sweep --jobs`` and ``check --jobs`` (spikecert/_workers.py): their
math libraries run one thread each (N workers x N BLAS threads on N cores spin against each
other) unless the user set the thread count, they ignore Ctrl-C (the parent handles it), they
are terminated when the parent leaves the pool by an exception and exit when the parent dies;
this process's environment and SIGINT handler are changed only while tasks are submitted."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from spikecert._workers import THREAD_VARIABLES, spawning, worker_pool

ROOT = Path(__file__).resolve().parents[2]
linux_only = pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="counts threads in /proc (Linux)")


@pytest.fixture
def unset(monkeypatch):
    for name in THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)


def threads_after_matmul() -> int:
    """In a worker: numpy loaded and its BLAS used, the number of threads of the process."""
    import numpy as np

    a = np.ones((300, 300))
    _ = a @ a
    return len(os.listdir("/proc/self/task"))


def run_in_worker(fn, *args):
    with worker_pool(1) as pool:
        with spawning():
            future = pool.submit(fn, *args)
        return future.result()


def test_a_worker_starts_with_one_thread_per_math_library(unset):
    assert {name: run_in_worker(os.getenv, name) for name in THREAD_VARIABLES} == {n: "1" for n in THREAD_VARIABLES}
    assert all(name not in os.environ for name in THREAD_VARIABLES)  # this process: as before


@linux_only
def test_the_variables_do_start_blas_on_one_thread(unset, monkeypatch):
    """Not only the variables: the worker's OpenBLAS really has one thread (the others are
    the worker's main thread and its parent watch); a count the user set wins."""
    single = run_in_worker(threads_after_matmul)
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "2")
    monkeypatch.setenv("OMP_NUM_THREADS", "2")
    assert run_in_worker(os.getenv, "OPENBLAS_NUM_THREADS") == "2"
    assert run_in_worker(threads_after_matmul) == single + 1
    assert single <= 2


def test_the_environment_is_changed_only_while_submitting(unset):
    with worker_pool(1) as pool:
        with spawning():
            assert os.environ["MKL_NUM_THREADS"] == "1"
            future = pool.submit(os.getenv, "MKL_NUM_THREADS")
        assert all(name not in os.environ for name in THREAD_VARIABLES)  # the pool still runs
        assert future.result() == "1"


def test_the_environment_and_sigint_are_restored_when_the_block_fails(unset):
    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(RuntimeError, match="inside"), spawning():
        assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
        raise RuntimeError("inside")
    assert all(name not in os.environ for name in THREAD_VARIABLES)
    assert signal.getsignal(signal.SIGINT) == before


def test_a_worker_ignores_ctrl_c():
    assert run_in_worker(signal.getsignal, signal.SIGINT) == signal.SIG_IGN


def test_leaving_the_pool_by_an_exception_terminates_the_running_workers():
    """Ctrl-C in the parent (or SIGTERM, or a broken pipe) does not wait for the running tasks."""
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt), worker_pool(2) as pool:
        with spawning():
            futures = [pool.submit(time.sleep, 60) for _ in range(3)]
        time.sleep(2.0)  # the workers are up and sleeping
        workers = [p.pid for p in pool._processes.values()]
        raise KeyboardInterrupt
    assert time.perf_counter() - t0 < 20
    assert len(workers) == 2 and not any(_alive(pid) for pid in workers)
    assert futures[2].cancelled() or futures[2].exception() is not None  # the queued one never ran


def test_a_worker_exits_when_its_parent_dies(tmp_path):
    """SIGKILL of the parent runs no cleanup: the workers notice and exit by themselves."""
    script = textwrap.dedent(f"""
        import os, sys, time
        sys.path.insert(0, {str(ROOT)!r})
        from spikecert._workers import spawning, worker_pool
        with worker_pool(1) as pool:
            with spawning():
                pid = pool.submit(os.getpid).result()
            pool.submit(time.sleep, 60)
            print(pid, flush=True)
            time.sleep(0.5)
            os._exit(0)  # dies without leaving the block
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    worker = int(out.stdout.split()[0])
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline and _alive(worker):
        time.sleep(0.2)
    assert not _alive(worker), f"worker {worker} outlived its parent"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    status = Path(f"/proc/{pid}/status")
    return not (status.exists() and "zombie" in status.read_text())
