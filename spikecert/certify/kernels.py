"""Sound L1 norms and exponential bounds of LTI kernels C exp(A s) B.

Every integral is an upper bound: a composite rule on a fine grid plus rigorous
local error terms and an explicit tail bound beyond the grid.
"""

from __future__ import annotations

from dataclasses import dataclass

import math

import numpy as np
from scipy.linalg import expm, matrix_balance, solve_continuous_lyapunov

from ..tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ["ExpBound", "exp_bound", "l1_parts", "l1_spectral", "peak_bound"]


@dataclass(frozen=True)
class ExpBound:
    """||exp(A t)|| <= kappa exp(-sigma t) for all t >= 0."""

    kappa: float
    sigma: float


def exp_bound(A: np.ndarray) -> ExpBound:
    """A Lyapunov bound on ||exp(A t)|| for Hurwitz A.

    For a normal A (e.g. diagonal) the exact ||exp(At)|| = exp(alpha t) is used.
    Otherwise, for a few rates sigma = f alpha (alpha = -max Re eig), solve
    (A + sigma I)'P + P(A + sigma I) = -I: then x'Px decays at least as exp(-2 sigma t)
    and ||exp(At)|| <= sqrt(cond P) exp(-sigma t).  The pair with the smallest
    kappa / sigma (the bound's integral) is returned.  Shifting keeps sigma near the
    true decay for strongly non-normal A, where the unshifted equation gives a
    useless sigma = 1 / (2 lambda_max(P)).
    """
    n = A.shape[0]
    eig = np.linalg.eigvals(A)
    alpha = -float(np.max(eig.real))
    if alpha <= 0:
        raise ValueError("exp_bound needs a Hurwitz matrix")
    if np.linalg.norm(A @ A.T - A.T @ A) <= 1e-13 * max(1.0, np.linalg.norm(A)) ** 2:
        return ExpBound(kappa=1.0 + 1e-12, sigma=alpha * (1 - 1e-12))
    best = None
    for frac in (0.25, 0.5, 0.75):
        sigma = frac * alpha
        As = A + sigma * np.eye(n)
        P = solve_continuous_lyapunov(As.T, -np.eye(n))
        P = (P + P.T) / 2
        w = np.linalg.eigvalsh(P)
        if w[0] <= 0 or np.linalg.eigvalsh(As.T @ P + P @ As)[-1] >= 0:
            continue
        cand = ExpBound(kappa=float(np.sqrt(w[-1] / w[0])) * (1 + 1e-10), sigma=sigma * (1 - 1e-10))
        if best is None or cand.kappa / cand.sigma < best.kappa / best.sigma:
            best = cand
    if best is None:
        raise ArithmeticError("no shifted Lyapunov equation verified for exp_bound")
    return best


def _grid(A: np.ndarray, B: np.ndarray, R: np.ndarray, tol: Tolerances, block: int = 512):
    """Yield (h, F, X) blocks: F[k] = R exp(A s_k) B and X[k] = exp(A s_k) B on a uniform
    grid s_k = k h, block by block, until the tail beyond the grid is negligible.

    Returns the step, and lets the caller bound what happens between grid points
    with local derivative bounds (no global constant needed).
    """
    n = A.shape[0]
    a_norm = max(float(np.linalg.norm(A, 2)), 1e-12)
    h = min(1e-3, 1e-3 / a_norm)
    E = expm(A * h)
    powers = np.empty((block, n, n))
    powers[0] = np.eye(n)
    for j in range(1, block):
        powers[j] = powers[j - 1] @ E
    step_block = powers[-1] @ E
    X0 = np.array(B, dtype=float)
    return h, powers, step_block, X0


def _integrate(A: np.ndarray, B: np.ndarray, R: np.ndarray, tol: Tolerances, *, spectral: bool):
    """Sound integrals over [0, inf) of the positive and negative parts of each entry of
    K(s) = R exp(A s) B (``spectral=False``) or of ||K(s)||_2 (``spectral=True``).

    Composite trapezoid rule on a fine grid plus a rigorous error term per interval:
    on [s_k, s_k + h], |K^(m)_ij| <= ||R_i A^m|| e^{||A|| h} |X_k,j| with
    X_k = exp(A s_k) B.  An interval where an entry may change sign (|K_k| <= h D1)
    gets error <= 2 D1 h^2 (both the integral and the rule are that small there);
    otherwise the entry is smooth and single-signed and the error is <= h^3 D2 / 12.
    The norm is only Lipschitz: error <= h^2 D1 / 4.  Beyond the grid, the tail is
    <= ||R|| kappa |X_N| / sigma with ||exp(At)|| <= kappa exp(-sigma t).
    """
    eb = exp_bound(A)
    h, powers, step_block, X = _grid(A, B, R, tol)
    grow = float(np.exp(np.linalg.norm(A, 2) * h))
    RA = np.linalg.norm(R @ A, axis=1)  # ||R_i A||
    RA2 = np.linalg.norm(R @ A @ A, axis=1)
    r_norm = float(np.linalg.norm(R, 2))
    RAs = float(np.linalg.norm(R @ A, 2))
    shape = (R.shape[0], B.shape[1])
    pos = np.zeros(shape)
    neg = np.zeros(shape)
    spec = 0.0
    err = np.zeros(shape)
    err_s = 0.0
    prev_F = None
    prev_X = None
    scale = 0.0
    for _ in range(200_000):
        Xs = powers @ X  # (block, n, n_in)
        Fs = R @ Xs  # (block, n_out, n_in)
        if prev_F is not None:
            Fs = np.concatenate([prev_F[None], Fs])
            Xs = np.concatenate([prev_X[None], Xs])
        a, b = Fs[:-1], Fs[1:]
        xcol = np.linalg.norm(Xs[:-1], axis=1)  # (m, n_in): |X_k,j|
        d1 = RA[None, :, None] * xcol[:, None, :] * grow
        if spectral:
            na = np.linalg.norm(a, ord=2, axis=(1, 2))
            nb = np.linalg.norm(b, ord=2, axis=(1, 2))
            spec += float(np.sum(na + nb) * h / 2)
            err_s += float(np.sum(RAs * np.linalg.norm(Xs[:-1], ord=2, axis=(1, 2)) * grow) * h * h / 4)
        else:
            pos += np.sum(np.maximum(a, 0) + np.maximum(b, 0), axis=0) * h / 2
            neg += np.sum(np.maximum(-a, 0) + np.maximum(-b, 0), axis=0) * h / 2
            d2 = RA2[None, :, None] * xcol[:, None, :] * grow
            kink = np.abs(a) <= h * d1
            err += np.sum(np.where(kink, 2 * d1 * h * h, d2 * h ** 3 / 12), axis=0)
        prev_F, prev_X = Fs[-1], Xs[-1]
        X = step_block @ X
        scale = max(scale, float(np.abs(pos).max() + np.abs(neg).max()) if not spectral else spec)
        tail = r_norm * eb.kappa * float(np.linalg.norm(prev_X, 2)) / eb.sigma
        if tail <= tol.quad_rel * 1e-3 * max(scale, 1e-300) or tail == 0.0:
            break
    else:  # pragma: no cover - only for pathologically slow decay
        raise ArithmeticError("kernel integral did not converge")
    if spectral:
        return spec + err_s + tail
    return pos + err + tail, neg + err + tail


def _parts_exact(A: np.ndarray, B: np.ndarray, R: np.ndarray, tol: Tolerances, max_depth: int = 40):
    """Sound int_0^inf max(+-K_ij, 0) for K(s) = R exp(A s) B, exact between sign changes.

    On a grid s_k = k h, an interval where an entry cannot vanish
    (|K_k| > h D1, D1 >= sup |K'| there from a 6th-order Taylor bound around s_k with
    X_k = exp(A s_k) B) is integrated exactly with the antiderivative
    R A^-1 exp(A s) B.  Intervals that may hold a zero are bisected (exact
    propagation exp(A h / 2^d)); at the depth limit, or once it is negligible, the
    interval's |K| integral is bounded by h' (|K_a| + |K_b|) / 2 + h'^2 D1 / 2 and
    added to both parts.
    Beyond the grid the tail <= ||R|| kappa |X_N| / sigma is added to both parts.
    """
    n = A.shape[0]
    eb = exp_bound(A)
    a_norm = max(float(np.linalg.norm(A, 2)), 1e-12)
    h = 0.05 / a_norm
    block = 256
    E = expm(A * h)
    powers = np.empty((block + 1, n, n))
    powers[0] = np.eye(n)
    for j in range(1, block + 1):
        powers[j] = powers[j - 1] @ E
    Ainv = np.linalg.inv(A)
    RAinv = R @ Ainv
    # Taylor bound of |K'| on [a, a + w]: sum_r w^r / r! |R A^(r+1) X_a| + remainder
    # w^m / m! ||R A^(m+1)|| e^{||A|| w} |X_a|.  Order m = 6 makes the remainder
    # ~(0.05)^6 / 720 of the scale, so only genuine zeros are ambiguous.
    order = 6
    RAk = [R @ np.linalg.matrix_power(A, r + 1) for r in range(order)]
    rem_n = np.linalg.norm(R @ np.linalg.matrix_power(A, order + 1), axis=1)
    fact = [math.factorial(r) for r in range(order + 1)]
    r_norm = float(np.linalg.norm(R, 2))
    sub = [expm(A * (h / 2 ** d)) for d in range(max_depth + 1)]
    grow = float(np.exp(a_norm * h))
    shape = (R.shape[0], B.shape[1])
    pos, neg, extra = np.zeros(shape), np.zeros(shape), np.zeros(shape)

    def refine(Xa: np.ndarray, depth: int, i: int, j: int) -> None:
        """Integrate entry (i, j) over [a, a + h / 2^depth] starting at state Xa (column j)."""
        width = h / 2 ** depth
        Xb = sub[depth] @ Xa
        fa, fb = float(R[i] @ Xa), float(R[i] @ Xb)
        d1 = sum(width ** r / fact[r] * abs(float(RAk[r][i] @ Xa)) for r in range(order))
        d1 += width ** order / fact[order] * rem_n[i] * float(np.sqrt(Xa @ Xa)) * np.exp(a_norm * width)
        if abs(fa) > width * d1:
            val = float(RAinv[i] @ (Xb - Xa))
            (pos if fa > 0 else neg)[i, j] += abs(val)
            return
        bound = width * (abs(fa) + abs(fb)) / 2 + width * width * d1 / 2
        if depth == max_depth or bound <= width * negligible:
            extra[i, j] += bound
            return
        refine(Xa, depth + 1, i, j)
        refine(sub[depth + 1] @ Xa, depth + 1, i, j)

    X = np.array(B, dtype=float)
    scale = 0.0
    # An interval whose |K| integral is provably below width * negligible is not
    # refined further (its bound is added instead): relative 1e-10 of the kernel's peak,
    # so the total added stays ~1e-10 of the integral per unit time.  Without it,
    # entries that vanish to high order at s = 0 would be bisected exponentially.
    # The scale is the kernel's peak on the first block, or 1e-3 ||R|| ||B|| when the
    # kernel vanishes there (possibly identically, e.g. a controller ignoring y_hat).
    negligible = 1e-10 * max(float(np.max(np.abs(R @ (powers @ X)))),
                             1e-3 * float(np.linalg.norm(R, 2) * np.linalg.norm(B, 2)), 1e-300)
    for _ in range(100_000):
        Xs = powers @ X  # (block + 1, n, n_in): grid points k .. k + block
        Fs = R @ Xs
        G = RAinv @ Xs
        exact = G[1:] - G[:-1]  # integral over each interval
        Xa = Xs[:-1]
        d1 = sum(h ** r / fact[r] * np.abs(RAk[r] @ Xa) for r in range(order))
        d1 += h ** order / fact[order] * rem_n[None, :, None] * np.linalg.norm(Xa, axis=1)[:, None, :] * grow
        clear = np.abs(Fs[:-1]) > h * d1
        pos += np.sum(np.where(clear & (Fs[:-1] > 0), np.abs(exact), 0.0), axis=0)
        neg += np.sum(np.where(clear & (Fs[:-1] < 0), np.abs(exact), 0.0), axis=0)
        unclear = ~clear
        if np.any(unclear):
            # Ambiguous intervals whose |K| integral is already negligible are bounded
            # here; only the others are bisected.
            small = h * (np.abs(Fs[:-1]) + np.abs(Fs[1:])) / 2 + h * h * d1 / 2
            settle = unclear & (small <= h * negligible)
            extra += np.sum(np.where(settle, small, 0.0), axis=0)
            for k, i, j in zip(*np.nonzero(unclear & ~settle)):
                refine(Xs[k][:, j], 0, i, j)
        X = Xs[-1]
        scale = max(scale, float(np.max(pos + neg)))
        tail = r_norm * eb.kappa * float(np.linalg.norm(X, 2)) / eb.sigma
        if tail <= tol.quad_rel * 1e-3 * max(scale, 1e-300) or tail == 0.0:
            break
    else:  # pragma: no cover
        raise ArithmeticError("kernel integral did not converge")
    return pos + extra + tail, neg + extra + tail


def _balanced(A: np.ndarray, B: np.ndarray, C: np.ndarray):
    """The same kernel C exp(As) B in exactly (power-of-two) diagonally balanced
    coordinates: a strongly non-normal A of huge norm otherwise forces a tiny grid step."""
    A = np.asarray(A, dtype=float)
    _, (d, _perm) = matrix_balance(A, permute=False, separate=True)
    return A * d[None, :] / d[:, None], np.asarray(B, float) / d[:, None], np.asarray(C, float) * d[None, :]


def l1_parts(
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    *,
    tol: Tolerances = DEFAULT_TOLERANCES,
) -> tuple[np.ndarray, np.ndarray]:
    """Upper bounds on int_0^inf max(+-K_ij(s), 0) ds for K(s) = C exp(A s) B.

    Returns ``(pos, neg)``, each ``C.shape[0] x B.shape[1]``.  ``A`` must be Hurwitz.
    See :func:`_parts_exact` for the method.
    """
    n_out, n_in = C.shape[0], B.shape[1]
    if n_out == 0 or n_in == 0 or not np.any(C) or not np.any(B):
        z = np.zeros((n_out, n_in))
        return z, z.copy()
    A, B, C = _balanced(A, B, C)
    return _parts_exact(A, B, C, tol)


def l1_spectral(A: np.ndarray, B: np.ndarray, C: np.ndarray, *, tol: Tolerances = DEFAULT_TOLERANCES) -> float:
    """Upper bound on int_0^inf ||C exp(A s) B||_2 ds."""
    if not np.any(C) or not np.any(B):
        return 0.0
    return float(_integrate(*_balanced(A, B, C), tol, spectral=True))


def peak_bound(A: np.ndarray, B: np.ndarray, C: np.ndarray, *, tol: Tolerances = DEFAULT_TOLERANCES) -> np.ndarray:
    """Peak-to-peak gains: |(C x)_i(t)| <= sum_j P_ij sup|u_j| for x' = Ax + Bu, x(0) = 0."""
    pos, neg = l1_parts(A, B, C, tol=tol)
    return pos + neg
