"""certify's exact bounds for many thresholds of one loop (issue 11's fast path).

Every check of THEORY section 3 runs once per loop structure (plant, decoder,
controller), and so does the threshold-independent part of the bounds
(:func:`spikecert.certify.routes.analyse`: kernels, LMI searches, the limsup
refinements' integrals); each threshold is then one
:func:`~spikecert.certify.routes.bound_case`, the very function ``certify`` calls, in
milliseconds.  Nothing here is a second implementation of a bound.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..cases import Case
from ..certify import routes
from ..certify.core import assumption_checks
from ..certify.result import BoundEntry
from ..errors import NumericalError, SpikecertError
from ..model import Study
from ..tolerances import DEFAULT_TOLERANCES, Tolerances
from .allocation import InfeasibleTarget, RateModel, allocate, rate_model
from .problem import DesignProblem, Target

__all__ = ["Point", "Evaluator", "StructureRejected", "SCALE_STEPS", "DIGITS"]

#: Bisection steps of the common threshold scale (:meth:`Evaluator.scale_up`): the
#: scale is found to a relative 2^-SCALE_STEPS of its bracket (in log units).
SCALE_STEPS = 30
#: Characters of a failed check's detail quoted when a structure is refused.
REASON_CHARS = 160
#: Halvings tried when the model's allocation does not meet the target with certify's
#: bounds (a nonlinear loop's envelope, which the model does not have).
MAX_HALVINGS = 40


#: Significant digits of the thresholds a design writes (rounded down).
DIGITS = 4


def _round_down(d: np.ndarray, lo: float) -> np.ndarray:
    """``d`` rounded down to DIGITS significant digits, never below ``lo``."""
    d = np.asarray(d, float)
    scale = 10.0 ** (np.floor(np.log10(d)) - (DIGITS - 1))
    out = np.floor(d / scale) * scale
    out = np.array([float(f"{v:.{DIGITS}g}") for v in out.reshape(-1)]).reshape(d.shape)  # shortest text
    return np.where(out <= d, np.maximum(out, lo), d)


class StructureRejected(SpikecertError):
    """The loop structure fails a check of THEORY section 3, so no bound means anything."""


@dataclass(frozen=True)
class Point:
    """One threshold choice with certify's bound entry for it.

    ``meets``: every bound of the target holds with certify's numbers; ``rate``: the
    objective's weighted sum of the certified steady-state per-neuron rates (None without
    a bound); ``ultimate``: certify's limsup |x_p| bound; ``use``: the largest ratio of
    a certified value to the target's bound on it (ultimate bound, components, outputs,
    envelope at T): <= 1 exactly when the target is met (None without a bound).
    """

    thresholds: np.ndarray
    entry: BoundEntry
    meets: bool
    rate: float | None
    use: float | None = None

    @property
    def ultimate(self) -> float | None:
        return self.entry.ultimate_bound_xp

    def to_dict(self) -> dict:
        return dict(thresholds=self.thresholds.tolist(), ultimate_bound=self.ultimate, target_use=self.use,
                    certified_rate=self.rate, meets_target=self.meets, method=self.entry.method,
                    max_spike_rate=self.entry.max_spike_rate)


class Evaluator:
    """certify's bounds for any thresholds of ``study``'s loop (its first loop's plant,
    decoder, controller, signals; the amplitude ratios and initial-potential fractions
    of its encoder).

    Raises
    ------
    StructureRejected
        When a check of THEORY section 3 fails for the loop (the message names them).
    NumericalError
        When the threshold-independent part of the bounds cannot be computed soundly.
    """

    def __init__(self, study: Study, problem: DesignProblem, *, tol: Tolerances = DEFAULT_TOLERANCES,
                 progress: Callable[[str], None] | None = None) -> None:
        self.study = study
        self.problem = problem
        ctx = assumption_checks(study, tol, progress)
        if not ctx.can_bound:
            why = [f"{c.id} ({' '.join(c.detail.split())[:REASON_CHARS]})" for c in ctx.results.values()
                   if c.status == "fail" or (c.id == "iss_lmi" and c.status != "pass")]
            raise StructureRejected("fails " + "; ".join(why))
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            self.analysis = routes.analyse(ctx)
        self.r0 = self.analysis.r0
        tr = problem.target.transient
        self.model: RateModel = rate_model(study.loops[0], ctx.low, transient_time=None if tr is None else tr[0],
                                           x0s=ctx.initial_deviations, tol=tol)
        self.mass = None
        if problem.objective == "measured_rate":
            from .measure import signal_mass

            self.mass = signal_mass(study)
        self.evaluations = 0

    def point(self, thresholds: np.ndarray, target: Target | None = None) -> Point:
        """certify's bound at ``thresholds`` (n_y x 2), judged against ``target`` (default:
        the problem's)."""
        target = self.problem.target if target is None else target
        d = np.asarray(thresholds, float).reshape(-1, 2)
        case = Case.spiking(self.study.loops[0].with_threshold(d))
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            try:
                entry = routes.bound_case(self.analysis, case)
            except NumericalError as exc:
                entry = routes._no_bound(case, f"the bound could not be computed soundly: {exc}", seed={})
        self.evaluations += 1
        rate = None
        if entry.max_spike_rate is not None and entry.ultimate_bound_xp is not None:
            r = np.asarray(entry.max_spike_rate, float).reshape(-1)
            rate = float(self.problem.neuron_weights() @ np.where(np.isfinite(r), r, np.inf))
            rate = rate if math.isfinite(rate) else None
        use = self.use(entry, target)
        return Point(thresholds=d, entry=entry, meets=use is not None and use <= 1, rate=rate, use=use)

    def _meets(self, entry: BoundEntry, target: Target) -> bool:
        use = self.use(entry, target)
        return use is not None and use <= 1

    def use(self, entry: BoundEntry, target: Target) -> float | None:
        """max over the target's bounds of certify's value / the bound (None when a value
        the target needs was not certified).  Each comparison is exact: a ratio <= 1 is
        ``value <= bound`` in floating point, which the ratio is checked against."""
        ult = entry.ultimate_bound_xp
        if ult is None:
            return None
        pairs: list[tuple[np.ndarray, np.ndarray]] = []
        if target.ultimate_bound is not None:
            pairs.append((np.array([ult]), np.array([target.ultimate_bound])))
        ebox = entry.tight.ebox
        x_lim = None if ebox is None else ebox.x_p_componentwise_limsup
        if target.components is not None:
            if x_lim is None:
                return None
            pairs.append((np.asarray(x_lim, float), target.components))
        if target.outputs is not None:
            ys = [np.abs(self.analysis.low.C_p) @ np.asarray(x_lim, float)] if x_lim is not None else []
            if ebox is not None and ebox.y_deviation_limsup is not None:
                ys.append(np.asarray(ebox.y_deviation_limsup, float))
            if not ys:
                return None
            pairs.append((np.min(ys, axis=0), target.outputs))
        if target.transient is not None:
            if entry.envelope is None or self.r0 is None:
                return None
            pairs.append((np.array([float(entry.envelope.at(target.transient[0], self.r0))]),
                          np.array([target.transient[1]])))
        ratios, met = [], True
        for value, bound in pairs:
            fin = ~np.isinf(bound)
            met = met and bool(np.all(value[fin] <= bound[fin]))  # exact, and False for NaN
            if fin.any():
                ratios.append(float(np.max(value[fin] / bound[fin])))
        use = max(ratios, default=0.0)
        if not math.isfinite(use):
            return math.inf
        return min(use, 1.0) if met else max(use, math.nextafter(1.0, 2.0))

    def optimise(self, target: Target | None = None) -> Point:
        """The best thresholds for ``target`` with certify's bounds: the model's optimum
        (:func:`.allocation.allocate`), then the largest common scale of it that still
        meets the target (:meth:`scale_up`).

        Raises
        ------
        InfeasibleTarget
            When even the model's floor misses the target, or no scale meets it.
        """
        target = self.problem.target if target is None else target
        alloc = allocate(self.model, target, self.problem.thresholds, self.problem.weights, self.mass)
        best = self.scale_up(alloc.thresholds, target)
        # Thresholds to DIGITS significant digits, rounded down (the bounds shrink with them),
        # so the written spec reads well; kept only when certify's bounds still meet the target.
        short = self.point(_round_down(best.thresholds, self.problem.thresholds.lo), target)
        return short if short.meets else best

    def scale_up(self, thresholds: np.ndarray, target: Target) -> Point:
        """The largest s with s * thresholds (within the allowed range) meeting ``target``
        with certify's bounds, found by bisection in log s.  The bounds grow with the
        thresholds (THEORY 4: the spike part is linear in them, the refinements
        monotone); the point returned is evaluated, never interpolated."""
        fr = self.problem.thresholds
        d = np.asarray(thresholds, float)
        s_hi = float(np.min(fr.hi / d))
        s_lo = float(np.max(fr.lo / d))
        best = self.point(d, target)
        if not best.meets:  # the model does not see every bound (an LMI envelope): shrink
            s = 1.0
            for _ in range(MAX_HALVINGS):
                s /= 2
                if s < s_lo:
                    break
                best = self.point(d * s, target)
                if best.meets:
                    break
            if not best.meets:
                raise InfeasibleTarget(f"no common scale of the model's thresholds meets the target "
                                       f"({target.text()}) with certify's bounds")
            good, bad = math.log(s), math.log(2 * s)
        else:
            if s_hi <= 1.0:
                return best
            top = self.point(d * s_hi, target)
            if top.meets:
                return self._better(best, top)
            good, bad = 0.0, math.log(s_hi)
        for _ in range(SCALE_STEPS):
            mid = 0.5 * (good + bad)
            p = self.point(d * math.exp(mid), target)
            if p.meets:
                good, best = mid, self._better(best, p)
            else:
                bad = mid
        return best

    def cost(self, point: Point) -> float:
        """What the objective minimises at ``point``: the certified weighted rate, or
        with the measured-rate objective the predicted measured rate (signal mass over
        thresholds, :mod:`.measure`)."""
        if self.mass is not None:
            return float(np.sum(self.problem.neuron_weights() * self.mass / point.thresholds.reshape(-1)))
        return math.inf if point.rate is None else point.rate

    def _better(self, a: Point, b: Point) -> Point:
        """The point with the smaller cost (both meet the target)."""
        return b if self.cost(b) < self.cost(a) else a
