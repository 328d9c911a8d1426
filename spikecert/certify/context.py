"""What a check is given: the study, its lowered loop and signals, the tolerances, and
what the checks before it found.  Immutable: each stage of ``certify`` makes a new
context with what it established (:meth:`CheckContext.with_result`,
:meth:`CheckContext.with_bounds`), so no result can be read before it exists."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from types import MappingProxyType

import numpy as np

from ..model import LoweredLoop, Study
from ..tolerances import Tolerances
from .result import BoundEntry, CheckResult, Status
from .signals import ChannelSignal

__all__ = ["CheckContext", "declared_result"]


def declared_result(check_id: str, *, status: Status, detail: str, margin: float | None = None,
                    data: dict | None = None) -> CheckResult:
    """The result of the declared check ``check_id``: its title and condition come from
    its declaration in :mod:`.registry` (never written twice)."""
    from .registry import definition  # the registry imports the check functions

    return definition(check_id).result(status, detail, margin, data)


@dataclass(frozen=True)
class CheckContext:
    """The inputs of every check.

    Attributes
    ----------
    study
        The study; its :attr:`~spikecert.model.Study.cases` are certified.
    low
        The first loop, lowered (every case shares plant, decoder and controller).
    lowered
        Every spiking case's lowered loop, in case order (their encoders differ).
    tol
        The tolerances of this certificate.
    noise, dist
        The analysed noise and disturbance channels (sup-norm bounds, sinusoids).
    results
        The results of the checks run so far, by id.
    bounds
        The per-case bounds, for the checks that judge them (None before they exist).
    """

    study: Study
    low: LoweredLoop
    lowered: tuple[LoweredLoop, ...]
    tol: Tolerances
    noise: tuple[ChannelSignal, ...]
    dist: tuple[ChannelSignal, ...]
    results: Mapping[str, CheckResult] = field(default_factory=lambda: MappingProxyType({}))
    bounds: tuple[BoundEntry, ...] | None = None

    def with_result(self, result: CheckResult) -> CheckContext:
        return replace(self, results=MappingProxyType({**self.results, result.id: result}))

    def with_bounds(self, bounds: tuple[BoundEntry, ...]) -> CheckContext:
        return replace(self, bounds=tuple(bounds))

    def status(self, check_id: str) -> str | None:
        """The status of an earlier check, None when it has not run."""
        res = self.results.get(check_id)
        return None if res is None else res.status

    @property
    def failed(self) -> list[str]:
        return [c.id for c in self.results.values() if c.status == "fail"]

    @property
    def can_bound(self) -> bool:
        """Bounds mean something only when every check they rest on holds, as each check
        declares (:attr:`~spikecert.certify.registry.CheckDef.gates_bounds`: iss_lmi
        passed, and no check failed but the small-gain test, ISS resting on iss_lmi)."""
        from .registry import bounds_allowed  # the registry imports the checks, which read the context

        return bounds_allowed(self.results)

    @property
    def local_regions(self) -> dict[int, tuple[float, float]]:
        """phi_j whose Lipschitz constant is proven on a region only: j -> (lo, hi).  Every
        bound then holds only for trajectories that stay in it (THEORY 4)."""
        lip = self.results.get("nonlinearity_lipschitz")
        verdicts = [] if lip is None else lip.data.get("verdicts", [])
        return {v["component"]: tuple(v["region"]) for v in verdicts if v["status"] == "proven_on_region"}

    @property
    def initial_deviations(self) -> np.ndarray | None:
        """The deviation X0 from the target of every initial condition of the spec, the
        figure run included (rows); None without a [simulation] table."""
        return self.study.initial_deviations()

    @property
    def t_ref(self) -> float:
        """Where envelopes should be tight: the start of the metric window (0 without one)."""
        sim = self.study.simulation
        return float(sim.window[0]) if sim is not None else 0.0
