"""spikecert.sweep.cluster (issue 24.8): a Dask scheduler address is checked before any
work (distributed's protocols, a host, a port 1-65535), and a cluster without workers is
given up on after a timeout (run_plan's watchdog) instead of waited for forever."""

from __future__ import annotations

from concurrent.futures import Executor, Future

import pytest

from spikecert.errors import SpecError
from spikecert.sweep import run as R
from spikecert.sweep.cluster import WorkerWatch, check_address

pytest.importorskip("distributed")


@pytest.mark.parametrize(("address", "message"), [
    ("", r"--dask-scheduler: is empty; expected a scheduler address PROTOCOL://HOST:PORT, PROTOCOL one of "
         r"inproc, tcp, tls, ucx, ws, wss \(tcp when left out\)"),
    ("nonsense://foo", r"--dask-scheduler: has the unknown protocol 'nonsense' \(found 'nonsense://foo'\)"),
    ("tcp://127.0.0.1:abc", r"has the port 'abc', not a number 1-65535 \(found 'tcp://127\.0\.0\.1:abc'\)"),
    ("tcp://127.0.0.1", r"has no port"),
    ("tcp://h:0", r"has the port '0', not a number 1-65535"),
    ("tcp://h:65536", r"has the port '65536', not a number 1-65535"),
    ("tcp://h:-1", r"has the port '-1'"),
    ("tcp://:8786", r"has no host"),
    ("tcp://h: 1", r"has white space in it"),
    ("tls://h:x", r"has the port 'x'"),
])
def test_a_bad_address_is_refused_saying_what_is_expected(address, message):
    with pytest.raises(SpecError, match=rf"^--dask-scheduler: {message.removeprefix('--dask-scheduler: ')}"):
        check_address(address)


@pytest.mark.parametrize("address", ["tcp://127.0.0.1:8786", "127.0.0.1:8786", "tcp://[::1]:8786",
                                     "tls://scheduler.example.org:8786", "ws://h:1", "inproc://10.0.0.1/123/1"])
def test_a_good_address_is_accepted_as_given(address):
    assert check_address(address) == address


class FakeClient:
    """``nthreads()`` answers from a list (the last answer repeats); an exception in
    the list is raised (a scheduler that does not answer)."""

    def __init__(self, *answers):
        self.answers = list(answers)

    def nthreads(self):
        answer = self.answers.pop(0) if len(self.answers) > 1 else self.answers[0]
        if isinstance(answer, Exception):
            raise answer
        return answer


class Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def test_the_watch_gives_up_after_the_timeout_without_a_worker_and_forgives_a_gap():
    clock = Clock()
    watch = WorkerWatch(FakeClient({"w": 1}, {}, {"w": 1}, {}), 5.0, clock=clock)
    for t in (0, 1, 4, 8):  # workers, none at 1 s, back at 4 s, none again from 8 s
        clock.now = t
        watch()
    clock.now = 12.9
    watch()  # 4.9 s alone
    clock.now = 13.0
    with pytest.raises(SpecError, match=r"^--dask-scheduler: has had no worker for 5 s with tasks of the sweep still "
                                        r"pending .*; expected workers that stay up .*--dask-timeout$"):
        watch()


def test_a_scheduler_that_does_not_answer_counts_as_no_worker():
    clock = Clock()
    watch = WorkerWatch(FakeClient(OSError("connection closed")), 1.0, option="--dask-local", clock=clock)
    watch()
    clock.now = 1.0
    with pytest.raises(SpecError, match=r"^--dask-local: has had no worker for 1 s"):
        watch()


class NeverDone(Executor):
    """An executor whose tasks never finish (a cluster whose workers are all gone)."""

    def submit(self, fn, /, *args, **kwargs):
        return Future()


def test_run_plan_calls_the_watchdog_while_tasks_are_pending_and_stops_on_its_error(monkeypatch):
    monkeypatch.setattr(R, "WATCH_INTERVAL", 0.01)
    p = R.plan(R.Path(__file__).parent / "data" / "small_loop.toml", {"wf": [10, 20]})
    calls = []

    def watchdog():
        calls.append(1)
        if len(calls) == 3:
            raise SpecError("has had no worker", path="--dask-scheduler")

    with pytest.raises(SpecError, match="has had no worker"):
        R.run_plan(p, executor=NeverDone(), watchdog=watchdog)
    assert len(calls) == 3
