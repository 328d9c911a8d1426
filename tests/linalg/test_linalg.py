"""spikecert/linalg.py: the spectral abscissa, the PBH rank test and the augmented pair of
THEORY section 3 (check 6), on small matrices whose answers are known by hand."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from spikecert.linalg import PBHMode, augmented_pair, pbh_modes, spectral_abscissa
from spikecert.tolerances import DEFAULT_TOLERANCES, Tolerances

RANK_REL = DEFAULT_TOLERANCES.rank_rel

# --------------------------------------------------------------------------- spectral_abscissa


@pytest.mark.parametrize(("A", "expected"), [
    ([[-3.0]], -3.0),
    ([[-1.0, 5.0], [0.0, -2.0]], -1.0),  # triangular: the diagonal
    ([[0.0, 1.0], [-1.0, 0.0]], 0.0),  # rotation: +-i
    ([[-0.5, 2.0], [-2.0, -0.5]], -0.5),  # -0.5 +- 2i
    ([[1.0, 0.0, 0.0], [0.0, -4.0, 0.0], [0.0, 0.0, 2.5]], 2.5),
    ([[0.0, 1.0], [-2.0, -3.0]], -1.0),  # s^2 + 3 s + 2: -1, -2
])
def test_spectral_abscissa_by_hand(A, expected):
    assert spectral_abscissa(np.array(A)) == pytest.approx(expected, abs=1e-14)


def test_spectral_abscissa_of_an_empty_matrix_is_minus_infinity():
    assert spectral_abscissa(np.zeros((0, 0))) == -math.inf


def test_spectral_abscissa_is_a_python_float():
    value = spectral_abscissa(np.array([[-2.0]]))
    assert type(value) is float


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_spectral_abscissa_refuses_non_finite_entries(bad):
    """No number is made up for a matrix with a NaN or an infinity (numpy refuses the eigenproblem)."""
    with pytest.raises(np.linalg.LinAlgError, match="infs or NaNs"):
        spectral_abscissa(np.array([[-1.0, bad], [0.0, -2.0]]))


def test_spectral_abscissa_refuses_a_non_square_matrix():
    with pytest.raises(np.linalg.LinAlgError, match="square"):
        spectral_abscissa(np.ones((2, 3)))


# --------------------------------------------------------------------------- pbh_modes


def test_pbh_controllable_and_uncontrollable_modes_by_hand():
    """A = diag(1, 2), B = (1, 0)': [A - I, B] = [[0, 0, 1], [0, 1, 0]] has singular values 1, 1;
    [A - 2I, B] = [[-1, 0, 1], [0, 0, 0]] is rank 1 (sigma_min 0). ||[A, B]|| = 2."""
    modes = pbh_modes(np.diag([1.0, 2.0]), np.array([[1.0], [0.0]]))
    assert [m.eigenvalue for m in modes] == [1.0, 2.0]
    assert modes[0].sigma_min == pytest.approx(1.0, rel=1e-14)
    assert modes[1].sigma_min == pytest.approx(0.0, abs=1e-15)
    assert [m.deficient for m in modes] == [False, True]
    assert all(m.threshold == pytest.approx(2.0 * RANK_REL, rel=1e-14) for m in modes)


def test_pbh_dual_tests_observability():
    """C = (1, 0): [A - 2I; C] = [[-1, 0], [0, 0], [1, 0]] has a zero column (x_2 unobservable)."""
    modes = pbh_modes(np.diag([1.0, 2.0]), np.array([[1.0, 0.0]]), dual=True)
    assert [m.deficient for m in modes] == [False, True]
    assert modes[0].sigma_min == pytest.approx(1.0, rel=1e-14)  # [[0, 0], [0, 1], [1, 0]]: 1, 1


def test_pbh_only_unstable_skips_stable_modes():
    A, B = np.diag([-1.0, 2.0]), np.array([[1.0], [0.0]])
    assert [m.eigenvalue for m in pbh_modes(A, B)] == [2.0]
    assert [m.eigenvalue for m in pbh_modes(A, B, only_unstable=False)] == [-1.0, 2.0]


def test_pbh_marginal_modes_count_as_unstable():
    """Re = 0 is in the closed right half-plane (stabilizability asks for it)."""
    modes = pbh_modes(np.diag([0.0, -1.0]), np.array([[0.0], [1.0]]))
    assert len(modes) == 1 and modes[0].eigenvalue == 0.0 and modes[0].deficient


def test_pbh_tests_a_conjugate_pair_once_by_hand():
    """A = [[0, 1], [-1, 0]], B = (0, 1)': at lambda = i, P = [[-i, 1, 0], [-1, -i, 1]] and
    P P^H = [[2, 2i], [-2i, 3]] has eigenvalues (5 -+ sqrt 17) / 2."""
    modes = pbh_modes(np.array([[0.0, 1.0], [-1.0, 0.0]]), np.array([[0.0], [1.0]]))
    assert len(modes) == 1
    assert modes[0].eigenvalue == pytest.approx(1j, abs=1e-14)
    assert modes[0].sigma_min == pytest.approx(math.sqrt((5 - math.sqrt(17)) / 2), rel=1e-12)
    assert not modes[0].deficient


def test_pbh_repeated_eigenvalue_is_tested_once():
    """A = I with one input: lambda = 1 twice, [A - I, B] = [[0, 0, 1], [0, 0, 0]] is rank 1."""
    modes = pbh_modes(np.eye(2), np.array([[1.0], [0.0]]))
    assert len(modes) == 1 and modes[0].deficient
    assert modes[0].threshold == pytest.approx(math.sqrt(2.0) * RANK_REL, rel=1e-14)  # ||[I, B]|| = sqrt 2


def test_pbh_jordan_block_with_input_at_its_end_is_controllable():
    modes = pbh_modes(np.array([[1.0, 1.0], [0.0, 1.0]]), np.array([[0.0], [1.0]]))
    assert len(modes) == 1 and modes[0].sigma_min == pytest.approx(1.0, rel=1e-12)


def test_pbh_agrees_with_the_kalman_rank_test():
    """A = T diag(d) T^-1 and B = T (b_1, b_2, 0)': the mode d_3 is exactly the uncontrollable one
    (Kalman rank 2); with a generic B every mode is controllable (rank 3)."""
    rng = np.random.default_rng(11)
    for _ in range(10):
        T = rng.normal(size=(3, 3)) + 3 * np.eye(3)
        d = np.array([-1.0, 0.5, 2.0])
        A = T @ np.diag(d) @ np.linalg.inv(T)
        B_bad = T @ np.array([[rng.normal()], [rng.normal()], [0.0]])
        B_good = rng.normal(size=(3, 1))
        bad = [m for m in pbh_modes(A, B_bad, only_unstable=False) if m.deficient]
        assert len(bad) == 1 and bad[0].eigenvalue.real == pytest.approx(2.0, rel=1e-9)
        assert np.linalg.matrix_rank(control.ctrb(A, B_bad)) == 2
        assert not any(m.deficient for m in pbh_modes(A, B_good, only_unstable=False))
        assert np.linalg.matrix_rank(control.ctrb(A, B_good)) == 3


def test_pbh_threshold_follows_the_tolerance():
    A, B = np.diag([1.0, 2.0]), np.array([[1.0], [1e-6]])  # at lambda = 2 sigma_min is about 1e-6
    loose = Tolerances(rank_rel=1e-3)
    assert not pbh_modes(A, B)[1].deficient
    assert pbh_modes(A, B, tol=loose)[1].deficient
    assert pbh_modes(A, B, tol=loose)[1].threshold == pytest.approx(2.0e-3, rel=1e-6)


def test_pbh_of_an_empty_system_is_empty():
    assert pbh_modes(np.zeros((0, 0)), np.zeros((0, 1))) == []


def test_pbh_refuses_non_finite_entries():
    with pytest.raises(np.linalg.LinAlgError, match="infs or NaNs"):
        pbh_modes(np.array([[math.nan]]), np.array([[1.0]]))


def test_pbh_mode_deficient_is_sigma_below_or_at_threshold():
    assert PBHMode(eigenvalue=1.0, sigma_min=1e-9, threshold=1e-9).deficient
    assert not PBHMode(eigenvalue=1.0, sigma_min=1.1e-9, threshold=1e-9).deficient


# --------------------------------------------------------------------------- augmented_pair


def test_augmented_pair_is_theorys_formula_by_hand():
    """A_cont = [[A_p, 0], [B_f C_p, A_f]], B_cont = [B_p; 0], C_cont = [0, C_f] (THEORY 3, check 6)
    with A_p = [[1, 2], [3, 4]], B_p = (5, 6)', C_p = (7, 8), A_f = -9, B_f = 10, C_f = 11."""
    A, B, C = augmented_pair(np.array([[1.0, 2.0], [3.0, 4.0]]), np.array([[5.0], [6.0]]), np.array([[7.0, 8.0]]),
                             np.array([[-9.0]]), np.array([[10.0]]), np.array([[11.0]]))
    np.testing.assert_array_equal(A, [[1.0, 2.0, 0.0], [3.0, 4.0, 0.0], [70.0, 80.0, -9.0]])
    np.testing.assert_array_equal(B, [[5.0], [6.0], [0.0]])
    np.testing.assert_array_equal(C, [[0.0, 0.0, 11.0]])


def test_augmented_pair_rectangular_decoder_by_hand():
    """n_p = 1, n_y = 2, n_f = 3, n_yhat = 2: B_f C_p = [[1, 0], [0, 1], [1, 1]] (1, 2)' = (1, 2, 3)'."""
    A, B, C = augmented_pair(np.array([[-1.0]]), np.array([[2.0, 3.0]]), np.array([[1.0], [2.0]]),
                             -np.eye(3), np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]),
                             np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]))
    np.testing.assert_array_equal(A, [[-1.0, 0.0, 0.0, 0.0], [1.0, -1.0, 0.0, 0.0], [2.0, 0.0, -1.0, 0.0],
                                      [3.0, 0.0, 0.0, -1.0]])
    np.testing.assert_array_equal(B, [[2.0, 3.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    np.testing.assert_array_equal(C, [[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])


def test_augmented_pair_is_the_series_connection_plant_then_decoder():
    """C_cont (sI - A_cont)^-1 B_cont = F(s) P(s), the transfer from u to y_hat."""
    rng = np.random.default_rng(5)
    A_p, B_p, C_p = rng.normal(size=(3, 3)), rng.normal(size=(3, 2)), rng.normal(size=(2, 3))
    A_f, B_f, C_f = -np.diag([1.0, 2.0]), rng.normal(size=(2, 2)), rng.normal(size=(2, 2))
    A, B, C = augmented_pair(A_p, B_p, C_p, A_f, B_f, C_f)
    series = control.series(control.ss(A_p, B_p, C_p, 0), control.ss(A_f, B_f, C_f, 0))
    for s in (0.5j, 1.0 + 1.0j, 3.0):
        got = C @ np.linalg.solve(s * np.eye(5) - A, B)
        np.testing.assert_allclose(got, series(s), rtol=1e-10, atol=1e-12)


def test_augmented_pair_without_decoder_states_is_the_plant():
    A_p, B_p, C_p = np.array([[0.0, 1.0], [2.0, 0.0]]), np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]])
    A, B, C = augmented_pair(A_p, B_p, C_p, np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((0, 0)))
    np.testing.assert_array_equal(A, A_p)
    np.testing.assert_array_equal(B, B_p)
    assert C.shape == (0, 2)


def test_augmented_pair_refuses_mismatched_blocks():
    with pytest.raises(ValueError):
        augmented_pair(np.eye(2), np.ones((2, 1)), np.ones((1, 2)), -np.eye(1), np.ones((1, 3)), np.eye(1))
