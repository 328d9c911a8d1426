"""The Lyapunov proofs of spikecert.verify.lyapunov on cases with known answers: each
holds just inside its exact boundary and is refused on and beyond it."""

from __future__ import annotations

import numpy as np
import pytest

from spikecert.certify.lmi import LMIProblem
from spikecert.verify.lyapunov import (
    decay_rate_holds,
    dissipation_matrix,
    full_column_rank,
    lmi_holds,
    output_gain_holds,
    stabilizable,
)


def test_decay_rates_up_to_the_spectral_abscissa():
    A = np.diag([-1.0, -2.0, -3.0, -4.0])
    assert decay_rate_holds(A, 0.999999)
    assert not decay_rate_holds(A, 1.0) and not decay_rate_holds(A, 1.000001)
    jordan = np.array([[-1.0, 100.0], [0.0, -1.0]])  # non-normal: ||exp(At)|| peaks near 37
    assert decay_rate_holds(jordan, 0.99) and not decay_rate_holds(jordan, 1.01)
    assert not decay_rate_holds(np.array([[0.0, 1.0], [-1.0, 0.0]]), 1e-9)  # marginally stable


def test_full_column_rank():
    assert full_column_rank(-np.diag([1.0, 2.0]))
    assert not full_column_rank(np.array([[1.0, 2.0], [2.0, 4.0], [0.0, 0.0]]))
    assert not full_column_rank(np.ones((1, 2)))


def test_output_gain_bound_at_its_exact_value():
    P, C = np.diag([1.0, 4.0]), np.array([[1.0, 1.0]])  # C P^-1 C' = 1.25
    assert output_gain_holds(P, C, 1.25 * (1 + 1e-9))
    assert not output_gain_holds(P, C, 1.25) and not output_gain_holds(P, C, 1.25 * (1 - 1e-9))


def test_scalar_lmi_at_its_exact_boundary():
    """x' = -x + v, V = x^2: V' = -2V + 2xv <= -lam V + mu v^2 with lam = 1 iff mu >= 1."""
    A, B = np.array([[-1.0]]), [np.array([[1.0]])]
    holds = [lmi_holds(A, [], [], [], B, np.eye(1), [], [mu], 1.0) for mu in (1.01, 1.0, 0.99)]
    assert holds == [True, False, False]
    assert not lmi_holds(A, [], [], [], B, np.eye(1), [], [-1.0], 1.0)  # a negative multiplier


def test_an_lmi_within_rounding_of_zero_passes_in_floating_point_and_is_refused():
    """Issue 29's soundness test on the LMI itself: x' = a x with a = -(1 + 2^-52)/2,
    P = 1, lambda = 1: the matrix 2 a + 1 = -2^-52 is negative in floating point (and
    truly), but within the rounding of its own computation: the checker refuses it, as
    does certify's re-verification (which needs it below -8 n eps ||M||)."""
    a = -(1 + 2.0 ** -52) / 2
    M = dissipation_matrix(np.array([[a]]), [], [], [], [], np.eye(1), [], [], 1.0)
    assert np.linalg.eigvalsh(M.mid)[-1] < 0  # floating point passes
    assert not lmi_holds(np.array([[a]]), [], [], [], [], np.eye(1), [], [], 1.0)


def test_the_enclosure_agrees_with_certifys_lmi_matrix():
    rng = np.random.default_rng(3)
    A = -2 * np.eye(3) + 0.3 * rng.standard_normal((3, 3))
    chans = [(rng.standard_normal(3), rng.standard_normal(3), 0.2)]
    Bs = [rng.standard_normal((3, 2))]
    problem = LMIProblem(A, chans, Bs, np.eye(3))
    P = np.eye(3) + 0.1 * np.ones((3, 3))
    tau, mu = np.array([0.5]), np.array([3.0])
    ref = problem.matrix(problem.scale[:, None] * P * problem.scale[None, :], tau, mu, 0.7)
    d = problem.scale
    enc = dissipation_matrix(problem.As, problem.Gs, problem.Hs, problem.Ls, problem.Bs,
                             d[:, None] * P * d[None, :], tau, mu, 0.7).symmetric()
    assert np.all(np.abs(enc.mid - ref) <= enc.rad + 1e-15 * np.abs(ref))


# ---------------------------------------------------------------- stabilizable (checks 5 and 6)


@pytest.mark.parametrize("A, B, expected", [
    ([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], True),  # a double integrator: controllable
    ([[-1.0, 0.0], [0.0, 1.0]], [[0.0], [1.0]], True),  # the uncontrollable mode is stable
    ([[1.0, 0.0], [0.0, -1.0]], [[0.0], [1.0]], False),  # an unstable mode B cannot reach
    ([[0.0, 0.0], [0.0, -1.0]], [[0.0], [1.0]], False),  # an uncontrollable mode at 0: not stabilizable
    ([[-1.0]], [[0.0]], True),  # Hurwitz: K = 0
])
def test_stabilizable_is_proven_only_for_stabilizable_pairs(A, B, expected):
    assert stabilizable(np.array(A), np.array(B)) is expected


def test_an_uncontrollable_mode_within_rounding_of_the_axis_is_not_proven():
    A = np.diag([2.0 ** -60, -1.0])  # unstable by 2^-60, out of B's reach
    assert not stabilizable(A, np.array([[0.0], [1.0]]))
