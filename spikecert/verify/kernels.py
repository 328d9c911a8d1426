"""Rigorous upper bounds on kernel L1 norms, int_0^inf |(C exp(A s) B)_ij| ds (issue 29;
THEORY, "The checker").

On each step [k h, (k + 1) h] the kernel is D_k exp(A tau) B with D_k = C exp(A h)^k,
enclosed (:mod:`.rigorous`); exp(A tau) B is its Taylor polynomial of degree M in tau
plus a remainder bounded by norms.  The integral of |polynomial| over a step is exact
where the polynomial cannot change sign (its constant term above the sum of the others),
else bounded by the sum of |coefficients| / (m + 1).  Beyond the last step T, a proven
decay (a Lyapunov witness P of A'P + PA + 2 a P < 0) bounds the tail by
sqrt(d'P^-1 d) sqrt(b'Pb) / a.  No integrator of certify is used.
"""

from __future__ import annotations

import math

import numpy as np

from .lyapunov import decay_witness
from .rigorous import Enclosure, U, exact, gamma, is_positive_definite, up

__all__ = ["kernel_l1_upper"]

#: Steps h with ||A||_inf h <= THETA, Taylor degree M.
THETA = 0.125
DEGREE = 16


def _inf_norm_up(M: np.ndarray) -> float:
    M = np.atleast_2d(np.abs(np.asarray(M, float)))
    if M.size == 0:
        return 0.0
    return float(up(np.max(np.sum(M, axis=1)) * (1.0 + gamma(M.shape[1] + 1))))


def _exp_enclosure(A: np.ndarray, h: float) -> Enclosure:
    """exp(A h) enclosed: the Taylor sum of degree DEGREE, evaluated in enclosures, plus the
    remainder ||A h||^(M+1) / (M+1)! / (1 - ||A h|| / (M + 2)) (infinity norm) on every entry."""
    n = A.shape[0]
    Ah = exact(A).scale(h)
    term = exact(np.eye(n))
    total = exact(np.eye(n))
    for m in range(1, DEGREE + 1):
        term = (term @ Ah).scale(1.0 / m)  # 1/m is rounded: enclosed below
        term = Enclosure(term.mid, up(term.rad + U * np.abs(term.mid)))
        total = total + term
    x = _inf_norm_up(np.abs(Ah.mid) + Ah.rad)
    rem = float(up(x ** (DEGREE + 1) / math.factorial(DEGREE + 1) / (1.0 - x / (DEGREE + 2)) * (1 + 8 * U)))
    return Enclosure(total.mid, up(total.rad + rem))


#: Pieces of a step on which the kernel may change sign; every table below is inflated by
#: REL, above the rounding of its float evaluation: a power a^m is within (m + 1) u, a
#: difference b^(m+1) - a^(m+1) (a / b <= 1 - 1 / PIECES, m + 1 <= M + 1) within
#: PIECES (M + 2) 2 u = 1.0e-12 relative.
PIECES = 256
REL = 1e-10
#: A positive floor under a norm that divides (a zero matrix) and under the total the tail is
#: compared with: any positive value keeps every inequality it enters conservative.
FLOOR = 1e-300
_a = np.arange(PIECES)[:, None] / PIECES
_b = (np.arange(PIECES)[:, None] + 1) / PIECES
_m = np.arange(DEGREE + 1)[None, :]
_POW_A = _a ** _m  # a^m
_INT = (_b ** (_m + 1) - _a ** (_m + 1)) / (_m + 1)  # int_a^b s^m ds
_VAR = _m * _b ** np.maximum(_m - 1, 0) / PIECES  # sup over [a, b] of |s^m - a^m|


def _pieces(cm: np.ndarray, cr: np.ndarray) -> np.ndarray:
    """Upper bounds on int_0^1 |sum_m c_m s^m| ds for coefficient enclosures (cm +- cr), one
    row per polynomial: on each piece [a, b], |int_a^b p| where p cannot change sign there
    (|p(a)| above the bound on |p(s) - p(a)|), else (b - a) sup |p|."""
    mag = up(np.abs(cm) + cr)  # rows x (M + 1)
    g = gamma(2 * DEGREE + 4)
    pa = cm @ _POW_A.T  # rows x PIECES
    pa_err = up(up(mag @ _POW_A.T) * (g + REL) + cr @ _POW_A.T)
    var = up(mag @ _VAR.T * (1 + REL + g))
    signed = cm @ _INT.T
    signed_err = up(up(mag @ _INT.T) * (g + REL) + cr @ _INT.T)
    exact_piece = up(np.abs(signed) + signed_err)
    crude_piece = up((np.abs(pa) + pa_err + var) * (1 + 4 * U) / PIECES)
    lower = np.abs(pa) - pa_err
    piece = np.where(lower - U * np.abs(lower) > var, np.minimum(exact_piece, crude_piece), crude_piece)
    return up(np.sum(piece, axis=1) * (1 + gamma(PIECES + 1)))


def kernel_l1_upper(A, B, C, *, rate: float | None = None, rel_tail: float = 1e-13,
                    max_steps: int = 2_000_000) -> np.ndarray | None:
    """Entrywise upper bounds U_ij >= int_0^inf |(C exp(A s) B)_ij| ds, proven, or None
    when no decay could be proven for A or the steps ran out.  ``rate``: the decay rate
    tried for the tail (default half the float spectral abscissa's magnitude)."""
    A, B, C = (np.atleast_2d(np.asarray(M, float)) for M in (A, B, C))
    n, n_in, n_out = A.shape[0], B.shape[1], C.shape[0]
    if n == 0 or not np.any(B) or not np.any(C):
        return np.zeros((n_out, n_in))
    if rate is None:
        rate = -float(np.max(np.linalg.eigvals(A).real)) / 2
    P = decay_witness(A, rate) if rate > 0 else None
    if P is None:
        return None
    # lambda_min(P) >= c: P - c I proven positive definite
    c = float(np.min(np.diag(P))) * 0.5
    while c > 0 and not is_positive_definite(P - c * np.eye(n)):
        c /= 4
    if not c > 0:
        return None
    p_norm = float(up(np.sqrt(np.sum(P * P)) * (1 + gamma(n * n + 1))))  # ||P||_2 <= ||P||_F
    h = THETA / max(_inf_norm_up(A), FLOOR)
    E = _exp_enclosure(A, h)
    # Taylor coefficients of exp(A tau) B in s = tau / h: Q_m = (A h)^m B / m!, stacked
    Ah = exact(A).scale(h)
    Q = [exact(B)]
    for m in range(1, DEGREE + 1):
        q = (Ah @ Q[-1]).scale(1.0 / m)
        Q.append(Enclosure(q.mid, up(q.rad + U * np.abs(q.mid))))
    Qs = Enclosure(np.hstack([q.mid for q in Q]), np.hstack([q.rad for q in Q]))
    weights = 1.0 / np.arange(1, DEGREE + 2)  # int_0^1 s^m ds, rounded: enclosed below
    # remainder of the Taylor polynomial on a step: |exp(A tau) B - poly| <= rem_B (infinity norms)
    x = THETA * (1 + 8 * U)
    rem_B = float(up(x ** (DEGREE + 1) / math.factorial(DEGREE + 1) * math.exp(x) * (1 + 8 * U)
                     * _inf_norm_up(B)))
    b_norm2 = float(up(np.sum(B * B, axis=0) * (1 + gamma(n + 1))).max())
    # D_k = C exp(A k h) = mid_k + e_k, the error in the norm dual to P's, ||e||_* = sqrt(e P^-1 e') <= eps_k:
    # exp(A h) contracts it by rho = exp(-a h) (the proven decay), so it does not grow with k (no wrapping)
    rho = float(np.nextafter(math.exp(-rate * h) * (1 + 4 * U), np.inf))
    sqrt_c = float(np.nextafter(math.sqrt(c) * (1 - 4 * U), 0.0))
    sqrt_pjj = up(np.sqrt(np.diag(P)) * (1 + 2 * U))
    g_n = gamma(2 * n + 2)
    mid, eps = C.copy(), np.zeros(n_out)
    total = np.zeros((n_out, n_in))
    for k in range(max_steps + 1):
        if k % 64 == 0:  # the tail from here: sqrt(d'P^-1 d) sqrt(b'Pb) / a, each factor bounded upwards
            dual = up(up(np.sqrt(np.sum(mid * mid, axis=1) * (1 + gamma(n + 1))) * (1 + 2 * U)) / sqrt_c + eps)
            tail = up(dual[:, None] * np.sqrt(b_norm2 * p_norm) / rate * (1 + 8 * U))
            tail = np.broadcast_to(tail, (n_out, n_in))
            if np.all(tail <= rel_tail * np.maximum(total, FLOOR)):
                return up(total + tail)
            if k == max_steps:
                return None
        D = Enclosure(mid, up(eps[:, None] * sqrt_pjj[None, :]))
        coef = D @ Qs  # n_out x (M + 1) n_in: coefficient m of entry (i, j) at column m n_in + j
        cm = coef.mid.reshape(n_out, DEGREE + 1, n_in)
        cr = coef.rad.reshape(n_out, DEGREE + 1, n_in)
        mag = up(np.abs(cm) + cr)
        rest = up(np.sum(mag[:, 1:, :], axis=1) * (1 + gamma(DEGREE + 1)))
        lower0 = np.abs(cm[:, 0, :]) - cr[:, 0, :]
        lower0 = lower0 - U * np.abs(lower0)
        w = up(weights * (1 + U))[None, :, None]
        crude = up(np.sum(mag * w, axis=1) * (1 + gamma(DEGREE + 2)))  # sum |c_m| / (m + 1)
        signed = np.sum(cm * (weights[None, :, None]), axis=1)  # int p, where p keeps its sign
        err = up(np.sum(np.abs(cm) * w + cr * w, axis=1) * gamma(2 * DEGREE + 4) + np.sum(cr * w, axis=1))
        exact_int = up(np.abs(signed) + err)
        step = np.where(lower0 > rest, np.minimum(exact_int, crude), crude)
        changes = ~(lower0 > rest)
        if np.any(changes):  # a possible sign change: the step's pieces of width 1/PIECES, each bounded alike
            step[changes] = np.minimum(step[changes], _pieces(cm.transpose(0, 2, 1)[changes],
                                                              cr.transpose(0, 2, 1)[changes]))
        row1 = up(np.sum(np.abs(D.mid) + D.rad, axis=1) * (1 + gamma(n + 1)))  # ||d_i||_1
        step = up(step + (row1 * rem_B)[:, None])
        total = up(up(total + up(step * h * (1 + U))) * (1 + U))
        # next row: mid E_mid in float; e' = e E + mid (E - E_mid) + the product's rounding
        am = np.abs(mid)
        r = up(am @ E.rad * (1 + g_n)) + up(g_n * up(am @ np.abs(E.mid) * (1 + g_n))) + 2 * (n + 1) * 2.0 ** -1074
        mid = mid @ E.mid
        r_norm = up(np.sqrt(np.sum(r * r, axis=1) * (1 + gamma(n + 1))) * (1 + 2 * U))
        eps = up(up(rho * eps) + up(r_norm / sqrt_c))
    return None
