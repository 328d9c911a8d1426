"""The simulator checks an envelope family exactly: the margin it reports is against
min_k c_k exp(-sigma_k t)|X0| + b_k at every checked instant (step ends, spikes, grid
points, window ends), a one-term family is the one-term envelope bit for bit, and a
family with one term made too small is flagged."""

from __future__ import annotations

import numpy as np
import pytest
from simloops import manipulator_loop

from spikecert.simulate import Envelope, SimulationOptions, simulate_batch, simulate_one

X0 = np.array([1.0, 0.0, 2.0, 0.0])
T = 2.0
WINDOW = (1.0, 2.0)
#: Three terms of a sound family for the run from X0 (|X0| = 9.59, |x_p| <= 3.41 on
#: [0, 2]), each the smallest on part of [0, 2]: a fast term with a large c (the primary;
#: smallest late), a flat one (smallest early) and a middle one.
TERMS = ((1.0, 2.5, 3.7), (0.0, 0.0, 4.3), (0.2, 1.5, 3.8))


@pytest.fixture(scope="module")
def loop():
    return manipulator_loop(0.1)


def _margin(tr) -> tuple[float, float]:
    return tr.envelope.min_margin, tr.envelope.t_worst


def test_family_margin_is_the_smallest_single_term_margin_bit_for_bit(loop):
    """min over instants of min over terms = min over terms of min over instants: the
    family's margin is exactly the smallest margin of its terms simulated one at a
    time (the trajectory does not depend on the envelope), at the same instant."""
    family = Envelope(*TERMS[0], terms=TERMS[1:])
    tr = simulate_one(loop, X0, horizon=T, window=WINDOW, envelope=family, n_record=2, record_events=False)
    singles = [simulate_one(loop, X0, horizon=T, window=WINDOW, envelope=Envelope(*term), n_record=2,
                            record_events=False) for term in TERMS]
    for s in singles:
        np.testing.assert_array_equal(s.state_final, tr.state_final)  # the same trajectory
    k = int(np.argmin([s.envelope.min_margin for s in singles]))
    assert _margin(tr) == _margin(singles[k])
    # not a degenerate family: the terms take turns (each is the smallest somewhere on [0, T])
    t = np.linspace(0.0, T, 201)
    values = np.array([Envelope(*term).at(t, tr.envelope.x0_norm) for term in TERMS])
    assert set(np.argmin(values, axis=0)) == {0, 1, 2}


def test_one_term_family_is_the_one_term_envelope_bit_for_bit(loop):
    """An Envelope with no further terms and the (c, sigma, b) tuple give the same run."""
    a = simulate_one(loop, X0, horizon=T, window=WINDOW, envelope=Envelope(*TERMS[2]), n_record=2)
    b = simulate_one(loop, X0, horizon=T, window=WINDOW, envelope=TERMS[2], n_record=2)
    assert _margin(a) == _margin(b) and a.envelope.envelope == b.envelope.envelope


def test_kernel_agrees_with_python_min_over_terms_on_the_recorded_trajectory(loop):
    """The record is taken on the kernel's own grid (n_record - 1 = T / grid_dt: the same
    instants k T / N), so Envelope.at minus |x_p| at the recorded instants is the margin
    the kernel evaluates there; the kernel checks those instants and more (step ends,
    spikes), so its minimum is at most the Python one and, on this smooth run, within the
    variation of |x_p| over one grid step of it."""
    family = Envelope(*TERMS[0], terms=TERMS[1:])
    dt = 1e-3
    n = round(T / dt)
    tr = simulate_one(loop, X0, horizon=T, window=WINDOW, envelope=family, n_record=n + 1,
                      options=SimulationOptions(grid_dt=dt), record_events=False)
    x0 = tr.envelope.x0_norm
    python = np.asarray(family.at(tr.times, x0)) - tr.x_p_norm
    k = int(np.argmin(python))
    scale = float(family.at(0.0, x0))
    assert tr.envelope.min_margin <= python[k] + 1e-12 * scale
    step_variation = float(np.max(np.abs(np.diff(tr.x_p_norm))) + np.max(np.abs(np.diff(family.at(tr.times, x0)))))
    assert tr.envelope.min_margin >= python[k] - step_variation
    assert tr.envelope.t_worst == pytest.approx(tr.times[k], abs=2 * dt)
    # and the family's margin is below every single term's (it is the tightest of them)
    for term in TERMS:
        single = np.asarray(Envelope(*term).at(tr.times, x0)) - tr.x_p_norm
        assert python.min() <= single.min()


def test_a_family_with_one_term_too_small_is_flagged(loop):
    """The branch that says "sound" can fail: a family whose terms all hold passes, the
    same family with one more term that is too small (b = 0, decaying faster than the
    loop) is violated, in simulate_one and in a batch, at the instant that term is
    beaten."""
    ics = np.vstack([X0, 0.5 * X0])
    good = Envelope(*TERMS[0], terms=TERMS[1:])
    batch = simulate_batch(loop, ics, horizon=T, window=WINDOW, envelope=good, workers=1, keep=None)
    assert batch.envelope_violations == 0 and batch.worst_margin > 0
    bad = Envelope(*TERMS[0], terms=TERMS[1:] + ((1.0, 3.0, 0.0),))
    tr = simulate_one(loop, X0, horizon=T, window=WINDOW, envelope=bad, n_record=2)
    assert tr.envelope.violated
    assert tr.envelope.min_margin < -1e-3
    alone = simulate_one(loop, X0, horizon=T, window=WINDOW, envelope=(1.0, 3.0, 0.0), n_record=2)
    assert _margin(tr) == _margin(alone)  # the too-small term is what is beaten, where it is beaten
    # without it the family holds at that instant: the excess is the small term's alone
    assert float(good.at(tr.envelope.t_worst, tr.envelope.x0_norm)) > float(
        bad.at(tr.envelope.t_worst, tr.envelope.x0_norm)) - tr.envelope.min_margin
    batch = simulate_batch(loop, ics, horizon=T, window=WINDOW, envelope=bad, workers=2, keep=None)
    assert batch.envelope_violations == 2
    np.testing.assert_array_equal(batch.envelope_margins < 0, [True, True])
