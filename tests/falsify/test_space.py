"""The search space: what a certificate quantifies over (the full initial state, the
potentials, the bounded channels), as the optimiser's box."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spikecert.errors import SpecError
from spikecert.expr import interval_sup_abs, parse_expr
from spikecert.falsify.space import BANG_SHARPNESS, SearchSpace, bang_bang_text


def test_the_full_state_ball_of_the_spec_initial_conditions_is_searched(cart):
    study, _ = cart
    case = study.spiking_cases[0]
    space = SearchSpace.of(study, case=case)
    sim = study.simulation
    x0s = np.vstack([sim.initial_conditions, sim.figure_initial_condition])
    low = case.loop.lower()
    assert space.radius == pytest.approx(max(np.linalg.norm(low.deviation(x, sim.x_f0, sim.x_c0)) for x in x0s))
    assert space.sizes == (4, 0, 2, 6) and space.n == 12
    # a direction for every component of X = (x_p, x_f, x_c), a radius, the 2 x 2 potentials
    assert space.n_state == 13 and space.n_xi == 4 and space.dim == 17 and space.channels == ()
    assert space.bounds() == [(-1.0, 1.0)] * 12 + [(0.0, 1.0)] * 5
    baseline = SearchSpace.of(study, case=study.cases[0])
    assert baseline.n_xi == 0 and baseline.dim == 13 and baseline.thresholds is None  # nothing spikes


def test_decode_covers_the_decoder_controller_and_potentials(cart):
    study, _ = cart
    space = SearchSpace.of(study, case=study.spiking_cases[0])
    z = np.zeros(space.dim)
    z[4] = 1.0  # the first decoder state only
    z[12] = 0.5  # half the radius
    z[13:17] = [0.0, 0.25, 1.0, 0.5]
    cand = space.decode(z)
    dev = space.deviation(cand)
    assert np.linalg.norm(dev) == pytest.approx(0.5 * space.radius, rel=1e-12)
    assert np.array_equal(np.flatnonzero(dev), [4])
    assert cand.x_f0[0] == pytest.approx(space.x_eq[4] + 0.5 * space.radius) and np.all(cand.x_p0 == 0)
    assert np.array_equal(cand.xi0, np.array([[0.0, 0.25], [1.0, 0.5]]) * 0.01)
    z[:12] = np.linspace(-1, 1, 12)
    z[12] = 1.0
    far = space.decode(z)
    assert np.linalg.norm(space.deviation(far)) == pytest.approx(space.radius, rel=1e-12)
    assert np.any(far.x_c0 != space.x_c0) and np.any(far.x_f0 != space.x_f0)


def test_the_spec_initial_conditions_seed_the_search_and_round_trip(cart):
    study, _ = cart
    space = SearchSpace.of(study, case=study.spiking_cases[0])
    seeds = space.corners(100)
    assert seeds.shape == (len(space.spec_states), space.dim)
    for z, dev in zip(seeds, space.spec_states):
        cand = space.decode(z)
        assert np.allclose(space.deviation(cand), dev, atol=1e-15)
        assert np.array_equal(cand.xi0, space.xi_frac0 * space.thresholds)  # the spec's potentials


@pytest.mark.parametrize("box, message", [
    ([[0, 1]], "shape"),
    ([[1, 0], [0, 0], [0, 0], [0, 0]], "not a box"),
    ([[0, math.inf], [0, 0], [0, 0], [0, 0]], "not a box"),
])
def test_a_bad_declared_box_is_refused(cart, box, message):
    with pytest.raises(SpecError, match=message):
        SearchSpace.of(cart[0], np.array(box, float))


def test_a_declared_box_searches_x_p_only(cart):
    box = np.array([[-1, 1], [0, 0], [-0.5, 0.5], [0, 0]], float)
    space = SearchSpace.of(cart[0], box)
    assert np.array_equal(space.lo, box[:, 0]) and space.source.startswith("a declared box")
    assert list(space.free) == [0, 2] and space.dim == 2 and space.n_xi == 0
    cand = space.decode(np.array([10.0, -10.0]))
    assert np.array_equal(cand.x_p0, [1.0, 0.0, -0.5, 0.0]) and cand.signals == ()
    full = space.complete(cand)  # the rest is the spec's
    assert np.array_equal(full.x_f0, space.x_f0) and np.array_equal(full.x_c0, space.x_c0)
    assert np.array_equal(full.xi0, space.xi_frac0 * space.thresholds)
    pts = space.corners(4)
    assert pts.shape == (4, 2) and np.all((pts == box[[0, 2], 0]) | (pts == box[[0, 2], 1]))
    assert np.all(np.diff(np.linalg.norm(pts, axis=1)) <= 0)  # far corners first


def test_bounded_channels_are_searched_and_their_witness_stays_within_the_bound(bounded):
    study, _ = bounded
    space = SearchSpace.of(study)
    assert [ch.name for ch in space.channels] == ["noise[0]", "disturbance[0]"]
    assert [ch.bound for ch in space.channels] == [0.01, 0.1]
    assert space.dim == space.n_state + space.n_xi + 4
    for ch in space.channels:
        text = bang_bang_text(ch.bound, 3.0, 0.5)
        expr = parse_expr(text, names=("t",))
        # Interval arithmetic (rounded outwards) proves the witness admissible, |s| <= W up
        # to its own rounding; evaluated in floating point |s| <= W exactly (tanh <= 1).
        assert interval_sup_abs(expr, {"t": (0.0, math.inf)}) <= ch.bound * (1 + 4 * np.finfo(float).eps)
        ts = np.linspace(0, 10, 2001)
        vals = np.array([expr.evaluate({"t": float(t)}) for t in ts])
        assert np.all(np.abs(vals) <= ch.bound)
        # ...and it is bang-bang: near +-W away from the switches.
        assert np.mean(np.abs(vals) > 0.95 * ch.bound) > 1 - 10 / BANG_SHARPNESS


def test_a_candidate_drives_only_its_bounded_channels(bounded):
    study, _ = bounded
    space = SearchSpace.of(study)
    z = np.zeros(space.dim)
    z[-4:] = [2.0, 0.0, 1.0, 0.0]
    cand = space.decode(z)
    loop = cand.loop(study.loops[0], space.channels)
    assert loop.noise.expressions[0] is not None and loop.disturbance.expressions[0] is not None
    assert loop.noise.bounds == study.loops[0].noise.bounds  # the declared bounds are kept
    assert study.loops[0].noise.expressions[0] is None  # the spec's loop is untouched
