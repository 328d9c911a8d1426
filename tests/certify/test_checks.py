"""Analytic cases for the structural checks of THEORY section 3 (checks 0-6), the
invariant zeros, the PBH helper and the pole-placement design."""

from __future__ import annotations

import re

import numpy as np
import pytest

from spikecert.certify.checks import (
    check_amplitude_threshold,
    check_decoder_hurwitz,
    check_decoder_input_rank,
    check_decoder_zeros,
    check_equilibrium,
    check_pbh,
    invariant_zeros,
)
from spikecert.design import GAIN_RATIO_MAX, augmented_pair, design_observer_controller, place
from spikecert.errors import DesignError
from spikecert.linalg import pbh_modes, spectral_abscissa
from spikecert.model import Decoder, Plant
from spikecert.tolerances import DEFAULT_TOLERANCES as TOL

# Companion decoder with poles -1, -2: C_f (sI - A_f)^-1 B_f = (c1 + c2 s) / ((s + 1)(s + 2)).
A_COMP = np.array([[0.0, 1.0], [-2.0, -3.0]])
B_COMP = np.array([[0.0], [1.0]])


def scalar(make_loop, *, a_f=-10.0, b_f=10.0, **kw):
    """x' = x + u, y = x; decoder a_f, b_f, c_f = 1; u = -3 y_hat by default."""
    kw.setdefault("D_c", [[-3.0]])
    return make_loop([[1.0]], [[1.0]], [[1.0]], [[a_f]], [[b_f]], [[1.0]], **kw).lower()


def with_decoder(make_loop, A_f, B_f, C_f, **kw):
    n_y = np.atleast_2d(B_f).shape[1]
    n_yhat = np.atleast_2d(C_f).shape[0]
    kw.setdefault("D_c", np.zeros((1, n_yhat)))
    return make_loop(-np.eye(1), [[1.0]], np.ones((n_y, 1)), A_f, B_f, C_f, **kw).lower()


# --------------------------------------------------------------------------- 0 equilibrium


def test_equilibrium_pass_for_consistent_offsets(make_loop):
    # y0 = 2: x_f* = -a_f^-1 b_f y0 = 2, u* = -1 * 2 + u0 = 0 needs u0 = 2.
    low = make_loop([[-1.0]], [[1.0]], [[1.0]], [[-10.0]], [[10.0]], [[1.0]], D_c=[[-1.0]], u0=[2.0],
                    y0=[2.0]).lower()
    res = check_equilibrium(low, TOL)
    assert res.status == "pass"
    np.testing.assert_allclose(low.link("sensor").x_eq, [2.0], rtol=1e-14)
    np.testing.assert_allclose(low.u_eq, [0.0], atol=1e-14)
    # Rounding-level limit: 64 * n * eps * (1 + |D_c||y_hat*| + |u0|) with n = 2 states.
    limit = TOL.equilibrium_rounding * 2 * np.finfo(float).eps * (1 + 2.0 + 2.0)
    assert res.data["limits"]["plant"] == pytest.approx(limit, rel=1e-12)
    assert res.margin == pytest.approx(1.0)


# The rounding-level limit here is 64 * 2 * eps * 5 = 1.42e-13; above it, up to the offset
# limit 1e-10 * 5 = 5e-10, the residual is the rounding of a computed set point.  Either way
# every bound carries |r| + the rounding limit as a constant disturbance (issue 24, defect
# 11; at rounding level too, since the exact residual may differ from the computed one by
# up to the limit: fix24.1); a residual of 1e-9 is a real constant force.
@pytest.mark.parametrize("du, status, carried", [
    (0.0, "pass", True), (1e-14, "pass", True), (1.3e-13, "pass", True), (1.6e-13, "pass", True),
    (7.8e-13, "pass", True), (4.9e-10, "pass", True), (1e-9, "fail", False), (1e-7, "fail", False),
    (1e-6, "fail", False), (0.5, "fail", False)])
def test_equilibrium_near_tolerance(make_loop, du, status, carried):
    low = make_loop([[-1.0]], [[1.0]], [[1.0]], [[-10.0]], [[10.0]], [[1.0]], D_c=[[-1.0]], u0=[2.0 + du],
                    y0=[2.0]).lower()
    res = check_equilibrium(low, TOL)
    assert res.status == status
    assert res.data["residuals"]["plant"] == pytest.approx(du, abs=1e-15)
    assert (res.data["disturbance"] is not None) == carried
    if carried:  # |r| plus its rounding-level limit, per state of X = (x_p, x_f)
        limit = TOL.equilibrium_rounding * 2 * np.finfo(float).eps * 5.0
        np.testing.assert_allclose(res.data["disturbance"], [abs(low.residuals["plant"][0]) + limit,
                                                             res.data["limits"]["decoder"]], rtol=1e-12)
        assert "every bound carries |r| + its rounding limit as a constant disturbance" in res.detail
        assert ("at rounding level" in res.detail) == (abs(low.residuals["plant"][0]) <= limit)
    if status == "fail":
        assert "the plant derivative is" in res.detail and res.margin < 0
        assert re.search(r"above the offset limit 5\.\de-10 of computed set points", res.detail)


def test_equilibrium_fails_for_wrong_u0(make_loop):
    res = check_equilibrium(scalar(make_loop, u0=[0.5]), TOL)
    assert res.status == "fail"
    assert res.data["residuals"]["plant"] == pytest.approx(0.5, rel=1e-15)
    assert "u* = 0.5" in res.detail


def test_reference_equilibrium(reference_study):
    """THEORY 6: u* = (a c / b) sin(x1*) = -0.1 and psi(0) + B u* = 0."""
    low = reference_study.loops[0].lower()
    res = check_equilibrium(low, TOL)
    assert res.status == "pass"
    np.testing.assert_allclose(low.u_eq, [-0.1], rtol=1e-12)
    x1s = 1.5 * np.pi
    # B_f = A_f (THEORY 6): the decoder has DC gain -1, so x_f* = -A_f^-1 B_f y0 = -x*.
    np.testing.assert_allclose(low.link("sensor").x_eq, [-x1s, 0, -(x1s - 0.1), 0], rtol=1e-14, atol=1e-15)
    assert max(res.data["residuals"].values()) < 1e-13


# --------------------------------------------------------------------------- 1 decoder Hurwitz


@pytest.mark.parametrize("a_f, status", [(-1.0, "pass"), (-2e-9, "pass"), (-1e-12, "fail"), (0.0, "fail"),
                                         (0.5, "fail")])
def test_decoder_hurwitz_scalar(make_loop, a_f, status):
    res = check_decoder_hurwitz(scalar(make_loop, a_f=a_f), TOL)
    assert res.status == status
    assert res.margin == pytest.approx(-a_f, rel=1e-12, abs=1e-300)


def test_decoder_hurwitz_complex_pair(make_loop):
    low = with_decoder(make_loop, [[-1.0, 5.0], [-5.0, -1.0]], [[1.0], [0.0]], [[1.0, 0.0]])
    res = check_decoder_hurwitz(low, TOL)
    assert res.status == "pass" and res.margin == pytest.approx(1.0, rel=1e-12)
    assert "-1+5j" in res.detail and "-1-5j" in res.detail


def test_decoder_hurwitz_reference_margin(reference_study):
    res = check_decoder_hurwitz(reference_study.loops[0].lower(), TOL)
    assert res.status == "pass" and res.margin == pytest.approx(1.0, rel=1e-14)


# --------------------------------------------------------------------------- 2 amplitude / threshold


@pytest.mark.parametrize("ratios, status", [
    ([1.0, 1.0], "pass"),
    ([1.0, 1.0 + 1e-15], "pass"),
    ([1.0 + 1e-15, 1.0 + 1e-15], "pass"),
    ([1.0, 1.0 + 1e-6], "fail"),
    ([1.0, 2.0], "fail"),
    ([2.0, 2.0], "warn"),
    ([1.0 + 1e-6, 1.0 + 1e-6], "warn"),
])
def test_amplitude_threshold(make_loop, ratios, status):
    th = 0.01
    low = scalar(make_loop, threshold=th, amplitudes=[[th * ratios[0], th * ratios[1]]])
    res = check_amplitude_threshold(low, TOL)
    assert res.status == status
    spread = abs(ratios[0] - ratios[1]) / max(ratios)
    if status == "fail":
        assert res.margin == pytest.approx(-spread, rel=1e-6)
        assert "differ" in res.detail
    else:
        assert res.margin > 0
    if status == "warn":
        np.testing.assert_allclose(res.data["kappa"], [ratios[0]], rtol=1e-12)
        assert "encoder gain kappa" in res.detail


def test_equal_ratio_gain_is_absorbed_into_b_f(make_loop):
    low = scalar(make_loop, threshold=0.01, amplitudes=[[0.02, 0.02]])
    np.testing.assert_allclose(low.link("sensor").filter[1], [[20.0]], rtol=1e-14)
    np.testing.assert_allclose(low.link("sensor").kappa, [2.0], rtol=1e-14)


# --------------------------------------------------------------------------- 3 B_f rank


@pytest.mark.parametrize("s2, status", [(1.0, "pass"), (2e-8, "pass"), (1e-9, "fail"), (0.0, "fail")])
def test_decoder_input_rank(make_loop, s2, status):
    low = with_decoder(make_loop, -np.eye(2), np.diag([1.0, s2]), np.eye(2))
    res = check_decoder_input_rank(low, TOL)
    assert res.status == status
    thr = TOL.rank_rel * 1.0
    assert res.margin == pytest.approx(s2 - thr, rel=1e-9, abs=1e-20)


def test_decoder_input_rank_wide_b_f(make_loop):
    # n_f = 1 < n_y = 2: never full column rank.
    low = make_loop([[-1.0]], [[1.0]], [[1.0], [1.0]], [[-1.0]], [[1.0, 1.0]], [[1.0]], D_c=[[0.0]]).lower()
    res = check_decoder_input_rank(low, TOL)
    assert res.status == "fail" and "1x2" in res.detail


def test_decoder_input_rank_scale_invariant_threshold(make_loop):
    # The threshold is relative to ||B_f||: diag(1e6, 1e-3) has sigma_min/sigma_max = 1e-9.
    low = with_decoder(make_loop, -np.eye(2), np.diag([1e6, 1e-3]), np.eye(2))
    assert check_decoder_input_rank(low, TOL).status == "fail"


# --------------------------------------------------------------------------- 4 decoder zeros


def _third_order_with_zeros(z1: float, z2: float):
    """A = diag(-1, -2, -3), B = 1: choose C so that the numerator is k (s - z1)(s - z2)."""
    # numerator of sum_i c_i / (s - p_i): c1 (s+2)(s+3) + c2 (s+1)(s+3) + c3 (s+1)(s+2)
    M = np.array([[1, 1, 1], [5, 4, 3], [6, 3, 2]], dtype=float)
    target = np.array([1.0, -(z1 + z2), z1 * z2])
    c = np.linalg.solve(M, target)
    return np.diag([-1.0, -2.0, -3.0]), np.ones((3, 1)), c[None, :]


def test_invariant_zeros_hand_computed_siso():
    z = invariant_zeros(A_COMP, B_COMP, np.array([[-1.0, 1.0]]))
    np.testing.assert_allclose(z, [1.0], rtol=1e-12)
    A, B, C = _third_order_with_zeros(1.0, -4.0)
    np.testing.assert_allclose(np.sort(invariant_zeros(A, B, C).real), [-4.0, 1.0], rtol=1e-10)
    np.testing.assert_allclose(invariant_zeros(A, B, C).imag, 0, atol=1e-10)


def test_invariant_zeros_complex_pair():
    A, B, C = _third_order_with_zeros(complex(1, 2), complex(1, -2))  # numerator s^2 - 2 s + 5
    A, B, C = A, B, C.real
    z = invariant_zeros(A, B, C)
    np.testing.assert_allclose(np.sort_complex(z), [1 - 2j, 1 + 2j], rtol=1e-10)


def test_invariant_zeros_with_feedthrough():
    # 1/(s + 1) + 1 = (s + 2)/(s + 1)
    np.testing.assert_allclose(invariant_zeros(-np.eye(1), np.eye(1), np.eye(1), np.eye(1)), [-2.0], rtol=1e-12)


def test_invariant_zeros_none_for_identity_output():
    assert invariant_zeros(-np.diag([1.0, 2.0]), np.eye(2), np.eye(2)).size == 0
    assert invariant_zeros(-np.diag([1.0, 2.0]), np.eye(2), np.array([[1.0, 1.0], [0.0, 1.0]])).size == 0


def test_invariant_zeros_tall_common_zero():
    # Both rows are multiples of (s + 3)/((s + 1)(s + 2)): common zero at -3.
    A, B = -np.diag([1.0, 2.0]), np.ones((2, 1))
    z = invariant_zeros(A, B, np.array([[2.0, -1.0], [4.0, -2.0]]))
    np.testing.assert_allclose(z, [-3.0], rtol=1e-8)


def test_invariant_zeros_tall_no_common_zero():
    # Row 1 vanishes at -3, row 2 = 1/(s + 1) never: no invariant zero.
    A, B = -np.diag([1.0, 2.0]), np.ones((2, 1))
    assert invariant_zeros(A, B, np.array([[2.0, -1.0], [1.0, 0.0]])).size == 0


def test_invariant_zeros_wide_are_the_zeros_of_the_dual():
    """The old import (``spikecert.certify.checks.invariant_zeros``, now spikecert.linalg's) handles wide
    systems through the tall dual; certify's check 4 still refuses a wide decoder before calling it."""
    A = -np.diag([1.0, 2.0])
    z = invariant_zeros(A, np.array([[2.0, 4.0], [-1.0, -2.0]]), np.ones((1, 2)))  # dual of the tall common zero
    np.testing.assert_allclose(z, [-3.0], rtol=1e-10)
    assert invariant_zeros(-np.eye(1), np.ones((1, 2)), np.eye(1)).size == 0


@pytest.mark.parametrize("c1, zero, status", [
    (-1.0, 1.0, "fail"),      # (s - 1): right half-plane
    (0.0, 0.0, "fail"),       # s: on the imaginary axis (closed RHP)
    (1e-12, -1e-12, "fail"),  # within eig_real of the axis
    (1e-6, -1e-6, "pass"),
    (3.0, -3.0, "pass"),
])
def test_decoder_zeros_companion(make_loop, c1, zero, status):
    low = with_decoder(make_loop, A_COMP, B_COMP, [[c1, 1.0]])
    res = check_decoder_zeros(low, TOL)
    assert res.status == status
    np.testing.assert_allclose(res.data["zeros"], [zero], rtol=1e-9, atol=1e-15)
    assert res.margin == pytest.approx(-zero, rel=1e-6, abs=1e-15)


def test_decoder_zeros_none_for_synaptic_filter(make_loop):
    low = with_decoder(make_loop, -np.diag([1.0, 2.0]), np.diag([1.0, 2.0]), np.eye(2))
    res = check_decoder_zeros(low, TOL)
    assert res.status == "pass" and res.margin is None and "none" in res.detail


def test_decoder_zeros_rank_deficient_b_f_fails(make_loop):
    # Every lambda is a zero: (x, u) = (0, (1, -1)) is in the kernel of the pencil.
    low = with_decoder(make_loop, -np.diag([10.0, 20.0]), np.ones((2, 2)), np.eye(2))
    res = check_decoder_zeros(low, TOL)
    assert res.status == "fail"
    assert "loses column rank at every lambda" in res.detail


def test_decoder_zeros_fast_high_relative_degree_chain_has_no_zeros(make_loop):
    """A chain of six first-order lags at -1000 (relative degree 6, no finite zeros) must not be
    mistaken for a rank-deficient pencil."""
    n = 6
    A = -1000 * np.eye(n) + np.diag(1000 * np.ones(n - 1), -1)
    B = np.zeros((n, 1))
    B[0, 0] = 1000.0
    C = np.zeros((1, n))
    C[0, -1] = 1.0
    res = check_decoder_zeros(with_decoder(make_loop, A, B, C), TOL)
    assert res.status == "pass" and "none" in res.detail


def test_decoder_zeros_fewer_outputs_than_inputs(make_loop):
    low = with_decoder(make_loop, -np.eye(2), np.eye(2), [[1.0, 1.0]])
    res = check_decoder_zeros(low, TOL)
    assert res.status == "fail" and "fewer rows than columns" in res.detail


# --------------------------------------------------------------------------- 5/6 PBH


@pytest.mark.parametrize("eps, status", [(1.01e-8, "pass"), (0.99e-8, "fail"), (1.0, "pass"), (0.0, "fail")])
def test_pbh_marginal_sigma_min(eps, status):
    """[A - 1, B] = [0, eps]: sigma_min = eps against the threshold 1e-8 * max(1, ||[A, B]||) = 1e-8."""
    A, B = np.array([[1.0]]), np.array([[eps]])
    res = check_pbh("plant_stabilizable", A, B, dual=False, tol=TOL)
    assert res.status == status
    (mode,) = res.data["modes"]
    assert mode["sigma_min"] == pytest.approx(eps, rel=1e-12, abs=1e-300)
    thr = TOL.rank_rel * max(1.0, np.hypot(1.0, eps))
    assert mode["threshold"] == pytest.approx(thr, rel=1e-15)
    assert res.margin == pytest.approx(eps - thr, rel=1e-6, abs=1e-22)


def test_pbh_detectability_hand_computed():
    # A = diag(1, -1), C = (c, 1): at lambda = 1, [[0, 0], [0, -2], [c, 1]] has
    # sigma_min^2 = (c^2 + 5 - sqrt((c^2 - 5)^2 + 4 c^2)) / 2.
    c = 0.3
    res = check_pbh("plant_detectable", np.diag([1.0, -1.0]), np.array([[c, 1.0]]), dual=True, tol=TOL)
    expected = np.sqrt((c**2 + 5 - np.sqrt((c**2 - 5) ** 2 + 4 * c**2)) / 2)
    assert res.status == "pass"
    (mode,) = res.data["modes"]
    assert mode["eigenvalue"] == pytest.approx(1.0, rel=1e-15)
    assert mode["sigma_min"] == pytest.approx(expected, rel=1e-12)
    res0 = check_pbh("plant_detectable", np.diag([1.0, -1.0]), np.array([[0.0, 1.0]]), dual=True, tol=TOL)
    assert res0.status == "fail" and "not detectable" in res0.detail


def test_pbh_hurwitz_is_trivially_stabilizable():
    res = check_pbh("plant_stabilizable", -np.diag([2.0, 3.0]), np.zeros((2, 1)), dual=False, tol=TOL)
    assert res.status == "pass" and res.margin == pytest.approx(2.0) and "trivially" in res.detail


def test_pbh_imaginary_axis_modes_are_tested_once_per_pair():
    A = np.array([[0.0, 1.0], [-1.0, 0.0]])  # eig +-j
    modes = pbh_modes(A, np.array([[0.0], [1.0]]))
    assert len(modes) == 1 and modes[0].eigenvalue.imag > 0
    assert not modes[0].deficient
    bad = check_pbh("plant_stabilizable", A, np.zeros((2, 1)), dual=False, tol=TOL)
    assert bad.status == "fail"


def test_pbh_barely_stable_mode_counts_as_unstable():
    # Re = -1e-10 is inside the eig_real tolerance: it must be tested (and is uncontrollable here).
    res = check_pbh("plant_stabilizable", np.diag([-1e-10, -1.0]), np.array([[0.0], [1.0]]), dual=False, tol=TOL)
    assert res.status == "fail"
    res2 = check_pbh("plant_stabilizable", np.diag([-1e-6, -1.0]), np.array([[0.0], [1.0]]), dual=False, tol=TOL)
    assert res2.status == "pass"


def test_augmented_pair_structure():
    plant = Plant(A=np.array([[0.0, 1.0], [0.0, 0.0]]), B=np.array([[0.0], [1.0]]), C=np.eye(2))
    dec = Decoder(A=-np.diag([1.0, 2.0]), B=np.diag([1.0, 2.0]), C=np.eye(2))
    A, B, C = augmented_pair(plant, dec)
    np.testing.assert_array_equal(A[2:, :2], np.diag([1.0, 2.0]))
    np.testing.assert_array_equal(A[:2, 2:], 0)
    np.testing.assert_array_equal(B.ravel(), [0, 1, 0, 0])
    np.testing.assert_array_equal(C, np.hstack([np.zeros((2, 2)), np.eye(2)]))
    assert spectral_abscissa(A) == 0.0


# --------------------------------------------------------------------------- design


def _double_integrator() -> Plant:
    return Plant(A=np.array([[0.0, 1.0], [0.0, 0.0]]), B=np.array([[0.0], [1.0]]), C=np.eye(2))


def test_design_places_requested_poles():
    dec = Decoder(A=-np.diag([5.0, 6.0]), B=np.diag([5.0, 6.0]), C=np.eye(2))
    c = design_observer_controller(_double_integrator(), dec, [-1, -2, -3, -4], [-6, -7, -8, -9])
    A, B, C = augmented_pair(_double_integrator(), dec)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(A + B @ c.K).real), [-4, -3, -2, -1], rtol=1e-8)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(A - c.L @ C).real), [-9, -8, -7, -6], rtol=1e-8)
    assert np.abs(c.K).max() < 100 and np.abs(c.L).max() < 100


def test_design_repeated_decoder_eigenvalue_single_input_is_uncontrollable():
    dec = Decoder(A=-np.diag([5.0, 5.0]), B=np.diag([5.0, 5.0]), C=np.eye(2))
    with pytest.raises(DesignError, match=r"state feedback \(A_cont, B_cont\): mode lambda = -5.* is uncontrollable"):
        design_observer_controller(_double_integrator(), dec, [-1, -2, -3, -4], [-6, -7, -8, -9])


def test_design_repeated_decoder_eigenvalue_single_output_is_unobservable():
    # Plant-only state feedback works; the observer sees y_hat = x_f1 + x_f2 only, and the
    # decoder mode x_f1 - x_f2 at -5 is invisible.
    dec = Decoder(A=-np.diag([5.0, 5.0]), B=np.diag([5.0, 5.0]), C=np.array([[1.0, 1.0]]))
    with pytest.raises(DesignError, match=r"observer \(A_cont, C_cont\): mode lambda = -5.* is unobservable"):
        design_observer_controller(_double_integrator(), dec, [-1, -2], [-6, -7, -8, -9])


@pytest.mark.parametrize("gap", [1e-5, 1e-8, 1e-12])
def test_design_nearly_repeated_eigenvalue_never_returns_huge_gains(gap):
    dec = Decoder(A=-np.diag([5.0, 5.0 + gap]), B=np.diag([5.0, 5.0 + gap]), C=np.eye(2))
    with pytest.raises(DesignError, match="uncontrollable|miss the requested"):
        design_observer_controller(_double_integrator(), dec, [-1, -2, -3, -4], [-6, -7, -8, -9])


def test_place_gain_ratio_guard():
    # (A, B) = (diag(0, 1e-4), (1, 1)): controllable, but moving both modes to -1, -2 needs
    # gains of order 1e4 / the eigenvalue gap.
    A, B = np.diag([0.0, 1e-4]), np.ones((2, 1))
    with pytest.raises(DesignError, match="nearly uncontrollable"):
        place(A, B, [-1.0, -2.0], what="test")
    K = place(np.diag([0.0, 1.0]), B, [-1.0, -2.0], what="test")
    assert np.linalg.norm(B @ K, 2) / (1.0 + 2.0) < GAIN_RATIO_MAX
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(np.diag([0.0, 1.0]) - B @ K).real), [-2, -1], rtol=1e-10)


def test_place_rejects_wrong_pole_count_and_multiplicity():
    with pytest.raises(DesignError, match="3 poles given for a pair of order 2"):
        place(np.eye(2), np.ones((2, 1)), [-1, -2, -3], what="t")
    with pytest.raises(DesignError, match="repeated 2 times but the pair has only 1 independent inputs"):
        place(np.diag([1.0, 2.0]), np.ones((2, 1)), [-1, -1], what="t")


def test_design_overflowing_augmented_matrices_is_a_design_error():
    plant = Plant(A=-np.eye(1), B=np.ones((1, 1)), C=np.array([[1e308]]))
    dec = Decoder(A=-np.eye(1), B=np.array([[1e308]]), C=np.eye(1))
    with pytest.raises(DesignError, match="overflow"):
        design_observer_controller(plant, dec, [-1.0, -2.0], [-3.0, -4.0])


# --------------------------------------------------------------------------- declared Lipschitz constants


def _verdict(text: str, L: float, region=None):
    from spikecert.certify.nonlinear import verify_lipschitz
    from spikecert.expr import parse_expr
    from spikecert.model import Nonlinearity

    nl = Nonlinearity(offset=np.zeros(1), G=np.ones((1, 1)), H=np.ones((1, 1)),
                      phi=(parse_expr(text, names={"z"}),), lipschitz=np.array([L]), region=region)
    (v,) = verify_lipschitz(nl)
    return v


@pytest.mark.parametrize("text, L", [("-0.1*sin(z + 3*pi/2)", 0.1), ("tanh(3*z)", 3.0), ("2*cos(z)", 2.0),
                                     ("atan(z)", 1.0)])
def test_lipschitz_proven_on_the_whole_line(text, L):
    v = _verdict(text, L)
    assert v.status == "proven" and v.counterexample is None
    assert L * (1 - 1e-9) <= v.proven_bound <= L * (1 + 1e-12)


@pytest.mark.parametrize("text, L, true_L", [("0.5*sin(2*z)", 0.5, 1.0), ("sin(z)", 0.99, 1.0),
                                             ("2*abs(z)", 1.0, 2.0), ("z**3", 10.0, np.inf)])
def test_lipschitz_refuted_with_a_counterexample(text, L, true_L):
    from spikecert.expr import parse_expr

    v = _verdict(text, L)
    assert v.status == "refuted"
    d = parse_expr(text, names={"z"}).derivative("z")
    assert abs(d.evaluate({"z": v.counterexample})) > L  # the counterexample really refutes L
    assert abs(d.evaluate({"z": v.counterexample})) <= true_L


def test_lipschitz_on_a_region():
    v = _verdict("z**2", 2.0, ((-1.0, 1.0),))
    assert v.status == "proven_on_region" and v.region == (-1.0, 1.0)
    v = _verdict("z**2", 1.9, ((-1.0, 1.0),))
    assert v.status == "refuted" and abs(v.counterexample) > 0.95 and abs(v.counterexample) <= 1.0
    v = _verdict("sqrt(z**2 + 1)", 1.0, ((-10.0, 10.0),))
    assert v.status == "proven_on_region" and v.proven_bound <= 1.0


def test_true_lipschitz_bound_is_never_refuted():
    # |z / sqrt(z^2 + 1)| <= 1 holds; plain interval arithmetic cannot show it on the whole line
    # (inf / inf), so today it is 'unproven', which fails the check -- but it must never be 'refuted'.
    v = _verdict("sqrt(z**2 + 1)", 1.0)
    assert v.status in ("proven", "unproven") and v.counterexample is None


def test_passing_lipschitz_check_has_a_nonnegative_margin(reference_study):
    from spikecert.certify.context import CheckContext
    from spikecert.certify.registry import definition

    ctx = CheckContext(study=reference_study, low=reference_study.loops[0].lower(), lowered=(), tol=TOL, noise=(),
                       dist=())
    res = definition("nonlinearity_lipschitz")(ctx)
    assert res.status == "pass"
    assert res.margin >= 0


def test_unstable_decoder_with_small_gain_structure_fails_cleanly(make_loop):
    """B_f = -A_f, C_f = I with A_f unstable: certify reports decoder_hurwitz instead of
    crashing in the small-gain kernels (regression)."""
    from spikecert.certify import certify

    loop = make_loop([[1.0]], [[1.0]], [[1.0]], [[5.0]], [[-5.0]], [[1.0]], D_c=[[0.0]],
                     A_c=[[-1.0]], B_c=[[1.0]], C_c=[[-3.0]])
    cert = certify(loop)
    assert not cert.certified
    assert cert.check("decoder_hurwitz").status == "fail"
    assert cert.check("small_gain").status == "skip"
    assert "A_f is not Hurwitz" in cert.check("small_gain").detail


def test_a_decoder_with_more_outputs_than_states_skips_small_gain(make_loop):
    """n_f = n_y but C_f is 2 x 1 (y_hat has two entries: the network's stacked loop when
    an agent receives two links): small_gain skips (C_f != I) instead of crashing while
    comparing C_f with the identity (regression, issue 27)."""
    from spikecert.certify import certify

    loop = make_loop([[-1.0]], [[1.0]], [[1.0]], [[-10.0]], [[10.0]], [[1.0], [1.0]], D_c=[[0.0, 0.0]],
                     A_c=[[-1.0]], B_c=[[1.0, 1.0]], C_c=[[-0.2]])
    cert = certify(loop)
    assert cert.check("small_gain").status == "skip"
    assert "C_f != I" in cert.check("small_gain").detail


# --------------------------------------------------------------------------- declared signal bounds


def _noise_loop(make_loop, bound):
    """x' = x + u, u = -3 y_hat with noise of declared sup|w_0| <= ``bound`` (no expression)."""
    from spikecert.model import Signal

    return make_loop([[1.0]], [[1.0]], [[1.0]], [[-10.0]], [[10.0]], [[1.0]], D_c=[[-3.0]],
                     noise=Signal(expressions=(None,), bounds=(bound,)))


def _forced_bound(make_loop, bound):
    """The loop with a declared bound that Signal refuses, written past its validation."""
    loop = _noise_loop(make_loop, 1.0)
    object.__setattr__(loop.noise, "bounds", (bound,))
    return loop


@pytest.mark.parametrize("bound", [-1.0, float("nan")])
def test_a_negative_or_nan_declared_bound_is_refused_by_the_python_api(make_loop, bound):
    from spikecert.errors import SpecError

    with pytest.raises(SpecError, match=r"^signal\.bounds\[0\]: is (negative|not finite) "):
        _noise_loop(make_loop, bound)


@pytest.mark.parametrize("bound", [-1.0, float("nan"), -0.5])
def test_a_negative_or_nan_declared_bound_fails_signal_bounds_never_passes(make_loop, bound):
    """Soundness: with sup|w_0| <= -1 taken as a bound, certify passed signal_bounds and
    certified a smaller bound than with +1.  A bound that is not >= 0 is never used."""
    from spikecert.certify import certify

    good = certify(_noise_loop(make_loop, 1.0))
    assert good.check("signal_bounds").status == "pass"
    assert good.check("signal_bounds").detail == "sup|w_0| <= 1 (declared)"
    cert = certify(_forced_bound(make_loop, bound))
    res = cert.check("signal_bounds")
    assert res.status == "fail" and not cert.certified
    assert f"noise[0]: declared bound {bound!r} is not a bound on sup|s(t)| (a number >= 0); it is not used" \
        in res.detail
    assert "no finite bound on sup|s(t)| over t >= 0 for w_0" in res.detail
    assert res.data["noise_sup"] == [float("inf")]
    assert [(e.ultimate_bound_xp, e.envelope) for e in cert.bounds] == [(None, None)] * 2  # nothing certified
    assert all(e.ultimate_bound_xp > 1.4 for e in good.bounds)  # (with -1, 1.45 was certified at Delta = 0.01)


def test_a_negative_declared_bound_beside_an_expression_fails_signal_bounds(make_loop):
    """With an expression the proven bound used to replace the negative one (a warning):
    the declaration is still wrong, and it fails."""
    from spikecert.certify import certify
    from spikecert.certify.signals import analyse_signal
    from spikecert.expr import parse_expr

    loop = _noise_loop(make_loop, 1.0)
    object.__setattr__(loop.noise, "expressions", (parse_expr("0.5*sin(t)", names={"t"}),))
    assert analyse_signal(loop.noise, "noise")[0].sup == pytest.approx(0.5, rel=1e-12)
    object.__setattr__(loop.noise, "bounds", (-1.0,))
    (channel,) = analyse_signal(loop.noise, "noise")
    assert channel.sup == float("inf") and channel.sinusoids is None
    assert certify(loop).check("signal_bounds").status == "fail"


def test_a_signal_with_fewer_bounds_than_channels_is_an_error_not_truncated(make_loop):
    from spikecert.certify.signals import analyse_signal
    from spikecert.errors import SpecError
    from spikecert.model import Signal

    sig = Signal(expressions=(None, None), bounds=(0.1, 0.2))
    object.__setattr__(sig, "bounds", (0.1,))
    with pytest.raises(SpecError, match=r"^noise\.bounds: has 1 bounds for 2 channels; expected one bound"):
        analyse_signal(sig, "noise")
