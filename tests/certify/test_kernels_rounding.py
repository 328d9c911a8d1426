"""The L1 parts of a kernel are upper bounds to the last bit: the float sum of exactly
integrated pieces is rounded up (it fell 1 ulp below int_0^inf exp(-s) ds = 1)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from tiers import examples

from spikecert.certify.kernels import l1_parts


@pytest.mark.parametrize("a", [-1.0, -3.0, -0.7, -10.0, -1e-3, -2.0 ** -20])
def test_scalar_exponential_is_never_below_its_integral(a):
    pos, neg = l1_parts(np.array([[a]]), np.array([[1.0]]), np.array([[1.0]]))
    assert pos[0, 0] >= -1.0 / a  # int_0^inf exp(a s) ds, exact in binary for these a up to rounding of 1/a
    assert pos[0, 0] <= -1.0 / a * (1 + 1e-8)  # and tight


@settings(max_examples=examples(40), deadline=None)
@given(st.lists(st.floats(0.05, 20.0), min_size=2, max_size=3, unique=True),
       st.lists(st.floats(-5.0, 5.0).filter(lambda c: abs(c) > 1e-3), min_size=3, max_size=3))
def test_sum_of_decaying_modes_is_bounded_above(rates, weights):
    """K(s) = sum_k c_k exp(-r_k s) with same-sign weights: its positive (negative) part is
    the exact sum of c_k / r_k, which l1_parts must not undercut."""
    n = len(rates)
    c = np.abs(np.array(weights[:n])) * np.sign(weights[0])
    A = -np.diag(rates)
    pos, neg = l1_parts(A, np.ones((n, 1)), c[None, :])
    exact = float(np.sum(np.abs(c) / np.array(rates)))
    got = pos[0, 0] if c[0] > 0 else neg[0, 0]
    assert got >= exact
    assert got <= exact * (1 + 1e-6)
