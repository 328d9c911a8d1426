"""The checker's arithmetic (spikecert.verify.rigorous): enclosures contain the exact
results (compared with exact rational arithmetic), and the positive-definiteness test
proves what is true with room and refuses what lies within rounding of the boundary."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from scipy.linalg import hilbert

from spikecert.verify.rigorous import (
    U,
    exact,
    frobenius_up,
    gamma,
    is_negative_definite,
    is_positive_definite,
    power_of_two,
)


def _exact_product(A: np.ndarray, B: np.ndarray) -> list[list[Fraction]]:
    return [[sum((Fraction(A[i, k]) * Fraction(B[k, j]) for k in range(A.shape[1])), Fraction(0))
             for j in range(B.shape[1])] for i in range(A.shape[0])]


def _contains(enc, exact_rows) -> bool:
    return all(abs(Fraction(enc.mid[i, j]) - v) <= Fraction(enc.rad[i, j])
               for i, row in enumerate(exact_rows) for j, v in enumerate(row))


@pytest.mark.parametrize("seed", range(4))
def test_a_product_and_a_sum_of_products_enclose_the_exact_results(seed):
    rng = np.random.default_rng(seed)
    A, B, C = (rng.standard_normal((6, 6)) * 10.0 ** rng.integers(-3, 4, (6, 6)) for _ in range(3))
    AB = exact(A) @ exact(B)
    assert _contains(AB, _exact_product(A, B))
    assert np.all(AB.rad > 0) and np.all(AB.rad <= 1e-12 * (np.abs(A) @ np.abs(B)))  # tight, not vacuous
    ABC = AB @ exact(C)  # a product with a radius: the exact (AB) C lies in it
    ab = _exact_product(A, B)
    abc = [[sum((ab[i][k] * Fraction(C[k, j]) for k in range(6)), Fraction(0)) for j in range(6)] for i in range(6)]
    assert _contains(ABC, abc)
    S = (AB + exact(C).scale(0.1)).symmetric()
    s_exact = [[(ab[i][j] + ab[j][i]) / 2 + Fraction(0.1) * (Fraction(C[i, j]) + Fraction(C[j, i])) / 2
                for j in range(6)] for i in range(6)]
    assert _contains(S, s_exact)


def test_frobenius_up_bounds_the_exact_norm_and_gamma_the_rounding():
    R = np.array([[1e-3, 2.0], [3.0, 1e-300]])
    exact_sq = sum(Fraction(x) ** 2 for x in R.ravel())
    assert Fraction(frobenius_up(R)) ** 2 >= exact_sq
    assert frobenius_up(R) <= np.sqrt(13.000001) * (1 + 1e-14)  # a few roundings up, no more
    assert gamma(1) > U and gamma(10) > 10 * U
    with pytest.raises(ValueError, match="gamma_"):
        gamma(2 ** 52)


def test_positive_definiteness_is_proven_with_room_and_refused_within_rounding():
    assert is_positive_definite(np.eye(3)) and not is_positive_definite(-np.eye(3))
    assert is_positive_definite(hilbert(10))  # lambda_min 1.1e-13: provable
    assert not is_positive_definite(hilbert(13))  # lambda_min 4e-19, far below the rounding of its Cholesky
    assert not is_positive_definite(np.ones((3, 3)))  # exactly singular
    assert not is_positive_definite(np.array([[1.0, 2.0], [0.0, 1.0]]))  # not symmetric
    assert not is_positive_definite(np.array([[np.inf, 0.0], [0.0, 1.0]]))


def test_floating_point_eigenvalues_pass_where_the_rigorous_test_refuses():
    """The soundness test of issue 29: matrices whose largest eigenvalue is -1e-18,
    within rounding of zero: eigvalsh calls some of them negative definite (and others
    not: it cannot tell), the rigorous test refuses every one; at -1e-6 it proves all."""
    rng = np.random.default_rng(0)
    float_pass = 0
    for _ in range(30):
        Q, _ = np.linalg.qr(rng.standard_normal((16, 16)))
        near = Q @ np.diag(np.r_[-np.ones(15), -1e-18]) @ Q.T
        clear = Q @ np.diag(np.r_[-np.ones(15), -1e-6]) @ Q.T
        float_pass += bool(np.linalg.eigvalsh((near + near.T) / 2)[-1] < 0)
        assert not is_negative_definite(exact(near))
        assert is_negative_definite(exact(clear))
    assert float_pass > 0


def test_an_enclosure_radius_counts_against_definiteness():
    M = exact(-np.eye(2))
    assert is_negative_definite(M)
    wide = type(M)(M.mid, np.full((2, 2), 0.6))  # a member: [[-1, 0.6], [0.6, -1]] + [[0.6, ...]] can reach 0
    assert not is_negative_definite(wide)


def test_power_of_two_scalings():
    assert power_of_two(np.array([1.0, 0.5, 2.0 ** 40, 2.0 ** -30]))
    assert not power_of_two(np.array([1.0, 3.0])) and not power_of_two(np.array([0.0])) \
        and not power_of_two(np.array([-2.0]))
