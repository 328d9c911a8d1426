"""The THEORY section 6 experiment: 100 initial conditions, three thresholds and the
continuous baseline, horizon 10, window [9, 10]."""

from __future__ import annotations

import pytest
from simloops import manipulator_ics

from spikecert.simulate import simulate_batch


@pytest.fixture(scope="module")
def experiment(manipulator):
    ics = manipulator_ics(10)
    runs = {delta: simulate_batch(manipulator(delta), ics, horizon=10.0, window=(9.0, 10.0))
            for delta in (0.01, 0.1, 1.0)}
    runs["baseline"] = simulate_batch(manipulator(0.1), ics, horizon=10.0, window=(9.0, 10.0),
                                      continuous=True)
    return runs


@pytest.mark.slow
def test_spike_rate_scales_like_one_over_delta(experiment):
    r = {d: experiment[d].mean_spike_rate for d in (0.01, 0.1, 1.0)}
    assert 5 <= r[0.01] / r[0.1] <= 20
    assert 5 <= r[0.1] / r[1.0] <= 20
    # channels 1 and 3 sit near y = x1* ~ 4.71 and x3* ~ 4.61: about 9.3/Delta spikes/s
    assert 9.3 / 0.01 <= r[0.01] <= 1.3 * 9.3 / 0.01
    assert experiment["baseline"].mean_spike_rate == 0.0


@pytest.mark.slow
def test_window_norm_grows_with_delta(experiment):
    norms = [experiment[d].mean_window_max_norm for d in ("baseline", 0.01, 0.1, 1.0)]
    assert norms == sorted(norms)
    assert norms[3] > 5 * norms[1]
    for run in experiment.values():
        assert len(run.trajectories) == 100
        assert run.worst_window_max_norm >= run.mean_window_max_norm
