"""Sound L1 norms and exponential bounds of LTI kernels C exp(A s) B.

Every integral is an upper bound: a composite rule on a fine grid plus rigorous
local error terms and an explicit tail bound beyond the grid.  Grid steps, block
sizes, split thresholds and rounding allowances are fields of
:class:`~spikecert.tolerances.Tolerances` (``tol``), documented there.
"""

from __future__ import annotations

import contextlib
import contextvars
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm, matrix_balance, schur, solve_continuous_lyapunov, solve_sylvester

from ..errors import NumericalError
from ..tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ["ExpBound", "exp_bound", "l1_parts", "l1_spectral", "local_growth", "peak_bound", "reuse",
           "semigroup_bounds", "shifted_lyapunov"]


@dataclass(frozen=True)
class ExpBound:
    """||exp(A t)|| <= kappa exp(-sigma t) for all t >= 0."""

    kappa: float
    sigma: float


#: A positive floor for the scale of a stopping test (arithmetic: keeps ``0 <= 0`` from
#: stopping an integral whose scale is still zero).
_TINY = 1e-300
#: math.exp overflows above about 709.78: a growth factor exp(x) with x >= this is useless.
_EXP_MAX = 700.0

#: Inside :func:`reuse`: the results of :func:`exp_bound` and :func:`l1_parts` so far, the
#: norms ||Phi_k|| of :func:`semigroup_bounds` and the bisection steps of
#: :func:`_parts_exact`, keyed by the exact bytes of their arguments and the tolerances
#: (None outside).
_MEMO: contextvars.ContextVar[dict | None] = contextvars.ContextVar("spikecert_kernel_memo", default=None)


@contextlib.contextmanager
def reuse() -> Iterator[None]:
    """Within the block, :func:`exp_bound` and :func:`l1_parts` compute each bound once
    and return it again for the same arguments (equal bytes, shapes and tolerances): one
    certify run asks for the same closed-loop kernels from several checks and routes
    (the same exp_bound of the closed-loop matrix from every integral).  Likewise the
    parts of a computation that depend on the matrix alone: the norms ||exp(A h)^k|| of
    :func:`semigroup_bounds` and the steps exp(A h / 2^d) of :func:`_parts_exact`.  All
    are deterministic functions of their arguments, so a reused result is exactly the
    one a new computation would return.  Scoped to a block, not the process: a long-lived
    process keeps nothing, and what a test patches in this module takes effect.  Nested
    blocks share the outermost one's results."""
    if _MEMO.get() is not None:
        yield
        return
    token = _MEMO.set({})
    try:
        yield
    finally:
        _MEMO.reset(token)


def _memo_key(name: str, tol: Tolerances, *arrays: np.ndarray) -> tuple:
    # The strides too: the same values in another memory layout may take other BLAS paths.
    return (name, tol, *((a.shape, a.strides, a.dtype.str, a.tobytes()) for a in arrays))


def _alpha(A: np.ndarray, stage: str) -> float:
    alpha = -float(np.max(np.linalg.eigvals(A).real)) if A.size else math.inf
    if not alpha > 0:
        raise NumericalError(f"needs a Hurwitz matrix (max Re eig = {-alpha:.4g})", stage=stage)
    return alpha


def shifted_lyapunov(A: np.ndarray, sigma: float) -> np.ndarray | None:
    """The solution P of (A + sigma I)'P + P(A + sigma I) = -I, symmetrised, when it is
    finite, positive definite and its residual (A + sigma I)'P + P(A + sigma I) is
    negative definite in float64 (then x'Px decays as exp(-2 sigma t)); else None."""
    n = A.shape[0]
    As = A + sigma * np.eye(n)
    P = solve_continuous_lyapunov(As.T, -np.eye(n))
    P = (P + P.T) / 2
    if not np.all(np.isfinite(P)) or np.linalg.eigvalsh(P)[0] <= 0 or np.linalg.eigvalsh(As.T @ P + P @ As)[-1] >= 0:
        return None
    return P


def _lyapunov_bounds(A: np.ndarray, alpha: float, tol: Tolerances) -> list[ExpBound]:
    """Shifted Lyapunov bounds: for sigma = f alpha (f in tol.lyapunov_fractions) solve (A + sigma I)'P + P(A + sigma I)
    = -I; when verified (:func:`shifted_lyapunov`), ||exp(At)|| <= sqrt(cond P)
    exp(-sigma t) (inflated by tol.inflate_eig).  For strongly non-normal A, cond P
    reaches 1e16 and the rounding error of the residual (~ eps ||A|| ||P||) exceeds 1:
    nothing verifies."""
    out = []
    for frac in tol.lyapunov_fractions:
        sigma = frac * alpha
        P = shifted_lyapunov(A, sigma)
        if P is None:
            continue
        w = np.linalg.eigvalsh(P)
        out.append(ExpBound(kappa=float(np.sqrt(w[-1] / w[0])) * (1 + tol.inflate_eig),
                            sigma=sigma * (1 - tol.inflate_eig)))
    return out


def _lognorm(A: np.ndarray) -> float:
    """max(0, mu_2(A)), the nonnegative part of the logarithmic 2-norm (the largest
    eigenvalue of (A + A') / 2): ||exp(As)|| <= exp(mu s) for s >= 0."""
    return max(float(np.linalg.eigvalsh((A + A.T) / 2)[-1]), 0.0) if A.size else 0.0


def local_growth(A: np.ndarray, width: float, *, tol: Tolerances = DEFAULT_TOLERANCES) -> float:
    """A bound on sup_{0 <= s <= width} ||exp(A s)||, rigorous in exact arithmetic (THEORY 4.3).

    The smallest of three bounds: exp(mu width), mu = max(0, mu_2(A)) the logarithmic
    norm; kappa_D exp(mu_D width) for the exactly (power-of-two) balanced D^-1 A D
    (exp(As) = D exp(D^-1 A D s) D^-1, kappa_D = ||D|| ||D^-1||, mu_D its logarithmic
    norm); and, when mu width > tol.semigroup_step_lognorm, a grid of m points
    (m = ceil(mu width / tol.semigroup_step_lognorm), at most tol.semigroup_local_points)
    of step w = width / m: s = j w + r with j < m and r in [0, w] gives
    exp(As) = exp(A w)^j exp(A r), so ||exp(As)|| <= max_{j < m} ||exp(A w)^j|| times
    the smaller of the first two bounds at w.  The grid norms are inflated by
    tol.inflate_accumulated, an allowance for the rounding of expm and of the products,
    not a proven bound on it (THEORY 4.3, *Rounding*).  mu is computed here from A,
    never taken from the caller.  A strongly non-normal A
    has mu_2(A) far above its decay rates (an observer with gains 1e4: mu_2 = 3.9e4
    while every eigenvalue is in [-12, -1]), and exp(mu width) loses what the grid keeps
    (exp(78) = 5e33 against a grid bound of 175 on [0, 0.002]).
    """
    A = np.asarray(A, dtype=float)
    # Computed here, never taken from the caller: the bound and its memo entry depend on
    # A and width alone.
    mu = _lognorm(A)
    plain = math.exp(mu * width) if mu * width < _EXP_MAX else math.inf
    if not mu * width > tol.semigroup_step_lognorm:
        return plain  # one step of the logarithmic norm is already tight
    memo = _MEMO.get()
    key = None if memo is None else (*_memo_key("local_growth", tol, A), width)
    if memo is not None and key in memo:
        return memo[key]
    _, (d, _perm) = matrix_balance(A, permute=False, separate=True)
    Ab = A * d[None, :] / d[:, None]
    mu_b = max(float(np.linalg.eigvalsh((Ab + Ab.T) / 2)[-1]), 0.0)
    kappa_d = float(np.max(d) / np.min(d))

    def step_bound(w: float) -> float:
        return min(math.exp(mu * w) if mu * w < _EXP_MAX else math.inf,
                   kappa_d * math.exp(mu_b * w) if mu_b * w < _EXP_MAX else math.inf)

    m = int(min(math.ceil(mu * width / tol.semigroup_step_lognorm), tol.semigroup_local_points))
    w = width / m
    E = expm(A * w)
    top, X = 1.0, np.eye(A.shape[0])
    for j0 in range(0, m, tol.semigroup_block):  # ||E^j|| for j < m, a block of powers at a time
        cnt = min(tol.semigroup_block, m - j0)
        Xs = np.empty((cnt, *X.shape))
        Xs[0] = X
        for j in range(1, cnt):
            Xs[j] = Xs[j - 1] @ E
        top = max(top, float(np.max(np.linalg.norm(Xs, 2, axis=(1, 2)))))
        X = Xs[-1] @ E
    gridded = top * (1 + tol.inflate_accumulated) * step_bound(w)
    out = min(plain, step_bound(width), gridded)
    if not math.isfinite(out):
        out = math.inf
    if memo is not None:
        memo[key] = out
    return out


def semigroup_bounds(A: np.ndarray, C: np.ndarray | None = None, *, alpha: float | None = None,
                     tol: Tolerances = DEFAULT_TOLERANCES,
                     rates: Sequence[float] = ()) -> list[tuple[float, float]]:
    """Pointwise bounds ||C exp(At)|| <= c exp(-sigma t), t >= 0, from the semigroup.

    On a grid s_k = k h of [0, T], T = tol.semigroup_horizon / alpha, with
    h = min(tol.semigroup_step_lognorm / mu, T / tol.semigroup_min_points) but at least
    T / tol.semigroup_max_points (h = T / semigroup_min_points when mu = 0),
    Phi_k = exp(A h)^k, mu = max(0, mu_2(A)) the logarithmic norm.  Each interval
    [s_k, s_k + h] is cut into p sub-steps of width h / p (p = 1 unless the step is
    capped, mu h > tol.semigroup_step_lognorm; then p = ceil(mu h /
    tol.semigroup_step_lognorm), with at most tol.semigroup_fine_points sub-steps in
    all), and for s = s_k + i h / p + r, r in [0, h / p]:
    ||C exp(As)|| <= ||C Phi_k exp(A h / p)^i|| G, G >= sup_{r <= h / p} ||exp(Ar)||
    from :func:`local_growth` (exp(mu h / p) when that is tight; for a strongly
    non-normal A a grid of the sub-step, THEORY 4.3).  So b_k = G max_i ||C Phi_k
    exp(A h / p)^i|| bounds ||C exp(As)|| on interval k, and m_k = max_{k' < k} b_k'
    bounds it on [0, tau), tau = s_k; with q = ||Phi_k|| < 1 and t = j tau + r,
    C exp(At) = C exp(Ar) exp(A tau)^j gives ||C exp(At)|| <= m_k q^j
    <= (m_k / q) exp(-(ln(1/q) / tau) t).  Every k with q < 1 gives a candidate
    (c, sigma) = (m_k / q, ln(1/q) / tau).  No Lyapunov equation is solved, so the bound
    does not degrade with non-normality (it is the true transient peak, up to G and
    rounding); the norms are inflated by tol.inflate_accumulated relative, an allowance
    for the rounding of expm and of the products, not a proven bound on it (THEORY 4.3,
    *Rounding*: the product error scales with the transient peak, not with ||Phi_k||).
    The powers are formed tol.semigroup_block at a time and about
    tol.semigroup_candidates candidates are kept per block.

    ``rates``: further candidates at prescribed decay rates sigma > 0, tight at later
    times.  The same decomposition t = j tau + r, r in [0, tau), gives
    ||C exp(At)|| <= ||C exp(Ar)|| q^j, and q exp(sigma tau) <= 1 turns q^j into
    exp(-sigma (t - r)), so ||C exp(At)|| <= c exp(-sigma t) with
    c = sup_{r in [0, tau)} ||C exp(Ar)|| exp(sigma r) <= max_{k' < k} b_k' exp(sigma s_{k'+1})
    (on [s_k', s_k' + h], exp(sigma r) <= exp(sigma s_{k'+1})).  For each sigma the
    first grid point tau = s_k > 0 with q exp(sigma tau) <= 1 is used (c grows with
    tau); the product is inflated once more by tol.inflate_accumulated (the same
    allowance).  With sigma = ln(1/q) / tau this c is at most the
    m_k / q above: the bound weighs ||C exp(Ar)|| at each r by its own exp(sigma r)
    instead of the worst one.  A rate for which no grid point qualifies gives no
    candidate.  The rate candidates follow the others in the list.

    Returns [] when no grid point has q < 1 (e.g. a step too coarse for a near-marginal
    stiff matrix), or when G overflows.
    """
    n = A.shape[0]
    C = np.eye(n) if C is None else np.asarray(C, float)
    alpha = _alpha(A, "semigroup bound") if alpha is None else alpha
    mu = _lognorm(A)
    T = tol.semigroup_horizon / alpha
    coarse = T / tol.semigroup_min_points
    h = coarse if mu == 0 else max(min(tol.semigroup_step_lognorm / mu, coarse), T / tol.semigroup_max_points)
    block = tol.semigroup_block
    n_points = block * math.ceil(T / h / block)  # the grid points the loop below visits
    sub = 1
    if mu * h > tol.semigroup_step_lognorm:  # a capped step: C exp(As) between the grid points too
        sub = int(max(1, min(math.ceil(mu * h / tol.semigroup_step_lognorm), tol.semigroup_fine_points // n_points)))
    inflate = 1 + tol.inflate_accumulated
    spread = local_growth(A, h / sub, tol=tol)
    if not math.isfinite(spread):  # exp would overflow: the bound would be useless anyway
        return []
    growth = spread * inflate
    E = expm(A * h)
    powers = np.empty((block, n, n))
    powers[0] = np.eye(n)
    for j in range(1, block):
        powers[j] = powers[j - 1] @ E
    step = powers[-1] @ E
    fine = None  # exp(A h / sub)^i, i < sub
    if sub > 1:
        E_sub = expm(A * (h / sub))
        fine = np.empty((sub, n, n))
        fine[0] = np.eye(n)
        for j in range(1, sub):
            fine[j] = fine[j - 1] @ E_sub
    X = np.eye(n)
    out = []
    run = 0.0
    k0 = 0
    # every grid interval's max_i ||C Phi_k exp(A h / sub)^i|| (inflated), and every grid
    # point's ||Phi_k||, for the rates
    qs: list[np.ndarray] = []
    cns: list[np.ndarray] = []
    # The norms ||Phi_k|| (a batched SVD per block, most of the work) depend on A and the
    # grid only, not on C: within kernels.reuse() they are computed once per matrix.
    memo = _MEMO.get()
    key = None if memo is None else (*_memo_key("semigroup_norms", tol, A), alpha)
    known = None if memo is None else memo.get(key)
    while k0 * h < T:
        Phis = powers @ X  # Phi_{k0} .. Phi_{k0 + block - 1}
        q = known[len(qs)] if known is not None else np.linalg.norm(Phis, 2, axis=(1, 2)) * inflate
        CPhis = C @ Phis
        if fine is None:
            cn = np.linalg.norm(CPhis, 2, axis=(1, 2)) * inflate
        else:
            cn = np.max(np.linalg.norm(CPhis[:, None] @ fine[None], 2, axis=(2, 3)), axis=1) * inflate
        qs.append(q)
        cns.append(cn)
        prev = np.maximum.accumulate(np.concatenate([[run], cn[:-1]]))  # max over k' < k
        run = max(run, float(cn.max()))
        ks = k0 + np.arange(block)
        ok = (q < 1) & (ks > 0)
        for k in np.nonzero(ok)[0][:: max(1, int(ok.sum()) // tol.semigroup_candidates)]:
            tau = ks[k] * h
            out.append((float(growth * prev[k] / q[k]), float(-math.log(q[k]) / tau)))
        X = step @ X
        k0 += block
    if memo is not None and known is None:
        memo[key] = qs
    if len(rates):
        q_all, cn_all = np.concatenate(qs), np.concatenate(cns)
        s_next = h * np.arange(1, q_all.size + 1)  # s_{k'+1}: the right end of interval k'
        for sigma in rates:
            if not sigma > 0 or not sigma * s_next[-1] < _EXP_MAX:
                continue
            fits = np.nonzero(q_all[1:] * np.exp(sigma * s_next[:-1]) <= 1)[0]
            if fits.size == 0:
                continue
            k = int(fits[0]) + 1  # tau = s_k, k >= 1: intervals k' = 0 .. k - 1 cover [0, tau)
            c = growth * float(np.max(cn_all[:k] * np.exp(sigma * s_next[:k]))) * inflate
            out.append((c, float(sigma)))
    return out


def _best(cands, key):
    return min(cands, key=key) if cands else None


def exp_bound(A: np.ndarray, *, tol: Tolerances = DEFAULT_TOLERANCES) -> ExpBound:
    """A rigorous bound ||exp(A t)|| <= kappa exp(-sigma t) for Hurwitz A.

    For a normal A (e.g. diagonal; ||AA' - A'A|| <= tol.normal_rel max(1, ||A||)^2) the
    exact ||exp(At)|| = exp(-alpha t) is used (inflated by tol.inflate_closed_form).
    Otherwise the shifted Lyapunov bounds of :func:`_lyapunov_bounds`; when none
    verifies (strongly non-normal A), the pointwise semigroup bound of
    :func:`semigroup_bounds`; when that has no candidate either (near-marginal and
    stiff A), the bound assembled from a spectral split (:func:`_split_exp_bound`).
    Among the candidates the smallest kappa / sigma (the bound's integral) is returned.

    Raises
    ------
    NumericalError
        A is not Hurwitz, or no bound could be verified.
    """
    A = np.asarray(A, dtype=float)
    memo = _MEMO.get()
    if memo is None:
        return _exp_bound(A, tol)
    key = _memo_key("exp_bound", tol, A)
    if key not in memo:
        memo[key] = _exp_bound(A, tol)  # an ExpBound is immutable: shared as it is
    return memo[key]


def _exp_bound(A: np.ndarray, tol: Tolerances) -> ExpBound:
    alpha = _alpha(A, "exp_bound")
    if np.linalg.norm(A @ A.T - A.T @ A) <= tol.normal_rel * max(1.0, float(np.linalg.norm(A))) ** 2:
        return ExpBound(kappa=1.0 + tol.inflate_closed_form, sigma=alpha * (1 - tol.inflate_closed_form))
    best = _best(_lyapunov_bounds(A, alpha, tol), key=lambda e: e.kappa / e.sigma)
    if best is not None:
        return best
    c = _best(semigroup_bounds(A, alpha=alpha, tol=tol), key=lambda e: e[0] / e[1])
    if c is not None:
        return ExpBound(kappa=c[0], sigma=c[1])
    split = _spectral_split(A, tol)
    if split is not None:
        return _split_exp_bound(split, tol)
    raise NumericalError(
        f"no bound on ||exp(At)|| could be verified (max Re eig = {-alpha:.4g}, ||A|| = "
        f"{np.linalg.norm(A, 2):.4g}): neither a shifted Lyapunov equation, nor the semigroup "
        "bound, nor a spectral split. Try a better-conditioned design (smaller gains, "
        "poles further from the imaginary axis)", stage="exp_bound")


@dataclass(frozen=True)
class _Split:
    """A = sum_i V_i A_i W_i + F: a block diagonalisation (W_i V_j = delta_ij I) with
    ||F|| <= ``residual`` (the computed decomposition is exact for A - F)."""

    pieces: tuple[tuple[np.ndarray, np.ndarray, np.ndarray], ...]
    residual: float


def _spectral_split(A: np.ndarray, tol: Tolerances) -> _Split | None:
    """Split the spectrum of A at the largest gap of the decay rates -Re(lambda).

    Real Schur form A = Z T Z' ordered slow block first, T = [[T11, T12], [0, T22]], and
    the Sylvester equation T11 Y - Y T22 = -T12 decouple the blocks:
    V = Z [[I, Y], [0, I]], V^-1 = [[I, -Y], [0, I]] Z'.  Pieces are split again while a
    gap remains and they are stiff.  The residual ||A - sum V_i A_i W_i|| is computed
    and inflated by the rounding of that computation (tol.inflate_split and 8 n eps).
    None when there is no gap of tol.kernel_split_gap or the transformation is worse
    conditioned than tol.kernel_split_cond.
    """
    n = A.shape[0]
    if n < 2:
        return None
    rates = np.sort(-np.linalg.eigvals(A).real)
    if rates[0] <= 0:
        return None
    ratios = rates[1:] / rates[:-1]
    g = int(np.argmax(ratios))
    if ratios[g] < tol.kernel_split_gap:
        return None
    thr = math.sqrt(rates[g] * rates[g + 1])
    T, Z, k = schur(A, output="real", sort=lambda re, im: -re < thr)
    if not 0 < k < n:
        return None
    T11, T12, T22 = T[:k, :k], T[:k, k:], T[k:, k:]
    Y = solve_sylvester(T11, -T22, -T12)
    V = Z @ np.block([[np.eye(k), Y], [np.zeros((n - k, k)), np.eye(n - k)]])
    W = np.block([[np.eye(k), -Y], [np.zeros((n - k, k)), np.eye(n - k)]]) @ Z.T
    if not np.all(np.isfinite(V)) or np.linalg.norm(V, 2) * np.linalg.norm(W, 2) > tol.kernel_split_cond:
        return None
    pieces = []
    for sl, Ai in ((slice(0, k), T11), (slice(k, n), T22)):
        Vi, Wi = V[:, sl], W[sl]
        sub = None
        if Ai.shape[0] > 1 and np.linalg.norm(Ai, 2) > tol.kernel_stiff_ratio * _alpha(Ai, "spectral split"):
            sub = _spectral_split(Ai, tol)
        if sub is None:
            pieces.append((Vi, Ai, Wi))
        else:
            pieces.extend((Vi @ v, a, w @ Wi) for v, a, w in sub.pieces)
    recon = sum(v @ a @ w for v, a, w in pieces)
    size = sum(np.linalg.norm(v, 2) * np.linalg.norm(a, 2) * np.linalg.norm(w, 2) for v, a, w in pieces)
    residual = float(np.linalg.norm(A - recon, 2)) * (1 + tol.inflate_split) + 8 * n * np.finfo(float).eps * (
        size + float(np.linalg.norm(A, 2)))
    return _Split(pieces=tuple(pieces), residual=residual)


def _split_exp_bound(split: _Split, tol: Tolerances) -> ExpBound:
    """||exp(At)|| from a split A = A' + F, A' = sum V_i A_i W_i.

    exp(A't) = sum_i V_i exp(A_i t) W_i, so ||exp(A't)|| <= kappa' exp(-sigma' t) with
    kappa' = sum ||V_i|| ||W_i|| kappa_i, sigma' = min sigma_i.  With
    ||F|| <= r, Gronwall on exp(At) = exp(A't) + int exp(A'(t-u)) F exp(Au) du gives
    ||exp(At)|| <= kappa' exp(-(sigma' - kappa' r) t); kappa' is inflated by
    tol.inflate_accumulated.
    """
    kap, sig = 0.0, math.inf
    for V, Ai, W in split.pieces:
        eb = exp_bound(Ai, tol=tol)
        kap += float(np.linalg.norm(V, 2) * np.linalg.norm(W, 2)) * eb.kappa
        sig = min(sig, eb.sigma)
    kap *= 1 + tol.inflate_accumulated
    sigma = sig - kap * split.residual
    if not sigma > 0:
        raise NumericalError(
            f"the spectral split is too inaccurate for the decay rate (residual {split.residual:.3g}, "
            f"kappa {kap:.3g}, rate {sig:.3g})", stage="exp_bound")
    return ExpBound(kappa=kap, sigma=sigma)


def _trapezoid_step(a_norm: float, tol: Tolerances) -> float:
    """The step of the trapezoid grid of :func:`_integrate` for a matrix of norm ``a_norm``."""
    return min(tol.quad_step, tol.quad_step / max(a_norm, tol.norm_floor))


def _grid(A: np.ndarray, B: np.ndarray, tol: Tolerances):
    """The uniform grid s_k = k h of :func:`_integrate`, h = :func:`_trapezoid_step`:
    ``(h, powers, step_block, X0)`` with powers[j] = exp(A h)^j for j < tol.quad_block,
    step_block = exp(A h)^quad_block and X0 = B; the caller advances X_k = exp(A s_k) B
    block by block and bounds what happens between grid points with local derivative
    bounds (no global constant needed).
    """
    n = A.shape[0]
    block = tol.quad_block
    h = _trapezoid_step(float(np.linalg.norm(A, 2)), tol)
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
    <= ||R|| kappa |X_N| / sigma with ||exp(At)|| <= kappa exp(-sigma t); the grid ends
    at the first block end where the tail is <= tol.quad_rel * tol.quad_tail times the
    integral so far.
    """
    eb = exp_bound(A, tol=tol)
    h, powers, step_block, X = _grid(A, B, tol)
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
    prev: tuple[np.ndarray, np.ndarray] | None = None  # (F, X) at the last grid point of the previous block
    scale = 0.0
    tail = math.inf
    for _ in range(tol.kernel_max_steps // tol.quad_block + 1):
        Xs = powers @ X  # (block, n, n_in)
        Fs = R @ Xs  # (block, n_out, n_in)
        if prev is not None:
            Fs = np.concatenate([prev[0][None], Fs])
            Xs = np.concatenate([prev[1][None], Xs])
        a, b = Fs[:-1], Fs[1:]
        xcol = np.linalg.norm(Xs[:-1], axis=1)  # (m, n_in): |X_k,j|
        d1 = RA[None, :, None] * xcol[:, None, :] * grow
        if spectral:
            nF = np.linalg.norm(Fs, ord=2, axis=(1, 2))  # every grid point's norm once (a and b overlap)
            na, nb = nF[:-1], nF[1:]
            spec += float(np.sum(na + nb) * h / 2)
            err_s += float(np.sum(RAs * np.linalg.norm(Xs[:-1], ord=2, axis=(1, 2)) * grow) * h * h / 4)
        else:
            pos += np.sum(np.maximum(a, 0) + np.maximum(b, 0), axis=0) * h / 2
            neg += np.sum(np.maximum(-a, 0) + np.maximum(-b, 0), axis=0) * h / 2
            d2 = RA2[None, :, None] * xcol[:, None, :] * grow
            kink = np.abs(a) <= h * d1
            err += np.sum(np.where(kink, 2 * d1 * h * h, d2 * h ** 3 / 12), axis=0)
        prev = (Fs[-1], Xs[-1])
        X = step_block @ X
        scale = max(scale, float(np.abs(pos).max() + np.abs(neg).max()) if not spectral else spec)
        tail = r_norm * eb.kappa * float(np.linalg.norm(prev[1], 2)) / eb.sigma
        if tail <= tol.quad_rel * tol.quad_tail * max(scale, _TINY) or tail == 0.0:
            break
    else:  # pragma: no cover - l1_spectral refuses such kernels before integrating
        raise NumericalError(f"did not converge in {tol.kernel_max_steps} steps (tail {tail:.3g})",
                             stage="kernel L1 norm")
    if spectral:
        return spec + err_s + tail
    return pos + err + tail, neg + err + tail


def _parts_exact(A: np.ndarray, B: np.ndarray, R: np.ndarray, tol: Tolerances, horizon: float | None = None):
    """Sound int_0^inf max(+-K_ij, 0) for K(s) = R exp(A s) B, exact between sign changes.

    On a grid s_k = k h, h = tol.exact_step / ||A||, an interval where an entry cannot
    vanish (|K_k| > h D1, D1 >= sup |K'| there from a Taylor bound of order
    tol.exact_taylor_order around s_k with X_k = exp(A s_k) B) is integrated exactly
    with the antiderivative R A^-1 exp(A s) B.  Intervals that may hold a zero are
    bisected (exact propagation exp(A h / 2^d)); at the depth limit
    tol.exact_max_depth, or once it is negligible, the interval's |K| integral is
    bounded by h' (|K_a| + |K_b|) / 2 + h'^2 D1 / 2 and added to both parts.
    Beyond the grid the tail <= ||R|| kappa |X_N| / sigma is added to both parts; the
    grid (tol.exact_block steps at a time) ends once the tail is <= tol.quad_rel *
    tol.quad_tail times the integral so far.

    With ``horizon``, the integrals cover [0, S], S >= horizon the first block end
    beyond it, no tail is added, and ``(pos, neg, X_S)`` is returned (X_S = exp(A S) B).
    """
    n = A.shape[0]
    eb = exp_bound(A, tol=tol) if horizon is None else None
    a_norm = max(float(np.linalg.norm(A, 2)), tol.norm_floor)
    h = tol.exact_step / a_norm
    block = tol.exact_block
    max_depth = tol.exact_max_depth
    E = expm(A * h)
    powers = np.empty((block + 1, n, n))
    powers[0] = np.eye(n)
    for j in range(1, block + 1):
        powers[j] = powers[j - 1] @ E
    Ainv = np.linalg.inv(A)
    RAinv = R @ Ainv
    # Taylor bound of |K'| on [a, a + w]: sum_r w^r / r! |R A^(r+1) X_a| + remainder
    # w^m / m! ||R A^(m+1)|| e^{||A|| w} |X_a|.  The default order m = 6 with the step
    # 0.05 / ||A|| makes the remainder ~(0.05)^6 / 720 of the scale, so only genuine
    # zeros are ambiguous.
    order = tol.exact_taylor_order
    RAk = [R @ np.linalg.matrix_power(A, r + 1) for r in range(order)]
    rem_n = np.linalg.norm(R @ np.linalg.matrix_power(A, order + 1), axis=1)
    fact = [math.factorial(r) for r in range(order + 1)]
    r_norm = float(np.linalg.norm(R, 2))
    # exp(A h / 2^d) of the bisection depths d, each formed when an interval first needs
    # it (sub[0] = exp(A h) = E): most kernels never bisect deeply, and forming all
    # tol.exact_max_depth + 1 of them up front was most of the integral's time.  Each is
    # checked finite as E is (||A h / 2^d|| <= tol.exact_step: none overflows unless A
    # holds non-finite numbers, which E shows already).  They depend on A and h only:
    # within reuse() the kernels of one closed loop share them.
    memo = _MEMO.get()
    sub = [E] if memo is None else memo.setdefault((*_memo_key("exact_substeps", tol, A), h), [E])

    def sub_at(depth: int) -> np.ndarray:
        while len(sub) <= depth:
            M = expm(A * (h / 2 ** len(sub)))
            if not np.all(np.isfinite(M)):
                raise _too_large(a_norm)
            sub.append(M)
        return sub[depth]

    grow = float(np.exp(a_norm * h))
    shape = (R.shape[0], B.shape[1])
    pos, neg, extra = np.zeros(shape), np.zeros(shape), np.zeros(shape)
    if not (all(np.all(np.isfinite(M)) for M in RAk + sub) and np.all(np.isfinite(rem_n))
            and np.all(np.isfinite(RAinv)) and math.isfinite(grow)):
        raise _too_large(a_norm)

    # The bisection of the ambiguous intervals runs breadth first: every interval of one
    # depth at once, vectorised (a recursion per interval and entry was the hot spot of
    # certify, tens of thousands of calls).  The same tests and bounds per interval as
    # interval by interval; only the order in which the parts are summed differs.  The
    # per-depth constants are formed exactly as the scalar expressions were.
    rows_taylor = np.stack([R, *RAk])  # (1 + order, n_out, n): K and its Taylor terms in one product
    widths = [h / 2 ** d for d in range(max_depth + 1)]
    taylor = [[w ** r / fact[r] for r in range(order)] for w in widths]
    taylor_v = [np.array(c) for c in taylor]
    rem_coef = [w ** order / fact[order] for w in widths]
    rem_grow = [float(np.exp(a_norm * w)) for w in widths]

    def refine(Xa: np.ndarray, i: np.ndarray, j: np.ndarray) -> None:
        """Integrate entries (i[m], j[m]) over [a_m, a_m + h] starting at states Xa[m]
        (rows: the column j[m] of X at a_m), bisecting where the sign is unclear."""
        for depth, width in enumerate(widths):
            if not i.size:
                return
            Xb = Xa @ sub_at(depth).T
            vals = np.einsum("rmk,mk->rm", rows_taylor[:, i, :], Xa)
            fa = vals[0]
            fb = np.einsum("mk,mk->m", R[i], Xb)
            d1 = taylor_v[depth] @ np.abs(vals[1:])
            d1 = d1 + rem_coef[depth] * rem_n[i] * np.sqrt(np.einsum("mk,mk->m", Xa, Xa)) * rem_grow[depth]
            clear = np.abs(fa) > width * d1
            if np.any(clear):
                val = np.abs(np.einsum("mk,mk->m", RAinv[i[clear]], Xb[clear] - Xa[clear]))
                up = fa[clear] > 0
                np.add.at(pos, (i[clear][up], j[clear][up]), val[up])
                np.add.at(neg, (i[clear][~up], j[clear][~up]), val[~up])
            bound = width * (np.abs(fa) + np.abs(fb)) / 2 + width * width * d1 / 2
            stop = ~clear & ((depth == max_depth) | (bound <= width * negligible))
            np.add.at(extra, (i[stop], j[stop]), bound[stop])
            go = ~clear & ~stop
            if depth == max_depth or not np.any(go):
                return
            Xg = Xa[go]
            Xa = np.concatenate([Xg, Xg @ sub_at(depth + 1).T])
            i = np.concatenate([i[go], i[go]])
            j = np.concatenate([j[go], j[go]])

    X = np.array(B, dtype=float)
    scale = 0.0
    # An interval whose |K| integral is provably below width * negligible is not
    # refined further (its bound is added instead): relative tol.exact_negligible_rel of
    # the kernel's peak, so the total added stays ~that fraction of the integral per
    # unit time.  Without it, entries that vanish to high order at s = 0 would be
    # bisected exponentially.  The scale is the kernel's peak on the first block, or
    # tol.exact_negligible_floor ||R|| ||B|| when the kernel vanishes there (possibly
    # identically, e.g. a controller ignoring y_hat).
    negligible = tol.exact_negligible_rel * max(
        float(np.max(np.abs(R @ (powers @ X)))),
        tol.exact_negligible_floor * float(np.linalg.norm(R, 2) * np.linalg.norm(B, 2)), _TINY)
    tail = math.inf
    # The kernel, its antiderivative and the Taylor terms of every grid point of a block
    # come from one product with the stacked rows (R; R A^-1; R A; ...; R A^order).
    n_out = R.shape[0]
    stacked = np.vstack([R, RAinv, *RAk])
    for it in range(tol.kernel_max_steps // block + 1):
        Xs = powers @ X  # (block + 1, n, n_in): grid points k .. k + block
        Ys = stacked @ Xs
        Fs = Ys[:, :n_out]
        G = Ys[:, n_out:2 * n_out]
        exact = G[1:] - G[:-1]  # integral over each interval
        Xa = Xs[:-1]
        terms = np.abs(Ys[:-1, 2 * n_out:]).reshape(block, order, n_out, -1)  # |R A^(r+1) X_k|
        d1 = sum(taylor[0][r] * terms[:, r] for r in range(order))  # taylor[0][r] = h^r / r!
        d1 += rem_coef[0] * rem_n[None, :, None] * np.linalg.norm(Xa, axis=1)[:, None, :] * grow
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
            ks, iis, js = np.nonzero(unclear & ~settle)
            refine(Xs[ks, :, js], iis, js)
        X = Xs[-1]
        if horizon is not None:
            s_end = (it + 1) * block * h
            if s_end >= horizon:
                return _summed_up(pos + extra, tol), _summed_up(neg + extra, tol), X
            continue
        assert eb is not None  # computed whenever there is no horizon
        scale = max(scale, float(np.max(pos + neg)))
        tail = r_norm * eb.kappa * float(np.linalg.norm(X, 2)) / eb.sigma
        if tail <= tol.quad_rel * tol.quad_tail * max(scale, _TINY) or tail == 0.0:
            break
    else:  # pragma: no cover - l1_parts refuses such kernels before integrating
        raise NumericalError(f"did not converge in {tol.kernel_max_steps} steps (tail {tail:.3g})",
                             stage="kernel L1 norm")
    return _summed_up(pos + extra, tol) + tail, _summed_up(neg + extra, tol) + tail


def _too_large(a_norm: float) -> NumericalError:
    return NumericalError(f"the matrix is too large for floating point (||A|| = {a_norm:.3g}: powers of A "
                          "overflow); rescale the states or time of the spec", stage="kernel L1 norm")


def _summed_up(total: np.ndarray, tol: Tolerances) -> np.ndarray:
    """A sum of exactly integrated pieces, rounded up: each piece and each addition
    rounds to nearest, so the float sum can fall below the exact one (by 1 ulp for
    int_0^inf exp(-s) ds); tol.inflate_accumulated covers the rounding of up to ~1e6
    terms."""
    return total * (1 + tol.inflate_accumulated)


def _balanced(A: np.ndarray, B: np.ndarray, C: np.ndarray):
    """The same kernel C exp(As) B in exactly (power-of-two) diagonally balanced
    coordinates: a strongly non-normal A of huge norm otherwise forces a tiny grid step."""
    A = np.asarray(A, dtype=float)
    _, (d, _perm) = matrix_balance(A, permute=False, separate=True)
    return A * d[None, :] / d[:, None], np.asarray(B, float) / d[:, None], np.asarray(C, float) * d[None, :]


def _stiffness(A: np.ndarray, stage: str) -> tuple[float, float]:
    """(alpha, ||A|| / alpha): the grid of :func:`_parts_exact` has about
    (tol.kernel_horizon / tol.exact_step) ||A|| / alpha steps (:func:`_exact_steps`)."""
    alpha = _alpha(A, stage)
    return alpha, float(np.linalg.norm(A, 2)) / alpha


def _exact_steps(ratio: float, tol: Tolerances) -> float:
    """Predicted grid steps of :func:`_parts_exact` for a kernel with ||A|| / alpha = ``ratio``:
    a horizon of tol.kernel_horizon / alpha at the step tol.exact_step / ||A||."""
    return tol.kernel_horizon / tol.exact_step * ratio


def _refuse_stiff(A: np.ndarray, alpha: float, steps: float, stage: str, tol: Tolerances) -> None:
    """Refuse a kernel whose integral would need more than tol.kernel_max_steps grid steps."""
    if steps > tol.kernel_max_steps:
        raise NumericalError(
            f"the kernel is too slow for its bandwidth to integrate: decay margin alpha = {alpha:.3g} "
            f"(max Re eig {-alpha:.3g}) against ||A|| = {float(np.linalg.norm(A, 2)):.3g}, and its spectrum "
            f"has no gap of {tol.kernel_split_gap:g}x that splits slow from fast modes. Move the slowest "
            "closed-loop poles away from the imaginary axis", stage=stage)


def _split_correction(split: _Split, A: np.ndarray, R: np.ndarray, B: np.ndarray, tol: Tolerances) -> np.ndarray:
    """Bound on int_0^inf |(R (exp(As) - sum_i V_i exp(A_i s) W_i) B)_kj| ds, entrywise.

    With V = [V_1 ...], W = [W_1; ...] (W V = I up to delta = ||I - W V||), the exact
    block coordinates y = V^-1 x obey y_i' = A_i y_i + sum_l G_il y_l with
    G = V^-1 A V - blkdiag(A_i); ||G_il|| <= g_il = ||W_i A V_l - delta_il A_i|| plus the
    rounding of that product and eps_W ||A|| ||V_l||, eps_W = ||W|| delta / (1 - delta)
    >= ||V^-1 - W||.  Let y0 solve the decoupled system (G = 0) from y(0) = V^-1 b_j and
    e_i = |y_i - y0_i|.  Variation of constants, ||exp(A_i t)|| <= kappa_i exp(-sigma_i t)
    and L_i = kappa_i / sigma_i give, integrating over t in [0, inf),
    int e_i <= L_i sum_l g_il (int |y0_l| + int e_l), int |y0_l| <= L_l (|W_l b_j| + eps_W |b_j|):
    a linear inequality E <= M (m + E), M = diag(L) g >= 0, so E <= (I - M)^-1 M m when
    rho(M) < 1.  The kernel error of row k is then <= sum_i |R_k V_i| (E_i + L_i eps_W |b_j|),
    the last term for projecting with W_i instead of (V^-1)_i in the decoupled kernel.
    Coupling into a slow block thus costs only in proportion to how strongly that
    block is driven and observed (a crude ||R|| ||B|| ||F|| L_A L_A' grows as 1/alpha^2).
    Computed norms are inflated by tol.inflate_split (and the result by
    tol.inflate_accumulated); delta must be below tol.kernel_split_delta_max.

    Raises
    ------
    NumericalError
        delta >= tol.kernel_split_delta_max, or rho(M) >= 1: the split is too inaccurate
        for the slow rates.
    """
    pieces = split.pieces
    V = np.hstack([p[0] for p in pieces])
    W = np.vstack([p[2] for p in pieces])
    n = A.shape[0]
    # Products are formed in extended precision (x87 long double where available):
    # their float64 rounding (~eps ||W|| ||A|| ||V||) would otherwise dominate for slow blocks.
    ext = np.longdouble
    eps_x = float(np.finfo(ext).eps)
    res = np.eye(n, dtype=ext) - W.astype(ext) @ V.astype(ext)
    delta = float(np.linalg.norm(res.astype(float), 2)) * (1 + tol.inflate_split) + 4 * n * eps_x * float(
        np.linalg.norm(W, 2) * np.linalg.norm(V, 2))
    if delta >= tol.kernel_split_delta_max:
        raise NumericalError(f"the spectral split is not invertible to working accuracy (delta = {delta:.3g})",
                             stage="kernel L1 norm")
    eps_W = float(np.linalg.norm(W, 2)) * delta / (1 - delta)
    a_norm = float(np.linalg.norm(A, 2))
    k = len(pieces)
    L = np.empty(k)
    g = np.empty((k, k))
    A_x = A.astype(ext)
    for i, (Vi, Ai, Wi) in enumerate(pieces):
        eb = exp_bound(Ai, tol=tol) if Ai.shape[0] > 1 else ExpBound(kappa=1.0, sigma=-float(Ai[0, 0]))
        L[i] = eb.kappa / eb.sigma
        WA = Wi.astype(ext) @ A_x
        for l_, (Vl, _, _) in enumerate(pieces):
            blk = WA @ Vl.astype(ext) - (Ai.astype(ext) if i == l_ else 0.0)
            g[i, l_] = (float(np.linalg.norm(blk.astype(float), 2)) * (1 + tol.inflate_split)
                        + 4 * n * eps_x * float(np.linalg.norm(Wi, 2) * a_norm * np.linalg.norm(Vl, 2))
                        + eps_W * a_norm * float(np.linalg.norm(Vl, 2)))
    M = L[:, None] * g
    rho = float(np.max(np.abs(np.linalg.eigvals(M))))
    if not rho < 1:
        raise NumericalError(
            f"the spectral split is too inaccurate for the slow rates (coupling gain {rho:.3g} >= 1; "
            f"slowest rate {min(1 / x for x in L):.3g}). Move the slowest closed-loop poles away from the "
            "imaginary axis", stage="kernel L1 norm")
    inv = np.linalg.inv(np.eye(k) - M)
    out = np.zeros((R.shape[0], B.shape[1]))
    RV = [np.linalg.norm(R @ p[0], axis=1) for p in pieces]  # |R_k V_i| per row k
    for j in range(B.shape[1]):
        b = B[:, j]
        nb = float(np.linalg.norm(b))
        m = np.array([L[i] * (float(np.linalg.norm(p[2] @ b)) + eps_W * nb) for i, p in enumerate(pieces)])
        E = np.maximum(inv @ (M @ m), 0.0)
        out[:, j] = sum(RV[i] * (E[i] + L[i] * eps_W * nb) for i in range(k))
    return out * (1 + tol.inflate_accumulated)


def _parts_scalar(lam: float, R: np.ndarray, B: np.ndarray, tol: Tolerances) -> tuple[np.ndarray, np.ndarray]:
    """K(s) = R B e^{lam s} (1 x 1 mode): int max(+-K, 0) = max(+-R B, 0) / |lam| exactly
    (inflated by tol.inflate_closed_form)."""
    c = R @ B
    inflate = (1 + tol.inflate_closed_form) / -lam
    return np.maximum(c, 0) * inflate, np.maximum(-c, 0) * inflate


def _parts_pair(Ai: np.ndarray, R: np.ndarray, B: np.ndarray,
                tol: Tolerances) -> tuple[np.ndarray, np.ndarray] | None:
    """Exact parts for a 2 x 2 block with eigenvalues -a +- i w, w >= a > 0 (lightly damped).

    K(s) = R exp(Ai s) B = 2 Re(c e^{lambda s}) = rho e^{-a s} cos(w s + psi) entrywise
    (c from the eigendecomposition, rho = 2|c|, psi = arg c).  With theta = w s + psi and
    beta = a / w, int max(+-K, 0) ds = (rho / w) int_psi^inf e^{-beta (theta - psi)}
    max(+-cos theta, 0) dtheta, and e^{-beta theta} cos theta has the antiderivative
    G = e^{-beta theta}(sin theta - beta cos theta) / (1 + beta^2).  The lobe of cos of
    sign (-1)^k, [k pi - pi/2, k pi + pi/2], contributes e^{-beta k pi} 2 cosh(beta pi / 2)
    / (1 + beta^2) (times e^{beta psi}), a geometric series of ratio e^{-2 beta pi} per
    sign: the first (partial) lobe from psi plus two series, summed in closed form.
    Exact up to rounding (inflated by tol.inflate_accumulated).  None when the block is not such a
    pair (then it is integrated numerically).
    """
    lam, X = np.linalg.eig(Ai)
    k = int(np.argmax(lam.imag))
    a, w = -float(lam[k].real), float(lam[k].imag)
    if not (a > 0 and w >= a):
        return None
    c = np.outer(R @ X[:, k], np.linalg.solve(X, B)[k])
    rho = 2 * np.abs(c)
    psi = np.angle(c)
    beta = a / w
    k0 = np.floor((psi + np.pi / 2) / np.pi)
    z0 = k0 * np.pi + np.pi / 2
    den = 1 + beta * beta

    def g(theta):  # e^{beta psi} G(theta)
        return np.exp(-beta * (theta - psi)) * (np.sin(theta) - beta * np.cos(theta)) / den

    first = np.abs(g(z0) - g(psi))
    lobe = 2 * np.cosh(beta * np.pi / 2) / den
    series = -1 / np.expm1(-2 * beta * np.pi)
    same = np.exp(beta * (psi - (k0 + 2) * np.pi)) * lobe * series
    opp = np.exp(beta * (psi - (k0 + 1) * np.pi)) * lobe * series
    even = np.mod(k0, 2) == 0  # the first lobe is positive
    scale = rho / w * (1 + tol.inflate_accumulated)
    pos = np.where(even, first + same, opp) * scale
    neg = np.where(even, opp, first + same) * scale
    return pos, neg


def _parts_piece(Ai: np.ndarray, R: np.ndarray, B: np.ndarray, tol: Tolerances):
    """Parts of one piece R exp(Ai s) B of a split: exact for 1 x 1 and lightly damped
    2 x 2 blocks, otherwise :func:`l1_parts` (which may split again)."""
    if Ai.shape[0] == 1:
        return _parts_scalar(float(Ai[0, 0]), R, B, tol)
    if Ai.shape[0] == 2:
        pair = _parts_pair(Ai, R, B, tol)
        if pair is not None:
            return pair
    return l1_parts(Ai, B, R, tol=tol)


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

    Slow kernels (||A|| / alpha > tol.kernel_stiff_ratio, e.g. a closed-loop pole near
    the imaginary axis) are split on their spectrum (:func:`_spectral_split`):
    on [0, S] the whole kernel is integrated as usual (S = tol.kernel_head_rates / the
    rate of the second slowest piece, capped at tol.kernel_head_steps grid steps); beyond S, K(S + s) = C exp(A s) X_S,
    X_S = exp(A S) B, is split as
    K = sum_i K_i + (K - sum_i K_i) with K_i(s) = C V_i exp(A_i s) W_i X_S.  Since
    max(a + b, 0) <= max(a, 0) + max(b, 0), pos(K) <= sum_i pos(K_i) + int |K - sum K_i|
    (and the same for neg): each piece is integrated with a step and a horizon of its
    own (1 x 1 and lightly damped 2 x 2 pieces exactly, :func:`_parts_scalar`,
    :func:`_parts_pair`), and the remainder is bounded
    by :func:`_split_correction`.  The bounds stay upper bounds; they may be looser
    than the unsplit integral by the cancellation between pieces.

    Raises
    ------
    NumericalError
        A is not Hurwitz, or the kernel is too slow to integrate and cannot be split.
    """
    memo = _MEMO.get()
    if memo is None:
        return _l1_parts(A, B, C, tol)
    key = _memo_key("l1_parts", tol, *(np.asarray(M, dtype=float) for M in (A, B, C)))
    if key not in memo:
        memo[key] = _l1_parts(A, B, C, tol)
    pos, neg = memo[key]
    return pos.copy(), neg.copy()  # callers may update their arrays in place


def _l1_parts(A: np.ndarray, B: np.ndarray, C: np.ndarray, tol: Tolerances) -> tuple[np.ndarray, np.ndarray]:
    n_out, n_in = C.shape[0], B.shape[1]
    if n_out == 0 or n_in == 0 or not np.any(C) or not np.any(B):
        z = np.zeros((n_out, n_in))
        return z, z.copy()
    A, B, C = _balanced(A, B, C)
    alpha, ratio = _stiffness(A, "kernel L1 norm")
    if ratio > tol.kernel_stiff_ratio and A.shape[0] == 2:
        pair = _parts_pair(A, C, B, tol)
        if pair is not None:
            return pair
    if ratio > tol.kernel_stiff_ratio:
        split = _spectral_split(A, tol)
        if split is not None:
            # Head [0, S] integrated whole, where the fast pieces live (no loss there);
            # the tail from X_S = exp(A S) B split, where the fast pieces are negligible.
            fast = sorted(-float(np.max(np.linalg.eigvals(Ai).real)) for _, Ai, _ in split.pieces)[1]
            S = min(tol.kernel_head_rates / fast, tol.kernel_head_steps * tol.exact_step / float(np.linalg.norm(A, 2)))
            pos, neg, X = _parts_exact(A, B, C, tol, horizon=S)
            for V, Ai, W in split.pieces:
                p, q = _parts_piece(Ai, C @ V, W @ X, tol)
                pos += p
                neg += q
            corr = _split_correction(split, A, C, X, tol)
            return pos + corr, neg + corr
        _refuse_stiff(A, alpha, _exact_steps(ratio, tol), "kernel L1 norm", tol)
    return _parts_exact(A, B, C, tol)


def l1_spectral(A: np.ndarray, B: np.ndarray, C: np.ndarray, *, tol: Tolerances = DEFAULT_TOLERANCES) -> float:
    """Upper bound on int_0^inf ||C exp(A s) B||_2 ds.

    Slow kernels (a trapezoid grid of more than tol.kernel_max_steps /
    tol.kernel_spectral_split_div steps) are split as in :func:`l1_parts` (the norm is
    subadditive)."""
    if not np.any(C) or not np.any(B):
        return 0.0
    A, B, C = _balanced(A, B, C)
    alpha, ratio = _stiffness(A, "kernel L1 norm")
    # the trapezoid grid of _integrate over ~tol.kernel_horizon / alpha
    steps = tol.kernel_horizon / alpha / _trapezoid_step(ratio * alpha, tol)
    if steps > tol.kernel_max_steps / tol.kernel_spectral_split_div:
        split = _spectral_split(A, tol)
        if split is not None:
            total = sum(float(np.linalg.norm(C @ V @ W @ B, 2)) * (1 + tol.inflate_closed_form) / -float(Ai[0, 0])
                        if Ai.shape[0] == 1 else l1_spectral(Ai, W @ B, C @ V, tol=tol)
                        for V, Ai, W in split.pieces)
            # ||D(s)||_2 <= sum_kj |D_kj(s)|: the entrywise bounds sum to a bound of the norm
            return float(total + _split_correction(split, A, C, B, tol).sum())
        _refuse_stiff(A, alpha, steps, "kernel L1 norm", tol)
    return float(_integrate(A, B, C, tol, spectral=True))


def peak_bound(A: np.ndarray, B: np.ndarray, C: np.ndarray, *, tol: Tolerances = DEFAULT_TOLERANCES) -> np.ndarray:
    """Peak-to-peak gains: |(C x)_i(t)| <= sum_j P_ij sup|u_j| for x' = Ax + Bu, x(0) = 0."""
    pos, neg = l1_parts(A, B, C, tol=tol)
    return pos + neg
