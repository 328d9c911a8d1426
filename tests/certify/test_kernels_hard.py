"""Kernels of hard loops (issue 8, defects 6 and 11): strongly non-normal and
near-marginal closed loops.  Every L1 norm is compared with an independent
integration (scipy.integrate.quad on the modal form of the kernel, plus an analytic tail)."""

from __future__ import annotations

import math
from itertools import pairwise
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.linalg import expm

from spikecert.certify import certify, kernels
from spikecert.certify.kernels import exp_bound, l1_parts, l1_spectral
from spikecert.errors import NumericalError, SpikecertError
from spikecert.spec import load_spec

SPECS = Path(__file__).parent / "specs"
NON_NORMAL = SPECS / "nonnormal_observer.toml"

MARGINAL = """
version = 1
name = "near-marginal observer loop (state pole at -{eps})"
[plant]
A = [[0, 1], [0, 0]]
B = [[0], [1]]
C = [[1, 0]]
[encoder]
amplitude_ratio = 1
initial_potential = 0
[decoder]
A = [[-10]]
B = [[10]]
C = [[1]]
[controller]
type = "observer"
state_poles = [-{eps}, -2, -3]
observer_poles = [-4, -5, -6]
[noise]
signals = ["0.01*sin(3*t)"]
[analysis]
thresholds = [0.01]
[simulation]
horizon = 10
window = [9, 10]
grid = [{{ start = -0.1, stop = 0.1, num = 2, endpoint = true }},
        {{ start = -0.1, stop = 0.1, num = 2, endpoint = true }}]
"""


def marginal_spec(tmp_path: Path, eps: float) -> Path:
    path = tmp_path / f"marginal_{eps:g}.toml"
    path.write_text(MARGINAL.format(eps=eps))
    return path


def _blocks(path: Path):
    blk = load_spec(path).loops[0].lower().linear_blocks()
    return blk["A"], blk["B_w"], blk["C_xp"]


def _reference_parts(A, B, R, horizon: float, width: float | None = None):
    """int_0^horizon max(+-K_ij, 0) by quad on K(s) = R V exp(Lambda s) V^-1 B (modal form,
    independent of the library's balanced grid propagation) over geometric sub-intervals,
    (or, with ``width``, geometric up to s = 10 and of that width after, for oscillating
    kernels) and the analytic tail sum_k |c_k| e^{Re(l_k) T} / |Re l_k| beyond the horizon.
    (Evaluating expm(A s) directly is no more accurate: for the non-normal loop its
    rounding gives |int K| ~ 1e-5 relative although int K = -R A^-1 B = 0 exactly.)"""
    w, V = np.linalg.eig(A)
    Vi = np.linalg.inv(V)
    if width is None:
        pts = np.concatenate([[0.0], np.geomspace(1e-4, horizon, 200)])
    else:
        pts = np.concatenate([[0.0], np.geomspace(1e-4, 10.0, 60), np.arange(10.0, horizon, width)[1:], [horizon]])
    pos = np.zeros((R.shape[0], B.shape[1]))
    neg = np.zeros_like(pos)
    tail = np.zeros_like(pos)
    for i in range(R.shape[0]):
        for j in range(B.shape[1]):
            c = (R[i] @ V) * (Vi @ B[:, j])

            def f(s, c=c):
                return float(np.sum(c * np.exp(w * s)).real)
            for a, b in pairwise(pts):
                pos[i, j] += quad(lambda s: max(f(s), 0.0), a, b, limit=100, epsabs=1e-14, epsrel=1e-10)[0]
                neg[i, j] += quad(lambda s: max(-f(s), 0.0), a, b, limit=100, epsabs=1e-14, epsrel=1e-10)[0]
            tail[i, j] = float(np.sum(np.abs(c) * np.exp(w.real * horizon) / -w.real))
    return pos, neg, tail


# --------------------------------------------------------------------------- defect 6


def test_non_normal_observer_loop_certifies():
    """certify used to raise ArithmeticError('no shifted Lyapunov equation verified for
    exp_bound') on this Hurwitz loop (gains ~1e4, eigenvector condition ~1e10)."""
    cert = certify(load_spec(NON_NORMAL))
    assert cert.certified
    assert cert.info["route"] == "LTI (E-box)"
    for b in cert.bounds:
        env = b.envelope
        assert math.isfinite(env.c) and env.sigma > 0 and math.isfinite(env.b)
        assert math.isfinite(b.ultimate_bound_xp)
    spiking = [b for b in cert.bounds if b.delta is not None]
    assert spiking and all(0 < b.ultimate_bound_xp < 1e6 for b in spiking)


@pytest.mark.parametrize("balanced", [False, True])
def test_exp_bound_of_non_normal_loop_is_rigorous(balanced):
    """In the balanced coordinates l1_parts integrates in, no shifted Lyapunov equation
    verifies (cond P ~ 1e16): exp_bound raised ArithmeticError there."""
    A, B, C = _blocks(NON_NORMAL)
    if balanced:
        A = kernels._balanced(A, B, C)[0]
    eb = exp_bound(A)
    assert 0 < eb.sigma < 2.0 and math.isfinite(eb.kappa)
    peak = 0.0
    for t in np.linspace(0.0, 25.0, 1001):
        nrm = np.linalg.norm(expm(A * t), 2)
        peak = max(peak, nrm)
        assert nrm <= eb.kappa * math.exp(-eb.sigma * t)
    assert peak > 1e4  # the transient peak is real: a bound of order 1 would be wrong


def test_l1_parts_of_non_normal_loop_matches_quad():
    A, B, C = _blocks(NON_NORMAL)
    pos, neg = l1_parts(A, B, C @ A)
    rpos, rneg, tail = _reference_parts(A, B, C @ A, 25.0)
    assert np.all(tail < 1e-12 * rpos)
    # int K = C A A^-1 (0 - B) = -C B = 0: the two parts are equal (a check of rounding)
    np.testing.assert_allclose(pos, neg, rtol=1e-12)
    # an upper bound, and tight; the reference's own accuracy is ~1e-7 here (eigenvector
    # condition ~1e10), hence the tolerance of the lower check
    assert np.all(pos >= (rpos + tail) * (1 - 1e-6)) and np.all(neg >= (rneg + tail) * (1 - 1e-6))
    np.testing.assert_allclose(pos, rpos, rtol=1e-6)
    np.testing.assert_allclose(neg, rneg, rtol=1e-6)


def test_exp_bound_failures_are_spikecert_errors(monkeypatch):
    with pytest.raises(NumericalError, match="Hurwitz"):
        exp_bound(np.array([[0.0, 1.0], [0.0, 0.0]]))
    assert issubclass(NumericalError, SpikecertError)
    monkeypatch.setattr(kernels, "_lyapunov_bounds", lambda A, alpha, tol: [])
    monkeypatch.setattr(kernels, "semigroup_bounds", lambda A, **kw: [])
    monkeypatch.setattr(kernels, "_spectral_split", lambda A, tol: None)
    with pytest.raises(NumericalError, match=r"exp_bound: no bound on \|\|exp\(At\)\|\|.*Try"):
        exp_bound(np.array([[-1.0, 100.0], [0.0, -2.0]]))


# --------------------------------------------------------------------------- defect 11


def test_l1_parts_slow_mode_closed_form(time_limit):
    """K(s) = e^{-1e-5 s} - e^{-50 s} >= 0: pos = 1e5 - 1/50, neg = 0.  The integrator used
    to walk 1e9 grid steps and raise ArithmeticError('kernel integral did not converge').
    The head [0, 30 / 50] is integrated whole, the slow tail exactly."""
    A = np.diag([-1e-5, -50.0])
    with time_limit(30):
        pos, neg = l1_parts(A, np.ones((2, 1)), np.array([[1.0, -1.0]]))
    exact = 1e5 - 1 / 50
    assert exact <= pos[0, 0] <= exact * (1 + 1e-9)
    assert 0 <= neg[0, 0] <= 1e-5  # the split's coupling bound (~1e-6 here) and rounding


def test_l1_spectral_slow_mode_closed_form(time_limit):
    with time_limit(30):
        v = l1_spectral(np.diag([-1e-4, -100.0]), np.eye(2), np.eye(2))  # ||exp(As)|| = e^{-1e-4 s}
    assert 1e4 <= v <= (1e4 + 1 / 100) * (1 + 1e-9)  # the modes are integrated apart


@pytest.mark.parametrize("a, w", [(1e-4, 1.0), (1e-6, 100.0)])
def test_l1_parts_lightly_damped_slow_pair_closed_form(time_limit, a, w):
    """K(s) = e^{-a s} sin(w s) with a << w: q = e^{-a pi / w},
    I0 = int_0^{pi/w} e^{-as} sin(ws) ds = w (1 + q) / (a^2 + w^2), pos = I0 / (1 - q^2),
    neg = q I0 / (1 - q^2).  Used to take minutes (a sign change every half period over
    ~40 / a) or to give up; now exact by the lobe series."""
    A = np.array([[-a, w], [-w, -a]])
    with time_limit(10):
        pos, neg = l1_parts(A, np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]]))
    q = math.exp(-a * math.pi / w)
    i0 = w * (1 + q) / (a * a + w * w)
    assert i0 / (1 - q * q) <= pos[0, 0] <= i0 / (1 - q * q) * (1 + 1e-8)
    assert q * i0 / (1 - q * q) <= neg[0, 0] <= q * i0 / (1 - q * q) * (1 + 1e-8)


def test_l1_parts_slow_pair_inside_a_fast_loop(time_limit):
    """A pair at -1e-2 +- 1i next to modes at -2 and -50, in random coordinates: split,
    the pair integrated exactly after the head; matches quad on the modal form."""
    rng = np.random.default_rng(0)
    D = np.zeros((4, 4))
    D[:2, :2] = [[-1e-2, 1.0], [-1.0, -1e-2]]
    D[2, 2], D[3, 3] = -2.0, -50.0
    T = rng.normal(size=(4, 4))
    A = T @ D @ np.linalg.inv(T)
    B, C = rng.normal(size=(4, 1)), rng.normal(size=(1, 4))
    with time_limit(20):
        pos, neg = l1_parts(A, B, C)
    assert np.linalg.norm(A, 2) > 2000 * 1e-2  # the split is exercised
    rpos, rneg, tail = _reference_parts(A, B, C, 2e3, width=2.0)
    assert np.all(tail < 1e-6 * rpos)
    assert np.all(pos >= (rpos + tail) * (1 - 1e-8)) and np.all(neg >= (rneg + tail) * (1 - 1e-8))
    np.testing.assert_allclose(pos, rpos, rtol=1e-6)
    np.testing.assert_allclose(neg, rneg, rtol=1e-6)


def test_stiff_kernel_without_spectral_gap_is_refused(time_limit):
    """Two lightly damped pairs with the same rate 1e-6 (frequencies 100 and 50): no gap to
    split at, too slow to integrate: a NumericalError naming the margin, never a hang or an
    ArithmeticError."""
    A = np.zeros((4, 4))
    A[:2, :2] = [[-1e-6, 100.0], [-100.0, -1e-6]]
    A[2:, 2:] = [[-1e-6, 50.0], [-50.0, -1e-6]]
    T = np.eye(4) + 0.3 * np.ones((4, 4))
    A = T @ A @ np.linalg.inv(T)
    with time_limit(30), pytest.raises(NumericalError, match="decay margin alpha = 1e-06"):
        l1_parts(A, np.ones((4, 1)), np.array([[1.0, 0.0, 0.0, 0.0]]))


@pytest.mark.parametrize("eps", [1e-2, 1e-3, 1e-5])
def test_near_marginal_loop_certifies(tmp_path, time_limit, eps):
    """A closed-loop pole at -eps: at 1e-3 and 1e-5 certify used to crash ('kernel integral
    did not converge'); at 1e-2 it took 17-34 s.  Now a finite bound in seconds."""
    with time_limit(60):
        cert = certify(load_spec(marginal_spec(tmp_path, eps)))
    assert cert.certified
    b = next(x for x in cert.bounds if x.delta is not None)
    # the spike part does not grow as the pole approaches the axis (R = C A cancels 1/eps)
    assert 0.15 < b.ultimate_bound_xp < 0.2
    assert 0 < b.envelope.sigma < eps


def test_l1_parts_near_marginal_matches_quad(tmp_path, time_limit):
    A, B, C = _blocks(marginal_spec(tmp_path, 1e-3))
    with time_limit(30):
        pos, neg = l1_parts(A, B, C @ A)
    rpos, rneg, tail = _reference_parts(A, B, C @ A, 3e4)
    assert np.all(pos >= (rpos + tail) * (1 - 1e-8)) and np.all(neg >= (rneg + tail) * (1 - 1e-8))
    np.testing.assert_allclose(pos, rpos, rtol=5e-3)  # the split costs < 0.5 %
    np.testing.assert_allclose(neg, rneg, rtol=5e-3)


def test_reuse_returns_what_a_new_computation_returns():
    """kernels.reuse(): a bound asked for twice is computed once and is the same numbers;
    the arrays handed out are the caller's own; outside the block nothing is kept."""
    A, B, C = _blocks(NON_NORMAL)
    fresh_eb, fresh = exp_bound(A), l1_parts(A, B, C @ A)
    fresh_sg = kernels.semigroup_bounds(A, C, rates=(0.5,))
    with kernels.reuse():
        first = l1_parts(A, B, C @ A)
        first[0][:] = -1.0  # a caller's update in place must not reach the stored result
        with kernels.reuse():  # nested: the outer block's results
            again = l1_parts(A, B, C @ A)
        assert exp_bound(A) == exp_bound(A) == fresh_eb
        assert kernels.semigroup_bounds(A, C, rates=(0.5,)) == kernels.semigroup_bounds(A, C, rates=(0.5,)) == fresh_sg
    for got, want in zip(again, fresh):
        np.testing.assert_array_equal(got, want)
    assert kernels._MEMO.get() is None
