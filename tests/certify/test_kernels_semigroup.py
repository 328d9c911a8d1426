"""The semigroup bound on strongly non-normal loops (issue 24, defect 7a; THEORY 4.3).

With a logarithmic norm mu_2(A) far above the decay rates, the step of the semigroup
grid is capped (at most tol.semigroup_max_points points), and the growth factor
exp(mu_2 h) of one interval lost up to 33 orders of magnitude (the high-gain observer
loop: exp(78)).  The interval is now covered by sub-steps and a gridded bound on
sup_{s <= h'} ||exp(A s)|| (kernels.local_growth).  Every bound is compared with a
closed form (Jordan blocks) or a fine evaluation of ||C exp(A t)||.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

from spikecert.certify.kernels import local_growth, semigroup_bounds
from spikecert.certify.routes import lti_envelope_family
from spikecert.linalg import spectral_abscissa
from spikecert.spec import load_spec
from spikecert.tolerances import DEFAULT_TOLERANCES as TOL

HIGH_GAIN = Path(__file__).parent / "specs" / "high_gain_observer.toml"
#: expm has its own rounding (~1e-15 relative to the peak): a bound may not be below the
#: exact norm by more than this.
EXPM_REL = 1e-10


def _norms_on_grid(A: np.ndarray, C: np.ndarray, pieces: list[tuple[float, int]]) -> tuple[np.ndarray, np.ndarray]:
    """||C exp(A t)|| on uniform pieces [previous end, end] of n steps each, by powers of
    one expm per piece (an expm per point of a matrix of norm 1e3 is slow)."""
    ts, out, X, t0 = [0.0], [float(np.linalg.norm(C, 2))], np.eye(A.shape[0]), 0.0
    for end, steps in pieces:
        dt = (end - t0) / steps
        E = expm(A * dt)
        for k in range(1, steps + 1):
            X = X @ E
            ts.append(t0 + k * dt)
            out.append(float(np.linalg.norm(C @ X, 2)))
        t0 = end
    return np.array(ts), np.array(out)


def _jordan(a: float, m: float) -> np.ndarray:
    return np.array([[-a, m], [0.0, -a]])


def _jordan_norm(t: np.ndarray, a: float, m: float) -> np.ndarray:
    """||exp(At)|| for A = [[-a, m], [0, -a]]: exp(-a t) (|m t| + sqrt(m^2 t^2 + 4)) / 2."""
    x = m * t
    return np.exp(-a * t) * (np.abs(x) + np.sqrt(x * x + 4)) / 2


@pytest.mark.parametrize("width", [1e-4, 1e-3, 1e-2])
def test_local_growth_of_a_jordan_block_is_above_the_truth_and_tight(width):
    """sup_{s <= w} ||exp(As)|| of [[-1, 1e4], [0, -1]] in closed form (it increases on
    [0, w] for these w): mu_2 = 5e3 - 1, so exp(mu_2 w) is 1.6, 1.5e2 and 1e21 times it."""
    a, m = 1.0, 1e4
    truth = float(np.max(_jordan_norm(np.linspace(0.0, width, 20001), a, m)))
    got = local_growth(_jordan(a, m), width)
    assert got >= truth
    assert got <= 1.06 * truth  # one grid step of the logarithmic norm: exp(0.05)


def test_local_growth_is_the_log_norm_bound_where_that_is_tight():
    A = _jordan(1.0, 10.0)  # mu_2 = 4: mu w = 0.004 <= 0.05
    mu = float(np.linalg.eigvalsh((A + A.T) / 2)[-1])
    assert local_growth(A, 1e-3) == math.exp(mu * 1e-3)
    assert local_growth(-np.diag([1.0, 2.0]), 5.0) == 1.0  # mu_2 < 0: ||exp(As)|| <= 1


def test_local_growth_takes_no_log_norm_from_its_caller():
    """fix24.2: local_growth trusted a caller's ``mu``, unchecked and outside its memo key:
    mu = 0 made it return 1.0 for [[-1, 1e4], [0, -1]] on [0, 1e-3] (truth 10.09), and
    inside kernels.reuse() a wrong value (mu = 100: 1.105) was returned again to every later caller."""
    from spikecert.certify.kernels import reuse

    A, width = _jordan(1.0, 1e4), 1e-3
    truth = float(np.max(_jordan_norm(np.linspace(0.0, width, 20001), 1.0, 1e4)))
    with pytest.raises(TypeError):
        local_growth(A, width, mu=0.0)  # type: ignore[call-arg]
    with reuse():
        assert local_growth(A, width) >= truth
        assert local_growth(A, width) == local_growth(A.copy(), width) >= truth


def test_semigroup_bound_of_a_stiff_jordan_block_keeps_the_true_peak():
    """[[-1, 1e4], [0, -1]]: sup_t ||exp(At)|| = 3679 (at t ~ 1), and for each rate sigma
    the least constant is sup_t ||exp(At)|| exp(sigma t).  The grid step is capped
    (mu_2 h = 10): the bound used to carry exp(10) = 2.2e4 on top of it."""
    a, m = 1.0, 1e4
    A = _jordan(a, m)
    rates = [0.25, 0.5, 0.75]
    cands = semigroup_bounds(A, rates=rates)
    t = np.concatenate([np.linspace(0.0, 3.0, 30001), np.linspace(3.0, 200.0, 20001)])
    exact = _jordan_norm(t, a, m)
    peak = float(np.max(exact))
    assert min(c for c, _ in cands) <= 3.0 * peak
    for c, sigma in cands:
        assert np.all(c * np.exp(-sigma * t) >= exact * (1 - EXPM_REL)), (c, sigma)
    by_rate = [(c, sigma) for c, sigma in cands if sigma in rates]
    assert len(by_rate) >= 2  # 0.75 may need a tau beyond the grid
    for c, sigma in by_rate:
        least = float(np.max(exact * np.exp(sigma * t)))
        assert least <= c <= 3.0 * least, (c, sigma, least)


def test_semigroup_bound_of_a_diagonal_matrix_is_exact():
    """||exp(At)|| = exp(-t) for A = -diag(1, 2, 3): sup_t ||exp(At)|| exp(0.5 t) = 1, and the
    rate candidate loses only exp(sigma h) of its grid (h = 40 / 1000)."""
    A = -np.diag([1.0, 2.0, 3.0])
    cands = semigroup_bounds(A, rates=[0.5])
    assert all(c >= 1.0 for c, _ in cands)
    assert cands[-1][1] == 0.5 and cands[-1][0] <= math.exp(0.5 * 0.04) * (1 + 1e-6)


@pytest.mark.parametrize("seed", range(4))
def test_semigroup_bound_of_random_stiff_non_normal_matrices_is_sound(seed):
    """A = V (D + N) V^-1 with a large strictly upper triangular N: the step is capped,
    and every candidate stays above ||C exp(At)|| on a fine grid of the transient."""
    rng = np.random.default_rng([20261224, seed])
    n = int(rng.integers(3, 6))
    D = np.diag(-rng.uniform(0.5, 5.0, size=n))
    N = np.triu(rng.normal(scale=3e3, size=(n, n)), 1)
    V = np.eye(n) + rng.normal(scale=0.3, size=(n, n))
    A = V @ (D + N) @ np.linalg.inv(V)
    C = rng.normal(size=(int(rng.integers(1, n)), n))
    alpha = -spectral_abscissa(A)
    mu = float(np.linalg.eigvalsh((A + A.T) / 2)[-1])
    assert mu * (2e-3 / alpha) > TOL.semigroup_step_lognorm  # the capped regime
    cands = semigroup_bounds(A, C, alpha=alpha, rates=[0.3 * alpha, 0.7 * alpha])
    t, exact = _norms_on_grid(A, C, [(1.0 / alpha, 1000), (30.0 / alpha, 300)])
    cs = np.array(cands)
    assert not np.any(cs[:, :1] * np.exp(-cs[:, 1:] * t[None, :]) < exact[None, :] * (1 - EXPM_REL))
    assert cs[:, 0].min() <= 30.0 * exact.max()


def test_high_gain_observer_envelope_drops_by_thirty_orders():
    """The loop of issue 24 (defect 7): sup_t ||C_xp exp(At)|| = 4.29e5 on a fine grid;
    the envelope family's constants were 2.4e39 (exp(78) per grid interval).  Now every
    term is above the exact norm and the smallest c within 20 times the peak."""
    blk = load_spec(HIGH_GAIN).loops[0].lower().linear_blocks()
    A, C = blk["A"], blk["C_xp"]
    (c0, s0), further = lti_envelope_family(A, C, 9.0, TOL)
    terms = [(c0, s0), *further]
    t = np.concatenate([np.linspace(0.0, 1.0, 4001), np.linspace(1.0, 40.0, 400)])
    w, V = np.linalg.eig(A)
    CV, Vi = C @ V, np.linalg.inv(V)  # the modal form: expm(A t) itself loses digits on this loop
    exact = np.array([np.linalg.norm((CV * np.exp(w * s)) @ Vi, 2) for s in t])
    peak = float(exact.max())
    assert 4.2e5 < peak < 4.4e5
    for c, sigma in terms:
        assert np.all(c * np.exp(-sigma * t) >= exact * (1 - 1e-6)), (c, sigma)
    assert min(c for c, _ in terms) <= 20 * peak
