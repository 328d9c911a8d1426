"""The limsup refinements of the E-box ultimate bound (THEORY 4.2, spikecert/certify/limsup.py).

Each piece is checked against what it claims to bound: the dynamic programme against
brute force, the rigorous kernel cells against dense samples, the sawtooth bound against
sawtooth responses built to be as bad as its assumptions allow, and the whole route
against the exact simulator, on loops that sit just inside and just outside the
condition that switches the periodic-offset refinement on.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from memo import certified
from scipy.linalg import expm
from tiers import examples

from spikecert.certify import certify
from spikecert.certify.limsup import (
    Firing,
    moment_bound,
    oscillation_bound,
    period_mean_bound,
    sawtooth_bound,
    spaced_kernel,
    spaced_sum,
    spaced_sum_blocks,
)
from spikecert.certify.signals import ChannelSignal
from spikecert.design import design_observer_controller
from spikecert.expr import parse_expr
from spikecert.model import ClosedLoop, Decoder, Encoder, Plant, Signal
from spikecert.simulate import simulate_batch
from spikecert.spec import load_spec
from spikecert.tolerances import DEFAULT_TOLERANCES

SPECS = Path(__file__).parent / "specs"
#: Relative accuracy of a simulated |x_p| (as in tests/simulate/test_soundness.py).
SIM_REL = 1e-7


# --------------------------------------------------------------------------- the pieces


@settings(max_examples=examples(60), deadline=None)
@given(st.lists(st.floats(0, 10), min_size=1, max_size=9), st.integers(1, 4))
def test_spaced_sum_is_the_best_sum_over_spaced_points(values, gap):
    f = np.array(values)[:, None]
    best = 0.0
    n = len(values)
    for r in range(1, n + 1):
        for idx in itertools.combinations(range(n), r):
            if all(b - a >= gap for a, b in zip(idx, idx[1:])):
                best = max(best, sum(values[i] for i in idx))
    assert spaced_sum(f, gap)[0] == pytest.approx(best, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("gap", [1, 2, 3, 5, 7, 64, 999, 1000, 1001, 5000])
def test_spaced_sum_blocks_gives_the_compiled_loop_s_numbers(gap):
    """The numpy form of the coarse look: bit for bit the numbers of the compiled loop
    (the same additions and maxima), zeros and ties included."""
    rng = np.random.default_rng(gap)
    f = np.abs(rng.standard_normal((1000, 3)))
    f[rng.random(f.shape) < 0.2] = 0.0
    f[::7, 1] = f[::7, 0]
    np.testing.assert_array_equal(spaced_sum_blocks(f, gap), spaced_sum(f, gap))
    np.testing.assert_array_equal(spaced_sum_blocks(f[:1], gap), spaced_sum(f[:1], gap))


def _kernel_system(seed: int):
    rng = np.random.default_rng(seed)
    n = 4
    A = rng.normal(size=(n, n)) - 3.5 * np.eye(n)
    A[0, 1] += 4.0  # a lightly damped oscillatory pair
    A[1, 0] -= 4.0
    assert np.max(np.linalg.eigvals(A).real) < 0
    return A, rng.normal(size=(n, 2)), rng.normal(size=(3, n))


def test_spaced_kernel_takes_its_growth_rate_from_the_one_lognorm_helper(monkeypatch):
    """mu = max(0, mu_2(A)) comes from kernels._lognorm (no copy of it in limsup): called
    once, and the kernel's numbers bit for bit those of the formula it replaced."""
    from spikecert.certify import kernels, limsup

    A, B, R = _kernel_system(0)
    seen: list[np.ndarray] = []

    def counted(M):
        seen.append(M)
        return kernels._lognorm(M)

    monkeypatch.setattr(limsup, "_lognorm", counted)
    got = spaced_kernel(A, B, R, DEFAULT_TOLERANCES)
    assert len(seen) == 1 and seen[0] is A
    monkeypatch.setattr(limsup, "_lognorm", lambda M: max(float(np.linalg.eigvalsh((M + M.T) / 2)[-1]), 0.0))
    want = spaced_kernel(A, B, R, DEFAULT_TOLERANCES)
    for name in ("width", "cells", "tail", "rate", "k1"):
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_spaced_kernel_cells_bound_every_sample_of_the_kernel(seed):
    A, B, R = _kernel_system(seed)
    sk = spaced_kernel(A, B, R, DEFAULT_TOLERANCES)
    n_cells = sk.cells.shape[0]
    T = n_cells * sk.width
    # Samples off the fine grid: 7 per cell, at irrational fractions of the cell.
    u = (np.arange(n_cells * 7) + np.sqrt(2) - 1) * sk.width / 7
    E = expm(A * sk.width / 7)
    X = expm(A * u[0]) @ B
    worst = 0.0
    for k, uk in enumerate(u):
        K = np.abs(R @ X)
        cell = sk.cells[int(uk // sk.width)]
        assert np.all(K <= cell), f"|K({uk:.4g})| above its cell bound"
        worst = max(worst, float(np.max(K / np.maximum(cell, 1e-300))))
        X = E @ X
    assert worst > 0.5  # the cells are bounds, not wildly loose ones
    for uk in T * np.array([1.0, 1.3, 2.0, 4.0]):
        K = np.abs(R @ expm(A * uk) @ B)
        assert np.all(K <= sk.tail * np.exp(-sk.rate * (uk - T)))
    assert np.all(sk.k1 > 0)


def test_oscillation_bound_of_a_sinusoid_and_of_a_bound():
    sin = ChannelSignal(sinusoids=((0.5, 100.0, 0.3),), sup=0.5, source="sinusoids")
    assert oscillation_bound(sin, 1.0) == pytest.approx(2 * 0.5 / 100)  # 2|a|/omega below a L / 3
    assert oscillation_bound(sin, 1e-3) == pytest.approx(0.5 * 1e-3 / 3)
    bounded = ChannelSignal(sinusoids=None, sup=0.2, source="declared")
    assert oscillation_bound(bounded, 0.3) == pytest.approx(0.2 * 0.3 / 3)
    assert oscillation_bound(ChannelSignal(sinusoids=(), sup=0.0, source="zero"), 1.0) == 0.0


@pytest.mark.parametrize("D", [0.1, 1.0, 10.0])
def test_period_mean_bound_is_attained_by_a_linear_charge(D):
    # y rises linearly from m at slope D: one firing period of length L <= Delta / m.
    m, delta = 2.0, 0.01
    L = (-m + np.sqrt(m * m + 2 * D * delta)) / D  # int_0^L (m + D s) ds = delta
    s = np.linspace(0.0, L, 200_001)
    xi = m * s + D * s * s / 2
    g = xi - delta / 2
    mean = float(np.sum((g[1:] + g[:-1]) / 2) * (s[1] - s[0]) / L)
    bound = period_mean_bound(D, delta / m, ChannelSignal(sinusoids=(), sup=0.0, source="zero"))
    assert abs(mean) <= bound
    assert abs(mean) > 0.8 * bound  # sharp: D L^2 / 12 with L close to Delta / m


def _period_means(y: np.ndarray, dt: float, delta: float):
    """Spike times of one neuron charged by y > 0 (sampled every dt) and its sawtooth."""
    xi = np.zeros_like(y)
    acc = 0.0
    for k in range(1, y.size):
        acc += 0.5 * (y[k - 1] + y[k]) * dt
        if acc >= delta:
            acc -= delta
        xi[k] = acc
    return xi


@pytest.mark.parametrize("shape", ["constant", "slow swing", "noisy"])
def test_sawtooth_bounds_hold_for_the_worst_sawtooth_its_assumptions_allow(shape):
    # Kernel H = r A exp(A s) b with r b = 0 (so int H = 0), H(0) != 0.
    A = np.array([[-1.0, 3.0, 0.0], [-3.0, -1.0, 1.0], [0.0, 0.0, -4.0]])
    b = np.array([0.0, 0.0, 1.0])
    r = np.array([1.0, 0.5, 0.0])
    assert r @ b == 0
    m, delta = 2.0, 0.05
    dt = 2e-4
    t = np.arange(0, 25, dt)
    D = 0.0
    if shape == "constant":
        y = np.full_like(t, m)
    elif shape == "slow swing":
        y = m + 0.5 + 0.5 * np.sin(1.7 * t)  # y >= m, |y'| <= 0.85
        D = 0.85
    else:
        y = m + 0.3 + 0.3 * np.sin(40 * t)
    xi = _period_means(y, dt, delta)
    # z = r X with X' = A X + b (xi - delta/2), exact discretisation of a piecewise-linear input
    Ad = expm(A * dt)
    G = np.linalg.solve(A, (Ad - np.eye(3)) @ b)
    X = np.zeros(3)
    z = np.empty_like(t)
    g = xi - delta / 2
    for k in range(t.size):
        z[k] = r @ X
        X = Ad @ X + G * g[k]
    late = np.abs(z[t > 15]).max()
    P = delta / m
    if shape == "noisy":  # the oscillating part is the "noise": |int_a^b| <= 2 a / omega
        noise = ChannelSignal(sinusoids=((0.3, 40.0, 0.0),), sup=0.3, source="sinusoids")
    else:
        noise = ChannelSignal(sinusoids=(), sup=0.0, source="zero")
    g_bar = period_mean_bound(D, P, noise)
    # L1 norms of H, H', H'' and |H(0)|, |H'(0)| on a fine grid (the test's own quadrature)
    s = np.arange(0, 30, 1e-3)
    Es = expm(A * 1e-3)
    Xs = b.copy()
    H = np.empty((3, s.size))
    for k in range(s.size):
        H[:, k] = [r @ A @ Xs, r @ A @ A @ Xs, r @ A @ A @ A @ Xs]
        Xs = Es @ Xs
    n0, n1, n2 = (np.array([np.abs(H[j]).sum() * 1e-3 * 1.01]) for j in range(3))
    h0, h1 = np.array([abs(r @ A @ b)]), np.array([abs(r @ A @ A @ b)])
    first = sawtooth_bound(delta, P, g_bar, n0, n1, n2, h0)[0]
    y_sup = float(y.max())
    second = moment_bound(Firing(delta=delta, P=P, m=m, Y=y_sup, D=D, noise=noise), n0, n1, n2, h0, h1)[0]
    bound = min(first, second)
    assert late <= bound, f"{shape}: late max {late:.4g} above the sawtooth bounds {first:.4g}, {second:.4g}"
    # How loose the bound is here (measured 2026-12-17: 28x, 124x, 470x; the partial
    # period and, with noise, the change of the period length dominate): a regression
    # guard on tightness, the line above is the soundness check.
    assert late > bound / {"constant": 40, "slow swing": 200, "noisy": 700}[shape]
    assert bound < delta / 2 * n0[0]  # and it improves on the one-sided box here


# --------------------------------------------------------------------------- the route, simulated


def _offset_loop(noise: str | None, y0: float = 0.8) -> ClosedLoop:
    plant = Plant(A=[[0.0, 1.0], [-2.0, -0.5]], B=[[0.0], [1.0]], C=[[1.0, 0.0]], y0=[y0])
    dec = Decoder(A=[[-5.0]], B=[[5.0]], C=[[1.0]])
    ctrl = design_observer_controller(plant, dec, [-1.5 + 1j, -1.5 - 1j], [-2.0, -3.0, -4.0])
    sig = Signal.zero(1) if noise is None else Signal(expressions=(parse_expr(noise),), bounds=(None,))
    return ClosedLoop(plant=plant, encoder=Encoder(thresholds=[[0.01, 0.01]]), decoder=dec, controller=ctrl,
                      noise=sig, disturbance=Signal.zero(0), name="offset loop")


def _late_max(loop: ClosedLoop, bound, T: float = 80.0) -> float:
    rng = np.random.default_rng(3)
    ics = np.vstack([[0.0, 0.0], [0.6, -0.6], [-0.7, 0.3], rng.normal(size=(5, 2))])
    batch = simulate_batch(loop, ics, 0.0, 0.0, T, (T / 2, T), envelope=bound.envelope, workers=2)
    assert batch.envelope_violations == 0
    X0 = max(np.linalg.norm(loop.lower().deviation(x, [0.0], np.zeros(loop.lower().dims["n_c"]))) for x in ics)
    allowance = float(bound.envelope.at(T / 2, X0)) - bound.envelope.b
    assert allowance < 1e-3 * bound.ultimate_bound_xp  # the check below is a limsup check
    return batch.worst_window_max_norm


def test_offset_channel_refinement_is_tighter_and_holds():
    loop = _offset_loop("0.05*sin(7*t) + 0.03*cos(23*t)")
    b = certify(loop).bounds[1]
    ref = b.details.limsup_refinement
    assert ref.applied and ref.offset_channels == (1,)
    assert b.ultimate_bound_xp < ref.ebox_ultimate_bound / 3
    assert "periodic-offset refinement on y_1" in b.details.ebox.peak_route
    late = _late_max(loop, b)
    assert late <= b.ultimate_bound_xp * (1 + SIM_REL)


def test_offset_refinement_stays_off_when_the_sign_is_not_proven():
    # Noise as large as the offset: y_1 may change sign, so the condition
    # |y0| - limsup|C x_p| - sup|w| > 0 fails just barely and the E-box stands.
    loop = _offset_loop("0.8*sin(7*t)")
    b = certify(loop).bounds[1]
    ref = b.details.limsup_refinement
    assert ref is None or not ref.offset_channels
    ebox_bound = None if ref is None else ref.ebox_ultimate_bound
    assert b.ultimate_bound_xp == pytest.approx(ebox_bound or b.ultimate_bound_xp, rel=1e-12)
    assert _late_max(loop, b) <= b.ultimate_bound_xp * (1 + SIM_REL)


def test_offset_refinement_just_inside_its_condition_holds():
    # The largest noise for which the sign is still proven (found by bisection on the
    # amplitude), simulated: the worst case the refinement's assumption allows.
    lo, hi = 0.0, 0.8
    for _ in range(12):
        mid = (lo + hi) / 2
        b = certify(_offset_loop(f"{mid:.6f}*sin(7*t)")).bounds[1]
        if b.details.limsup_refinement is not None and b.details.limsup_refinement.offset_channels:
            lo = mid
        else:
            hi = mid
    loop = _offset_loop(f"{lo:.6f}*sin(7*t)")
    b = certify(loop).bounds[1]
    ref = b.details.limsup_refinement
    assert ref.offset_channels == (1,) and 0 < ref.lower_bound_abs_y[0] < 0.05
    assert _late_max(loop, b) <= b.ultimate_bound_xp * (1 + SIM_REL)


@pytest.mark.slow
def test_rate_limited_refinement_on_a_resonant_loop_is_tighter_and_holds():
    study = load_spec(SPECS / "resonant_weak_feedback.toml")
    cert = certify(study)
    b = cert.bounds[1]
    ref = b.details.limsup_refinement
    assert ref.rate_channels == (1,) and not ref.offset_channels
    assert b.ultimate_bound_xp < ref.ebox_ultimate_bound / 1.5
    loop = study.spiking_cases[0].loop
    sim = study.simulation
    batch = simulate_batch(loop, sim.initial_conditions, sim.x_f0, sim.x_c0, 600.0, (300.0, 600.0),
                           envelope=b.envelope, workers=2)
    assert batch.envelope_violations == 0
    assert float(b.envelope.at(300.0, 2.0)) - b.envelope.b < 1e-3 * b.ultimate_bound_xp
    assert batch.worst_window_max_norm <= b.ultimate_bound_xp * (1 + SIM_REL)
    assert batch.worst_window_max_norm > b.ultimate_bound_xp / 10  # the loop does fire


def test_reference_example_uses_the_offset_refinement(reference_spec):
    cert = certified(load_spec(reference_spec))  # the session's memo: Delta = 0.01 is its first spiking case
    b = cert.bounds[1]
    assert b.delta == 0.01
    ref = b.details.limsup_refinement
    assert ref.offset_channels == (1, 3)
    assert b.ultimate_bound_xp < ref.ebox_ultimate_bound / 2
    # the steady-state dwell time follows the tighter bound on y
    assert b.min_interspike_time[1][0] > 0.3  # 0.176 s from the E-box bound


def test_output_envelope_bounds_every_output_of_the_cart_pole(examples_dir):
    """The dwell time from t = 0 uses sup_t |C_p,i x_p(t)| <= peak_i |X0| + (E-box,
    noise, disturbance parts of row i) (THEORY 4.1): its peak is above dense samples of
    ||C_p,i C_xp exp(At)||, and simulated outputs stay below the reach."""
    from spikecert.certify.routes import output_envelope
    from spikecert.certify.signals import analyse_signal

    study = load_spec(examples_dir / "cart_pendulum.toml")
    low = study.loops[0].lower()
    out = output_envelope(low, tuple(analyse_signal(low.loop.noise, "noise")), (), DEFAULT_TOLERANCES)
    assert out is not None
    blk = low.linear_blocks()
    rows = low.C_p @ blk["C_xp"]
    E = expm(blk["A"] * 1e-3)
    X = np.eye(blk["A"].shape[0])
    sampled = np.zeros(rows.shape[0])
    for _ in range(8000):
        sampled = np.maximum(sampled, np.linalg.norm(rows @ X, axis=1))
        X = E @ X
    assert np.all(sampled <= out.peak) and np.all(out.peak < 1.2 * sampled)
    cert = certify(study)
    sim = study.simulation
    for case, b in zip(study.spiking_cases, cert.bounds[1:]):
        batch = simulate_batch(case.loop, sim.initial_conditions, sim.x_f0, sim.x_c0, 10.0, (9.0, 10.0),
                               envelope=b.envelope, workers=2, n_record=4001)
        reach = b.tight.y_reach_all
        for tr in batch.trajectories:
            y_dev = np.abs(tr.x_p @ low.C_p.T).max(axis=0)
            assert np.all(y_dev <= reach * (1 + SIM_REL))
