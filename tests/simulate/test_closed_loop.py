"""Closed-loop behaviour: the THEORY section 2 invariant, the scipy reference, metrics,
the continuous baseline, the batch API, guards and input errors."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from simloops import manipulator_ics, manipulator_loop, open_loop

from spikecert.errors import SimulationError, SpecError
from spikecert.model import ClosedLoop, Decoder, Encoder, LTIController, Plant, Signal
from spikecert.simulate import Envelope, SimulationOptions, simulate_batch, simulate_one
from spikecert.simulate.reference import reference_simulate

X0 = np.array([1.0, 0.0, 2.0, 0.0])


def decaying_loop(rate: float = 1.0) -> ClosedLoop:
    """x_p' = -rate x_p, no coupling (the encoder still runs on y = x_p)."""
    return ClosedLoop(
        plant=Plant(A=[[-rate]], B=[[0.0]], C=[[1.0]]), encoder=Encoder(thresholds=[[0.1, 0.1]]),
        decoder=Decoder(A=[[-1.0]], B=[[1.0]], C=[[1.0]]),
        controller=LTIController(A=np.zeros((0, 0)), B=np.zeros((0, 1)), C=np.zeros((1, 0)), D=[[0.0]]),
        noise=Signal.zero(1), disturbance=Signal.zero(0))


@pytest.mark.parametrize("delta", [0.1, 1.0])
def test_invariant_E_equals_potential_difference(delta):
    """E_i(t) = int_0^t y_i - (Delta_1 N_1(t) - Delta_2 N_2(t)) equals
    (xi_i1(t) - xi_i1(0)) - (xi_i2(t) - xi_i2(0)) at every jump (xi(0) = 0)."""
    tr = simulate_one(manipulator_loop(delta), X0, horizon=2.0, window=(1.0, 2.0), n_record=2)
    ev = tr.events
    assert ev.t.size > 10
    for i in range(4):
        n1 = np.searchsorted(tr.spike_times[i][0], ev.t, side="right")
        n2 = np.searchsorted(tr.spike_times[i][1], ev.t, side="right")
        E = ev.I[:, i] - delta * (n1 - n2)
        np.testing.assert_allclose(E, ev.xi[:, i, 0] - ev.xi[:, i, 1], rtol=0, atol=1e-9)
        assert np.all(E <= delta + 1e-9) and np.all(E >= -delta - 1e-9)  # the E box of section 2
    E_end = tr.integral_y_final - delta * (tr.spike_counts[:, 0] - tr.spike_counts[:, 1])
    np.testing.assert_allclose(E_end, tr.xi_final[:, 0] - tr.xi_final[:, 1], rtol=0, atol=1e-9)


def test_a_run_starts_from_the_given_potentials_the_same_as_an_encoder_declaring_them():
    """simulate_one(xi0=...) is the loop whose encoder declares those potentials, bit for
    bit (falsify searches and replays potentials this way); potentials outside [0, Delta]
    or of the wrong shape are refused."""
    delta = 0.1
    loop = manipulator_loop(delta)
    xi0 = np.tile([[0.07, 0.02]], (4, 1))
    given = simulate_one(loop, X0, horizon=1.0, window=(0.5, 1.0), n_record=50, xi0=xi0)
    declared = replace(loop, encoder=Encoder(thresholds=loop.encoder.thresholds, amplitudes=loop.encoder.amplitudes,
                                             initial_potential=xi0))
    ref = simulate_one(declared, X0, horizon=1.0, window=(0.5, 1.0), n_record=50)
    assert np.array_equal(given.state_final, ref.state_final) and np.array_equal(given.xi_final, ref.xi_final)
    assert not np.array_equal(given.state_final, simulate_one(loop, X0, horizon=1.0, window=(0.5, 1.0),
                                                              n_record=50).state_final)
    for bad in (np.full((4, 2), 0.2), np.zeros((3, 2)), -xi0):
        with pytest.raises(SpecError, match="xi0"):
            simulate_one(loop, X0, horizon=1.0, window=(0.5, 1.0), xi0=bad)
    with pytest.raises(SpecError, match="x_g0"):  # no actuator filter: x_g is empty
        simulate_one(loop, X0, horizon=1.0, window=(0.5, 1.0), x_g0=[1.0])


@pytest.mark.slow
@pytest.mark.parametrize("delta, horizon", [(1.0, 1.5), (0.1, 0.6)])
def test_matches_scipy_reference_with_restarted_events(delta, horizon):
    loop = manipulator_loop(delta)
    x0 = np.array([2.0, 0.0, 5.0, 0.0])
    ref = reference_simulate(loop, x0, 0.0, 0.0, horizon, rtol=1e-12, atol=1e-12)
    tr = simulate_one(loop, x0, horizon=horizon, window=(0.0, horizon), n_record=2)
    assert ref.n_restarts > 10
    for i in range(4):
        for lo in range(2):
            got, want = tr.spike_times[i][lo], ref.spike_times[i][lo]
            assert got.size == want.size, (i, lo)
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-6)
    np.testing.assert_allclose(tr.state_final, ref.state_final, rtol=0, atol=1e-6)


def test_continuous_baseline_matches_solve_ivp():
    """Baseline: x_f' = A_f x_f + B_f y with the lowered B_f, same controller."""
    loop = manipulator_loop(0.1)
    lw = loop.lower()
    nl = loop.plant.nonlinearity
    A_f, B_f, C_f = lw.link("sensor").filter

    def rhs(t, z):
        xp, xf, xc = z[:4], z[4:8], z[8:]
        yhat = C_f @ xf
        y = lw.C_p @ xp + lw.y0 + loop.noise.values(t)
        u = lw.C_c @ xc + lw.D_c @ yhat + lw.u0
        dxc = lw.A_c @ xc + lw.B_c @ yhat + lw.c0 + lw.G_c @ (nl.phi_values(lw.H_c @ xc) - nl.phi0())
        return np.concatenate([lw.A_p @ xp + lw.B_p @ u + nl(xp), A_f @ xf + B_f @ y, dxc])

    T = 0.3
    ref = solve_ivp(rhs, (0, T), np.concatenate([X0, np.zeros(12)]), method="DOP853", rtol=1e-12, atol=1e-13)
    tr = simulate_one(loop, X0, horizon=T, window=(0.0, T), continuous=True, n_record=2)
    np.testing.assert_allclose(tr.state_final, ref.y[:, -1], rtol=0, atol=1e-8)
    assert tr.n_spikes == 0


def test_window_max_envelope_and_record_of_a_known_decay():
    """|x_p(t)| = e^{-t}: window max on [0.5, 1] is e^{-0.5}; the envelope
    c e^{-sigma t}|X0| + b with (1, 1, 0) is tight (margin 0), with sigma = 1.2 violated
    where e^{-1.2 t} - e^{-t} is smallest."""
    loop = decaying_loop()
    tr = simulate_one(loop, [1.0], x_f0=0.0, horizon=2.0, window=(0.5, 1.0), n_record=101,
                      envelope=(1.0, 1.0, 0.0))
    assert tr.window_max_norm == pytest.approx(math.exp(-0.5), abs=1e-9)
    assert abs(tr.envelope.min_margin) < 1e-8 and not tr.envelope.min_margin < -1e-8
    np.testing.assert_allclose(tr.times, np.linspace(0, 2, 101), rtol=0, atol=0)
    np.testing.assert_allclose(tr.x_p[:, 0], np.exp(-tr.times), rtol=0, atol=1e-9)
    bad = simulate_one(loop, [1.0], horizon=2.0, window=(0.5, 1.0), envelope=Envelope(1.0, 1.2, 0.0))
    assert bad.envelope.violated
    # min of e^{-1.2 t} - e^{-t} at t* = 5 ln 1.2: 1.2^-6 - 1.2^-5 (grid spacing 1e-3)
    assert bad.envelope.min_margin == pytest.approx(1.2**-6 - 1.2**-5, abs=1e-6)
    assert bad.envelope.t_worst == pytest.approx(5 * math.log(1.2), abs=2e-3)


def test_envelope_uses_the_deviation_from_the_target():
    """|X0| = |(x_p0, x_f0 - x_f_eq, x_c0 - x_c_eq)| (LoweredLoop.deviation)."""
    loop = manipulator_loop(1.0)
    lw = loop.lower()
    tr = simulate_one(loop, X0, horizon=0.5, window=(0.0, 0.5), envelope=(2.0, 0.5, 0.1), n_record=2)
    assert tr.envelope.x0_norm == pytest.approx(np.linalg.norm(lw.deviation(X0, np.zeros(4), np.zeros(8))))
    assert tr.envelope.min_margin <= 2.0 * tr.envelope.x0_norm + 0.1 - np.linalg.norm(X0) + 1e-12


def test_batch_is_deterministic_across_workers_and_reports_progress():
    loop = manipulator_loop(0.1)
    ics = manipulator_ics(3)
    calls = []
    one = simulate_batch(loop, ics, horizon=1.0, window=(0.5, 1.0), workers=1,
                         progress=lambda done, total: calls.append((done, total)))
    two = simulate_batch(loop, ics, horizon=1.0, window=(0.5, 1.0), workers=2)
    assert calls == [(k, 9) for k in range(1, 10)]
    for a, b in zip(one.trajectories, two.trajectories):
        assert a.window_max_norm == b.window_max_norm
        for i in range(4):
            for lo in range(2):
                np.testing.assert_array_equal(a.spike_times[i][lo], b.spike_times[i][lo])
    rates = [tr.n_spikes / 1.0 for tr in one.trajectories]
    assert one.mean_spike_rate == pytest.approx(np.mean(rates))
    assert one.worst_window_max_norm == max(tr.window_max_norm for tr in one.trajectories)
    assert one.envelope_violations == 0 and one.worst_margin is None


def test_tighter_tolerances_converge():
    loop = manipulator_loop(0.1)
    a = simulate_one(loop, X0, horizon=2.0, window=(1.0, 2.0), n_record=2)
    b = simulate_one(loop, X0, horizon=2.0, window=(1.0, 2.0), n_record=2,
                     options=SimulationOptions(rtol=1e-11, atol=1e-13))
    np.testing.assert_array_equal(a.spike_counts, b.spike_counts)
    for i in range(4):
        for lo in range(2):
            np.testing.assert_allclose(a.spike_times[i][lo], b.spike_times[i][lo], rtol=0, atol=1e-7)


def test_zeno_guard_trips():
    loop = open_loop([1000.0], (None,), threshold=1e-4)  # 10^7 spikes/s
    with pytest.raises(SimulationError, match=r"Zeno guard tripped .* neuron \(1,1\) fired"):
        simulate_one(loop, [0.0], horizon=1.0, window=(0.0, 1.0),
                     options=SimulationOptions(max_spike_rate=1e5))


def test_non_finite_state_raises():
    loop = decaying_loop(rate=-800.0)  # x' = 800 x overflows before t = 1
    with pytest.raises(SimulationError, match="non-finite|underflow"):
        simulate_one(loop, [1.0], horizon=2.0, window=(0.0, 2.0), continuous=True)


@pytest.mark.parametrize("kwargs, match", [
    (dict(initial_conditions=np.zeros((3, 2))), "initial_conditions"),
    (dict(window=(0.5, 3.0)), "window"),
    (dict(horizon=-1.0, window=(0.0, 0.0)), "horizon"),
    (dict(x_f0=np.zeros(3)), "x_f0"),
    (dict(workers=0), "workers"),
    (dict(envelope=(1.0, 1.0)), "envelope"),
])
def test_bad_inputs_raise_spec_error(kwargs, match):
    args = dict(initial_conditions=np.zeros((2, 4)), horizon=2.0, window=(1.0, 2.0))
    args.update(kwargs)
    with pytest.raises(SpecError, match=match):
        simulate_batch(manipulator_loop(1.0), args.pop("initial_conditions"), **args)


def test_bad_options_raise_spec_error():
    with pytest.raises(SpecError, match="rtol"):
        SimulationOptions(rtol=0.0)
