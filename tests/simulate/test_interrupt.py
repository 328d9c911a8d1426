"""The kernel returns to Python at a bounded interval (``STATUS_YIELD``), which changes
nothing in the arithmetic, and a batch stops when the calling thread is interrupted
(issue 24.4: SIGTERM did not stop ``simulate --horizon 1e12``)."""

from __future__ import annotations

import _thread
import faulthandler
import signal
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest

import spikecert.simulate.simulator as S
from spikecert.simulate import SimulationOptions, simulate_batch, simulate_one

# How long an interrupted run may take to end, and how long a broken one may hang before
# the test process is ended with every thread's traceback (instead of hanging the suite).
WITHIN_S = 2.0
HANG_S = 120.0
NO_LIMIT = SimulationOptions(max_work=float("inf"))


def _fields(tr) -> dict[str, np.ndarray]:
    out = dict(x_p=tr.x_p, counts=tr.spike_counts, xi=tr.xi_final, state=tr.state_final, I=tr.integral_y_final,
               steps=np.array([tr.n_steps, tr.n_rejected]), scalars=np.array([tr.window_max_norm, tr.t_end]),
               spikes=np.concatenate([np.concatenate(ch) for ch in tr.spike_times]))
    if tr.envelope is not None:
        out["margin"] = np.array([tr.envelope.min_margin, tr.envelope.t_worst])
    if tr.events is not None:
        out.update(ev_t=tr.events.t, ev_I=tr.events.I, ev_xi=tr.events.xi, ev_minus=tr.events.x_minus,
                   ev_plus=tr.events.x_plus)
    return out


def _with_budget(monkeypatch, first: int, most: int) -> None:
    monkeypatch.setattr(S, "YIELD_FIRST_STEPS", first)
    monkeypatch.setattr(S, "YIELD_MAX_STEPS", most)


@pytest.mark.parametrize("continuous", [False, True])
def test_a_trajectory_run_in_slices_is_the_trajectory_run_in_one_call(manipulator, monkeypatch, continuous):
    """Bit for bit: spikes, counts, states, records, jump records, envelope margin."""
    loop = manipulator(0.01)
    x0 = [1.0, 0.0, 2.0, 0.0]
    run = dict(horizon=0.4, window=(0.2, 0.4), continuous=continuous, envelope=(70.0, 0.5, 0.05), n_record=41)
    _with_budget(monkeypatch, 1 << 40, 1 << 40)  # one call
    whole = _fields(simulate_one(loop, x0, **run))
    assert whole["steps"][0] > 100 and (continuous or whole["counts"].sum() > 50)
    calls = []
    real = S.K.run_kernel
    monkeypatch.setattr(S.K, "run_kernel", lambda *a: calls.append(a[-1]) or real(*a))
    for budget in (1, 7):  # a slice of one step, and slices that end between spikes
        _with_budget(monkeypatch, budget, budget)
        calls.clear()
        sliced = _fields(simulate_one(loop, x0, **run))
        assert len(calls) >= whole["steps"][0] // budget
        assert sorted(sliced) == sorted(whole)
        differ = [k for k in whole if not (sliced[k].dtype == whole[k].dtype and
                                           np.array_equal(sliced[k], whole[k], equal_nan=True))]
        assert not differ, f"differ from the run in one call (slices of {budget} steps): {differ}"


def test_a_batch_run_in_slices_has_the_same_summaries(manipulator, monkeypatch):
    loop = manipulator(0.01)
    ics = [[1.0, 0.0, 2.0, 0.0], [4.0, 0.0, 4.5, 0.0], [0.0, 0.0, 1.0, 0.0]]
    run = dict(horizon=0.3, window=(0.2, 0.3), workers=2, keep=None, envelope=(70.0, 0.5, 0.05))
    _with_budget(monkeypatch, 1 << 40, 1 << 40)
    whole = simulate_batch(loop, ics, **run)
    _with_budget(monkeypatch, 3, 3)
    sliced = simulate_batch(loop, ics, **run)
    for name in ("spike_counts", "window_max_norms", "min_interspike", "final_states", "t_end", "envelope_margins",
                 "envelope_t_worst"):
        assert np.array_equal(getattr(sliced, name), getattr(whole, name), equal_nan=True), name


def test_the_step_budget_adapts_to_the_wall_time_of_a_call():
    target = S.YIELD_SECONDS
    assert S._next_budget(64, 0.1 * target) == 128  # fast calls: longer slices
    assert S._next_budget(S.YIELD_MAX_STEPS, 0.0) == S.YIELD_MAX_STEPS  # capped
    assert S._next_budget(64, target) == 64  # about right
    assert S._next_budget(64, 5 * target) == 32  # slow calls: shorter slices
    assert S._next_budget(1, 100 * target) == 1  # never below one step
    assert S.YIELD_SECONDS <= 0.1


@contextmanager
def _interrupted_after(seconds: float) -> Iterator[list[float]]:
    """KeyboardInterrupt in this (the main) thread after ``seconds``, as SIGINT raises it;
    yields a list that holds the time it was sent.  A run that ignores it ends the test
    process after HANG_S with every thread's traceback."""
    sent: list[float] = []

    def interrupt() -> None:
        sent.append(time.monotonic())
        _thread.interrupt_main()

    timer = threading.Timer(seconds, interrupt)
    # Python's own SIGINT handler for the test: interrupt_main() does nothing where SIGINT is
    # ignored, as in a process started from a background job without job control (nohup ... &)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    faulthandler.dump_traceback_later(HANG_S, exit=True)
    timer.start()
    try:
        yield sent
    finally:
        timer.cancel()
        faulthandler.cancel_dump_traceback_later()
        signal.signal(signal.SIGINT, previous)


def _simulating_threads() -> list[threading.Thread]:
    return [th for th in threading.enumerate() if th.name.startswith("spikecert-simulate-")]


def test_an_interrupt_stops_a_long_batch_and_its_threads(manipulator):
    """Before the fix the calling thread, once interrupted, joined threads that never came
    back from the kernel: the run went on forever."""
    loop = manipulator(0.01)
    simulate_one(loop, [1.0, 0.0, 2.0, 0.0], horizon=0.01, window=(0.0, 0.01), n_record=2)  # compiled
    with pytest.raises(KeyboardInterrupt), _interrupted_after(1.0) as sent:
        simulate_batch(loop, [[1.0, 0.0, 2.0, 0.0], [4.0, 0.0, 4.5, 0.0]], horizon=1e7, window=(0.0, 1e7),
                       workers=2, keep=None, options=NO_LIMIT)
    assert sent and time.monotonic() - sent[0] < WITHIN_S
    assert not _simulating_threads()


def test_an_interrupt_stops_one_trajectory_on_this_thread(manipulator):
    """A trajectory run on the main thread (a figure run) never returned to Python before
    the fix (but to grow its spike buffer: the baseline, which does not spike, here), so
    a signal's handler never ran."""
    loop = manipulator(0.01)
    simulate_one(loop, [1.0, 0.0, 2.0, 0.0], horizon=0.01, window=(0.0, 0.01), n_record=2, continuous=True)
    with pytest.raises(KeyboardInterrupt), _interrupted_after(1.0) as sent:
        simulate_one(loop, [1.0, 0.0, 2.0, 0.0], horizon=1e7, window=(0.0, 1e7), n_record=2, continuous=True,
                     options=NO_LIMIT)
    assert sent and time.monotonic() - sent[0] < WITHIN_S


def test_a_failure_in_the_calling_thread_stops_the_running_trajectories(manipulator):
    """The calling thread leaving by any exception (here its progress callback, after a
    short trajectory) abandons the long one running on the other thread: no thread
    outlives the batch."""
    loop = manipulator(0.01)
    simulate_one(loop, [1.0, 0.0, 2.0, 0.0], horizon=0.01, window=(0.0, 0.01), n_record=2)  # compiled
    setups = [S._setup(loop, T, (0.0, T), False, None, NO_LIMIT, False) for T in (0.01, 1e7)]
    dims = setups[0].lowered.dims
    x_p0, x_f0, x_c0 = np.array([1.0, 0.0, 2.0, 0.0]), np.zeros(dims["n_f"]), np.zeros(dims["n_c"])

    def run(k: int, stop: threading.Event) -> None:  # k = 0: 0.01 s; k = 1: 1e7 s, hours
        S._run_raw(setups[k], x_p0, x_f0, x_c0, 2, store_spikes=False, stop=stop)

    class Stop(Exception):
        pass

    def progress(done: int, total: int) -> None:
        raise Stop

    t0 = time.monotonic()
    faulthandler.dump_traceback_later(HANG_S, exit=True)
    try:
        with pytest.raises(Stop):
            S._run_parallel(run, 2, 2, progress)
    finally:
        faulthandler.cancel_dump_traceback_later()
    assert time.monotonic() - t0 < 10 * WITHIN_S
    assert not _simulating_threads()
