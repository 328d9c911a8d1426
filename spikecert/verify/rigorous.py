"""The checker's arithmetic: enclosures of float matrix expressions and a rigorous test of
positive definiteness (THEORY, "The checker").

Everything here is numpy on IEEE float64 with rounding to nearest, and nothing else: no
solver, no eigenvalue routine.  An :class:`Enclosure` is a midpoint matrix and a radius
matrix such that the exact real matrix lies entrywise in [mid - rad, mid + rad]; every
operation adds an a-priori bound on its own rounding error to the radius, and every
radius is rounded upwards (:func:`up`).  :func:`is_positive_definite` is Rump's test: a
floating-point Cholesky factorisation of A - c I, with c above the a-priori bound on its
backward error, proves A positive definite.

References
----------
S. M. Rump, "Verification of positive definiteness", BIT 46 (2006) 433-452.
N. J. Higham, *Accuracy and Stability of Numerical Algorithms*, 2nd ed., SIAM 2002,
sections 3.1-3.5 (the bounds gamma_k of sums and products) and 10.1 (Cholesky).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["U", "ETA", "gamma", "up", "Enclosure", "exact", "block", "is_positive_definite", "frobenius_up",
           "is_negative_definite", "power_of_two"]

#: The unit roundoff of float64 (rounding to nearest): u = 2^-53.
U = 2.0 ** -53
#: The smallest positive (subnormal) float64: every underflow error is below it.
ETA = 2.0 ** -1074


def gamma(k: int) -> float:
    """gamma_k = k u / (1 - k u), rounded upwards (Higham 3.1: a sum of k + 1 terms or a
    product of k factors has a relative error at most gamma_k)."""
    ku = k * U
    if not ku < 0.5:
        raise ValueError(f"gamma_{k} is not defined in float64 (k u = {ku} >= 1/2)")
    return float(np.nextafter(np.nextafter(ku, np.inf) / np.nextafter(1.0 - ku, 0.0), np.inf))


def up(x):
    """An upper bound of ``x`` >= 0 as computed, whatever one rounding of the operation
    that produced it did: x (1 + 4u) + eta, rounded upwards."""
    return np.nextafter(np.asarray(x, float) * (1.0 + 4 * U) + ETA, np.inf)


def frobenius_up(R: np.ndarray) -> float:
    """An upper bound on ||R||_F >= ||R||_2 for a matrix R >= 0 (a radius)."""
    R = np.asarray(R, float)
    if R.size == 0:
        return 0.0
    s = float(np.sum(R * R))  # m = R.size products and sums: relative error <= gamma_{m+1}
    s = float(up(s * (1.0 + gamma(R.size + 1)))) + R.size * ETA
    return float(up(np.sqrt(s)))


@dataclass(frozen=True)
class Enclosure:
    """A real matrix known to lie in [mid - rad, mid + rad] (entrywise).

    Operations return enclosures of the exact results of the same operations on the
    exact operands; ``rad`` is always >= 0 and rounded upwards.
    """

    mid: np.ndarray
    rad: np.ndarray

    @property
    def shape(self) -> tuple[int, ...]:
        return self.mid.shape

    @property
    def T(self) -> Enclosure:
        return Enclosure(self.mid.T, self.rad.T)

    def __add__(self, other: Enclosure) -> Enclosure:
        mid = self.mid + other.mid  # one rounding: |fl(a + b) - (a + b)| <= u |fl(a + b)| (+ nothing: exact below)
        rad = up(up(self.rad + other.rad) + U * np.abs(mid))
        return Enclosure(mid, rad)

    def __neg__(self) -> Enclosure:
        return Enclosure(-self.mid, self.rad)

    def __sub__(self, other: Enclosure) -> Enclosure:
        return self + (-other)

    def scale(self, s: float) -> Enclosure:
        """The exact float ``s`` times the matrix."""
        s = float(s)
        mid = s * self.mid
        rad = up(up(abs(s) * self.rad) + U * np.abs(mid))
        return Enclosure(mid, rad)

    def __matmul__(self, other: Enclosure) -> Enclosure:
        """Product of two enclosures: |XY - fl(m_X m_Y)| <= |fl(m_X m_Y) - m_X m_Y| + |m_X| r_Y
        + r_X (|m_Y| + r_Y), with |fl(m_X m_Y) - m_X m_Y| <= gamma_n |m_X||m_Y| + 2 n eta
        (Higham 3.5, any order of summation, fused multiply-adds included); a product of
        nonnegative matrices computed in float is at least (1 - gamma_n) times the exact
        one, so the exact one is at most (1 + gamma_{2n+2}) times the computed one."""
        n = self.mid.shape[-1]
        mid = self.mid @ other.mid
        g = gamma(2 * n + 2)
        am, bm = np.abs(self.mid), np.abs(other.mid)
        rounding = up(g * up((am @ bm) * (1.0 + g)))
        if np.any(self.rad) or np.any(other.rad):
            cross = up((am @ other.rad + self.rad @ up(bm + other.rad)) * (1.0 + g))
            rounding = up(rounding + cross)
        rad = up(rounding + 2 * (n + 1) * ETA)
        return Enclosure(mid, rad)

    def symmetric(self) -> Enclosure:
        """The enclosure of a matrix known to be symmetric: (mid + mid') / 2 with the
        larger radius of each pair (the exact matrix equals its symmetric part)."""
        mid = (self.mid + self.mid.T) / 2
        rad = up(np.maximum(self.rad, self.rad.T) + U * np.abs(mid))
        return Enclosure(mid, rad)


def exact(A) -> Enclosure:
    """A float matrix taken as exact (radius 0)."""
    A = np.atleast_2d(np.asarray(A, float))
    return Enclosure(A, np.zeros_like(A))


def block(rows: list[list[Enclosure]]) -> Enclosure:
    """The block matrix of enclosures (no arithmetic, no rounding)."""
    return Enclosure(np.block([[e.mid for e in row] for row in rows]), np.block([[e.rad for e in row] for row in rows]))


def is_positive_definite(A: np.ndarray) -> bool:
    """Whether the symmetric float matrix ``A`` is proven positive definite.

    Rump (2006), Theorem 2.3 with Demmel's bound: if the floating-point Cholesky
    factorisation of a symmetric B with positive diagonal runs to completion, then
    lambda_min(B) >= -(gamma_{n+1} / (1 - 2 gamma_{n+1})) tr(B) - (tiny), the tiny term
    4 n (2 (n + 1) + max b_ii) eta covering underflow.  Here B = fl(A - c I) with c above
    that bound and the rounding of the subtraction, |fl(a_ii - c) - (a_ii - c)| <=
    u (|a_ii| + c), so lambda_min(A) >= c - bound(B) - u (max |a_ii| + c) > 0 (B's
    trace is at most A's: c >= 2 u max |a_ii|).  Cholesky is LAPACK's ``potrf`` through
    numpy: each entry a sum of products in some order (what the bound allows).  Never
    an eigenvalue: a False is "not proven", not "indefinite".
    """
    A = np.asarray(A, float)
    n = A.shape[0]
    if A.shape != (n, n) or not np.all(np.isfinite(A)) or not np.array_equal(A, A.T):
        return False
    if n == 0:
        return True
    d = np.diag(A)
    if np.any(d <= 0):
        return False
    g = gamma(n + 1)
    factor = float(up(g / (1.0 - 2 * g)))
    tr = float(up(np.sum(d) * (1.0 + gamma(n))))
    dmax = float(np.max(d))
    tiny = 4 * n * (2 * (n + 1) + dmax) * ETA
    c = float(up(up(factor * tr) + tiny))
    c = float(up(c * (1.0 + 8 * U) + 2 * U * dmax))  # the subtraction's rounding on the diagonal
    B = A - c * np.eye(n)
    if not np.all(np.isfinite(B)):
        return False
    try:
        np.linalg.cholesky(B)
    except np.linalg.LinAlgError:
        return False
    return True


def is_negative_definite(M: Enclosure) -> bool:
    """Whether every symmetric matrix of the enclosure ``M`` is proven negative definite:
    by Weyl, lambda_max(X) <= lambda_max(mid) + ||X - mid||_2 <= lambda_max(mid) + ||rad||_F,
    so -mid - ||rad||_F I positive definite (:func:`is_positive_definite`) proves it."""
    S = M.symmetric()
    n = S.mid.shape[0]
    if n == 0:
        return True
    r = frobenius_up(S.rad)
    # fl(-m_ii - s) is within u (|m_ii| + s) of -m_ii - s: s covers r and that rounding
    s = float(up(r * (1.0 + 2 * U) + 2 * U * float(np.max(np.abs(np.diag(S.mid))))))
    return is_positive_definite(-S.mid - s * np.eye(n))

def power_of_two(x: np.ndarray) -> bool:
    """Whether every entry is a positive power of two (an exact diagonal scaling)."""
    x = np.asarray(x, float)
    if not np.all(np.isfinite(x)) or np.any(x <= 0):
        return False
    mant, _ = np.frexp(x)
    return bool(np.all(mant == 0.5))
