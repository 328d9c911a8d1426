"""Small linear-algebra tests shared by the controller design and ``certify``."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ["PBHMode", "augmented_pair", "invariant_zeros", "pbh_modes", "pencil_normal_rank_deficient", "series_pair",
           "spectral_abscissa", "vector_norm"]


@dataclass(frozen=True)
class PBHMode:
    """One eigenvalue of A and the smallest singular value of its PBH matrix."""

    eigenvalue: complex
    sigma_min: float
    threshold: float

    @property
    def deficient(self) -> bool:
        return self.sigma_min <= self.threshold


def vector_norm(v) -> float:
    """The Euclidean norm |v| without overflow in the squares: s |v / s|, s = max_i |v_i|
    (np.linalg.norm squares the entries, so a vector whose entries are finite but above
    1.3e154 gets the norm inf).  inf only when |v| itself is beyond the largest float (or
    an entry is inf), nan for a nan entry."""
    v = np.abs(np.asarray(v, dtype=float)).ravel()
    if v.size == 0:
        return 0.0
    s = float(np.max(v))
    if not (math.isfinite(s) and s > 0):
        return float(np.nan) if np.any(np.isnan(v)) else s
    with np.errstate(over="ignore"):
        return float(s * np.linalg.norm(v / s))


def spectral_abscissa(A: np.ndarray) -> float:
    """max Re eig(A) (-inf for an empty matrix)."""
    if A.size == 0:
        return -np.inf
    return float(np.max(np.linalg.eigvals(A).real))


def pbh_modes(
    A: np.ndarray,
    M: np.ndarray,
    *,
    dual: bool = False,
    only_unstable: bool = True,
    tol: Tolerances = DEFAULT_TOLERANCES,
) -> list[PBHMode]:
    """PBH rank test of (A, M) at the eigenvalues of A.

    ``dual=False``: rank [A - lambda I, M] (controllability, M = B).
    ``dual=True``:  rank [A - lambda I; M] (observability, M = C).
    With ``only_unstable`` only eigenvalues with Re >= -tol.eig_real are tested
    (stabilizability/detectability, THEORY section 3 check 5).

    Returns one :class:`PBHMode` per tested eigenvalue (conjugate pairs once; eigenvalues
    within ``tol.eig_same_rel * max(1, ||[A, M]||)`` of a tested one are the same mode).
    The rank threshold is ``tol.rank_rel * max(1, ||[A, M]||)``.
    """
    n = A.shape[0]
    if n == 0:
        return []
    eigs = np.linalg.eigvals(A)
    stack = (lambda P: np.vstack([P, M])) if dual else (lambda P: np.hstack([P, M]))
    scale = max(1.0, float(np.linalg.norm(stack(A), 2)))
    thr = tol.rank_rel * scale
    modes: list[PBHMode] = []
    for lam in eigs:
        if only_unstable and lam.real < -tol.eig_real:
            continue
        if lam.imag < -tol.eig_real:  # its conjugate is tested
            continue
        if any(abs(lam - m.eigenvalue) <= tol.eig_same_rel * scale for m in modes):
            continue
        P = stack(A - lam * np.eye(n))
        s = np.linalg.svd(P, compute_uv=False)
        modes.append(PBHMode(eigenvalue=complex(lam), sigma_min=float(s[-1]), threshold=thr))
    return modes


def augmented_pair(A_p: np.ndarray, B_p: np.ndarray, C_p: np.ndarray, A_f: np.ndarray, B_f: np.ndarray,
                   C_f: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A_cont, B_cont, C_cont) of THEORY section 3, check 6: the plant in series with the
    decoder filter, A_cont = [[A_p, 0], [B_f C_p, A_f]], B_cont = [B_p; 0],
    C_cont = [0, C_f] (B_f with the encoder gain kappa absorbed, where there is one).
    :func:`series_pair` without an plant-input filter."""
    n_u = B_p.shape[1]
    return series_pair(A_p, B_p, C_p, np.zeros((0, 0)), np.zeros((0, n_u)), np.zeros((n_u, 0)), A_f, B_f, C_f)


def series_pair(A_p: np.ndarray, B_p: np.ndarray, C_p: np.ndarray, A_g: np.ndarray, B_g: np.ndarray,
                C_g: np.ndarray, A_f: np.ndarray, B_f: np.ndarray,
                C_f: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A_cont, B_cont, C_cont) of the series connection plant-input filter -> plant -> sensor
    filter (THEORY sections 3.6 and 7), state (x_p, x_g, x_f):

        A_cont = [[A_p, B_p C_g, 0], [0, A_g, 0], [B_f C_p, 0, A_f]]
        B_cont = [B_p D_g; B_g; 0]        C_cont = [D_f C_p, 0, C_f]

    A link without a filter passes its signal straight through (D_g = I when n_g = 0;
    D_f = I when n_f = 0 and C_f is the n_y x 0 placeholder of a controller that reads
    y); with a filter D = 0.  Without an plant-input filter this is the
    augmented pair [[A_p, 0], [B_f C_p, A_f]], [B_p; 0], [0, C_f] of section 3; without a
    sensor filter it is section 7's [[A_p, B_p C_g], [0, A_g]], [0; B_g], [C_p, 0].
    The one implementation: the observer design, the lowered loop and certify use it."""
    n_p, n_g, n_f = A_p.shape[0], A_g.shape[0], A_f.shape[0]
    n_u = B_p.shape[1]
    Z = np.zeros
    A = np.block([[A_p, B_p @ C_g, Z((n_p, n_f))],
                  [Z((n_g, n_p)), A_g, Z((n_g, n_f))],
                  [B_f @ C_p, Z((n_f, n_g)), A_f]])
    B = np.vstack([B_p if n_g == 0 else Z((n_p, n_u)), B_g, Z((n_f, n_u))])
    n_yhat = C_f.shape[0]
    direct = n_f == 0 and n_yhat == C_p.shape[0]  # no sensor filter, C_f an n_y x 0 placeholder: y_hat = y
    C = np.hstack([C_p if direct else Z((n_yhat, n_p)), Z((n_yhat, n_g)), C_f])
    return A, B, C


def invariant_zeros(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray | None = None, *,
                    tol: Tolerances = DEFAULT_TOLERANCES) -> np.ndarray:
    """Finite invariant zeros of (A, B, C, D): the s where the Rosenbrock pencil
    [[A - s I, B], [C, D]] drops below its normal rank.

    Square systems: finite generalised eigenvalues of the Rosenbrock pencil (modulus
    below tol.zero_finite_max).  Tall systems (more outputs than inputs): zeros common
    to two random square-downs (R C, R D), within tol.zero_match_rel, confirmed by the
    rank of the pencil (tol.rank_rel).  Wide systems (more inputs than outputs): the
    zeros of the dual (A', C', B', D'), which is tall (its pencil is the transpose).

    The pencil must have full normal rank (:func:`pencil_normal_rank_deficient` is None):
    a singular square pencil has no well-defined generalised eigenvalues.
    """
    import scipy.linalg  # here: ``spikecert.linalg`` itself loads numpy only

    n, m = B.shape
    p = C.shape[0]
    D = np.zeros((p, m)) if D is None else D
    if p < m:
        return invariant_zeros(A.T, C.T, B.T, D.T, tol=tol)

    def square_zeros(Cs: np.ndarray, Ds: np.ndarray) -> np.ndarray:
        M = np.block([[A, B], [Cs, Ds]])
        N = np.block([[np.eye(n), np.zeros((n, m))], [np.zeros((m, n + m))]])
        w = scipy.linalg.eigvals(M, N)
        return w[np.isfinite(w) & (np.abs(w) < tol.zero_finite_max)]

    if p == m:
        return square_zeros(C, D)
    rng = np.random.default_rng(0)
    R1, R2 = rng.standard_normal((m, p)), rng.standard_normal((m, p))
    z1, z2 = square_zeros(R1 @ C, R1 @ D), square_zeros(R2 @ C, R2 @ D)
    out = []
    for z in z1:
        if z2.size and np.min(np.abs(z2 - z)) <= tol.zero_match_rel * max(1.0, abs(z)):
            P = np.block([[A - z * np.eye(n), B], [C, D]])
            s = np.linalg.svd(P, compute_uv=False)
            if s[-1] <= tol.rank_rel * max(1.0, s[0]):
                out.append(z)
    return np.array(out, dtype=complex)


def pencil_normal_rank_deficient(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray | None = None, *,
                                 tol: Tolerances = DEFAULT_TOLERANCES) -> float | None:
    """sigma_min of the Rosenbrock pencil [[A - lambda I, B], [C, D]] at generic points when it is rank
    deficient (column rank for square and tall systems, row rank for wide ones) at all of them (a
    singular pencil: every lambda is a zero); None when it has full normal rank.

    A singular square pencil has no well-defined generalised eigenvalues (LAPACK returns 0/0),
    so this must be tested before :func:`invariant_zeros` is trusted.  Tested at
    tol.pencil_generic_points points, with the rank threshold of tol.rank_rel.
    """
    n, m = B.shape
    D = np.zeros((C.shape[0], m)) if D is None else D
    # Generic points on the scale of A's spectrum (far larger |lambda| would shrink sigma_min of a
    # regular pencil like |C_f (lambda I - A_f)^-1 B_f|, i.e. with the relative degree).
    radius = max(1.0, float(np.max(np.abs(np.linalg.eigvals(A)), initial=0.0)))
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(tol.pencil_generic_points):
        lam = radius * complex(rng.standard_normal(), rng.standard_normal())
        P = np.block([[A - lam * np.eye(n), B], [C, D]])
        s = np.linalg.svd(P, compute_uv=False)
        if s[-1] > tol.rank_rel * max(1.0, float(s[0])):
            return None
        worst = max(worst, float(s[-1]))
    return worst
