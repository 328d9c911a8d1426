"""Verified LTI utilities that python-control and MATLAB lack.

- :func:`peak_to_peak_gain`: rigorous upper bounds on the L1 norms of the impulse-response
  kernel, i.e. the peak-to-peak (L-infinity-induced) gains, per output/input pair and for the
  whole system.  The integrals are certify's own (:func:`spikecert.certify.kernels.peak_bound`).
- :func:`is_stabilizable`, :func:`is_detectable`: the PBH rank test with a decay-rate margin,
  returning the modes that fail (:func:`spikecert.linalg.pbh_modes`).
- :func:`invariant_zeros`: finite invariant zeros of square, tall and wide systems
  (:func:`spikecert.linalg.invariant_zeros`).

Every function takes a python-control ``StateSpace`` (or ``TransferFunction``, converted with
``control.ss``) or the matrices themselves.  ``import spikecert.lti`` loads numpy only; the
kernel integrals (which live in ``spikecert.certify``) are imported when first used.
"""

from __future__ import annotations

import math
import numbers
import sys as _sys
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._matrix import as_matrix
from .errors import SpecError
from .linalg import PBHMode, pbh_modes, pencil_normal_rank_deficient, spectral_abscissa
from .linalg import invariant_zeros as _invariant_zeros
from .tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ["PBHResult", "PeakToPeakGain", "invariant_zeros", "is_detectable", "is_stabilizable",
           "peak_to_peak_gain"]


@dataclass(frozen=True)
class PeakToPeakGain:
    """Upper bounds on the peak-to-peak gains of a stable continuous-time system.

    For y = h * u + D u with h(t) = C exp(A t) B and zero initial state,
    sup_t |y_i(t)| <= sum_j matrix[i, j] sup_t |u_j(t)| and
    sup_t max_i |y_i(t)| <= norm * sup_t max_j |u_j(t)|.

    Attributes
    ----------
    matrix
        ``p x m``: upper bounds on ||h_ij||_1 + |D_ij| (the L-infinity-induced gain of each
        output/input pair).
    kernel
        ``p x m``: upper bounds on ||h_ij||_1 alone (without D).
    norm
        Upper bound on the induced norm of the whole system for the max-norm on vectors:
        the largest row sum of ``matrix``.
    """

    matrix: np.ndarray
    kernel: np.ndarray
    norm: float


@dataclass(frozen=True)
class PBHResult:
    """Result of a PBH stabilizability or detectability test.

    True in a boolean context exactly when the test passes (``ok``), so
    ``if is_stabilizable(A, B): ...`` reads as expected.

    Attributes
    ----------
    ok
        No tested mode fails the rank test.
    modes
        Every tested mode (eigenvalue with Re >= -alpha; conjugate pairs once), with the
        smallest singular value of its PBH matrix and the rank threshold.
    failing
        The offending modes: tested modes whose PBH matrix is rank deficient.
    margin
        min(sigma_min - threshold) over the tested modes (negative when a mode fails);
        ``math.inf`` when no mode needs testing.
    """

    ok: bool
    modes: tuple[PBHMode, ...]
    failing: tuple[PBHMode, ...]
    margin: float

    def __bool__(self) -> bool:
        return self.ok


# --------------------------------------------------------------------------- input coercion


def _control_system(value: object) -> Any | None:
    """``value`` as a python-control StateSpace when it is a python-control LTI system, else None.

    python-control is not imported here: a system of it can only exist once it is loaded."""
    control = _sys.modules.get("control")
    if control is None or not isinstance(value, control.LTI):
        return None
    try:
        return control.ss(value)
    except ValueError as exc:  # e.g. a non-proper transfer function
        raise SpecError(f"cannot be converted to a state-space system: {exc}", path="sys",
                        expected="a proper StateSpace or TransferFunction") from None


def _system(sys_or_A: object, B: object, C: object, D: object, *, need: str, continuous: bool,
            what: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C, D) as checked float matrices, from a python-control system or from matrices.

    ``need``: the matrices required when given as arrays ("B", "C" or "BC"); a missing C (or B)
    becomes an empty matrix of the right shape.  ``continuous``: refuse discrete-time systems."""
    ss = _control_system(sys_or_A)
    if ss is not None:
        given = [name for name, v in (("B", B), ("C", C), ("D", D)) if v is not None]
        if given:
            raise SpecError(f"{', '.join(given)} given together with a python-control system", path=given[0],
                            expected=f"either {what}(sys) or {what}(A, {', '.join(need)}, ...) with matrices")
        if continuous and ss.dt not in (0, None):
            raise SpecError(f"is a discrete-time system (dt = {ss.dt!r})", path="sys",
                            expected="a continuous-time system (dt = 0)")
        return (np.array(ss.A, dtype=float), np.array(ss.B, dtype=float), np.array(ss.C, dtype=float),
                np.array(ss.D, dtype=float))
    A = as_matrix(sys_or_A, name="A", square=True)
    n = A.shape[0]
    for name in need:
        if {"B": B, "C": C}[name] is None:
            raise SpecError(f"{name} is missing", path=name,
                            expected=f"{what}(A, {', '.join(need)}, ...) or {what}(sys) with a python-control system")
    Bm = np.zeros((n, 0)) if B is None else as_matrix(B, shape=(n, None), name="B")
    Cm = np.zeros((0, n)) if C is None else as_matrix(C, shape=(None, n), name="C")
    p, m = Cm.shape[0], Bm.shape[1]
    Dm = np.zeros((p, m)) if D is None else as_matrix(D, shape=(p, m), name="D")
    return np.asarray(A), np.asarray(Bm), np.asarray(Cm), np.asarray(Dm)


# --------------------------------------------------------------------------- peak-to-peak gain


def _rounded_up(x: np.ndarray) -> np.ndarray:
    """The next float above each entry: a float sum (at most half an ulp low) rounded up."""
    return np.nextafter(x, np.inf)


def peak_to_peak_gain(sys: object, B: object = None, C: object = None, D: object = None, *,
                      tol: Tolerances = DEFAULT_TOLERANCES) -> PeakToPeakGain:
    """Verified peak-to-peak gains: upper bounds on the L1 norms of the impulse response.

    For x' = A x + B u, y = C x + D u, x(0) = 0, the kernel h(t) = C exp(A t) B gives
    ||y_i||_inf <= sum_j (||h_ij||_1 + |D_ij|) ||u_j||_inf, and the L-infinity-induced norm of
    the system (max-norm on vectors) is the largest row sum of that matrix.  Each ||h_ij||_1 is
    bounded from above by certify's sign-exact kernel integrals
    (:func:`spikecert.certify.kernels.peak_bound`): a composite rule plus rigorous local error
    terms and a tail bound, so the returned numbers are upper bounds, tight to about
    ``tol.quad_rel``; the additions of |D| and the row sums are rounded up.

    Parameters
    ----------
    sys
        A python-control ``StateSpace`` or ``TransferFunction`` (converted with ``control.ss``;
        continuous-time: ``dt`` 0 or unspecified), or the matrix A (then pass B and C).
    B, C, D
        The input, output and feedthrough matrices (``n x m``, ``p x n``, ``p x m``) when ``sys``
        is A; D defaults to zero.
    tol
        Tolerances of the kernel integrals (:class:`spikecert.tolerances.Tolerances`).

    Returns
    -------
    PeakToPeakGain
        ``matrix`` (``p x m``, with |D|), ``kernel`` (``p x m``, without D) and ``norm``
        (largest row sum of ``matrix``).

    Raises
    ------
    SpecError
        A is not Hurwitz (max Re eig >= -``tol.eig_real``: the kernel is not integrable, also when
        an unstable mode is hidden by a non-minimal realization; reduce it with
        ``control.minreal`` first), the system is discrete-time or not proper, or a matrix is
        missing, not numeric or of the wrong shape.
    NumericalError
        The kernel is too slow for its bandwidth to integrate (a pole very close to the
        imaginary axis compared with ||A||).

    Examples
    --------
    >>> import control
    >>> from spikecert.lti import peak_to_peak_gain
    >>> G = control.tf([1, -1], [1, 2, 1])  # h(t) = (1 - 2t) e^-t changes sign
    >>> g = peak_to_peak_gain(G)
    >>> round(g.norm, 6), float(abs(control.dcgain(G)))  # the exact L1 norm is 4 / sqrt(e) - 1
    (1.426123, 1.0)
    """
    A, Bm, Cm, Dm = _system(sys, B, C, D, need="BC", continuous=True, what="peak_to_peak_gain")
    abscissa = spectral_abscissa(A)
    if not abscissa < -tol.eig_real:
        raise SpecError(f"is not Hurwitz (max Re eig = {abscissa:.6g}): the impulse response is not integrable",
                        path="A", expected="a stable continuous-time system (every eigenvalue with Re < 0)")
    # certify's package import loads the LMI stack (cvxpy): only when a gain is computed
    from .certify.kernels import peak_bound

    kernel = np.asarray(peak_bound(A, Bm, Cm, tol=tol), dtype=float) if A.size else np.zeros(Dm.shape)
    absD = np.abs(Dm)
    matrix = np.where(absD > 0, _rounded_up(kernel + absD), kernel)
    rows = [math.fsum(row) for row in matrix]  # correctly rounded: one step up makes it an upper bound
    norm = float(_rounded_up(np.array(max(rows)))) if rows and max(rows) > 0 else 0.0
    return PeakToPeakGain(matrix=matrix, kernel=kernel, norm=norm)


# --------------------------------------------------------------------------- stabilizability, detectability


def _pbh(A: np.ndarray, M: np.ndarray, *, dual: bool, alpha: float, tol: Tolerances) -> PBHResult:
    if not (isinstance(alpha, numbers.Real) and not isinstance(alpha, bool) and math.isfinite(alpha) and alpha >= 0):
        raise SpecError("is not a finite number >= 0", path="alpha", found=alpha,
                        expected="a decay rate alpha >= 0 (0: the usual test of the closed right half-plane)")
    modes = tuple(m for m in pbh_modes(A, M, dual=dual, only_unstable=False, tol=tol)
                  if m.eigenvalue.real >= -alpha - tol.eig_real)
    failing = tuple(m for m in modes if m.deficient)
    margin = min((m.sigma_min - m.threshold for m in modes), default=math.inf)
    return PBHResult(ok=not failing, modes=modes, failing=failing, margin=float(margin))


def is_stabilizable(sys: object, B: object = None, *, alpha: float = 0.0,
                    tol: Tolerances = DEFAULT_TOLERANCES) -> PBHResult:
    """PBH stabilizability test of (A, B), optionally with a decay-rate margin ``alpha``.

    (A, B) is alpha-stabilizable when rank [A - lambda I, B] = n at every eigenvalue lambda of A
    with Re(lambda) >= -alpha (then some state feedback gives closed-loop poles with
    Re < -alpha).  The rank is decided by the smallest singular value against
    ``tol.rank_rel * max(1, ||[A, B]||)`` (:func:`spikecert.linalg.pbh_modes`); an eigenvalue
    counts as tested when Re >= -alpha - ``tol.eig_real``.

    Parameters
    ----------
    sys
        A continuous-time python-control ``StateSpace`` / ``TransferFunction``, or the matrix A.
    B
        The input matrix (``n x m``) when ``sys`` is A.
    alpha
        Decay-rate margin >= 0; 0 is the usual stabilizability.
    tol
        Tolerances of the rank test.

    Returns
    -------
    PBHResult
        ``ok`` (also the truth value), the tested ``modes``, the ``failing`` ones (the
        uncontrollable modes with Re >= -alpha) and the rank ``margin``.

    Raises
    ------
    SpecError
        B is missing or of the wrong shape, A is not square, alpha is negative, or the system
        is discrete-time.

    Examples
    --------
    >>> import numpy as np
    >>> from spikecert.lti import is_stabilizable
    >>> res = is_stabilizable(np.diag([1.0, -2.0]), [[1.0], [0.0]])  # the mode -2 is not controllable
    >>> bool(res), bool(is_stabilizable(np.diag([1.0, -2.0]), [[1.0], [0.0]], alpha=3.0))
    (True, False)
    >>> is_stabilizable(np.diag([1.0, -2.0]), [[1.0], [0.0]], alpha=3.0).failing[0].eigenvalue
    (-2+0j)
    """
    A, Bm, _, _ = _system(sys, B, None, None, need="B", continuous=True, what="is_stabilizable")
    return _pbh(A, Bm, dual=False, alpha=alpha, tol=tol)


def is_detectable(sys: object, C: object = None, *, alpha: float = 0.0,
                  tol: Tolerances = DEFAULT_TOLERANCES) -> PBHResult:
    """PBH detectability test of (A, C), optionally with a decay-rate margin ``alpha``.

    The dual of :func:`is_stabilizable`: rank [A - lambda I; C] = n at every eigenvalue lambda
    of A with Re(lambda) >= -alpha (then some observer has error poles with Re < -alpha).

    Parameters
    ----------
    sys
        A continuous-time python-control ``StateSpace`` / ``TransferFunction``, or the matrix A.
    C
        The output matrix (``p x n``) when ``sys`` is A.
    alpha
        Decay-rate margin >= 0; 0 is the usual detectability.
    tol
        Tolerances of the rank test.

    Returns
    -------
    PBHResult
        ``ok`` (also the truth value), the tested ``modes``, the ``failing`` ones (the
        unobservable modes with Re >= -alpha) and the rank ``margin``.

    Raises
    ------
    SpecError
        C is missing or of the wrong shape, A is not square, alpha is negative, or the system
        is discrete-time.

    Examples
    --------
    >>> import numpy as np
    >>> from spikecert.lti import is_detectable
    >>> res = is_detectable(np.diag([1.0, -2.0]), [[0.0, 1.0]])  # the unstable mode 1 is unobservable
    >>> bool(res), [m.eigenvalue for m in res.failing]
    (False, [(1+0j)])
    """
    A, _, Cm, _ = _system(sys, None, C, None, need="C", continuous=True, what="is_detectable")
    return _pbh(A, Cm, dual=True, alpha=alpha, tol=tol)


# --------------------------------------------------------------------------- invariant zeros


def invariant_zeros(sys: object, B: object = None, C: object = None, D: object = None, *,
                    tol: Tolerances = DEFAULT_TOLERANCES) -> np.ndarray:
    """Finite invariant zeros of (A, B, C, D), for square, tall and wide systems.

    The zeros are the s at which the Rosenbrock pencil [[A - s I, B], [C, D]] loses rank.
    Square systems: the finite generalised eigenvalues of the pencil (modulus below
    ``tol.zero_finite_max``); tall systems: the zeros common to two random square-downs,
    confirmed by the rank of the pencil (``tol.zero_match_rel``, ``tol.rank_rel``); wide systems:
    the zeros of the (tall) dual system (:func:`spikecert.linalg.invariant_zeros`).  Zeros are
    algebraic, so discrete-time systems are accepted too.

    Parameters
    ----------
    sys
        A python-control ``StateSpace`` or ``TransferFunction``, or the matrix A.
    B, C, D
        The input, output and feedthrough matrices when ``sys`` is A; D defaults to zero.
    tol
        Tolerances of the rank decisions.

    Returns
    -------
    numpy.ndarray
        The finite zeros (complex), each once per multiplicity, in the order of
        ``numpy.sort_complex`` (real, then imaginary part: the two zeros of a conjugate pair whose
        real parts differ by rounding may come in either order); empty when there is none.

    Raises
    ------
    SpecError
        A matrix is missing, not numeric or of the wrong shape, or the pencil is singular (it
        loses rank at every s, e.g. B with dependent columns or C with dependent rows in a
        square system): then every complex number is an invariant zero.

    Examples
    --------
    >>> import numpy as np
    >>> from spikecert.lti import invariant_zeros
    >>> invariant_zeros(-np.diag([1.0, 2.0]), np.ones((2, 1)), [[2.0, -1.0]])  # (s + 3) / ((s + 1)(s + 2))
    array([-3.+0.j])
    """
    A, Bm, Cm, Dm = _system(sys, B, C, D, need="BC", continuous=False, what="invariant_zeros")
    deficient = pencil_normal_rank_deficient(A, Bm, Cm, Dm, tol=tol)
    if deficient is not None:
        raise SpecError(f"has a singular Rosenbrock pencil [[A - sI, B], [C, D]] (sigma_min = {deficient:.3g} at "
                        "generic points): every complex number is an invariant zero", path="sys",
                        expected="a system whose pencil has full normal rank (independent inputs and outputs)")
    z = _invariant_zeros(A, Bm, Cm, Dm, tol=tol)
    return np.sort_complex(z.astype(complex))
