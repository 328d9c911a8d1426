"""``spikecert design``: from a precision target to a certified loop with few spikes
(issue 11).

1. The spec's own loop: every check once, certify's bounds at the spec's thresholds (the
   *reference*: the cheapest of them that meets the target), and the optimal threshold
   allocation for the target on the spec's structure (:class:`.evaluate.Evaluator`).
2. With decoder or controller freedom: the structure search (:func:`.search.search`),
   each candidate scored by its model optimum; the best ``EXACT_CANDIDATES`` get the
   exact stage (every check, certify's bounds, :meth:`.evaluate.Evaluator.optimise`).
3. The chosen design is written as a spec and certified by ``certify`` itself, as a user
   would run it; it is kept only when that certificate passes and meets the target.
4. The Pareto front: the exact optimum at targets from a tenth to ten times the target,
   on the spec's structure and on the chosen one.
5. With ``simulate`` (or the measured-rate objective): the simulator's spike rates and
   envelope checks for the chosen design, the reference and the front.
"""

from __future__ import annotations

import hashlib
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..cases import Threshold, case_label
from ..certify import Certificate, certify
from ..errors import NumericalError, SpecError
from ..model import Study
from ..spec.loader import load_spec_data, read_spec_data, spec_name_hint, spec_source
from ..tolerances import DEFAULT_TOLERANCES, Tolerances
from .allocation import InfeasibleTarget
from .evaluate import Evaluator, Point, StructureRejected
from .measure import Measured, measure
from .problem import DesignProblem, read_problem, sensor_decoder
from .search import SearchResult, search

__all__ = ["Design", "FrontPoint", "TradeOff", "TradeOffRow", "design", "designed_spec", "designed_spec_text",
           "EXACT_CANDIDATES", "FRONT_SPAN", "FRONT_INITIAL_CONDITIONS", "DESIGN_FORMAT", "DESIGN_VERSION",
           "TRADEOFF_QUANTITIES"]

DESIGN_FORMAT = "spikecert.design"
DESIGN_VERSION = 1
#: Structures of the search that get the exact stage (every check, certify's bounds).
EXACT_CANDIDATES = 3
#: The front's targets run from target / FRONT_SPAN to target * FRONT_SPAN (log-spaced).
FRONT_SPAN = 10.0
#: The threshold a design spec without thresholds is loaded at (none of the design's
#: figures depends on it: every threshold the design reports is its own).
PLACEHOLDER_THRESHOLD = 1e-3
#: Initial conditions simulated per front point (evenly subsampled; the chosen design
#: and the reference run the spec's whole grid).
FRONT_INITIAL_CONDITIONS = 8


@dataclass(frozen=True)
class FrontPoint:
    """The exact optimum of one structure ("spec" or "designed") at one target."""

    structure: str
    target: float
    point: Point | None
    reason: str | None = None
    measured: Measured | None = None

    def to_dict(self) -> dict:
        out: dict[str, Any] = dict(structure=self.structure, target=self.target, reachable=self.point is not None,
                                   reason=self.reason)
        if self.point is not None:
            out.update(self.point.to_dict())
        out["measured"] = None if self.measured is None else self.measured.to_dict()
        return out


#: The rows of the trade-off table (:class:`TradeOff`): (key, what it is, whether a
#: larger value is the better one).  Certified numbers from certify's bound entry of each
#: design (the envelope's primary term), measured ones from the simulation (--simulate).
TRADEOFF_QUANTITIES = (
    ("envelope_c", "certified envelope constant c", False),
    ("envelope_sigma", "certified decay rate sigma [1/s]", True),
    ("ultimate_bound", "certified limsup |x_p|", False),
    ("certified_rate", "certified spike rate [spikes/s]", False),
    ("measured_rate", "measured spike rate [spikes/s]", False),
    ("window_max", "measured worst window max |x_p|", False),
)


@dataclass(frozen=True)
class TradeOffRow:
    """One quantity of the spec's design and of the designed loop; ``better`` is which
    has the better value ("spec", "designed" or "equal"), None when either is missing."""

    quantity: str
    name: str
    spec: float | None
    designed: float | None
    higher_is_better: bool

    @property
    def better(self) -> str | None:
        if self.spec is None or self.designed is None or not (math.isfinite(self.spec)
                                                               and math.isfinite(self.designed)):
            return None
        if self.spec == self.designed:
            return "equal"
        return "designed" if (self.designed > self.spec) == self.higher_is_better else "spec"

    def to_dict(self) -> dict:
        return dict(quantity=self.quantity, name=self.name, spec=self.spec, designed=self.designed,
                    better=self.better)


@dataclass(frozen=True)
class TradeOff:
    """What the design traded: the spec's own design (``against``: the reference, its
    cheapest threshold meeting the target, else its structure with allocated
    thresholds) against the designed loop, quantity by quantity (TRADEOFF_QUANTITIES)."""

    against: str
    label: str
    rows: tuple[TradeOffRow, ...]

    def row(self, quantity: str) -> TradeOffRow:
        return next(r for r in self.rows if r.quantity == quantity)

    def to_dict(self) -> dict:
        return dict(against=self.against, label=self.label, rows=[r.to_dict() for r in self.rows])


def _tradeoff_values(point: Point, measured: Measured | None) -> dict[str, float | None]:
    env = point.entry.envelope
    return dict(envelope_c=None if env is None else env.c, envelope_sigma=None if env is None else env.sigma,
                ultimate_bound=point.ultimate, certified_rate=point.rate,
                measured_rate=None if measured is None else measured.rate,
                window_max=None if measured is None else measured.window_max)


@dataclass(frozen=True)
class Design:
    """The result of :func:`design` (JSON: :meth:`to_dict`)."""

    name: str
    spec_path: str | None
    spec_sha256: str | None
    problem: DesignProblem
    seed: int
    spec_points: tuple[tuple[Threshold, Point], ...]
    reference: tuple[Threshold, Point] | None
    start_allocated: Point | None
    start_reason: str | None
    chosen: Point
    chosen_structure: dict
    chosen_data: dict
    certificate: Certificate
    search: dict
    front: tuple[FrontPoint, ...]
    measured: dict[str, Measured] = field(default_factory=dict)
    wall_time_s: float = 0.0
    timings: dict = field(default_factory=dict)

    @property
    def saving_certified(self) -> float | None:
        """Reference certified rate / designed certified rate."""
        if self.reference is None or self.reference[1].rate is None or not self.chosen.rate:
            return None
        return self.reference[1].rate / self.chosen.rate

    @property
    def saving_measured(self) -> float | None:
        ref, new = self.measured.get("reference"), self.measured.get("chosen")
        if ref is None or new is None or not new.rate > 0:
            return None
        return ref.rate / new.rate

    @property
    def tradeoff(self) -> TradeOff | None:
        """The spec's design against the designed loop (None when the spec's own loop
        has neither a threshold meeting the target nor an allocation)."""
        if self.reference is not None:
            th, spec = self.reference
            against, label, m_spec = "reference", f"the spec's design at {case_label(th)}", self.measured.get(
                "reference")
        elif self.start_allocated is not None:
            spec, against, label = self.start_allocated, "start_allocated", "the spec's structure, thresholds allocated"
            m_spec = self.measured.get("start_allocated")
        else:
            return None
        a, b = _tradeoff_values(spec, m_spec), _tradeoff_values(self.chosen, self.measured.get("chosen"))
        return TradeOff(against=against, label=label,
                        rows=tuple(TradeOffRow(key, name, a[key], b[key], higher) for key, name, higher
                                   in TRADEOFF_QUANTITIES))

    @property
    def ok(self) -> bool:
        """The written design is certified, meets the target and, where simulated, no
        trajectory left its envelope."""
        m = self.measured.get("chosen")
        return self.certificate.certified and self.certificate.bounds_certified and self.chosen.meets and (
            m is None or m.envelope_violations == 0)

    def to_dict(self) -> dict:
        from ..certify.result import jsonable

        p = self.problem
        ref = None
        if self.reference is not None:
            th, pt = self.reference
            ref = dict(pt.to_dict(), label=case_label(th),
                       measured=_m(self.measured.get("reference")))
        bound = self.certificate.bounds[1] if len(self.certificate.bounds) > 1 else None
        tradeoff = self.tradeoff
        return jsonable(dict(
            format=DESIGN_FORMAT, version=DESIGN_VERSION, spikecert=__version__, name=self.name, spec=self.spec_path,
            spec_sha256=self.spec_sha256, target=p.target.to_dict(), target_text=p.target.text(),
            objective=p.objective, weights=p.weights.tolist(),
            freedom=dict(thresholds=dict(share=p.thresholds.share, min=p.thresholds.lo, max=p.thresholds.hi),
                         decoder_poles=None if p.structure.decoder_poles is None
                         else p.structure.decoder_poles.tolist(),
                         state_pole_scale=p.structure.state_scale, observer_pole_scale=p.structure.observer_scale),
            budget=p.budget, seed=self.seed, search=self.search,
            spec_points=[dict(pt.to_dict(), label=case_label(th),
                              measured=_m(self.measured.get(f"spec:{th.text()}")))
                         for th, pt in self.spec_points],
            reference=ref,
            start_allocated=None if self.start_allocated is None else dict(
                self.start_allocated.to_dict(), measured=_m(self.measured.get("start_allocated"))),
            start_reason=self.start_reason,
            chosen=dict(self.chosen.to_dict(), structure=self.chosen_structure,
                        measured=_m(self.measured.get("chosen"))),
            front=[f.to_dict() for f in self.front],
            saving=dict(certified=self.saving_certified, measured=self.saving_measured),
            tradeoff=None if tradeoff is None else tradeoff.to_dict(),
            certificate=dict(certified=self.certificate.certified,
                             bounds_certified=self.certificate.bounds_certified,
                             ultimate_bound=None if bound is None else bound.ultimate_bound_xp,
                             failed=[c.id for c in self.certificate.failed()]),
            ok=self.ok, wall_time_s=self.wall_time_s, timings=self.timings))


def _m(m: Measured | None) -> dict | None:
    return None if m is None else m.to_dict()


def designed_spec(data: Mapping[str, Any], thresholds: np.ndarray) -> dict:
    """The spec data of a design: ``data`` (the chosen structure) at ``thresholds``, the
    [design] table removed (the written spec is a design, not a problem)."""
    out = {k: v for k, v in data.items() if k != "design"}
    if "name" in out:
        out["name"] = f"{out['name']} [designed]"
    th = Threshold.of(np.asarray(thresholds, float))
    analysis = dict(out.get("analysis", {}))
    analysis["thresholds"] = [th.to_json()]
    out["analysis"] = analysis
    enc = dict(out.get("encoder", {}))
    enc.pop("threshold", None)
    out["encoder"] = enc
    return out


def designed_spec_text(result: Design, *, json_spec: bool = False) -> str:
    """The designed spec as TOML: a comment saying where it comes from, then the spec
    (the chosen structure and thresholds, every number exact; the source's comments are
    not kept).  ``json_spec``: as JSON instead (for an output file named ``*.json``)."""
    import json

    from ..spec.writer import dumps

    if json_spec:
        return json.dumps(result.chosen_data, indent=2, allow_nan=False) + "\n"

    p = result.problem
    head = [f"# Designed by spikecert design from {result.spec_path} (seed {result.seed}, budget {p.budget}).",
            f"# Target: {p.target.text()}; objective: {p.objective}.",
            f"# Certified: limsup |x_p| <= {result.chosen.ultimate:.6g}, "
            f"{result.chosen.rate:.6g} certified spikes/s (weighted).",
            "# Check it with: spikecert certify THIS_FILE && spikecert simulate THIS_FILE", ""]
    return "\n".join(head) + dumps(result.chosen_data)


def _structure_values(study: Study) -> dict:
    loop = study.loops[0]
    ctl = loop.controller
    design = getattr(ctl, "design", {}) or {}
    def poles(key: str) -> list | None:
        vals = design.get(key)
        return None if vals is None else [complex(v).real if complex(v).imag == 0 else complex(v) for v in vals]

    A_f = sensor_decoder(loop).A
    decoder = sorted(np.linalg.eigvals(A_f).tolist(), key=lambda z: (z.real, z.imag))
    return dict(decoder_A_diagonal=np.diag(A_f).tolist(),
                decoder_poles=[z.real if z.imag == 0 else z for z in decoder], state_poles=poles("state_poles"),
                observer_poles=poles("observer_poles"))


def design(spec: str | Path, *, budget: int | None = None, seed: int = 0, simulate: bool = False,
           workers: int | None = None, tol: Tolerances = DEFAULT_TOLERANCES,
           progress: Callable[[int], None] | None = None, describe: Callable[[str], None] | None = None) -> Design:
    """Design the loop of the spec file ``spec`` (``'-'``: standard input) for its ``[design]`` table (module
    docstring).

    Raises
    ------
    SpecError
        For a malformed spec or [design] table (located in the file).
    InfeasibleTarget
        When no allowed design reaches the target (the message gives the floor).
    """
    t0 = time.perf_counter()
    say: Callable[[str], None] = describe or (lambda _t: None)
    advance: Callable[[int], None] = progress or (lambda _n: None)
    source = spec_source(spec)
    data, raw = read_spec_data(spec)
    own_thresholds = _has_thresholds(data)
    if not own_thresholds:  # choosing them is the point: load the loop at a placeholder
        data = {**data, "analysis": {**dict(data.get("analysis") or {}), "thresholds": [PLACEHOLDER_THRESHOLD]}}
    try:
        study = load_spec_data(data, name_hint=spec_name_hint(spec), source=source,
                               sha256=hashlib.sha256(raw).hexdigest())
        problem = read_problem(data, study).with_budget(budget)
    except SpecError as exc:
        raise exc.with_context(file=source) from None
    timings: dict[str, float] = {}

    def lap(key: str, since: float) -> float:
        now = time.perf_counter()
        timings[key] = timings.get(key, 0.0) + now - since
        return now

    # 1. the spec's own loop
    say("checking the spec's loop")
    t = time.perf_counter()
    start_ev: Evaluator | None = None
    start_reason = None
    try:
        start_ev = Evaluator(study, problem, tol=tol)
    except (StructureRejected, NumericalError) as exc:
        start_reason = f"the spec's own loop cannot be bounded: {exc}"
    spec_points: list[tuple[Threshold, Point]] = []
    start_alloc = None
    if start_ev is not None:
        if own_thresholds:
            spec_points = [(th, start_ev.point(th.array)) for th in study.thresholds]
        try:
            start_alloc = start_ev.optimise()
        except InfeasibleTarget as exc:
            start_reason = str(exc)
    meeting = [(th, p) for th, p in spec_points if p.meets and p.rate is not None]
    # The spec's cheapest threshold by the objective (measured: its predicted measured rate).
    reference = min(meeting, key=lambda tp: start_ev.cost(tp[1])) if meeting and start_ev is not None else None
    t = lap("spec loop (checks, kernels, allocation)", t)
    advance(1)

    # 2. the structure search and its exact stage
    say("searching decoder and controller")
    result: SearchResult = search(data, study, problem, seed=seed, tol=tol, progress=advance)
    t = lap("structure search (model scores)", t)
    exact: list[tuple[Point, Evaluator, dict]] = []
    if start_ev is not None and start_alloc is not None:
        exact.append((start_alloc, start_ev, dict(data)))
    rejected = 0
    if problem.structure.free:
        say("exact bounds of the best structures")
        for cand in [c for c in result.ranked() if c is not result.start][:EXACT_CANDIDATES]:
            try:
                cstudy = load_spec_data(cand.data, name_hint=spec_name_hint(spec))
                ev = Evaluator(cstudy, problem, tol=tol)
                exact.append((ev.optimise(), ev, dict(cand.data)))
            except (StructureRejected, NumericalError, InfeasibleTarget):
                rejected += 1
            advance(1)
    t = lap("exact stage", t)
    if not exact:
        own = start_reason or result.start.reason or ""
        if problem.structure.free:
            raise InfeasibleTarget(
                f"no design in the allowed freedom reaches the target ({problem.target.text()}): "
                f"{len(result.candidates)} structures scored, {result.feasible_count} in reach, "
                f"{rejected} refused at the exact stage; raise --budget or the target, or widen the freedom. "
                f"The spec's own structure: {own}")
        raise InfeasibleTarget(own or f"the target ({problem.target.text()}) is out of reach")
    measured: dict[str, Measured] = {}
    if problem.objective == "measured_rate":
        say("simulating the candidates")
        for k, (pt, ev, _d) in enumerate(exact):
            measured[f"candidate:{k}"] = _simulate(ev, pt, workers=workers, max_ics=FRONT_INITIAL_CONDITIONS)
        best_k = min(range(len(exact)), key=lambda k: measured[f"candidate:{k}"].rate)
        t = lap("simulation", t)
    else:
        best_k = min(range(len(exact)), key=lambda k: exact[k][0].rate or math.inf)
    chosen, chosen_ev, chosen_data = exact[best_k]

    # 3. the written spec, certified as a user would certify it
    say("certifying the design")
    out_data = designed_spec(chosen_data, chosen.thresholds)
    out_study = load_spec_data(out_data, name_hint=spec_name_hint(spec))
    cert = certify(out_study, tol=tol)
    bound = cert.bounds[1] if len(cert.bounds) > 1 else None
    if bound is None or not chosen_ev._meets(bound, problem.target):
        # certify and the evaluator run the same bound_case on the same loop: a difference is a bug
        raise RuntimeError("the designed spec's own certificate does not meet the target "
                           f"({problem.target.text()}) that the design stage found met")
    t = lap("certify the design", t)
    advance(1)

    # 4. the Pareto front
    say("Pareto front")
    front: list[FrontPoint] = []
    structures = [("spec", start_ev)] if start_ev is not None else []
    if chosen_ev is not start_ev:
        structures.append(("designed", chosen_ev))
    span = math.log10(FRONT_SPAN)
    for factor in np.logspace(-span, span, problem.front):
        tgt = problem.target.scaled(float(factor))
        for name, ev in structures:
            try:
                front.append(FrontPoint(name, tgt.primary, ev.optimise(tgt)))
            except (InfeasibleTarget, NumericalError) as exc:
                front.append(FrontPoint(name, tgt.primary, None, reason=str(exc)))
        advance(1)
    t = lap("Pareto front", t)

    # 5. simulation: with --simulate, and for the measured objective the figures it is about
    if simulate or problem.objective == "measured_rate":
        say("simulating the design and the reference")
        measured["chosen"] = _simulate(chosen_ev, chosen, workers=workers)
        advance(1)
        if reference is not None and start_ev is not None:
            measured["reference"] = _simulate(start_ev, reference[1], workers=workers)
        if start_alloc is not None and start_ev is not None:
            measured["start_allocated"] = _simulate(start_ev, start_alloc, workers=workers)
        t = lap("simulation", t)
    if simulate:
        say("simulating the front")
        if start_ev is not None:
            for th, pt in spec_points:
                measured[f"spec:{th.text()}"] = _simulate(start_ev, pt, workers=workers,
                                                          max_ics=FRONT_INITIAL_CONDITIONS)
        evs = dict(structures)
        front = [f if f.point is None else FrontPoint(f.structure, f.target, f.point, f.reason,
                                                      _simulate(evs[f.structure], f.point, workers=workers,
                                                                max_ics=FRONT_INITIAL_CONDITIONS))
                 for f in front]
        lap("simulation", t)
    search_summary = dict(scored=len(result.candidates), in_reach=result.feasible_count,
                          exact=len(exact) - (1 if start_alloc is not None else 0) + rejected,
                          exact_rejected=rejected, structure_free=problem.structure.free,
                          start_score=_finite_or_none(result.start.score),
                          best_score=_finite_or_none(min((c.score for c in result.candidates), default=math.inf)))
    return Design(name=study.name, spec_path=source, spec_sha256=study.sha256, problem=problem, seed=seed,
                  spec_points=tuple(spec_points), reference=reference, start_allocated=start_alloc,
                  start_reason=start_reason, chosen=chosen, chosen_structure=_structure_values(out_study),
                  chosen_data=out_data, certificate=cert, search=search_summary, front=tuple(front),
                  measured=measured, wall_time_s=time.perf_counter() - t0, timings=timings)


def _has_thresholds(data: Mapping[str, Any]) -> bool:
    analysis, encoder = data.get("analysis"), data.get("encoder")
    return (isinstance(analysis, Mapping) and "thresholds" in analysis) or (
        isinstance(encoder, Mapping) and "threshold" in encoder)


def _finite_or_none(x: float) -> float | None:
    """A score in the JSON: None where no candidate reached the target."""
    return x if math.isfinite(x) else None


def _simulate(ev: Evaluator, point: Point, *, workers: int | None, max_ics: int | None = None) -> Measured:
    return measure(ev.study, point.thresholds, point.entry, ev.problem.weights, workers=workers, max_ics=max_ics)
