"""Verification of a declared Lipschitz constant of phi (THEORY section 4).

phi_j is Lipschitz with constant L_j on an interval I iff sup_{z in I} |phi_j'(z)| <= L_j
(phi_j is smooth: built from whitelisted smooth functions).  The derivative is
taken symbolically and bounded by interval arithmetic, on the whole line or on
the declared region, bisecting a finite region (up to tol.lipschitz_depth levels)
when the first enclosure is too wide.  Samples can only refute: a sample (one of
tol.lipschitz_samples on the region, an infinite end replaced by
-+tol.lipschitz_sample_span) with |phi'(z)| > L_j is a counterexample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..expr import Expr, interval_sup_abs
from ..model import Nonlinearity
from ..tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ["LipschitzVerdict", "verify_lipschitz"]


@dataclass(frozen=True)
class LipschitzVerdict:
    """``status``: 'proven' (whole line), 'proven_on_region', 'refuted', 'unproven'."""

    component: int
    declared: float
    status: str
    proven_bound: float
    region: tuple[float, float]
    counterexample: float | None = None
    derivative: str = ""


def _enclose(d: Expr, lo: float, hi: float, target: float, depth: int) -> float:
    """Sound sup |d| on [lo, hi], bisecting (finite intervals) until <= target or depth 0."""
    bound = interval_sup_abs(d, {"z": (lo, hi)})
    if bound <= target or depth == 0 or not (math.isfinite(lo) and math.isfinite(hi)):
        return bound
    mid = 0.5 * (lo + hi)
    return max(_enclose(d, lo, mid, target, depth - 1), _enclose(d, mid, hi, target, depth - 1))


def verify_lipschitz(nl: Nonlinearity, *, tol: Tolerances = DEFAULT_TOLERANCES) -> list[LipschitzVerdict]:
    """Check every declared L_j; see the module docstring for the method."""
    out = []
    for j, phi in enumerate(nl.phi):
        L = float(nl.lipschitz[j])
        region = nl.region[j] if nl.region is not None else (-math.inf, math.inf)
        d = phi.derivative("z")
        target = L * (1 + tol.lipschitz_rel)
        whole = interval_sup_abs(d, {"z": (-math.inf, math.inf)})
        lo, hi = region
        proven = whole if whole <= target else _enclose(d, lo, hi, target, tol.lipschitz_depth)
        span_lo = lo if math.isfinite(lo) else -tol.lipschitz_sample_span
        span_hi = hi if math.isfinite(hi) else tol.lipschitz_sample_span
        zs = np.linspace(span_lo, span_hi, tol.lipschitz_samples)
        vals = np.abs([d.evaluate({"z": float(z)}) for z in zs])
        # phi' is undefined at isolated points (e.g. z/|z| at 0): NaN samples refute nothing.
        vals = np.where(np.isnan(vals), -np.inf, vals)
        k = int(np.argmax(vals))
        if vals[k] > target:
            status, cex = "refuted", float(zs[k])
        elif whole <= target:
            status, cex = "proven", None
        elif proven <= target:
            status, cex = "proven_on_region", None
        else:
            status, cex = "unproven", None
        out.append(LipschitzVerdict(component=j, declared=L, status=status,
                                    proven_bound=float(min(whole, proven)),
                                    region=(float(lo), float(hi)), counterexample=cex,
                                    derivative=d.to_source()))
    return out
