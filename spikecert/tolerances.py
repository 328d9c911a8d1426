"""Named numerical tolerances, in one place; every certificate prints them."""

from __future__ import annotations

from dataclasses import asdict, dataclass

__all__ = ["Tolerances", "DEFAULT_TOLERANCES"]


@dataclass(frozen=True)
class Tolerances:
    """Tolerances used by checks and solvers.

    Attributes
    ----------
    eig_real
        An eigenvalue with Re >= -eig_real counts as in the closed right half-plane.
    rank_rel
        A matrix M is rank deficient when sigma_min(M) <= rank_rel * max(1, ||M||).
    equilibrium_rounding
        Equilibrium residuals must be at rounding level: <= equilibrium_rounding * n * eps
        * (1 + sum of the magnitudes of the terms of that row), n the loop's size.
    ratio_rel
        Amplitude/threshold ratios are equal when they agree to this relative tolerance.
    lmi_margin
        The LMI is solved with M <= -lmi_margin * I (scaled problem) so that the
        returned point can be verified strictly.
    lmi_verify
        Re-verification: max eig of the LMI matrix must be <= -lmi_verify * ||M||
        (covers rounding in forming M and in eigvalsh).
    placement_rel
        Designed closed-loop poles must match the requested ones to this relative error.
    quad_rel
        Relative accuracy of L1-norm integrals; the quadrature's error estimate and a
        tail bound are added to every integral, so bounds stay upper bounds.
    lipschitz_rel
        A declared Lipschitz constant L is proven when the interval enclosure of
        sup |phi'| is <= L (1 + lipschitz_rel) (covers outward rounding only).
    """

    eig_real: float = 1e-9
    rank_rel: float = 1e-8
    equilibrium_rounding: float = 64.0
    ratio_rel: float = 1e-12
    lmi_margin: float = 1e-6
    lmi_verify: float = 1e-12
    placement_rel: float = 1e-6
    quad_rel: float = 1e-9
    lipschitz_rel: float = 1e-12

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


DEFAULT_TOLERANCES = Tolerances()
