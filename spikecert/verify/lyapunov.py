"""Rigorous checks of Lyapunov witnesses: the dissipation LMI of THEORY section 4 at a
given point, a decay rate of a matrix, a bound on ||C P^-1 C'|| (THEORY, "The checker").

Each function takes float data (from the spec, rebuilt) and a float witness, both taken
as exact, encloses the matrix the claim is about (:mod:`.rigorous`) and proves its sign;
it answers "proven" or "not proven", never "disproven".
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
from scipy.linalg import solve_continuous_are, solve_continuous_lyapunov

from .rigorous import Enclosure, block, exact, is_negative_definite, is_positive_definite

__all__ = ["dissipation_matrix", "lmi_holds", "decay_rate_holds", "output_gain_holds", "full_column_rank",
           "stabilizable", "decay_witness"]


def _zeros(r: int, c: int) -> Enclosure:
    return exact(np.zeros((r, c)))


def dissipation_matrix(A, Gs: Sequence, Hs: Sequence, Ls: Sequence, Bs: Sequence, P, tau, mu,
                       lam: float) -> Enclosure:
    """An enclosure of the S-procedure matrix of THEORY 4 (``spikecert.certify.lmi.LMIProblem.matrix``)

        [ A'P + PA + lam P + sum_j tau_j L_j^2 H_j'H_j   P G_j    P B_g  ]
        [ G_j'P                                          -tau_j   0      ]
        [ B_g'P                                          0       -mu_g I ]

    at the exact floats ``P`` (symmetric), ``tau``, ``mu``, ``lam``."""
    Ae, Pe = exact(A), exact(P)
    AtP = Ae.T @ Pe
    top = AtP + AtP.T + Pe.scale(lam)
    for h, L, t in zip(Hs, Ls, tau):
        he = exact(np.asarray(h, float).reshape(-1, 1))
        top = top + (he @ he.T).scale(float(L)).scale(float(L)).scale(float(t))
    cols = [Pe @ exact(np.asarray(g, float).reshape(-1, 1)) for g in Gs] + [Pe @ exact(B) for B in Bs]
    diag = [exact(np.array([[-float(t)]])) for t in tau] + [exact(-float(m) * np.eye(np.shape(B)[1]))
                                                           for m, B in zip(mu, Bs)]
    rows = [[top] + cols]
    for a, (c, d) in enumerate(zip(cols, diag)):
        rows.append([c.T] + [d if a == b else _zeros(d.shape[0], diag[b].shape[1]) for b in range(len(diag))])
    return block(rows)


def lmi_holds(A, Gs, Hs, Ls, Bs, P, tau, mu, lam: float) -> bool:
    """Whether (P, tau, mu, lam) proves V' <= -lam V + sum_g mu_g |v_g|^2 for V = x'Px > 0:
    P positive definite, tau, mu >= 0 and the matrix of :func:`dissipation_matrix`
    negative definite, each proven."""
    P = np.asarray(P, float)
    tau, mu = np.asarray(tau, float), np.asarray(mu, float)
    if not (np.all(np.isfinite(tau)) and np.all(tau >= 0) and np.all(np.isfinite(mu)) and np.all(mu >= 0)):
        return False
    if not (np.isfinite(lam) and lam > 0) or not is_positive_definite(P):
        return False
    return is_negative_definite(dissipation_matrix(A, Gs, Hs, Ls, Bs, P, tau, mu, lam))


def decay_rate_holds(A, rate: float) -> bool:
    """Whether every eigenvalue of ``A`` is proven to have real part below -``rate``: a
    Lyapunov witness P of (A + rate I)'P + P(A + rate I) = -I is computed (scipy, not
    trusted) and A'P + PA + 2 rate P < 0 with P > 0 is proven; then
    ||exp(At)|| <= sqrt(cond P) exp(-rate t)."""
    A = np.asarray(A, float)
    return A.shape[0] == 0 or decay_witness(A, rate) is not None


def decay_witness(A, rate: float) -> np.ndarray | None:
    """The P of :func:`decay_rate_holds` when it proves the rate (x'Px decays at 2 rate),
    else None."""
    A = np.asarray(A, float)
    n = A.shape[0]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a near-singular equation: its P is checked like any other
            P = solve_continuous_lyapunov((A + rate * np.eye(n)).T, -np.eye(n))
    except (ValueError, np.linalg.LinAlgError):
        return None
    P = (P + P.T) / 2
    if not np.all(np.isfinite(P)) or not is_positive_definite(P):
        return None
    Ae, Pe = exact(A), exact(P)
    AtP = Ae.T @ Pe
    return P if is_negative_definite(AtP + AtP.T + Pe.scale(2.0 * float(rate))) else None


def output_gain_holds(P, C, g: float) -> bool:
    """Whether ||C P^-1 C'|| <= ``g`` is proven for P > 0: g P - C'C positive definite
    (|Cx|^2 <= g x'Px for all x, the Schur complement of [[P, C'], [C, g I]])."""
    C = np.atleast_2d(np.asarray(C, float))
    if not (np.isfinite(g) and g > 0) or not is_positive_definite(np.asarray(P, float)):
        return False
    Ce = exact(C)
    return is_negative_definite(Ce.T @ Ce - exact(P).scale(g))


def full_column_rank(B) -> bool:
    """Whether ``B`` (m x k, m >= k) is proven to have full column rank: B'B positive definite."""
    B = np.atleast_2d(np.asarray(B, float))
    if B.shape[0] < B.shape[1]:
        return False
    Be = exact(B)
    return is_negative_definite(-(Be.T @ Be))


def _lyapunov_proves_hurwitz(M: Enclosure) -> bool:
    """Whether every matrix of the enclosure ``M`` is proven Hurwitz: P > 0 from the
    Lyapunov equation of its midpoint (scipy, not trusted) and M'P + PM < 0 proven for the
    whole enclosure."""
    n = M.shape[0]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            P = solve_continuous_lyapunov(M.mid.T, -np.eye(n))
    except (ValueError, np.linalg.LinAlgError):
        return False
    P = (P + P.T) / 2
    if not np.all(np.isfinite(P)) or not is_positive_definite(P):
        return False
    MtP = M.T @ exact(P)
    return is_negative_definite(MtP + MtP.T)


def stabilizable(A, B) -> bool:
    """Whether (A, B) is proven stabilizable: a gain K (from the Riccati equation with
    Q = I, R = I, or K = 0; scipy, not trusted) for which A + BK, enclosed, is proven
    Hurwitz.  Detectability of (A, C) is stabilizability of (A', C')."""
    A, B = np.asarray(A, float), np.atleast_2d(np.asarray(B, float))
    n = A.shape[0]
    if n == 0:
        return True
    gains = [np.zeros((B.shape[1], n))]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            X = solve_continuous_are(A, B, np.eye(n), np.eye(B.shape[1]))
        gains.append(-B.T @ X)
    except (ValueError, np.linalg.LinAlgError):
        pass
    for K in gains:
        if np.all(np.isfinite(K)) and _lyapunov_proves_hurwitz(exact(A) + exact(B) @ exact(K)):
            return True
    return False
