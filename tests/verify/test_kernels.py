"""Rigorous upper bounds of kernel L1 norms (spikecert.verify.kernels) against closed
forms: never below the exact value, and close above it."""

from __future__ import annotations

import math

import numpy as np

from spikecert.verify.kernels import kernel_l1_upper


def test_a_decaying_exponential_is_bounded_tightly():
    U = kernel_l1_upper(np.array([[-2.0]]), np.array([[1.0]]), np.array([[1.0]]))
    assert U.shape == (1, 1) and 0.5 <= U[0, 0] <= 0.5 * (1 + 1e-11)


def test_an_oscillating_kernel_is_bounded_above_its_exact_l1_norm():
    # K(t) = exp(-t) sin(t): int_0^inf |K| = coth(pi / 2) / 2, with a sign change every pi
    A, B, C = np.array([[-1.0, 1.0], [-1.0, -1.0]]), np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]])
    exact = 0.5 / math.tanh(math.pi / 2)
    U = kernel_l1_upper(A, B, C)
    assert exact <= U[0, 0] <= exact * (1 + 1e-6)
    # the signed integral would be 1/2: far below, so the bound is of |K|, not K
    assert U[0, 0] > 0.5 * (1 + 0.08)


def test_several_entries_each_bound_their_own_kernel():
    A = np.diag([-1.0, -4.0])
    U = kernel_l1_upper(A, np.eye(2), np.array([[1.0, 1.0], [2.0, 0.0]]))
    expected = np.array([[1.0, 0.25], [2.0, 0.0]])
    assert np.all(U >= expected) and np.all(U <= expected * (1 + 1e-11) + 1e-12)


def test_no_bound_without_a_proven_decay():
    assert kernel_l1_upper(np.array([[0.1]]), np.array([[1.0]]), np.array([[1.0]])) is None
    assert kernel_l1_upper(np.array([[0.0]]), np.array([[1.0]]), np.array([[1.0]])) is None
