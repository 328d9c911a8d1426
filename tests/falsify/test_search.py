"""The oracle: each claim measured on a trajectory exactly as the module says, and the
optimiser's bookkeeping (archive, budget, determinism)."""

from __future__ import annotations

import numpy as np
import pytest

from spikecert.falsify.search import CLAIMS, Evaluator, measure, search_claim
from spikecert.falsify.space import Candidate, SearchSpace
from spikecert.simulate import SimulationOptions


@pytest.fixture(scope="module")
def evaluator(cart):
    study, cert = cart
    case = study.spiking_cases[0]
    return Evaluator(case, cert.bound(case), SearchSpace.of(study), horizon=3.0, window=(2.0, 3.0),
                     options=SimulationOptions(), workers=2, t_after=1.0)


def test_measure_is_what_the_module_docstring_says(evaluator):
    ev = evaluator
    cand = Candidate(x_p0=np.array([0.2, 0.0, 0.1, 0.0]))
    tr = ev.simulate(cand, ev.horizon, ev.window)
    x0 = ev.x0_norm(cand)
    m = measure(tr, ev.bound, x0, t_after=1.0, radius=ev.space.radius)
    assert m.window_max == tr.window_max_norm
    keep = tr.times >= 1.0
    ratio = tr.x_p_norm[keep] / ev.bound.envelope.at(tr.times[keep], x0)
    assert m.env_ratio == pytest.approx(ratio.max(), rel=1e-12)
    assert m.env_attained / m.env_certified == pytest.approx(m.env_ratio, rel=1e-12)
    dwell = np.asarray(ev.bound.dwell_time_from_t0)
    gaps = np.array([[np.diff(st[l]).min() if len(st[l]) > 1 else np.inf for l in range(2)] for st in tr.spike_times])
    assert m.dwell_ratio == pytest.approx((dwell / gaps).max(), rel=1e-12)
    i, l = m.dwell_neuron
    assert m.dwell_attained == gaps[i - 1, l - 1] and m.dwell_certified == dwell[i - 1, l - 1]
    assert m.score("ultimate_bound") == m.window_max and m.score("envelope") == m.env_ratio


def test_the_dwell_time_is_only_compared_within_the_radius_it_is_certified_for(evaluator):
    ev = evaluator
    cand = Candidate(x_p0=np.array([0.2, 0.0, 0.1, 0.0]))
    tr = ev.simulate(cand, ev.horizon, ev.window)
    x0 = ev.x0_norm(cand)
    assert measure(tr, ev.bound, x0, t_after=1.0, radius=x0).dwell_ratio > 0
    outside = measure(tr, ev.bound, x0, t_after=1.0, radius=x0 / 2)
    assert outside.dwell_ratio == 0 and outside.dwell_attained is None


def test_a_batch_and_single_runs_measure_the_same(evaluator):
    ev = evaluator
    cands = [Candidate(x_p0=np.array([a, 0.0, b, 0.0])) for a, b in ((0.1, -0.05), (-0.2, 0.1))]
    batch = ev.run(cands)
    for cand, m in zip(cands, batch):
        single = ev.measure(cand, ev.simulate(cand, ev.horizon, ev.window))
        assert single == m


@pytest.mark.parametrize("claim", CLAIMS)
def test_search_spends_at_most_its_budget_and_is_deterministic(cart, claim):
    study, cert = cart
    case = study.spiking_cases[0]

    def archive(seed: int):
        ev = Evaluator(case, cert.bound(case), SearchSpace.of(study), horizon=2.0, window=(1.0, 2.0),
                       options=SimulationOptions(), workers=2, t_after=1.0)
        search_claim(ev, claim, 16, np.random.default_rng(seed))
        return ev

    a, b = archive(3), archive(3)
    assert 0 < len(a.archive) <= 16
    assert [c.x_p0.tolist() for c, _ in a.archive] == [c.x_p0.tolist() for c, _ in b.archive]
    best = a.best(claim)
    assert best is not None and best[1].score(claim) == max(m.score(claim) for _, m in a.archive)


def test_a_budget_below_a_population_still_spends_exactly_the_budget(cart):
    study, cert = cart
    case = study.spiking_cases[0]
    ev = Evaluator(case, cert.bound(case), SearchSpace.of(study), horizon=1.0, window=(0.5, 1.0),
                   options=SimulationOptions(), workers=2, t_after=0.5)
    search_claim(ev, "envelope", 3, np.random.default_rng(0))
    assert len(ev.archive) == 3
