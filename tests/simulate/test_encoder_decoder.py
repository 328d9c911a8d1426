"""Encoder and decoder on inputs known in closed form (THEORY section 1)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import brentq
from simloops import open_loop

from spikecert.simulate import SimulationOptions, simulate_one

TIGHT = SimulationOptions(rtol=1e-11, atol=1e-13)


def sine_crossings(amp: float, omega: float, delta: float, horizon: float, *, negative: bool) -> np.ndarray:
    """Spike times of an IaF neuron driven by max(0, +-amp sin(omega t)), xi(0) = 0.

    One positive half-wave carries 2 amp/omega; inside it the potential grows by
    (amp/omega)(1 - cos(omega tau)).  A crossing that lands exactly on a half-wave's
    end is reached there (inf of the crossing set).
    """
    period = 2 * math.pi / omega
    wave = 2 * amp / omega
    shift = period / 2 if negative else 0.0
    times = []
    k = 1
    while True:
        value = k * delta
        n, r = divmod(value, wave)
        t = shift + n * period + math.acos(1 - r * omega / amp) / omega
        if t > horizon:
            return np.array(times)
        times.append(t)
        k += 1


@pytest.mark.parametrize("amp, f, delta", [(1.0, 3.0, 0.0137), (0.4, 50.0, 1e-3)])
def test_spike_times_pure_sine(amp, f, delta):
    omega = 2 * math.pi * f
    loop = open_loop([0.0], (f"{amp}*sin({omega!r}*t)",), threshold=delta)
    tr = simulate_one(loop, [0.0], horizon=2.0, window=(0.0, 2.0), options=TIGHT, n_record=2)
    for lo, negative in ((0, False), (1, True)):
        expected = sine_crossings(amp, omega, delta, 2.0, negative=negative)
        got = tr.spike_times[0][lo]
        assert got.size == expected.size > 10
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)


def test_spike_times_offset_sine():
    """y = 0.3 + sin(5 t): crosses zero, both neurons fire; potentials from the
    antiderivative, crossings by brentq on it."""
    c0, omega, delta = 0.3, 5.0, 0.05
    loop = open_loop([c0], ("sin(5*t)",), threshold=delta)
    tr = simulate_one(loop, [0.0], horizon=6.0, window=(0.0, 6.0), options=TIGHT, n_record=2)
    z = [r for r in (math.asin(-c0) + 2 * math.pi * k for k in range(-2, 6))] + \
        [math.pi - math.asin(-c0) + 2 * math.pi * k for k in range(-2, 6)]
    roots = np.sort([r / omega for r in z if 0 < r / omega < 6.0])

    def F(t: float, sign: float) -> float:  # int_0^t max(0, sign y)
        edges = np.concatenate([[0.0], roots[roots < t], [t]])
        total = 0.0
        for a, b in zip(edges[:-1], edges[1:]):
            val = c0 * (b - a) + (math.cos(omega * a) - math.cos(omega * b)) / omega
            total += max(0.0, sign * val)
        return total

    for lo, sign in ((0, 1.0), (1, -1.0)):
        expected = []
        k = 1
        while F(6.0, sign) >= k * delta:
            expected.append(brentq(lambda t: F(t, sign) - k * delta, 0.0, 6.0, xtol=1e-15, rtol=1e-15))
            k += 1
        got = tr.spike_times[0][lo]
        assert got.size == len(expected) > 3
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)


def test_spike_times_generic_noise_formula():
    """A noise that is not a sum of sinusoids goes through the program interpreter:
    y = 0.5 sin(3t)^2, int_0^t y = (t - sin(6 t)/6)/4."""
    delta = 0.01
    loop = open_loop([0.0], ("0.5*sin(3*t)**2",), threshold=delta)
    tr = simulate_one(loop, [0.0], horizon=3.0, window=(0.0, 3.0), options=TIGHT, n_record=2)
    G = lambda t: (t - math.sin(6 * t) / 6) / 4  # noqa: E731
    expected = [brentq(lambda t: G(t) - k * delta, 0.0, 3.0, xtol=1e-15, rtol=1e-15)
                for k in range(1, int(G(3.0) / delta) + 1)]
    got = tr.spike_times[0][0]
    assert tr.spike_counts[0, 1] == 0
    assert got.size == len(expected) > 50
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)


@pytest.mark.parametrize("ratio", [1.0, 2.5])
def test_decoder_is_the_spike_train_convolution(ratio):
    """x_f(T) = exp(A_f T) x_f(0) + sum_k exp(A_f (T - t_k)) B_f Gamma_k with the raw
    decoder B and the true amplitudes alpha = ratio * Delta."""
    A_f = np.array([[-1.0, 2.0], [0.0, -3.0]])
    B_f = np.array([[1.0], [0.5]])
    delta = 0.02
    loop = open_loop([0.2], ("0.7*cos(4*t + 0.3)",), threshold=delta,
                     amplitudes=np.full((1, 2), ratio * delta), A_f=A_f, B_f=B_f)
    x_f0 = np.array([0.3, -0.1])
    T = 2.5
    tr = simulate_one(loop, [0.0], x_f0=x_f0, horizon=T, window=(0.0, T), options=TIGHT, n_record=2)
    expected = expm(A_f * T) @ x_f0
    for lo, sign in ((0, 1.0), (1, -1.0)):
        for tk in tr.spike_times[0][lo]:
            expected = expected + expm(A_f * (T - tk)) @ B_f[:, 0] * (sign * ratio * delta)
    assert tr.spike_counts.min() > 5
    np.testing.assert_allclose(tr.state_final[1:3], expected, rtol=0, atol=1e-10)


def test_spike_at_time_zero_and_both_neurons_at_once():
    """A potential initialised at its threshold fires at t = 0; both neurons of a
    channel at threshold fire together, in one jump B (alpha_1 - alpha_2)."""
    delta = 0.1
    amps = np.array([[0.3, 0.1], [0.2, 0.2]])
    loop = open_loop([0.0, 0.0], (None, None), threshold=delta, amplitudes=amps,
                     initial_potential=[[delta, delta], [delta, 0.0]],
                     A_f=-np.eye(2), B_f=np.eye(2))
    tr = simulate_one(loop, [0.0], horizon=1.0, window=(0.0, 1.0), n_record=2)
    assert [list(tr.spike_times[i][lo]) for i in range(2) for lo in range(2)] == [[0.0], [0.0], [0.0], []]
    assert tr.events.t.tolist() == [0.0]  # one jump
    np.testing.assert_allclose(tr.state_final[1:], np.exp(-1.0) * np.array([0.3 - 0.1, 0.2]), atol=1e-12)
    np.testing.assert_array_equal(tr.xi_final, 0.0)


def test_simultaneous_crossings_are_one_jump():
    """Two channels with identical inputs cross at the same instants: one jump each time."""
    loop = open_loop([1.0, 1.0], ("0.3*sin(7*t)", "0.3*sin(7*t)"), threshold=0.05,
                     A_f=-np.eye(2), B_f=np.eye(2))
    tr = simulate_one(loop, [0.0], horizon=2.0, window=(0.0, 2.0), n_record=2)
    t1, t2 = tr.spike_times[0][0], tr.spike_times[1][0]
    assert t1.size == 40  # int_0^2 y = 2 + (0.3/7)(1 - cos 14) ~ 2.005: 40 spikes of 0.05
    np.testing.assert_array_equal(t1, t2)
    assert tr.events.t.size == t1.size
    np.testing.assert_allclose(tr.state_final[1], tr.state_final[2], rtol=0, atol=0)


def test_threshold_reached_exactly_at_the_horizon():
    """y = 1, Delta = 0.25: spikes at 0.25, 0.5, 0.75 and 1.0 = T."""
    loop = open_loop([1.0], (None,), threshold=0.25)
    tr = simulate_one(loop, [0.0], horizon=1.0, window=(0.0, 1.0), n_record=2)
    np.testing.assert_allclose(tr.spike_times[0][0], [0.25, 0.5, 0.75, 1.0], rtol=0, atol=1e-14)
    assert tr.xi_final[0, 0] <= 1e-14


def test_the_first_spike_after_t0_is_not_an_inter_spike_interval():
    """THEORY 1 (fix24.6): the dwell time bounds the intervals t_{j+1} - t_j, j >= 1,
    between spikes; a first spike at t_1 near 0 (xi(0) near Delta) is no interval.
    With y = 1 and Delta = 0.5 from xi(0) = Delta - 1e-9 the first spike comes at 1e-9 s
    and the next ones every 0.5 s: both the kernel's running minimum (simulate_batch,
    what ``simulate`` checks) and the recorded spike times measure 0.5 s."""
    from spikecert.simulate import simulate_batch

    loop = open_loop([1.0], threshold=0.5, initial_potential=[[0.5 - 1e-9, 0.0]])
    tr = simulate_one(loop, [0.0], horizon=2.2, window=(2.0, 2.2), options=TIGHT)
    first = np.asarray(tr.spike_times[0][0])
    assert first[0] == pytest.approx(1e-9, rel=1e-3) and first.size == 5
    assert tr.min_interspike[0, 0] == pytest.approx(0.5, rel=1e-9)
    batch = simulate_batch(loop, [[0.0]], horizon=2.2, window=(2.0, 2.2), options=TIGHT, workers=1)
    assert batch.min_interspike_measured[0, 0] == pytest.approx(0.5, rel=1e-9)
    assert batch.min_interspike_measured[0, 1] == math.inf  # the negative neuron never fires
