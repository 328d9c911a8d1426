"""The search space: what a certificate quantifies over, as a box."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spikecert.errors import SpecError
from spikecert.expr import interval_sup_abs, parse_expr
from spikecert.falsify.space import BANG_SHARPNESS, SearchSpace, bang_bang_text


def test_the_box_is_the_spec_initial_conditions_bounding_box(cart):
    study, _ = cart
    space = SearchSpace.of(study)
    sim = study.simulation
    x0s = np.vstack([sim.initial_conditions, sim.figure_initial_condition])
    assert np.array_equal(space.lo, x0s.min(axis=0)) and np.array_equal(space.hi, x0s.max(axis=0))
    assert list(space.free) == [0, 2]  # the velocities are 0 in every initial condition
    assert space.dim == 2 and space.channels == ()  # the cart-pole's noise is a known expression
    low = study.loops[0].lower()
    assert space.radius == pytest.approx(max(np.linalg.norm(low.deviation(x, sim.x_f0, sim.x_c0)) for x in x0s))


def test_decode_clips_into_the_box_and_fixes_the_fixed_components(cart):
    space = SearchSpace.of(cart[0])
    cand = space.decode(np.array([10.0, -10.0]))
    assert np.array_equal(cand.x_p0, [space.hi[0], 0.0, space.lo[2], 0.0])
    assert cand.signals == ()


def test_corners_come_far_first_and_stay_in_the_box(cart):
    space = SearchSpace.of(cart[0])
    pts = space.corners(4)
    assert pts.shape == (4, 2)
    lo, hi = space.lo[space.free], space.hi[space.free]
    assert np.all((pts == lo) | (pts == hi))
    norms = np.linalg.norm(pts, axis=1)
    assert np.all(np.diff(norms) <= 0)


@pytest.mark.parametrize("box, message", [
    ([[0, 1]], "shape"),
    ([[1, 0], [0, 0], [0, 0], [0, 0]], "not a box"),
    ([[0, math.inf], [0, 0], [0, 0], [0, 0]], "not a box"),
])
def test_a_bad_declared_box_is_refused(cart, box, message):
    with pytest.raises(SpecError, match=message):
        SearchSpace.of(cart[0], np.array(box, float))


def test_a_declared_box_replaces_the_spec_box(cart):
    box = np.array([[-1, 1], [0, 0], [-0.5, 0.5], [0, 0]], float)
    space = SearchSpace.of(cart[0], box)
    assert np.array_equal(space.lo, box[:, 0]) and space.source == "a declared box"


def test_bounded_channels_are_searched_and_their_witness_stays_within_the_bound(bounded):
    study, _ = bounded
    space = SearchSpace.of(study)
    assert [ch.name for ch in space.channels] == ["noise[0]", "disturbance[0]"]
    assert [ch.bound for ch in space.channels] == [0.01, 0.1]
    assert space.dim == len(space.free) + 4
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
    cand = space.decode(np.array(list((space.lo + space.hi)[space.free] / 2) + [2.0, 0.0, 1.0, 0.0]))
    loop = cand.loop(study.loops[0], space.channels)
    assert loop.noise.expressions[0] is not None and loop.disturbance.expressions[0] is not None
    assert loop.noise.bounds == study.loops[0].noise.bounds  # the declared bounds are kept
    assert study.loops[0].noise.expressions[0] is None  # the spec's loop is untouched
