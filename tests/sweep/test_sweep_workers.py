"""The worker processes of ``sweep --jobs`` and ``check --jobs`` (spikecert/_workers.py): their
math libraries run one thread each (N workers x N BLAS threads on N cores spin against each
other), unless the user set the thread count; this process's environment is left as it was."""

from __future__ import annotations

import os

import pytest

from spikecert._workers import THREAD_VARIABLES, single_threaded_children, worker_pool


@pytest.fixture
def unset(monkeypatch):
    for name in THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)


def test_a_worker_starts_with_one_thread_per_math_library(unset):
    with worker_pool(2) as pool:
        seen = {name: pool.submit(os.getenv, name).result() for name in THREAD_VARIABLES}
    assert seen == {name: "1" for name in THREAD_VARIABLES}
    assert all(name not in os.environ for name in THREAD_VARIABLES)  # this process: as before


def test_a_thread_count_the_user_set_wins(unset, monkeypatch):
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "2")
    with worker_pool(1) as pool:
        assert pool.submit(os.getenv, "OPENBLAS_NUM_THREADS").result() == "2"
        assert pool.submit(os.getenv, "OMP_NUM_THREADS").result() == "1"
    assert os.environ["OPENBLAS_NUM_THREADS"] == "2" and "OMP_NUM_THREADS" not in os.environ


def test_the_environment_is_restored_when_the_block_fails(unset):
    with pytest.raises(RuntimeError, match="inside"), single_threaded_children():
        assert os.environ["MKL_NUM_THREADS"] == "1"
        raise RuntimeError("inside")
    assert all(name not in os.environ for name in THREAD_VARIABLES)
