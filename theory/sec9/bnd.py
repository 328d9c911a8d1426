"""Bound evaluations for the checks (fine grids; the implementation uses rigorous L1 norms)."""
import os
os.environ.setdefault("OMP_NUM_THREADS", "1"); os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
import math
import numpy as np
from scipy.linalg import expm

def alpha(A):
    return -max(np.linalg.eigvals(A).real)

def grid(A, R, B, T=None, h=2e-4, span=40.0):
    """K[k, r, j] = R_r exp(A k h) B_j on [0, T] (T default span/alpha)."""
    A = np.asarray(A, float); R = np.atleast_2d(R); B = np.asarray(B, float).reshape(A.shape[0], -1)
    if T is None:
        T = span / alpha(A)
    n = int(math.ceil(T / h))
    E = expm(A * h)
    X = B.copy()
    out = np.empty((n + 1, R.shape[0], B.shape[1]))
    for k in range(n + 1):
        out[k] = R @ X
        X = E @ X
    return h, out

def l1(f, h):
    a = np.abs(f)
    return h * (a.sum(axis=0) - 0.5 * (a[0] + a[-1]))

def H_of(A, R, B, **kw):
    """H = R A exp(A u) B."""
    return grid(A, np.atleast_2d(R) @ A, B, **kw)

def peak_row(A, R, T=None, h=1e-3):
    """sup_t ||R_r exp(A t)|| per row."""
    A = np.asarray(A, float); R = np.atleast_2d(R)
    if T is None:
        T = 40 / alpha(A)
    E = expm(A * h); X = np.eye(A.shape[0]); best = np.zeros(R.shape[0])
    for k in range(int(T / h) + 1):
        best = np.maximum(best, np.linalg.norm(R @ X, axis=1)); X = E @ X
    return best

def sin_resp(A, B, R, a, w, ph=0.0):
    """(limsup, alltime-ish) of R x for x' = A x + B a cos(w t + ph): exact amplitude, and L1 bound."""
    n = A.shape[0]
    phasor = np.linalg.solve(1j * w * np.eye(n) - A, np.asarray(B, float)) * a
    amp = np.abs(np.atleast_2d(R) @ phasor)
    h, K = grid(A, R, B)
    return amp, abs(a) * l1(K, h)[:, 0]

def spaced_sum(f, gap):
    """max over index sets with consecutive differences >= gap of sum f (f >= 0, 1-D)."""
    n = f.shape[0]; gap = max(int(gap), 1)
    V = np.zeros(n + 1)
    for j in range(n):
        prev = V[j + 1 - gap] if j + 1 - gap >= 0 else 0.0
        V[j + 1] = max(V[j], f[j] + prev)
    return V[n]

def spaced_sum_fast(f, gap):
    f = np.asarray(f, float); n = f.shape[0]; gap = max(int(gap), 1)
    V = np.zeros(n + 1)
    for s in range(0, n, gap):
        e = min(s + gap, n)
        prev = V[max(s + 1 - gap, 0):max(e + 1 - gap, 0)]
        c = f[s:e].copy()
        c[c.shape[0] - prev.shape[0]:] += prev
        V[s + 1:e + 1] = np.maximum.accumulate(np.concatenate([V[s:s + 1], c]))[1:]
    return V[n]

def window_sums(absK, h, width, spacing):
    """sup over window starts a_k >= -width, a_{k+1} - a_k >= spacing, of sum int_{[a_k, a_k+width] cap [0,inf)} |K|.
    On the grid: F(a) for a = -width .. T, then the spaced DP."""
    w = int(round(width / h))
    c = np.concatenate([[0.0], np.cumsum(absK) * h])  # int_0^{k h}
    n = absK.shape[0]
    starts = np.arange(-w, n)  # index of a
    lo = np.clip(starts, 0, n); hi = np.clip(starts + w + 1, 0, n)
    F = c[hi] - c[lo]
    gap = int(math.floor(spacing / h))
    return spaced_sum_fast(F, gap)
