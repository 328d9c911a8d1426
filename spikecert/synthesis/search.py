"""The decoder and controller search (issue 11): each candidate structure scored by the
certified rate of its optimal threshold allocation in the E-box model.

A candidate is a point x of the search box (log units, :meth:`StructureFreedom.bounds`):
the decoder poles p (A_f = -diag(p), B_f = +-diag(p) with the spec's signs) and factors on
the observer controller's state and observer poles.  It is written into a copy of the
spec's data and loaded with the ordinary loader, so the candidate is exactly the spec a
user would write (the controller is placed by the loader, refused when placement fails).
Its score is the model's optimal weighted certified rate at the target
(:func:`.allocation.allocate`: the kernels of certify's E-box route, no simulation),
inf when the target is out of its reach or the loop is refused.

The search spends ``budget`` scores: the spec's own structure, a scrambled Sobol sample
of the box (half the budget), then Nelder-Mead (bounded) from the best sample with what
is left.  The candidates stay ranked for the exact stage (:mod:`.core`).
"""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import NumericalError, SpikecertError
from ..model import Study
from ..spec.loader import SpecNumbers, load_spec_data
from ..tolerances import DEFAULT_TOLERANCES, Tolerances
from .allocation import allocate, rate_model
from .problem import DesignProblem, StructureFreedom, sensor_decoder

__all__ = ["Candidate", "SearchResult", "apply_structure", "start_point", "search"]

#: Share of the budget spent on the space-filling sample (the rest on Nelder-Mead).
SAMPLE_SHARE = 0.5


@dataclass(frozen=True)
class Candidate:
    """One scored structure: the search point, the spec data it stands for, its model
    score (weighted certified rate at the target; inf when out of reach) and why when
    it has none."""

    x: np.ndarray
    data: Mapping[str, Any]
    score: float
    reason: str | None = None

    @property
    def feasible(self) -> bool:
        return math.isfinite(self.score)


@dataclass(frozen=True)
class SearchResult:
    candidates: tuple[Candidate, ...]  # in the order scored
    start: Candidate

    def ranked(self) -> list[Candidate]:
        """Feasible candidates, best first, distinct structures only."""
        seen: set[str] = set()
        out = []
        for c in sorted((c for c in self.candidates if c.feasible), key=lambda c: c.score):
            key = json.dumps([c.data.get("decoder"), c.data.get("controller")], sort_keys=True, default=str)
            if key not in seen:
                seen.add(key)
                out.append(c)
        return out

    @property
    def feasible_count(self) -> int:
        return sum(c.feasible for c in self.candidates)


def _decoder_signs(data: Mapping[str, Any], study: Study) -> np.ndarray:
    return np.sign(np.diag(sensor_decoder(study.loops[0]).B))


def start_point(data: Mapping[str, Any], study: Study, freedom: StructureFreedom) -> np.ndarray:
    """The spec's own structure as a search point (clipped into the box)."""
    x = []
    if freedom.decoder_poles is not None:
        x += list(np.log(np.abs(np.diag(sensor_decoder(study.loops[0]).A))))
    if freedom.state_scale is not None:
        x.append(0.0)
    if freedom.observer_scale is not None:
        x.append(0.0)
    b = freedom.bounds()
    return np.clip(np.array(x, float), b[:, 0], b[:, 1])


#: Significant digits of the poles a candidate is written with (the written spec is the
#: candidate scored, digit for digit).
DIGITS = 4


def _short(value: float) -> float:
    return float(f"{float(value):.{DIGITS}g}")


def apply_structure(data: Mapping[str, Any], study: Study, freedom: StructureFreedom, x: np.ndarray) -> dict:
    """A copy of the spec data with the structure of the search point ``x`` (poles to
    DIGITS significant digits)."""
    out = copy.deepcopy(dict(data))
    k = 0
    if freedom.decoder_poles is not None:
        n_f = len(freedom.decoder_poles)
        p = [_short(v) for v in np.exp(x[:n_f])]
        signs = _decoder_signs(data, study)
        dec = dict(out.get("decoder", {}))
        dec["A"] = [[-float(p[i]) if i == j else 0.0 for j in range(n_f)] for i in range(n_f)]
        dec["B"] = [[float(signs[i] * p[i]) if i == j else 0.0 for j in range(n_f)] for i in range(n_f)]
        out["decoder"] = dec
        k = n_f
    nums = SpecNumbers.of(data)
    ctl = dict(out.get("controller", {}))
    for key, rng in (("state_poles", freedom.state_scale), ("observer_poles", freedom.observer_scale)):
        if rng is None:
            continue
        poles = nums.vector(ctl[key], f"controller.{key}")
        ctl[key] = [_short(v) for v in poles * math.exp(x[k])]
        k += 1
    out["controller"] = ctl
    return out


def score(data: Mapping[str, Any], problem: DesignProblem, tol: Tolerances = DEFAULT_TOLERANCES
          ) -> tuple[float, str | None]:
    """The model score of the spec data (module docstring) and the reason when inf."""
    try:
        study = load_spec_data(data)
        model = rate_model(study.loops[0], tol=tol)
        mass = None
        if problem.objective == "measured_rate":
            from .measure import signal_mass

            mass = signal_mass(study)
        return allocate(model, problem.target, problem.thresholds, problem.weights, mass).score, None
    except (SpikecertError, np.linalg.LinAlgError) as exc:
        return math.inf, " ".join(str(exc).split())


def search(data: Mapping[str, Any], study: Study, problem: DesignProblem, *, seed: int = 0,
           tol: Tolerances = DEFAULT_TOLERANCES, progress: Callable[[int], None] | None = None) -> SearchResult:
    """Score ``problem.budget`` structures (module docstring).  Without structure freedom
    only the spec's own structure is scored."""
    from scipy.optimize import minimize
    from scipy.stats import qmc

    freedom = problem.structure
    advance = progress or (lambda _n: None)
    done: list[Candidate] = []

    def evaluate(x: np.ndarray, own: bool = False) -> float:
        d = apply_structure(data, study, freedom, x) if freedom.free and not own else dict(data)
        s, why = score(d, problem, tol)
        done.append(Candidate(x=np.array(x, float), data=d, score=s, reason=why))
        advance(1)
        return s

    x0 = start_point(data, study, freedom) if freedom.free else np.zeros(0)
    evaluate(x0, own=True)  # the spec's own structure, as written
    start = done[0]
    if not freedom.free or problem.budget <= 1:
        return SearchResult(candidates=tuple(done), start=start)
    box = freedom.bounds()
    n_sample = max(1, int(problem.budget * SAMPLE_SHARE) - 1)
    sampler = qmc.Sobol(d=len(box), scramble=True, seed=seed)
    unit = sampler.random(2 ** math.ceil(math.log2(max(n_sample, 2))))[:n_sample]
    for x in qmc.scale(unit, box[:, 0], box[:, 1]) if np.all(box[:, 1] > box[:, 0]) else []:
        evaluate(x)
    left = problem.budget - len(done)
    best = min(done, key=lambda c: c.score)
    if left > 0 and best.feasible and np.any(box[:, 1] > box[:, 0]):
        finite_max = max(c.score for c in done if c.feasible)

        def objective(x: np.ndarray) -> float:
            if len(done) >= problem.budget:
                return finite_max * 10  # budget spent: the optimiser only wraps up
            s = evaluate(np.clip(x, box[:, 0], box[:, 1]))
            return s if math.isfinite(s) else finite_max * 10

        try:
            minimize(objective, best.x, method="Nelder-Mead", bounds=list(map(tuple, box)),
                     options=dict(maxfev=left, xatol=1e-3, fatol=1e-4 * best.score))
        except (ValueError, NumericalError):  # a degenerate box: the sample stands
            pass
    return SearchResult(candidates=tuple(done), start=start)
