"""Random certified loops (spikecert.falsify.randomized): the generator draws what it
says, and falsify finds no counterexample on any of them (the offline campaign of
benchmarks/falsify_soundness.py runs thousands; here a handful, every route: E-box with
known sinusoids, bounded channels with worst-case signals, offsets of xi(0))."""

from __future__ import annotations

import numpy as np
import pytest
from tiers import seeds

from spikecert.certify import certify
from spikecert.falsify import falsify, replay
from spikecert.falsify.randomized import random_study
from spikecert.falsify.space import SearchSpace
from spikecert.simulate import simulate_one
from spikecert.simulate.reference import reference_simulate

SEEDS = range(8)


def test_the_generator_is_deterministic_and_draws_both_kinds_of_channel():
    kinds = set()
    for seed in range(12):
        a, da = random_study(seed)
        b, db = random_study(seed)
        assert da == db and np.array_equal(a.simulation.initial_conditions, b.simulation.initial_conditions)
        loop = a.loops[0]
        kinds |= {"bounded" if e is None and w else "known" if e is not None else "zero"
                  for e, w in zip(loop.noise.expressions, loop.noise.bounds)}
        assert loop.encoder.n_y in (1, 2) and 1 <= loop.plant.n_p <= 3
    assert kinds == {"bounded", "known", "zero"}


@pytest.mark.parametrize("seed", seeds(SEEDS, fast=(0, 2)))
def test_no_counterexample_on_a_random_certified_loop(seed):
    study, desc = random_study(seed)
    cert = certify(study)
    assert cert.passed, desc
    doc = falsify(study, cert, budget=4, horizon=5.0, workers=2, seed=seed)
    assert not doc.beaten, (desc, [(c.label, cl.to_dict()) for c, cl in doc.beaten])
    for case in doc.cases:
        for claim in case.claims:
            if claim.attained is not None and claim.claim != "ultimate_bound":
                assert claim.gap >= 1 - 1e-6, (desc, case.label, claim.claim)


@pytest.mark.slow
def test_a_bounded_channel_witness_replays_and_agrees_with_the_reference():
    seed = next(s for s in range(40) if SearchSpace.of(random_study(s)[0]).channels)
    study, desc = random_study(seed)
    cert = certify(study)
    doc = falsify(study, cert, budget=3, horizon=3.0, workers=2, seed=0)
    assert all(r.reproduced for r in replay(study, cert, doc)), desc
    case = study.spiking_cases[0]
    w = doc.cases[1].claim("envelope").witness
    space = SearchSpace.of(study)
    loop = case.loop
    from spikecert.falsify.space import with_signals

    texts = tuple(dict(w.signals).get(ch.name) for ch in space.channels)
    driven = with_signals(loop, space.channels, texts)
    tr = simulate_one(driven, w.x_p0, w.x_f0, w.x_c0, 1.0, (0.0, 1.0))
    ref = reference_simulate(driven, w.x_p0, w.x_f0, w.x_c0, 1.0)
    for i in range(len(tr.spike_times)):
        for l in range(2):
            assert len(tr.spike_times[i][l]) == len(ref.spike_times[i][l])
            assert np.allclose(tr.spike_times[i][l], ref.spike_times[i][l], atol=1e-7, rtol=0)
    assert np.allclose(tr.state_final, ref.state_final, atol=1e-6)
