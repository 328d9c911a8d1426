"""spikecert.lti: verified peak-to-peak gains, PBH stabilizability/detectability and invariant zeros,
against closed forms, independent numerical integration and python-control (and slycot when installed)."""

from __future__ import annotations

import math
import subprocess
import sys as _sys

import control
import numpy as np
import pytest
import scipy.linalg
from scipy import integrate

import spikecert
from spikecert import lti
from spikecert.certify import checks
from spikecert.errors import SpecError
from spikecert.lti import (
    PBHResult,
    PeakToPeakGain,
    invariant_zeros,
    is_detectable,
    is_stabilizable,
    peak_to_peak_gain,
)

# The kernel integrals are upper bounds tight to about Tolerances.quad_rel (1e-9).
TIGHT = 1e-8


def assert_same_zeros(z, ref, rtol=1e-8, atol=1e-10):
    """The same multiset of zeros (each of ``ref`` matched to the nearest of ``z``): the order of np.sort_complex
    is not stable for conjugate pairs whose real parts differ by rounding."""
    z, ref = np.asarray(z, complex), list(np.asarray(ref, complex))
    assert z.size == len(ref), (z, ref)
    for w in z:
        k = int(np.argmin([abs(w - r) for r in ref]))
        assert abs(w - ref[k]) <= atol + rtol * abs(ref[k]), (z, ref)
        ref.pop(k)


def assert_upper_and_tight(bound, exact, rtol=TIGHT):
    bound, exact = np.asarray(bound, float), np.asarray(exact, float)
    assert np.all(bound >= exact), f"{bound} is not an upper bound of {exact}"
    np.testing.assert_allclose(bound, exact, rtol=rtol)


def random_similarity(rng, n):
    T = rng.standard_normal((n, n)) + 2 * np.eye(n)
    return T, np.linalg.inv(T)


# --------------------------------------------------------------------------- peak-to-peak gain: closed forms


@pytest.mark.parametrize(("k", "a"), [(3.0, 2.0), (-0.5, 0.1), (40.0, 7.0)])
def test_first_order_l1_norm_is_k_over_a(k, a):
    """G = k / (s + a): h(t) = k e^{-a t}, ||h||_1 = |k| / a, the same from a tf, an ss and arrays."""
    G = control.tf([k], [1, a])
    for sys in (G, control.ss(G)):
        g = peak_to_peak_gain(sys)
        assert isinstance(g, PeakToPeakGain)
        assert g.matrix.shape == (1, 1)
        assert_upper_and_tight(g.norm, abs(k) / a)
    assert_upper_and_tight(peak_to_peak_gain([[-a]], [[1.0]], [[k]]).norm, abs(k) / a)


def lobes_l1(h, zeros, ratio):
    """int_0^inf |h| by scipy.integrate.quad lobe by lobe between consecutive sign changes ``zeros``
    (starting at 0), plus the geometric tail of a lobe ratio ``ratio`` < 1 beyond the last lobe."""
    edges = np.concatenate([[0.0], zeros])
    parts = [integrate.quad(lambda t: abs(h(t)), lo, hi, epsabs=0, epsrel=1e-13, limit=200)[0]
             for lo, hi in zip(edges[:-1], edges[1:])]
    return math.fsum(parts) + parts[-1] * ratio / (1 - ratio)


@pytest.mark.parametrize(("zeta", "wn"), [(0.1, 2.0), (0.3, 0.5), (0.05, 10.0)])
def test_second_order_underdamped_against_numerical_integration_of_the_impulse_response(zeta, wn):
    """G = wn^2 / (s^2 + 2 zeta wn s + wn^2): h(t) = wn / sqrt(1 - zeta^2) e^{-zeta wn t} sin(wd t).
    ||h||_1 by quad over each half period [k pi / wd, (k + 1) pi / wd]; it exceeds G(0) = 1."""
    wd = wn * math.sqrt(1 - zeta**2)

    def h(t):
        return wn / math.sqrt(1 - zeta**2) * math.exp(-zeta * wn * t) * math.sin(wd * t)

    ratio = math.exp(-zeta * wn * math.pi / wd)
    lobes = int(math.ceil(40 / (zeta * wn) * wd / math.pi))
    ref = lobes_l1(h, math.pi / wd * np.arange(1, lobes + 1), ratio)
    g = peak_to_peak_gain(control.tf([wn**2], [1, 2 * zeta * wn, wn**2]))
    np.testing.assert_allclose(g.norm, ref, rtol=1e-7)
    assert g.norm >= ref * (1 - 1e-10)
    assert g.norm > 1.0 + 0.1  # well above the DC gain: the kernel changes sign


def test_sign_change_l1_exceeds_dc_gain_in_closed_form():
    """G = (1 - s) / (s + 1)^2: h(t) = (2t - 1) e^{-t}, G(0) = 1 but ||h||_1 = 4 / sqrt(e) - 1."""
    G = control.tf([-1, 1], [1, 2, 1])
    g = peak_to_peak_gain(G)
    assert_upper_and_tight(g.norm, 4 / math.sqrt(math.e) - 1)
    assert g.norm > abs(control.dcgain(G)) + 0.4


def test_feedthrough_adds_abs_d():
    """G = 3 / (s + 2) - 0.7: ||h||_1 + |D| = 1.5 + 0.7; the kernel part alone is 1.5."""
    g = peak_to_peak_gain([[-2.0]], [[1.0]], [[3.0]], [[-0.7]])
    assert_upper_and_tight(g.kernel, [[1.5]])
    assert_upper_and_tight(g.matrix, [[2.2]])
    assert_upper_and_tight(g.norm, 2.2)
    assert_upper_and_tight(peak_to_peak_gain(control.tf([-0.7, 1.6], [1, 2])).norm, 2.2)  # the same as a tf


def test_mimo_matrix_and_max_row_sum():
    """diag(-1, -2), B = I, C = [[1, 1], [2, -1]], D = [[0, 0.5], [0, 0]]: entries 1, 1/2 + 1/2, 2, 1/2;
    row sums 2 and 2.5."""
    A, C, D = np.diag([-1.0, -2.0]), np.array([[1.0, 1.0], [2.0, -1.0]]), np.array([[0.0, 0.5], [0.0, 0.0]])
    g = peak_to_peak_gain(A, np.eye(2), C, D)
    assert_upper_and_tight(g.kernel, [[1.0, 0.5], [2.0, 0.5]])
    assert_upper_and_tight(g.matrix, [[1.0, 1.0], [2.0, 0.5]])
    assert_upper_and_tight(g.norm, 2.5)
    assert_upper_and_tight(peak_to_peak_gain(control.ss(A, np.eye(2), C, D)).norm, 2.5)


def test_random_mimo_against_a_fine_grid_integral_of_the_kernel():
    """A non-normal 3-state, 2x2 system: each ||h_ij||_1 against scipy's Simpson rule on a fine grid of
    h(t) = C V exp(Lambda t) V^-1 B (eigendecomposition, independent of certify's quadrature)."""
    rng = np.random.default_rng(7)
    T, Ti = random_similarity(rng, 3)
    A = T @ np.array([[-1.0, 3.0, 0.0], [-3.0, -1.0, 0.0], [0.0, 0.0, -0.5]]) @ Ti
    B, C = rng.standard_normal((3, 2)), rng.standard_normal((2, 3))
    lam, V = np.linalg.eig(A)
    t = np.linspace(0.0, 80.0, 800_001)
    left, right = C @ V, np.linalg.solve(V, B)
    h = np.einsum("ik,kt,kj->ijt", left, np.exp(np.outer(lam, t)), right).real
    ref = integrate.simpson(np.abs(h), x=t, axis=-1)
    g = peak_to_peak_gain(A, B, C)
    np.testing.assert_allclose(g.kernel, ref, rtol=1e-6)
    assert g.norm == pytest.approx(max(g.matrix.sum(axis=1)), rel=1e-15)


def test_static_gain_has_only_the_feedthrough():
    g = peak_to_peak_gain(control.tf([-2.0], [1.0]))
    assert g.kernel.shape == (1, 1) and g.kernel[0, 0] == 0
    assert_upper_and_tight(g.norm, 2.0)


# --------------------------------------------------------------------------- peak-to-peak gain: refusals


@pytest.mark.parametrize("sys", [
    control.tf([1], [1, -1]),  # unstable
    control.tf([1], [1, 0]),  # an integrator: marginal
    control.tf([1], [1, 0, 1]),  # undamped oscillator
], ids=["unstable", "integrator", "oscillator"])
def test_non_hurwitz_is_refused(sys):
    with pytest.raises(SpecError, match=r"^A: is not Hurwitz .*expected a stable continuous-time system"):
        peak_to_peak_gain(sys)


def test_hidden_unstable_mode_is_refused_too():
    A = np.diag([-1.0, 1.0])  # the mode +1 is neither controllable nor observable
    with pytest.raises(SpecError, match=r"A: is not Hurwitz \(max Re eig = 1\)"):
        peak_to_peak_gain(A, [[1.0], [0.0]], [[1.0, 0.0]])


def test_discrete_time_is_refused():
    with pytest.raises(SpecError, match=r"sys: is a discrete-time system \(dt = 0.1\); expected a continuous-time"):
        peak_to_peak_gain(control.tf([1], [1, 0.5], 0.1))


def test_improper_transfer_function_is_refused():
    with pytest.raises(SpecError, match="sys: cannot be converted to a state-space system: .*non-proper"):
        peak_to_peak_gain(control.tf([1, 0, 0], [1, 1]))


@pytest.mark.parametrize(("args", "match"), [
    (([[-1.0, 0.0]], [[1.0]], [[1.0]]), r"A: is 1x2; expected a square matrix"),
    (([[-1.0]], [[1.0], [1.0]], [[1.0]]), r"B: is 2x1; expected shape 1x\*"),
    (([[-1.0]], [[1.0]], [[1.0, 2.0]]), r"C: is 1x2; expected shape \*x1"),
    (([[-1.0]], [[1.0]], [[1.0]], [[1.0, 2.0]]), r"D: is 1x2; expected shape 1x1"),
    (([[-1.0]], [[1.0]]), r"C: C is missing; expected peak_to_peak_gain\(A, B, C, \.\.\.\)"),
    (([[-1.0]], [["x"]], [[1.0]]), r"B: is not a numeric matrix"),
])
def test_wrong_shapes_and_missing_matrices_are_refused(args, match):
    with pytest.raises(SpecError, match=match):
        peak_to_peak_gain(*args)


def test_matrices_next_to_a_control_system_are_refused():
    with pytest.raises(SpecError, match=r"B: B given together with a python-control system; expected either"):
        peak_to_peak_gain(control.tf([1], [1, 1]), [[1.0]])


# --------------------------------------------------------------------------- stabilizability, detectability


def unstable_pair(rng, n, k):
    """(A, B, lam): A with all eigenvalues in Re >= 0.5 (so stabilizable <=> controllable); when k < n
    the modes of the last n - k states (eigenvalues lam) are uncontrollable."""

    def unstable(size, floor):  # leftmost eigenvalue at Re = floor
        M = rng.standard_normal((size, size))
        return M - (np.min(np.linalg.eigvals(M).real) - floor) * np.eye(size)

    A = np.zeros((n, n))
    A[:k, :k], A[:k, k:] = unstable(k, 0.5), rng.standard_normal((k, n - k))
    if k < n:  # another floor: no eigenvalue shared with the upper block
        A[k:, k:] = unstable(n - k, 1.3)  # block upper triangular: the lower block is not reached from B
    B = np.vstack([rng.standard_normal((k, 2)), np.zeros((n - k, 2))])
    T, Ti = random_similarity(rng, n)
    return T @ A @ Ti, T @ B, np.linalg.eigvals(A[k:, k:])


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("k", [4, 3, 2])
def test_stabilizable_agrees_with_the_rank_of_control_ctrb_for_unstable_systems(seed, k):
    rng = np.random.default_rng(seed)
    A, B, lam = unstable_pair(rng, 4, k)
    controllable = bool(np.linalg.matrix_rank(control.ctrb(A, B)) == 4)
    res = is_stabilizable(A, B)
    assert isinstance(res, PBHResult)
    assert bool(res) is res.ok is controllable is (k == 4)
    assert len(res.failing) == sum(1 for z in lam if z.imag >= 0)  # conjugate pairs reported once
    for m in res.failing:
        assert np.min(np.abs(lam - m.eigenvalue)) < 1e-6
    assert (res.margin > 0) is controllable
    # the dual: (A', B') detectability is (A, B) stabilizability, and control.obsv agrees
    dual = is_detectable(A.T, B.T)
    assert dual.ok is res.ok is bool(np.linalg.matrix_rank(control.obsv(A.T, B.T)) == 4)


def test_stabilizable_but_not_controllable():
    """The uncontrollable mode -2 is stable: stabilizable although rank ctrb < n; with a decay margin
    alpha = 3 it must be controllable too, and it is the one failing mode."""
    A, B = np.array([[1.0, 1.0], [0.0, -2.0]]), np.array([[1.0], [0.0]])
    assert np.linalg.matrix_rank(control.ctrb(A, B)) == 1
    res = is_stabilizable(A, B)
    assert res.ok and [m.eigenvalue for m in res.modes] == [1.0]
    strict = is_stabilizable(A, B, alpha=3.0)
    assert not strict and [m.eigenvalue for m in strict.failing] == [-2.0]
    assert strict.margin < 0


def test_detectable_from_a_state_space_and_the_unobservable_mode():
    sys = control.ss(np.diag([1.0, -3.0, 2.0]), np.ones((3, 1)), [[1.0, 1.0, 0.0]], 0)
    assert np.linalg.matrix_rank(control.obsv(sys.A, sys.C)) == 2
    res = is_detectable(sys)
    assert not res and [m.eigenvalue for m in res.failing] == [2.0]
    assert is_stabilizable(sys).ok


def test_hurwitz_is_trivially_stabilizable_and_detectable():
    A = np.array([[-1.0, 5.0], [0.0, -2.0]])
    for res in (is_stabilizable(A, np.zeros((2, 1))), is_detectable(A, np.zeros((1, 2)))):
        assert res.ok and res.modes == () and res.margin == math.inf


def test_complex_unstable_pair_is_one_mode():
    A = np.array([[0.5, 2.0], [-2.0, 0.5]])
    res = is_stabilizable(A, np.zeros((2, 1)))
    assert not res and len(res.failing) == 1 and res.failing[0].eigenvalue == pytest.approx(0.5 + 2j)
    assert is_stabilizable(A, [[1.0], [0.0]]).ok


@pytest.mark.parametrize(("call", "match"), [
    (lambda: is_stabilizable(np.eye(2), np.ones((3, 1))), r"B: is 3x1; expected shape 2x\*"),
    (lambda: is_detectable(np.eye(2), np.ones((1, 3))), r"C: is 1x3; expected shape \*x2"),
    (lambda: is_stabilizable(np.ones((2, 3)), np.ones((2, 1))), r"A: is 2x3; expected a square matrix"),
    (lambda: is_stabilizable(np.eye(2)), r"B: B is missing"),
    (lambda: is_detectable(np.eye(2)), r"C: C is missing"),
    (lambda: is_stabilizable(np.eye(1), [[1.0]], alpha=-1.0), r"alpha: is not a finite number >= 0"),
    (lambda: is_stabilizable(control.ss(0.5, 1, 1, 0, 0.1)), r"sys: is a discrete-time system"),
    (lambda: is_detectable(control.ss(-1, 1, 1, 0), [[1.0]]), r"C: C given together with a python-control"),
])
def test_pbh_refusals(call, match):
    with pytest.raises(SpecError, match=match):
        call()


# --------------------------------------------------------------------------- invariant zeros


def siso_numerator_roots(A, B, C, D):
    num, _ = control.tfdata(control.ss2tf(A, B, C, D))
    return np.roots(np.trim_zeros(np.asarray(num[0][0], float), "f"))


@pytest.mark.parametrize("seed", range(5))
def test_square_zeros_agree_with_python_control(seed):
    rng = np.random.default_rng(seed)
    n, m = 4, 2
    A, B, C, D = (rng.standard_normal((n, n)), rng.standard_normal((n, m)), rng.standard_normal((m, n)),
                  rng.standard_normal((m, m)) if seed % 2 else np.zeros((m, m)))
    sys = control.ss(A, B, C, D)
    z = invariant_zeros(A, B, C, D)
    assert z.size == (n if seed % 2 else n - m)  # D invertible: n zeros; D = 0, CB invertible: n - m
    assert_same_zeros(z, control.zeros(sys))
    assert_same_zeros(invariant_zeros(sys), sys.zeros())


@pytest.mark.parametrize("seed", range(4))
def test_siso_zeros_are_the_roots_of_the_numerator(seed):
    rng = np.random.default_rng(10 + seed)
    A, B, C = rng.standard_normal((3, 3)), rng.standard_normal((3, 1)), rng.standard_normal((1, 3))
    D = np.array([[0.0 if seed < 2 else 0.8]])
    assert_same_zeros(invariant_zeros(A, B, C, D), siso_numerator_roots(A, B, C, D), rtol=1e-7, atol=1e-9)
    G = control.ss2tf(A, B, C, D)  # a TransferFunction is converted
    assert_same_zeros(invariant_zeros(G), invariant_zeros(A, B, C, D), rtol=1e-7, atol=1e-9)


def tall_common_zero(rng):
    """Rows (s + 3)(s + r) / ((s + 1)(s + 2)(s + 4)) for r = 5 and r = 0.5 in random coordinates: the
    only invariant zero of the 2 x 1 system is -3 (each row alone also has -r)."""
    poles = np.array([1.0, 2.0, 4.0])
    rows = [[(3 - a) * (r - a) / np.prod([b - a for b in poles if b != a]) for a in poles] for r in (5.0, 0.5)]
    T, Ti = random_similarity(rng, 3)
    return T @ np.diag(-poles) @ Ti, T @ np.ones((3, 1)), np.array(rows) @ Ti


def test_tall_and_wide_common_zero():
    A, B, C = tall_common_zero(np.random.default_rng(3))
    for row, r in zip(C, (5.0, 0.5)):  # the construction is right: each row has -3 and -r
        assert_same_zeros(invariant_zeros(A, B, row[None, :]), [-3.0, -r])
    np.testing.assert_allclose(invariant_zeros(A, B, C), [-3.0], rtol=1e-8)
    np.testing.assert_allclose(invariant_zeros(control.ss(A, B, C, 0)), [-3.0], rtol=1e-8)
    np.testing.assert_allclose(invariant_zeros(A.T, C.T, B.T), [-3.0], rtol=1e-8)  # the wide dual
    np.testing.assert_allclose(invariant_zeros(control.ss(A.T, C.T, B.T, 0)), [-3.0], rtol=1e-8)


@pytest.mark.parametrize("seed", range(3))
def test_generic_tall_and_wide_systems_have_no_zeros(seed):
    rng = np.random.default_rng(20 + seed)
    A, B, C = rng.standard_normal((4, 4)), rng.standard_normal((4, 1)), rng.standard_normal((3, 4))
    assert invariant_zeros(A, B, C).size == 0
    assert invariant_zeros(A, C.T, B.T).size == 0


def test_zeros_with_feedthrough_and_of_a_discrete_time_system():
    # 1 / (s + 1) + 1 = (s + 2) / (s + 1); zeros are algebraic, so a discrete-time system is accepted
    np.testing.assert_allclose(invariant_zeros([[-1.0]], [[1.0]], [[1.0]], [[1.0]]), [-2.0], rtol=1e-12)
    np.testing.assert_allclose(invariant_zeros(control.ss(-1, 1, 1, 1, 0.1)), [-2.0], rtol=1e-12)


def test_wide_system_with_dependent_inputs_is_regular():
    """A wide pencil needs full row rank only: two equal input columns do not make every s a zero."""
    assert invariant_zeros(-np.diag([1.0, 2.0]), np.eye(2)[:, [0, 1, 1]], [[1.0, 0.0]]).size == 0


def test_old_import_is_the_same_function():
    assert checks.invariant_zeros is spikecert.linalg.invariant_zeros


@pytest.mark.parametrize(("B", "C"), [
    (np.array([[1.0, 1.0], [1.0, 1.0]]), np.eye(2)),  # square, two equal input columns
    (np.array([[1.0, 1.0], [1.0, 1.0]]), np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])),  # tall, equal inputs
    (np.eye(2)[:, [0, 1, 0]], np.array([[1.0, 0.0], [1.0, 0.0]])),  # wide, dependent output rows
], ids=["square", "tall", "wide"])
def test_singular_pencil_is_refused(B, C):
    """A pencil that loses rank at every s (column rank when p >= m, row rank when p < m)."""
    A = -np.diag([1.0, 2.0])
    with pytest.raises(SpecError, match=r"sys: has a singular Rosenbrock pencil .* every complex number is an"):
        invariant_zeros(A, B, C)


@pytest.mark.parametrize(("args", "match"), [
    ((np.eye(2), np.ones((2, 1)), np.ones((1, 3))), r"C: is 1x3; expected shape \*x2"),
    ((np.eye(2), np.ones((2, 1)), np.ones((1, 2)), np.ones((2, 1))), r"D: is 2x1; expected shape 1x1"),
    ((np.eye(2), np.ones((2, 1))), r"C: C is missing"),
])
def test_zeros_refusals(args, match):
    with pytest.raises(SpecError, match=match):
        invariant_zeros(*args)


def test_square_zeros_agree_with_slycot_when_installed():
    slycot = pytest.importorskip("slycot")
    rng = np.random.default_rng(5)
    A, B, C, D = rng.standard_normal((4, 4)), rng.standard_normal((4, 2)), rng.standard_normal((2, 4)), np.zeros((2, 2))
    out = slycot.ab08nd(4, 2, 2, A, B, C, D)
    nu, Af, Bf = out[0], out[8], out[9]
    ref = np.sort_complex(scipy.linalg.eigvals(Af[:nu, :nu], Bf[:nu, :nu]))  # as python-control reads ab08nd
    assert_same_zeros(invariant_zeros(A, B, C, D), ref)


# --------------------------------------------------------------------------- the package exports them


def test_exported_from_the_package():
    for name in ("peak_to_peak_gain", "is_stabilizable", "is_detectable", "invariant_zeros", "PeakToPeakGain",
                 "PBHResult"):
        assert getattr(spikecert, name) is getattr(lti, name)


def test_importing_the_module_loads_neither_control_nor_the_lmi_stack():
    """python-control systems are recognised without importing python-control; certify (cvxpy) is loaded
    by the first peak_to_peak_gain only."""
    code = ("import sys, spikecert.lti; "
            "print(sorted(m for m in ('scipy', 'cvxpy', 'numba', 'control') if m in sys.modules))")
    out = subprocess.run([_sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_the_documented_example_runs_and_prints_what_it_says(capsys):
    from pathlib import Path

    page = (Path(__file__).resolve().parents[2] / "docs" / "python.md").read_text(encoding="utf-8")
    section = page.split("## Verified LTI utilities (Python API)", 1)[1].split("\n## ", 1)[0]
    lines = [line[4:] for line in section.splitlines() if line.startswith("    ")]
    assert len(lines) == 5
    exec("\n".join(lines), {})  # noqa: S102 - the page's own example
    printed = capsys.readouterr().out.splitlines()
    assert printed == [line.split("# ")[-1].split(" >=")[0] for line in lines[3:]]


def test_the_docstring_examples_hold():
    import doctest

    result = doctest.testmod(lti, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted >= 8 and result.failed == 0
