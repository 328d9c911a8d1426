"""Small linear-algebra tests shared by the controller design and ``certify``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ["PBHMode", "pbh_modes", "spectral_abscissa"]


@dataclass(frozen=True)
class PBHMode:
    """One eigenvalue of A and the smallest singular value of its PBH matrix."""

    eigenvalue: complex
    sigma_min: float
    threshold: float

    @property
    def deficient(self) -> bool:
        return self.sigma_min <= self.threshold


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
    The one implementation: the observer design, the lowered loop and certify use it."""
    n_p, n_f = A_p.shape[0], A_f.shape[0]
    A = np.block([[A_p, np.zeros((n_p, n_f))], [B_f @ C_p, A_f]])
    B = np.vstack([B_p, np.zeros((n_f, B_p.shape[1]))])
    C = np.hstack([np.zeros((C_f.shape[0], n_p)), C_f])
    return A, B, C

