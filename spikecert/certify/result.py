"""Structured certificate results: one :class:`CheckResult` per condition."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

__all__ = ["CERTIFICATE_FORMAT", "CERTIFICATE_VERSION", "Status", "Verdict", "VERDICT_TEXT", "CheckResult",
           "BoundEntry", "Certificate", "jsonable"]

Status = Literal["pass", "fail", "warn", "skip"]


def jsonable(value: Any) -> Any:
    """Convert numpy scalars/arrays, complex and non-finite floats to JSON-safe values."""
    import numpy as np

    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, complex) or isinstance(value, np.complexfloating):
        c = complex(value)
        return {"re": jsonable(c.real), "im": jsonable(c.imag)} if c.imag else jsonable(c.real)
    if isinstance(value, (float, np.floating)):
        f = float(value)
        if math.isnan(f):
            return "nan"
        if math.isinf(f):
            return "inf" if f > 0 else "-inf"
        return f
    return value


@dataclass(frozen=True)
class CheckResult:
    """The outcome of one condition of THEORY section 3.

    Attributes
    ----------
    id
        Stable identifier, e.g. ``decoder_hurwitz``.
    title
        Human-readable name.
    status
        ``pass``, ``fail``, ``warn`` (holds with a caveat) or ``skip`` (does not apply;
        ``detail`` says why).
    margin
        The numeric margin (positive = satisfied), or ``None`` where none applies.
    detail
        What was found, in words and numbers.
    condition
        The condition implemented, with its THEORY reference.
    data
        Extra numbers (eigenvalues, zeros, gains, ...), JSON-serialisable.
    """

    id: str
    title: str
    status: Status
    margin: float | None
    detail: str
    condition: str
    data: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return jsonable(asdict(self))


@dataclass(frozen=True)
class BoundEntry:
    """Bounds for one threshold (``delta`` None = continuous baseline)."""

    delta: float | tuple | None
    ultimate_bound_xp: float | None
    envelope: dict | None  # {"c", "sigma", "b"}: |x_p(t)| <= c exp(-sigma t)|x(0)| + b
    min_interspike_time: list | None
    max_spike_rate: list | None
    seed: dict = field(default_factory=dict)
    tight: dict = field(default_factory=dict)
    method: str = ""
    details: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return jsonable(asdict(self))


#: The certificate JSON document: its name and version (bumped on any incompatible change).
CERTIFICATE_FORMAT = "spikecert.certificate"
CERTIFICATE_VERSION = 1

Verdict = Literal["certified", "stable_no_bounds", "not_certified"]

VERDICT_TEXT: dict[str, str] = {
    "certified": "CERTIFIED",
    "stable_no_bounds": "STABLE, NO QUANTITATIVE BOUND",
    "not_certified": "NOT CERTIFIED",
}


@dataclass(frozen=True)
class Certificate:
    """All checks and bounds for one spec.

    Attributes
    ----------
    certified
        Every assumption of the design method holds (every check but ``bounds``
        passes or warns): the loop is practically ISS.
    bounds_certified
        Every requested case (each threshold and the continuous baseline) has a
        finite, sound ultimate bound, envelope and (for thresholds) dwell time:
        the ``bounds`` check passes.  A certificate is a pass (:attr:`passed`) only
        with both.
    """

    name: str
    certified: bool
    checks: tuple[CheckResult, ...]
    bounds: tuple[BoundEntry, ...]
    tolerances: dict
    solver: dict
    versions: dict
    spec_sha256: str | None
    spec_path: str | None
    wall_time_s: float
    info: dict = field(default_factory=dict)
    bounds_certified: bool = False

    @property
    def passed(self) -> bool:
        """Certified with quantitative bounds: the only state that is a pass."""
        return self.certified and self.bounds_certified

    @property
    def verdict(self) -> Verdict:
        """``certified`` (with bounds), ``stable_no_bounds`` or ``not_certified``."""
        if not self.certified:
            return "not_certified"
        return "certified" if self.bounds_certified else "stable_no_bounds"

    @property
    def verdict_text(self) -> str:
        return VERDICT_TEXT[self.verdict]

    def check(self, check_id: str) -> CheckResult:
        for c in self.checks:
            if c.id == check_id:
                return c
        raise KeyError(check_id)

    def bound(self, delta: float | None) -> BoundEntry:
        for b in self.bounds:
            if b.delta == delta:
                return b
        raise KeyError(delta)

    def failed(self) -> list[CheckResult]:
        return [c for c in self.checks if c.status == "fail"]

    def to_dict(self) -> dict:
        return jsonable({
            "format": CERTIFICATE_FORMAT,
            "version": CERTIFICATE_VERSION,
            "name": self.name,
            "certified": self.certified,
            "bounds_certified": self.bounds_certified,
            "verdict": self.verdict,
            "checks": [c.to_dict() for c in self.checks],
            "bounds": [b.to_dict() for b in self.bounds],
            "tolerances": self.tolerances,
            "solver": self.solver,
            "versions": self.versions,
            "spec_sha256": self.spec_sha256,
            "spec_path": self.spec_path,
            "wall_time_s": self.wall_time_s,
            "info": self.info,
        })
