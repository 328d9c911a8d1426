"""Explicit bounds of THEORY sections 2 and 4 against closed forms: the spike-error bound,
the seed constants, L1 norms of kernels, exponential bounds and signal responses."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from spikecert.certify.bounds import box_response, seed_constants, spike_error_bound
from spikecert.certify.kernels import exp_bound, l1_parts, l1_spectral, peak_bound
from spikecert.certify.signals import ChannelSignal, analyse_signal, response_bounds
from spikecert.errors import NumericalError
from spikecert.expr import parse_expr
from spikecert.model import Signal
from spikecert.tolerances import DEFAULT_TOLERANCES

# --------------------------------------------------------------------------- box helpers


def test_box_response_by_hand():
    lo, hi = np.array([-1.0, -2.0]), np.array([3.0, 0.5])
    pos, neg = np.array([[2.0, 0.0]]), np.array([[0.0, 1.0]])
    # up: 2*3 + 1*2 = 8; down: 2*1 + 1*0.5 = 2.5
    np.testing.assert_array_equal(box_response(pos, neg, lo, hi), [8.0])


# --------------------------------------------------------------------------- spike error (THEORY 2)


def _scalar_loop(make_loop, l: float, delta: float, **kw):
    return make_loop([[-1.0]], [[1.0]], [[1.0]], [[-l]], [[l]], [[1.0]], D_c=[[-1.0]], threshold=delta, **kw)


@pytest.mark.parametrize("l, delta", [(1.0, 0.01), (3.0, 0.1), (40.0, 1e-3)])
def test_tight_spike_error_bound_scalar_decoder(make_loop, l, delta):
    """a_f = -l, b_f = l, c_f = 1, xi(0) = 0, E in [-Delta, Delta]:
    y_hat_e = l E(t) - l^2 int e^{-l s} E(t - s) ds, direct part <= l Delta, integral part
    <= l Delta (int l^2 e^{-ls} = l, single-signed), so sup |y_hat_e| <= 2 l Delta."""
    loop = _scalar_loop(make_loop, l, delta)
    lo, hi = loop.encoder.error_box()
    np.testing.assert_allclose(lo, [-delta], rtol=1e-15)
    np.testing.assert_allclose(hi, [delta], rtol=1e-15)
    bound = spike_error_bound(loop.lower(), loop.encoder)
    np.testing.assert_allclose(bound, [2 * l * delta], rtol=1e-8)
    assert bound[0] >= 2 * l * delta * (1 - 1e-15)  # sound: never below the exact value


def test_spike_error_bound_reference_decoder(reference_study):
    """THEORY 6: A_f = -diag(1..4), B_f = A_f, C_f = I: per channel 2 l_i Delta."""
    for delta, loop in zip(reference_study.deltas, reference_study.loops):
        bound = spike_error_bound(loop.lower(), loop.encoder)
        np.testing.assert_allclose(bound, 2 * delta * np.arange(1, 5), rtol=1e-8)
        assert np.linalg.norm(bound) == pytest.approx(2 * delta * math.sqrt(30), rel=1e-8)


def test_spike_error_bound_scales_linearly_with_delta(make_loop):
    a = spike_error_bound(_scalar_loop(make_loop, 2.0, 0.01).lower(), _scalar_loop(make_loop, 2.0, 0.01).encoder)
    b = spike_error_bound(_scalar_loop(make_loop, 2.0, 0.1).lower(), _scalar_loop(make_loop, 2.0, 0.1).encoder)
    np.testing.assert_allclose(b, 10 * a, rtol=1e-12)


def test_spike_error_bound_covers_a_simulated_spike_train(make_loop):
    """Encode y(t) = sin(3 t) with Delta = 0.05 exactly (fine grid), decode, and compare
    sup |C_f x_fe| with the bound: x_fe' = A_f x_fe + B_f (y - y_s)."""
    l, delta = 5.0, 0.05
    loop = _scalar_loop(make_loop, l, delta)
    bound = spike_error_bound(loop.lower(), loop.encoder)[0]
    dt = 1e-4
    t = np.arange(0, 10, dt)
    y = np.sin(3 * t)
    xi = np.zeros(2)
    x_fe, worst = 0.0, 0.0
    decay = math.exp(-l * dt)
    for yk in y:
        # exact flow of x_fe' = -l x_fe + l y over dt (y held), then the spike jumps
        x_fe = x_fe * decay + (1 - decay) * yk
        xi += dt * np.array([max(yk, 0.0), max(-yk, 0.0)])
        if xi[0] >= delta:
            xi[0] -= delta
            x_fe -= l * delta
        if xi[1] >= delta:
            xi[1] -= delta
            x_fe += l * delta
        worst = max(worst, abs(x_fe))
    assert worst <= bound
    assert worst >= 0.5 * bound  # and the bound is not wildly conservative here


def test_tight_spike_error_bound_asymmetric_box(make_loop):
    l, delta = 3.0, 0.01
    loop = _scalar_loop(make_loop, l, delta)
    from spikecert.model import Encoder

    enc = Encoder(thresholds=loop.encoder.thresholds, initial_potential=np.array([[delta, 0.0]]))
    lo, hi = enc.error_box()
    np.testing.assert_allclose([lo[0], hi[0]], [-2 * delta, 0.0], atol=1e-18)
    np.testing.assert_allclose(spike_error_bound(loop.lower(), enc), [2 * l * delta], rtol=1e-8)


# --------------------------------------------------------------------------- seed constants


@pytest.mark.parametrize("l", [1.0, 3.0])
def test_seed_constants_scalar_decoder(make_loop, l):
    """gamma_z = |b_f| + int |a_f e^{a_f s} b_f| = 2 l; c_z = |b_f| (1 + 1) = 2 l (normal A_f);
    |alpha| = sqrt(2) Delta; x_fe bound (2 gamma_z + c_z)|alpha| = 6 sqrt(2) l Delta;
    gamma_s = 2 (c_z + 2 gamma_z) = 12 l."""
    delta = 0.01
    loop = _scalar_loop(make_loop, l, delta)
    seed = seed_constants(loop.lower(), loop.encoder)
    # the integral is an upper bound by quadrature; allow its documented looseness, never below
    assert 2 * l <= seed["gamma_z"] <= 2 * l * (1 + 1e-3)
    assert 2 * l <= seed["c_z"] <= 2 * l * (1 + 1e-9)
    assert seed["alpha_norm"] == pytest.approx(math.sqrt(2) * delta, rel=1e-15)
    assert 6 * math.sqrt(2) * l * delta <= seed["x_fe_bound"] <= 6 * math.sqrt(2) * l * delta * (1 + 1e-3)
    assert 12 * l <= seed["gamma_s"] <= 12 * l * (1 + 1e-3)
    tight = spike_error_bound(loop.lower(), loop.encoder)[0]
    assert seed["y_hat_e_bound"] >= tight  # the seed bound is the looser one


# --------------------------------------------------------------------------- kernels


def test_l1_parts_sign_change_closed_form():
    """K(s) = e^{-s} - 2 e^{-2s}: negative on [0, ln 2), positive after; both parts = 1/4."""
    pos, neg = l1_parts(np.diag([-1.0, -2.0]), np.ones((2, 1)), np.array([[1.0, -2.0]]))
    assert pos.shape == neg.shape == (1, 1)
    assert 0.25 <= pos[0, 0] <= 0.25 * (1 + 1e-8)
    assert 0.25 <= neg[0, 0] <= 0.25 * (1 + 1e-8)


@pytest.mark.parametrize("w", [1.0, 20.0])
def test_l1_parts_damped_oscillation_closed_form(w):
    """K(s) = e^{-s} sin(w s): positive on (2k pi/w, (2k+1) pi/w).  With q = e^{-pi/w} and
    I0 = int_0^{pi/w} e^{-s} sin(w s) ds = w (1 + q) / (1 + w^2): pos = I0 / (1 - q^2),
    neg = q I0 / (1 - q^2)."""
    A = np.array([[-1.0, w], [-w, -1.0]])
    pos, neg = l1_parts(A, np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]]))
    q = math.exp(-math.pi / w)
    i0 = w * (1 + q) / (1 + w * w)
    assert i0 / (1 - q * q) <= pos[0, 0] <= i0 / (1 - q * q) * (1 + 1e-8)
    assert q * i0 / (1 - q * q) <= neg[0, 0] <= q * i0 / (1 - q * q) * (1 + 1e-8)
    # the signed integral is int e^{-s} sin(ws) = w / (1 + w^2)
    assert pos[0, 0] - neg[0, 0] == pytest.approx(w / (1 + w * w), rel=1e-8)


def test_l1_parts_matrix_shape_and_single_signed_entries():
    l = np.array([1.0, 2.0, 4.0])
    A = -np.diag(l)
    pos, neg = l1_parts(A, np.diag(l), -A)  # K_ii(s) = l_i^2 e^{-l_i s} >= 0: integral l_i
    np.testing.assert_allclose(np.diag(pos), l, rtol=1e-8)
    np.testing.assert_allclose(neg, 0, atol=1e-9)  # only the (sound) tail/error terms
    np.testing.assert_allclose(pos - np.diag(np.diag(pos)), 0, atol=1e-9)
    np.testing.assert_allclose(peak_bound(A, np.diag(l), -A), pos + neg, rtol=1e-12)


def test_l1_parts_zero_kernel_shortcut():
    pos, neg = l1_parts(-np.eye(2), np.zeros((2, 1)), np.ones((3, 2)))
    assert pos.shape == (3, 1) and not pos.any() and not neg.any()


def test_l1_parts_structurally_zero_entry_is_fast(time_limit):
    """An entry that vanishes identically (R_i exp(As) B_j = 0 with R_i, B_j nonzero) must not
    send the sign-change bisection into all 2^depth subintervals (this hung certify once)."""
    A = np.diag([-1.0, -2.0])
    B = np.array([[1.0, 0.0], [0.0, 1.0]])
    C = np.array([[0.0, 1.0]])  # K = (0, e^{-2s}): the first entry vanishes identically
    with time_limit(20):
        pos, neg = l1_parts(A, B, C)
    np.testing.assert_allclose(pos, [[0.0, 0.5]], rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(neg, 0, atol=1e-9)


def test_l1_spectral_closed_form():
    # ||exp(A s)|| = e^{-s} for A = -diag(1, 2): integral 1; scalar 3 * 2 * e^{-3s}: integral 2.
    v = l1_spectral(-np.diag([1.0, 2.0]), np.eye(2), np.eye(2))
    assert 1.0 <= v <= 1.0 + 1e-3
    v = l1_spectral(np.array([[-3.0]]), np.array([[2.0]]), np.array([[-3.0]]))
    assert 2.0 <= v <= 2.0 * (1 + 1e-3)


def test_exp_bound_normal_and_non_normal():
    eb = exp_bound(-np.diag([1.0, 3.0]))
    assert eb.kappa == pytest.approx(1.0, abs=1e-9) and eb.sigma == pytest.approx(1.0, rel=1e-9)
    A = np.array([[-1.0, 10.0], [0.0, -1.0]])
    eb = exp_bound(A)
    assert 0 < eb.sigma < 1.0
    for t in np.linspace(0, 30, 61):
        assert np.linalg.norm(expm(A * t), 2) <= eb.kappa * math.exp(-eb.sigma * t) * (1 + 1e-12)
    with pytest.raises(NumericalError, match="Hurwitz"):
        exp_bound(np.array([[0.0]]))


# --------------------------------------------------------------------------- signals


def _sinusoid(a, w, ph) -> list[ChannelSignal]:
    return [ChannelSignal(sinusoids=((a, w, ph),), sup=a, source="sinusoids")]


@pytest.mark.parametrize("w", [0.5, 3.0, 40.0])
def test_response_bounds_first_order_amplitude(w):
    """x' = -x + a cos(w t + ph): steady-state amplitude a |G(jw)| = a / sqrt(1 + w^2)."""
    a, ph = 0.3, 0.4
    lim, all_t = response_bounds(-np.eye(1), np.eye(1), np.eye(1), _sinusoid(a, w, ph))
    amp = a / math.sqrt(1 + w * w)
    assert amp <= lim[0] <= amp * (1 + 1e-10)
    # sup over all t: the exact response from x(0) = 0 is x_ss(t) - e^{-t} x_ss(0)
    t = np.linspace(0, 20, 200_001)
    G = 1 / (1j * w + 1)
    x = np.real(a * np.exp(1j * ph) * G * (np.exp(1j * w * t) - np.exp(-t)))
    assert np.max(np.abs(x)) <= all_t[0]
    # never worse than the peak-to-peak gain (int e^{-s} = 1, rounded up by the sum's allowance)
    assert all_t[0] <= a * (1 + DEFAULT_TOLERANCES.inflate_accumulated)


def test_response_bounds_resonance_against_frequency_response():
    """x'' + 0.4 x' + 4 x = u: |G(2j)| = 1 / 0.8; the peak-to-peak gain is larger."""
    A = np.array([[0.0, 1.0], [-4.0, -0.4]])
    B, C = np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]])
    a = 0.2
    lim, all_t = response_bounds(A, B, C, _sinusoid(a, 2.0, 0.0))
    assert a / 0.8 <= lim[0] <= a / 0.8 * (1 + 1e-10)
    p2p = peak_bound(A, B, C)[0, 0] * a
    assert lim[0] < p2p
    assert all_t[0] <= p2p * (1 + 1e-12)
    # simulate exactly (zero-order hold is exact for the cos input only in the limit; use fine steps)
    dt = 1e-3
    E = expm(A * dt)
    G = np.linalg.solve(A, (E - np.eye(2)) @ B)  # ZOH input matrix
    x, worst = np.zeros((2, 1)), 0.0
    for k in range(60_000):
        u = a * math.cos(2.0 * (k + 0.5) * dt)
        x = E @ x + G * u
        worst = max(worst, abs((C @ x).item()))
    assert worst <= all_t[0]
    assert worst >= 0.95 * lim[0]


def test_response_bounds_constant_and_bounded_channels():
    A, B, C = -2 * np.eye(1), np.eye(1), np.eye(1)
    const = [ChannelSignal(sinusoids=((0.6, 0.0, 0.0),), sup=0.6, source="sinusoids")]
    lim, _ = response_bounds(A, B, C, const)
    assert lim[0] == pytest.approx(0.3, rel=1e-10)  # DC gain 1/2
    bounded = [ChannelSignal(sinusoids=None, sup=0.6, source="declared")]
    lim, all_t = response_bounds(A, B, C, bounded)
    assert lim[0] == pytest.approx(0.3, rel=1e-8) and all_t[0] == pytest.approx(0.3, rel=1e-8)
    zero = [ChannelSignal(sinusoids=(), sup=0.0, source="zero")]
    assert not any(response_bounds(A, B, C, zero)[0])


def test_analyse_signal_sinusoids_and_declared_bounds():
    e = parse_expr("0.2*sin(2*pi*20*t) + 0.5*cos(2*pi*500*t)", names={"t"})
    (ch,) = analyse_signal(Signal(expressions=(e,), bounds=(None,)), "noise")
    assert ch.sup == pytest.approx(0.7, rel=1e-12) and len(ch.sinusoids) == 2 and not ch.note
    (ch,) = analyse_signal(Signal(expressions=(e,), bounds=(1.0,)), "noise")
    assert ch.sup == pytest.approx(0.7, rel=1e-12) and not ch.note
    (ch,) = analyse_signal(Signal(expressions=(e,), bounds=(0.3,)), "noise")
    assert ch.sup == pytest.approx(0.7, rel=1e-12)  # the refuted declaration is not used
    assert "refuted" in ch.note
    (ch,) = analyse_signal(Signal(expressions=(None,), bounds=(0.25,)), "noise")
    assert ch.sup == 0.25 and ch.sinusoids is None and ch.source == "declared"


def test_the_bound_routes_are_one_table_each_saying_why_it_refuses():
    """ROUTES lists the routes bound_case runs (issue 25): the E-box route for every loop,
    the LMI route for nonlinear loops only, refusing an LTI loop with its reason."""
    from types import SimpleNamespace

    from spikecert.certify.routes import ROUTES, ebox_route, lmi_route

    assert list(ROUTES) == ["ebox", "lmi"]
    assert (ROUTES["ebox"].run, ROUTES["lmi"].run) == (ebox_route, lmi_route)
    lti, nonlinear = SimpleNamespace(lti=True), SimpleNamespace(lti=False, low=SimpleNamespace(spiking=()))
    assert ROUTES["ebox"].refuses(lti) is None and ROUTES["ebox"].refuses(nonlinear) is None
    assert ROUTES["lmi"].refuses(lti) == "the loop is LTI: the exact E-box route applies"
    assert ROUTES["lmi"].refuses(nonlinear) is None
    assert all(r.needs for r in ROUTES.values())
