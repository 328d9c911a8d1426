"""The falsifier's oracle and optimiser: simulate candidates, measure how close each comes
to a certified claim, search with differential evolution (issue 10).

Three claims per case (THEORY sections 3.9 and 4), each measured on one trajectory:

- ``ultimate_bound``: limsup |x_p| <= U.  Measured: the window max of |x_p| (the
  simulator's exact max over the metric window at the end of the run).
- ``envelope``: |x_p(t)| <= envelope(t) for all t (the certified family, THEORY 4.1).
  Measured: the largest
  ratio |x_p(t)| / envelope(t) over the recorded instants with t >= ``t_after`` (and any
  violation the simulator's kernel saw at any instant).
- ``dwell_time``: every inter-spike time of neuron k is >= d_k (from t = 0, for |X0| up
  to the spec's largest).  Measured: the largest d_k / (smallest measured inter-spike
  time of k) over the neurons.

Every simulated candidate is kept (an archive); each claim's search is seeded with the
best candidates found so far and its result is the best over the whole archive.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import differential_evolution
from scipy.stats import qmc

from ..cases import Case
from ..certify import BoundEntry
from ..simulate import SimulationOptions, Trajectory, simulate_one
from ..simulate.cases import certified_dwell_time, guard_rate
from .space import Candidate, SearchSpace

__all__ = ["CLAIMS", "Evaluator", "Measure", "measure", "search_claim"]

CLAIMS = ("ultimate_bound", "envelope", "dwell_time")

#: Recorded instants per trajectory on which the envelope ratio is measured.
RECORD_POINTS = 4000
#: A candidate's |X0| may exceed the dwell radius by this relative amount (round-off of
#: the deviation's norm) and still be compared with the dwell time from t = 0.
RADIUS_RTOL = 1e-12


@dataclass(frozen=True)
class Measure:
    """How close one trajectory came to each claim of its case.

    ``*_score`` is what the search maximises (0 when the claim does not apply): the
    window max, the envelope ratio, the dwell ratio certified / measured.  A score above
    1 for ``envelope`` or ``dwell_time`` (above U for ``ultimate_bound``) beats the claim.
    """

    window_max: float
    env_ratio: float
    env_t: float | None
    env_attained: float | None
    env_certified: float | None
    dwell_ratio: float
    dwell_attained: float | None
    dwell_certified: float | None
    dwell_neuron: tuple[int, int] | None
    x0_norm: float
    stopped: str | None
    outside: bool = False

    @classmethod
    def outside_set(cls, x0_norm: float) -> Measure:
        """A candidate outside the certified initial set: not simulated, scores 0."""
        return cls(window_max=0.0, env_ratio=0.0, env_t=None, env_attained=None, env_certified=None,
                   dwell_ratio=0.0, dwell_attained=None, dwell_certified=None, dwell_neuron=None, x0_norm=x0_norm,
                   stopped=None, outside=True)

    def score(self, claim: str) -> float:
        return {"ultimate_bound": self.window_max, "envelope": self.env_ratio, "dwell_time": self.dwell_ratio}[claim]


def measure(tr: Trajectory, bound: BoundEntry, x0_norm: float, *, t_after: float, radius: float) -> Measure:
    """Measure trajectory ``tr`` against ``bound`` (see the module docstring)."""
    env_ratio, env_t, env_att, env_cert = 0.0, None, None, None
    if bound.envelope is not None:
        ts, norms = np.asarray(tr.times), np.asarray(tr.x_p_norm)
        keep = (ts >= t_after) & (ts <= tr.t_end)
        if np.any(keep):
            env = np.asarray(bound.envelope.at(ts[keep], x0_norm))
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(env > 0, norms[keep] / env, np.where(norms[keep] > 0, np.inf, 0.0))
            k = int(np.argmax(ratio))
            env_ratio, env_t = float(ratio[k]), float(ts[keep][k])
            env_att, env_cert = float(norms[keep][k]), float(env[k])
        check = tr.envelope
        if check is not None and check.violated:  # the kernel saw |x_p| above the envelope somewhere
            cert = float(bound.envelope.at(check.t_worst, x0_norm))
            att = cert - check.min_margin
            r = att / cert if cert > 0 else math.inf
            if r > env_ratio:
                env_ratio, env_t, env_att, env_cert = r, float(check.t_worst), att, cert
    dwell_ratio, d_att, d_cert, d_neuron = 0.0, None, None, None
    d = None if bound.continuous else certified_dwell_time(bound)
    if d is not None and x0_norm <= radius * (1 + RADIUS_RTOL):
        d = np.broadcast_to(d, (len(tr.spike_times), 2))
        for i, pair in enumerate(tr.spike_times):
            for lo in range(2):
                st = np.asarray(pair[lo])
                if st.size < 2 or not math.isfinite(d[i, lo]):
                    continue
                gap = float(np.min(np.diff(st)))
                r = d[i, lo] / gap if gap > 0 else math.inf
                if r > dwell_ratio:
                    dwell_ratio, d_att, d_cert, d_neuron = r, gap, float(d[i, lo]), (i + 1, lo + 1)
    return Measure(window_max=float(tr.window_max_norm), env_ratio=env_ratio, env_t=env_t, env_attained=env_att,
                   env_certified=env_cert, dwell_ratio=dwell_ratio, dwell_attained=d_att, dwell_certified=d_cert,
                   dwell_neuron=d_neuron, x0_norm=x0_norm, stopped=tr.stopped)


class Evaluator:
    """Simulates candidates of one case and keeps every (candidate, measure) pair.

    Each candidate has its own initial hybrid state (and, with bounded channels, its own
    signals): they run one per thread (the compiled kernel releases the GIL).
    """

    def __init__(self, case: Case, bound: BoundEntry, space: SearchSpace, *, horizon: float,
                 window: tuple[float, float], options: SimulationOptions, workers: int | None,
                 t_after: float, progress: Callable[[int], None] | None = None) -> None:
        self.case, self.bound, self.space = case, bound, space
        self.horizon, self.window, self.t_after = horizon, window, t_after
        self.workers = workers
        dwell = None if case.continuous else certified_dwell_time(bound)
        self.options = replace(options, max_spike_rate=guard_rate(options.max_spike_rate, bound)) \
            if dwell is not None else options
        self.on_zeno = "raise" if dwell is None else "record"
        self.progress = progress
        self.archive: list[tuple[Candidate, Measure]] = []

    def x0_norm(self, cand: Candidate) -> float:
        """|X0|: the norm of ``cand``'s deviation of (x_p, x_g, x_f, x_c) from the target."""
        return float(np.linalg.norm(self.space.deviation(cand)))

    def simulate(self, cand: Candidate, horizon: float, window: tuple[float, float], *,
                 record_events: bool = True) -> Trajectory:
        """One trajectory of ``cand`` (the search's, the witnesses' and their replay's)."""
        c = self.space.complete(cand)
        assert c.x_f0 is not None and c.x_c0 is not None  # complete() fills them
        return simulate_one(c.loop(self.case.loop, self.space.channels), c.x_p0, c.x_f0, c.x_c0, horizon, window,
                            continuous=self.case.continuous, envelope=self.bound.envelope, options=self.options,
                            n_record=RECORD_POINTS, record_events=record_events, on_zeno=self.on_zeno,
                            case=self.case.label, x_g0=c.x_g0, xi0=c.xi0)

    def covered(self, cand: Candidate) -> bool:
        """Whether the certificate covers ``cand``'s initial state: always, unless its
        bounds hold only on a proven invariant region, whose certified initial set is
        {X0 : X0' P X0 < level} (``details.region_invariance``, THEORY 4)."""
        inv = self.bound.details.region_invariance
        if inv is None or inv.P is None or inv.level is None:
            return True
        X0 = self.space.deviation(cand)
        return float(X0 @ inv.P @ X0) < float(inv.level)

    def measure(self, cand: Candidate, tr: Trajectory) -> Measure:
        return measure(tr, self.bound, self.x0_norm(cand), t_after=self.t_after, radius=self.space.radius)

    def run(self, cands: list[Candidate]) -> list[Measure]:
        """Simulate and measure ``cands`` (archived), in order."""
        progress = self.progress
        out: list[Measure | None] = [None] * len(cands)
        for k, c in enumerate(cands):  # nothing is claimed for it: not simulated (it may diverge)
            if not self.covered(c):
                out[k] = Measure.outside_set(self.x0_norm(c))
        todo = [k for k in range(len(cands)) if out[k] is None]

        def one(k: int) -> Measure:
            m = self.measure(cands[k], self.simulate(cands[k], self.horizon, self.window, record_events=False))
            if progress is not None:
                progress(1)
            return m

        if todo:
            with ThreadPoolExecutor(max_workers=self.workers) as pool:
                for k, m in zip(todo, pool.map(one, todo)):
                    out[k] = m
        measures = [m for m in out if m is not None]
        self.archive.extend(zip(cands, measures))
        return measures

    def best(self, claim: str) -> tuple[Candidate, Measure] | None:
        """The archived candidate the certificate covers with the highest score for
        ``claim`` (first on ties); None when there is none."""
        inside = [j for j, (_, m) in enumerate(self.archive) if not m.outside]
        if not inside:
            return None
        k = max(inside, key=lambda j: (self.archive[j][1].score(claim), -j))
        return self.archive[k]


def _initial_population(space: SearchSpace, size: int, seeds: list[np.ndarray | None],
                        rng: np.random.Generator) -> np.ndarray:
    bounds = np.array(space.bounds(), float)
    rows: list[np.ndarray] = [s for s in seeds if s is not None and s.shape == (space.dim,)][:size]
    rows += list(space.corners(max(0, size // 2 - len(rows))))
    rows = rows[:size]
    n_rest = size - len(rows)
    if n_rest > 0:
        sample = qmc.LatinHypercube(d=space.dim, rng=rng).random(n_rest)
        rows += list(qmc.scale(sample, bounds[:, 0], bounds[:, 1]))
    return np.clip(np.array(rows, float), bounds[:, 0], bounds[:, 1])


def search_claim(ev: Evaluator, claim: str, budget: int, rng: np.random.Generator,
                 seeds: tuple[np.ndarray, ...] | list[np.ndarray] = ()) -> None:
    """Spend at most ``budget`` simulations maximising ``claim`` with differential
    evolution (scipy), seeded by ``rng``; the results land in ``ev.archive``.  The first
    population holds the best archived candidates so far, then ``seeds`` (optimiser
    points, e.g. :func:`~spikecert.falsify.worst.peak_seeds`), the spec's initial
    conditions (or the box's far corners), then a Latin hypercube sample."""
    space = ev.space
    if space.dim == 0:
        if not ev.archive:
            ev.run([space.decode(np.zeros(0))])
        return
    size = int(min(max(5, 4 * space.dim), max(5, budget // 3)))
    ranked = sorted((cm for cm in ev.archive if cm[0].z is not None), key=lambda cm: -cm[1].score(claim))
    best = [c.z for c, _ in ranked[: max(1, size // 4)]]
    if budget < size:  # too few for a population: the seeds, the spec's states and a Latin hypercube sample
        pop = _initial_population(space, budget, list(seeds), rng)
        ev.run([space.decode(z) for z in pop])
        return
    pop = _initial_population(space, size, best + list(seeds), rng)

    def objective(X: np.ndarray) -> np.ndarray:
        cands = [space.decode(X[:, j]) for j in range(X.shape[1])]
        return -np.array([m.score(claim) for m in ev.run(cands)])

    differential_evolution(objective, space.bounds(), init=pop, maxiter=max(0, budget // size - 1), polish=False,
                           vectorized=True, updating="deferred", rng=rng, tol=0.0, atol=0.0)
