"""Sound L1 norms and exponential bounds of LTI kernels C exp(A s) B.

Every integral is an upper bound: the adaptive quadrature's own error estimate and
an explicit tail bound beyond the integration horizon are added.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import quad_vec
from scipy.linalg import expm, solve_continuous_lyapunov

from ..tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ["ExpBound", "exp_bound", "l1_parts", "l1_spectral", "peak_bound"]


@dataclass(frozen=True)
class ExpBound:
    """||exp(A t)|| <= kappa exp(-sigma t) for all t >= 0."""

    kappa: float
    sigma: float


def exp_bound(A: np.ndarray) -> ExpBound:
    """A Lyapunov bound on ||exp(A t)|| for Hurwitz A.

    With A'P + PA = -I: V = x'Px decays as V' <= -V / lambda_max(P), so
    ||exp(At)|| <= sqrt(cond(P)) exp(-t / (2 lambda_max(P))).  For a normal A
    (e.g. diagonal) the exact ||exp(At)|| = exp(alpha t) is used instead.
    """
    n = A.shape[0]
    eig = np.linalg.eigvals(A)
    alpha = float(np.max(eig.real))
    if alpha >= 0:
        raise ValueError("exp_bound needs a Hurwitz matrix")
    if np.linalg.norm(A @ A.T - A.T @ A) <= 1e-13 * max(1.0, np.linalg.norm(A)) ** 2:
        return ExpBound(kappa=1.0 + 1e-12, sigma=-alpha * (1 - 1e-12))
    P = solve_continuous_lyapunov(A.T, -np.eye(n))
    P = (P + P.T) / 2
    w = np.linalg.eigvalsh(P)
    if w[0] <= 0:
        raise ValueError("Lyapunov solution not positive definite")
    return ExpBound(kappa=float(np.sqrt(w[-1] / w[0])) * (1 + 1e-10), sigma=float(1 / (2 * w[-1])) * (1 - 1e-10))


def l1_parts(
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    *,
    tol: Tolerances = DEFAULT_TOLERANCES,
) -> tuple[np.ndarray, np.ndarray]:
    """Upper bounds on int_0^inf max(+-K_ij(s), 0) ds for K(s) = C exp(A s) B.

    Returns ``(pos, neg)``, each ``C.shape[0] x B.shape[1]``.  ``A`` must be Hurwitz.
    """
    n_out, n_in = C.shape[0], B.shape[1]
    if n_out == 0 or n_in == 0 or not np.any(C) or not np.any(B):
        z = np.zeros((n_out, n_in))
        return z, z.copy()
    T, tail, scale = _horizon(A, B, C, tol)

    def f(s: float) -> np.ndarray:
        K = C @ expm(A * s) @ B
        return np.concatenate([np.maximum(K, 0).ravel(), np.maximum(-K, 0).ravel()])

    val, err = quad_vec(f, 0.0, T, epsrel=tol.quad_rel, epsabs=tol.quad_rel * 1e-3 * scale, norm="max",
                        limit=20000)
    val = np.asarray(val) + float(err) + tail
    k = n_out * n_in
    return val[:k].reshape(n_out, n_in), val[k:].reshape(n_out, n_in)


def _horizon(A: np.ndarray, B: np.ndarray, C: np.ndarray, tol: Tolerances) -> tuple[float, float, float]:
    """(T, tail, scale): int_T^inf ||C exp(As) B|| ds <= tail = 1e-3 quad_rel scale."""
    eb = exp_bound(A)
    scale = eb.kappa * np.linalg.norm(C, 2) * np.linalg.norm(B, 2) / eb.sigma
    T = float(np.log(1.0 / (tol.quad_rel * 1e-3))) / eb.sigma
    return T, float(scale * np.exp(-eb.sigma * T)), float(scale)


def l1_spectral(A: np.ndarray, B: np.ndarray, C: np.ndarray, *, tol: Tolerances = DEFAULT_TOLERANCES) -> float:
    """Upper bound on int_0^inf ||C exp(A s) B||_2 ds (quadrature + its error + tail)."""
    if not np.any(C) or not np.any(B):
        return 0.0
    T, tail, scale = _horizon(A, B, C, tol)
    val, err = quad_vec(lambda s: np.linalg.norm(C @ expm(A * s) @ B, 2), 0.0, T, epsrel=tol.quad_rel,
                        epsabs=tol.quad_rel * 1e-3 * scale, limit=20000)
    return float(val) + float(err) + tail


def peak_bound(A: np.ndarray, B: np.ndarray, C: np.ndarray, *, tol: Tolerances = DEFAULT_TOLERANCES) -> np.ndarray:
    """Peak-to-peak gains: |(C x)_i(t)| <= sum_j P_ij sup|u_j| for x' = Ax + Bu, x(0) = 0."""
    pos, neg = l1_parts(A, B, C, tol=tol)
    return pos + neg
