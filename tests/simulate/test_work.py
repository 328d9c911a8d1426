"""The work of a run, estimated from the certified spike rates before it starts, and the
limit above which it is refused (issue 24.4: ``simulate --horizon 1e12`` ran for ever)."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest
from memo import certified

import spikecert.simulate.simulator as S
from spikecert.cases import Threshold
from spikecert.certify import BoundEntry
from spikecert.errors import SpecError
from spikecert.simulate import SimulationOptions, run_study, simulate_batch, simulate_one
from spikecert.simulate.cases import (
    DEFAULT_MAX_WORK,
    WorkEstimate,
    certified_rates,
    check_work,
    estimate_work,
    short_number,
)
from spikecert.simulate.simulator import largest_step
from spikecert.simulate.study import check_study_work
from spikecert.spec import load_spec

CART = Path(__file__).resolve().parents[2] / "examples" / "cart_pendulum.toml"
RATES = [[95.0, 95.0], [66.0, 66.0]]
DWELL = [[1e-4, 1e-4], [2e-4, 2e-4]]


def _bound(max_spike_rate=None, dwell=None) -> BoundEntry:
    return BoundEntry(threshold=Threshold.of([[1e-3, 1e-3], [1e-3, 1e-3]]), ultimate_bound_xp=1.0, envelope=None,
                      max_spike_rate=max_spike_rate, dwell_time_from_t0=dwell)


@pytest.fixture(scope="module")
def cart():
    study = load_spec(CART)
    return study, certified(study)


def test_the_certified_rates_are_the_steady_ones_else_one_over_the_dwell_time():
    assert np.array_equal(certified_rates(_bound(RATES, DWELL)), RATES)
    assert np.array_equal(certified_rates(_bound(None, DWELL)), [[1e4, 1e4], [5e3, 5e3]])
    partial = certified_rates(_bound([[95.0, math.inf], [66.0, 66.0]], DWELL))
    assert np.array_equal(partial, [[95.0, 1e4], [66.0, 66.0]])
    assert certified_rates(_bound()) is None and certified_rates(None) is None
    assert certified_rates(_bound([[math.inf, 1.0], [1.0, 1.0]])) is None  # no number for one neuron


def test_the_estimate_counts_a_step_per_largest_step_and_per_spike():
    w = estimate_work(_bound(RATES), horizon=10.0, max_step=0.1, trajectories=9)
    per_trajectory = 322.0 * 10.0  # spikes over the horizon at the certified rates
    assert w.spikes == pytest.approx(9 * per_trajectory)
    assert w.steps == pytest.approx(9 * (100.0 + per_trajectory))
    assert w.trajectories == 9
    baseline = estimate_work(None, horizon=10.0, max_step=0.1, trajectories=9)
    assert (baseline.steps, baseline.spikes) == pytest.approx((900.0, 0.0))
    total = w + baseline
    assert (total.steps, total.spikes, total.trajectories) == pytest.approx((w.steps + 900.0, w.spikes, 18))


def test_a_run_above_the_limit_is_refused_with_its_estimate():
    work = WorkEstimate(steps=4.1e14, spikes=3e13, trajectories=100)
    check_work(work, 4.1e14, "a run")  # at the limit: allowed
    check_work(work, math.inf, "a run")
    with pytest.raises(SpecError, match=r"^--max-work: the run is too long to start: about 4\.1e14 integrator steps "
                                        r"and 3e13 spikes \(a run; .*\); expected at most 1e10 steps: shorten "
                                        r"the run \(--horizon, --max-ics\) or raise the limit \(--max-work N"):
        check_work(work, 1e10, "a run")
    assert [short_number(x) for x in (1e9, 1.23e16, 2e-5, 10.0, 0.5)] == ["1e9", "1.2e16", "2e-5", "10", "0.5"]


@pytest.mark.parametrize("value", [0.0, -1.0, math.nan, "1e9"])
def test_the_limit_is_a_positive_number(value):
    with pytest.raises(SpecError, match="simulation.max_work: must be a positive number"):
        SimulationOptions(max_work=value)
    assert SimulationOptions(max_work=math.inf).max_work == math.inf
    assert SimulationOptions().max_work == DEFAULT_MAX_WORK


def test_an_absurd_horizon_is_refused_before_the_kernel_runs(cart, monkeypatch):
    study, cert = cart
    monkeypatch.setattr(S.K, "run_kernel", lambda *a: pytest.fail("the kernel ran"))
    loop = study.loops[0]
    step = largest_step(loop, False, SimulationOptions())
    with pytest.raises(SpecError, match=r"about 1e13 integrator steps \(horizon 1e12 s x 1 trajectories;"):
        simulate_one(loop, [0.1, 0.0, 0.05, 0.0], horizon=1e12, window=(0.0, 1e12))
    assert step == SimulationOptions().max_step  # this loop's sinusoidal noise does not limit the step
    with pytest.raises(SpecError, match=r"Delta = 0.001: horizon 1e12 s x 9 trajectories"):
        simulate_batch(loop, study.simulation.initial_conditions, horizon=1e12, window=(0.0, 1e12),
                       case="Delta = 0.001")
    t0 = time.perf_counter()
    with pytest.raises(SpecError, match=r"about 9e15 integrator steps and 8\.6e15 spikes \(horizon 1e12 s x 40 "
                                        r"trajectories: 9 initial conditions and a figure run, x 4 cases;"):
        run_study(study, cert, horizon=1e12)
    assert time.perf_counter() - t0 < 5


def test_a_bundled_example_is_far_below_the_default_limit_and_near_its_true_steps(cart):
    study, cert = cart
    sim = study.simulation
    work = check_study_work(study, cert)
    assert work.trajectories == 4 * (len(sim.initial_conditions) + 1)
    assert 1e4 < work.steps < DEFAULT_MAX_WORK / 1000
    # One trajectory of each case against its own estimate: within a factor 2 (an estimate, not a
    # bound) where spikes or a signal set the steps.  The baseline's noise is split off in closed
    # form (issue 28) and limits no step: its 377 error-controlled steps are above the horizon over
    # max_step (100), which the estimate counts; below 4x of it.
    opts = SimulationOptions()
    for case in study.cases:
        tr = simulate_one(case.loop, sim.figure_initial_condition, sim.x_f0, sim.x_c0, sim.horizon, sim.window,
                          continuous=case.continuous, n_record=2, record_events=False)
        one = estimate_work(cert.bound(case), horizon=sim.horizon,
                            max_step=largest_step(case.loop, case.continuous, opts), trajectories=1)
        if case.continuous:
            assert one.steps == sim.horizon / opts.max_step and 1 < tr.n_steps / one.steps < 4, tr.n_steps
        else:
            assert 0.5 < one.steps / tr.n_steps < 2, (case.label, one.steps, tr.n_steps)
