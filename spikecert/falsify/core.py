"""``falsify``: for each case, the trajectory that comes closest to each certified claim;
``replay``: run a falsification's witnesses again (issue 10).

The search space is what the certificate quantifies over (:mod:`spikecert.falsify.space`),
the oracle the exact simulator, the optimiser scipy's differential evolution, seeded
(:mod:`spikecert.falsify.search`).  The ultimate bound bounds limsup |x_p|: the best
candidates of the search are run again over ``long_horizon`` and the window max over its
last window (as long as the spec's window) is what is attained.
"""

from __future__ import annotations

import math
import shlex
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from ..cases import Case
from ..certify import BoundEntry, Certificate
from ..errors import SpecError
from ..model import Study, metric_window
from ..simulate import SimulationOptions
from ..simulate.cases import WorkEstimate, certified_dwell_time, check_work, short_number
from ..simulate.study import case_work
from .document import (
    SETTLED_TRANSIENT,
    CaseFalsification,
    ClaimResult,
    DwellDetails,
    EnvelopeDetails,
    Falsification,
    NotMeasured,
    UltimateDetails,
    Witness,
)
from .search import CLAIMS, Evaluator, Measure, search_claim
from .space import Candidate, SearchSpace
from .worst import kernel_sign_candidates, peak_seeds

__all__ = ["applicable_claims", "attach", "falsify", "replay", "ReplayedClaim", "DEFAULT_BUDGET", "LONG_HORIZON_FACTOR",
           "ENVELOPE_AFTER"]

#: Simulations per claim and case.
DEFAULT_BUDGET = 60
#: The ultimate bound's witnesses are run again over this many times the search horizon.
LONG_HORIZON_FACTOR = 3.0
#: The best candidates (by window max) run again over the long horizon.
LONG_RERUNS = 8
#: The ultimate bound is measured over the late part of the long run where the envelope's
#: remaining transient is at most this fraction of the certified bound (the start is
#: the first of LATE_WINDOW_STARTS evenly spaced times that qualifies).
LATE_ALLOWANCE = 0.01
LATE_WINDOW_STARTS = 41
#: A replayed value "reproduces" the stored one within this relative difference (bit for
#: bit on the machine that made it; another platform's libm may differ in the last digits),
#: and a certified value read from a falsification must match the certificate's as closely.
REPRODUCED_REL = 1e-9
#: Relative accuracy allowed a measured |x_p| (Dormand-Prince rtol 1e-9 accumulated over a
#: run; the value tests/simulate/test_soundness.py compares bounds with).  A heuristic tied
#: to the integrator's tolerances, not a proven bound on the integration error: on a
#: non-normal loop the global error can exceed it by the transient's amplification (THEORY 8).
SIMULATION_REL = 1e-7
#: Samples of the measuring window on which the envelope over it is taken (its maximum:
#: the value at the window's start, the family being nonincreasing).
WINDOW_ENVELOPE_SAMPLES = 101
#: The envelope ratio is measured after this time (s): where the envelope's transient
#: constant, not its value at t = 0, decides the gap.
ENVELOPE_AFTER = 1.0


def transient_allowance(bound: BoundEntry, x0_norm: float, t0: float) -> float:
    """What the certified envelope still allows an initial deviation of norm ``x0_norm``
    at time ``t0`` beyond its offset b: envelope(t0, |X0|) - b (0 without an envelope;
    >= 0, every term of a family has b_k >= b)."""
    env = bound.envelope
    return 0.0 if env is None else float(env.at(t0, x0_norm)) - env.b


def accuracy(options: SimulationOptions, value: float | None) -> float:
    """How far a measured |x_p| is allowed to be off the true one before it refutes a
    bound: the simulator's atol plus :data:`SIMULATION_REL` of the value compared with (a
    bound the loop attains exactly, such as the peak-to-peak gain against a kernel-sign
    witness, is met to ~1e-9).  An estimate tied to the integrator's tolerances, not a
    bound on its error (THEORY 8)."""
    return options.atol + SIMULATION_REL * abs(value or 0.0)


def applicable_claims(case: Case, bound: BoundEntry) -> list[str]:
    """The claims of :data:`CLAIMS` that ``bound`` certifies for ``case``."""
    return [c for c in CLAIMS if _applicable(c, case, bound) is None]


def _applicable(claim: str, case: Case, bound: BoundEntry) -> str | None:
    """None when ``bound`` certifies ``claim`` for ``case``; else why not."""
    if claim == "ultimate_bound" and bound.ultimate_bound_xp is None:
        return "no certified ultimate bound"
    if claim == "envelope" and bound.envelope is None:
        return "no certified envelope"
    if claim == "dwell_time":
        if case.continuous:
            return "the continuous baseline does not spike"
        if certified_dwell_time(bound) is None:
            return "no certified dwell time from t = 0"
    return None


def _witness(ev: Evaluator, cand: Candidate, horizon: float, window: tuple[float, float], *,
             t: float | None = None, neuron: tuple[int, int] | None = None) -> Witness:
    c = ev.space.complete(cand)
    signals = tuple((ch.name, text) for ch, text in zip(ev.space.channels, c.signals) if text is not None)
    return Witness(threshold=ev.case.threshold, x_p0=np.array(c.x_p0, float), x_f0=np.array(c.x_f0, float),
                   x_c0=np.array(c.x_c0, float), x_g0=np.array(c.x_g0, float),
                   xi0=None if c.xi0 is None else np.array(c.xi0, float), signals=signals, horizon=horizon,
                   window=window, t=t, neuron=neuron)


def ultimate_result(bound: BoundEntry, attained: float, x0_norm: float, window: tuple[float, float],
                    options: SimulationOptions, witness: Witness | None,
                    search: tuple[float, int] | None = None) -> ClaimResult:
    """The ultimate bound's claim for a window max ``attained`` over ``window`` from an
    initial state of norm ``x0_norm``: settled or not, what it is reported against, and
    what would refute it, the envelope over the window
    (:class:`~spikecert.falsify.document.ClaimResult`).  ``search``: the search's window
    max and the number of reruns, for a long rerun of the search's candidates."""
    ult, env = bound.ultimate_bound_xp, bound.envelope
    window_env = None if env is None else \
        float(np.max(env.at(np.linspace(window[0], window[1], WINDOW_ENVELOPE_SAMPLES), x0_norm)))
    transient = transient_allowance(bound, x0_norm, window[0])
    settled = env is not None and ult is not None and transient <= SETTLED_TRANSIENT * ult
    # Refuted only beyond the envelope over the window (THEORY 8): the allowance is the
    # simulator's accuracy at that value.
    allowance = accuracy(options, window_env if window_env is not None else ult)
    return ClaimResult("ultimate_bound", attained=attained, certified=ult, witness=witness, allowance=allowance,
                       settled=settled, window_envelope=window_env,
                       details=UltimateDetails(x0_norm=x0_norm, transient=transient,
                                               search_window_max=None if search is None else search[0],
                                               reruns=None if search is None else search[1]))


def _claim(ev: Evaluator, claim: str, long_horizon: float, window_len: float) -> ClaimResult:
    bound = ev.bound
    best = ev.best(claim)
    if best is None:
        return ClaimResult(claim, attained=None, certified=None, witness=None,  # type: ignore[arg-type]
                           details=NotMeasured("no candidate in the certified initial set"))
    cand, m = best
    if claim == "ultimate_bound":
        ranked = sorted((cm for cm in ev.archive if not cm[1].outside), key=lambda cm: -cm[1].window_max)
        seen: list[Candidate] = []
        for c, _ in ranked:
            if len(seen) == LONG_RERUNS:
                break
            if not any(c.same_as(s) for s in seen):
                seen.append(c)
        long_window = _late_window(bound, max(ev.x0_norm(c) for c in seen), ev.horizon, long_horizon, window_len)
        # The kernel-sign signals peak at the end of the run they were built for: build
        # them again for the long horizon.
        seen += kernel_sign_candidates(ev.case.loop, ev.space.channels, ev.space.center(), long_horizon)
        results = []
        for c in seen:
            tr = ev.simulate(c, long_horizon, long_window)
            results.append(ultimate_result(bound, float(tr.window_max_norm), ev.x0_norm(c), long_window, ev.options,
                                           _witness(ev, c, long_horizon, long_window),
                                           search=(m.window_max, len(seen))))
        return worst_rerun(results)
    if claim == "envelope":
        if m.env_attained is None:
            return ClaimResult("envelope", attained=None, certified=None, witness=None,
                               details=NotMeasured(f"no recorded instant after t = {ev.t_after:g} s"))
        return ClaimResult("envelope", attained=m.env_attained, certified=m.env_certified,
                           witness=_witness(ev, cand, ev.horizon, ev.window, t=m.env_t),
                           allowance=accuracy(ev.options, m.env_certified),
                           details=_envelope_details(bound, m))
    if m.dwell_attained is None:
        return ClaimResult("dwell_time", attained=None, certified=None, witness=None,
                           details=NotMeasured("no neuron fired twice in any candidate within the dwell radius"))
    return ClaimResult("dwell_time", attained=m.dwell_attained, certified=m.dwell_certified,
                       witness=_witness(ev, cand, ev.horizon, ev.window, neuron=m.dwell_neuron),
                       details=DwellDetails(neuron=tuple(m.dwell_neuron or ()), x0_norm=m.x0_norm))


def _envelope_details(bound: BoundEntry, m: Measure) -> EnvelopeDetails:
    return EnvelopeDetails(ratio=m.env_ratio, x0_norm=m.x0_norm,
                           envelope=None if bound.envelope is None else bound.envelope.to_dict())


def worst_rerun(results: list[ClaimResult]) -> ClaimResult:
    """The ultimate bound's result among its long reruns: a real violation (beyond the
    envelope over its window) first, settled or not, so that none is ever discarded;
    then a settled window (it tests the limsup), and among those the one closest to
    what it is reported against."""
    return max(results, key=lambda r: (r.beaten, r.settled,
                                       (r.attained or 0.0) / r.reference if r.reference else 0.0))


def _late_window(bound: BoundEntry, x0_norm: float, horizon: float, long_horizon: float,
                 window_len: float) -> tuple[float, float]:
    """Where the ultimate bound's reruns are measured, up to the end of the long run.

    The limsup is a sup over every late time, and a late trajectory can wander (on the
    cart-pole at Delta = 1e-3 the max over a 1 s window moves between 0.04 and 0.12), so
    the window is as long as the transient allows: it starts at the first time in
    [horizon, long_horizon - window_len] at which the transient the envelope still
    allows is at most LATE_ALLOWANCE of the certified bound, and no later than halfway
    through the extension [horizon, long_horizon] (a loose envelope must not shrink the
    window to nothing); the last ``window_len`` when the run is not extended."""
    last = long_horizon - window_len
    ult = bound.ultimate_bound_xp
    if last <= horizon:
        return last, long_horizon
    latest = max(horizon, min(last, (horizon + long_horizon) / 2))
    if ult is None:
        return latest, long_horizon
    for t in np.linspace(horizon, latest, LATE_WINDOW_STARTS):
        if transient_allowance(bound, x0_norm, float(t)) <= LATE_ALLOWANCE * ult:
            return float(t), long_horizon
    return latest, long_horizon


def falsify(study: Study, certificate: Certificate, *, budget: int = DEFAULT_BUDGET, seed: int = 0,
            horizon: float | None = None, long_factor: float = LONG_HORIZON_FACTOR, t_after: float = ENVELOPE_AFTER,
            box: np.ndarray | None = None, continuous: bool = True, workers: int | None = None,
            options: SimulationOptions | None = None, progress: Callable[[int], None] | None = None,
            describe: Callable[[str], None] | None = None) -> Falsification:
    """Search, for every case of ``study`` (the baseline unless ``continuous`` is False),
    the trajectories that come closest to each claim of ``certificate``.

    Parameters
    ----------
    budget
        Simulations per claim and case (the search's own; the long reruns come on top).
    seed
        Seeds the optimiser: the same seed gives the same document.
    horizon, long_factor
        The search simulates [0, horizon] (default: the spec's) and measures the window
        ``simulate --horizon`` would (:func:`spikecert.model.metric_window`: a window
        that ends with the spec's run moves with it); the ultimate bound's best
        candidates run over ``long_factor * horizon``, measured over a window as long.
    t_after
        The envelope ratio is measured for t >= t_after.
    box
        n_p x 2 box of x_p(0) to search instead of the spec's initial conditions' box.

    Raises
    ------
    SpecError
        For a spec without [simulation], a bad budget, horizon or box, and a search whose
        work, estimated from the certified spike rates, exceeds ``options.max_work``
        (checked before it starts).
    MissingBoundError
        For a case the certificate has no bound for.
    """
    t0 = time.perf_counter()
    if isinstance(budget, bool) or not isinstance(budget, int) or budget < 1:
        raise SpecError("must be a whole number >= 1", path="--budget", found=budget)
    if not (math.isfinite(long_factor) and long_factor >= 1):
        raise SpecError("must be >= 1", path="long_factor", found=long_factor)
    SearchSpace.of(study, box)  # refuses a spec without [simulation] and a bad box before anything runs
    sim = study.simulation
    assert sim is not None  # SearchSpace.of refuses a spec without one
    T = float(sim.horizon if horizon is None else horizon)
    if not (math.isfinite(T) and T > 0):
        raise SpecError("must be positive and finite", path="--horizon", found=horizon)
    if not (math.isfinite(t_after) and 0 <= t_after <= T):
        raise SpecError("is not inside the search horizon", path="--envelope-after", found=t_after,
                        expected=f"0 <= T <= the horizon {T:g} s (the envelope ratio is measured for t >= T)")
    window = metric_window(sim, T)  # the window simulate --horizon T measures
    w = window[1] - window[0]
    long_T = long_factor * T
    options = options or SimulationOptions()
    rng = np.random.default_rng(seed)
    cases = [c for c in study.cases if continuous or not c.continuous]
    bounds = [certificate.bound(c) for c in cases]
    _check_work(cases, bounds, budget, T, long_T, options)
    out = []
    described: dict = {}
    for case, bound in zip(cases, bounds):
        tc = time.perf_counter()
        if describe:
            describe(f"falsifying {case.label}")
        space = SearchSpace.of(study, box, case)
        described = space.describe()
        ev = Evaluator(case, bound, space, horizon=T, window=window, options=options, workers=workers,
                       t_after=t_after, progress=progress)
        claims = applicable_claims(case, bound)
        ev.run(kernel_sign_candidates(case.loop, space.channels, space.center(), T))
        for claim in claims:
            search_claim(ev, claim, budget, rng, peak_seeds(space, case.loop, claim, bound.envelope, t_after, T))
        results = [_claim(ev, claim, long_T, w) if claim in claims else
                   ClaimResult(claim, attained=None, certified=None, witness=None,  # type: ignore[arg-type]
                               details=NotMeasured(str(_applicable(claim, case, bound))))  # not None: not applicable
                   for claim in CLAIMS]
        out.append(CaseFalsification(threshold=case.threshold, claims=tuple(results), evaluations=len(ev.archive),
                                     wall_time_s=time.perf_counter() - tc))
    return Falsification(name=study.name, spec_sha256=study.sha256, spec_path=study.source,
                         command=" ".join(shlex.quote(a) for a in sys.argv), seed=seed, budget=budget, horizon=T,
                         long_horizon=long_T, window=window, t_after=t_after, space=described,
                         cases=tuple(out), wall_time_s=time.perf_counter() - t0)


def _check_work(cases: list[Case], bounds: list[BoundEntry], budget: int, horizon: float, long_horizon: float,
                options: SimulationOptions) -> None:
    """Refuse, before the search, a falsification whose work, estimated from the
    certified spike rates, exceeds ``options.max_work``: ``budget`` simulations per claim
    over ``horizon`` and the :data:`LONG_RERUNS` of the ultimate bound over
    ``long_horizon``, per case (:func:`~spikecert.simulate.cases.check_work`)."""
    work, searched, reruns = WorkEstimate(), 0, 0
    for case, bound in zip(cases, bounds):
        claims = applicable_claims(case, bound)
        work += case_work(case, bound, horizon=horizon, trajectories=budget * len(claims), options=options)
        searched += budget * len(claims)
        if "ultimate_bound" in claims:
            work += case_work(case, bound, horizon=long_horizon, trajectories=LONG_RERUNS, options=options)
            reruns += LONG_RERUNS
    check_work(work, options.max_work, f"{searched} searched trajectories over {short_number(horizon, 6)} s and "
               f"{reruns} long reruns over {short_number(long_horizon, 6)} s, {len(cases)} cases",
               shorten="--horizon, --budget")


@dataclass(frozen=True)
class ReplayedClaim:
    """A witness run again: the value stored in the document, the value now, the
    certified value now."""

    case: str
    claim: str
    stored: float | None
    replayed: float | None
    certified: float | None
    result: ClaimResult

    @property
    def reproduced(self) -> bool:
        a, b = self.stored, self.replayed
        return a is not None and b is not None and math.isclose(a, b, rel_tol=REPRODUCED_REL, abs_tol=0.0)


def replay(study: Study, certificate: Certificate, document: Falsification, *,
           options: SimulationOptions | None = None) -> list[ReplayedClaim]:
    """Run every witness of ``document`` again on ``study`` and measure its claim against
    ``certificate`` (which must have a bound for each of the document's cases)."""
    options = options or SimulationOptions()
    cases = {c.key: c for c in study.cases}
    out = []
    for cf in document.cases:
        case = cases.get(cf.key)
        if case is None:
            raise SpecError(f"has the case {cf.label}, which the spec does not", path="--replay",
                            expected="a falsification of this spec (the same thresholds; or pass them with --delta)")
        bound = certificate.bound(case)
        space = SearchSpace.of(study, case=case)
        names = [ch.name for ch in space.channels]
        for res in cf.claims:
            w = res.witness
            if w is None:
                continue
            unknown = [c for c, _ in w.signals if c not in names]
            if unknown:
                raise SpecError(f"drives {', '.join(unknown)}, not a bounded channel of the spec", path="--replay")
            texts = tuple(dict(w.signals).get(n) for n in names)
            ev = Evaluator(case, bound, space, horizon=w.horizon, window=w.window, options=options, workers=1,
                           t_after=document.t_after)
            cand = Candidate(x_p0=w.x_p0, signals=texts, x_g0=w.x_g0, x_f0=w.x_f0, x_c0=w.x_c0, xi0=w.xi0)
            _check_witness_state(space, cand, f"--replay: {cf.label}: {res.claim}")
            tr = ev.simulate(cand, w.horizon, w.window)
            m: Measure = ev.measure(cand, tr)
            if res.claim == "ultimate_bound":
                now = ultimate_result(bound, float(tr.window_max_norm), m.x0_norm, w.window, options, w)
            else:
                value, cert = {"envelope": (m.env_attained, m.env_certified),
                               "dwell_time": (m.dwell_attained, m.dwell_certified)}[res.claim]
                details = (_envelope_details(bound, m) if res.claim == "envelope" else
                           DwellDetails(neuron=tuple(m.dwell_neuron or ()), x0_norm=m.x0_norm))
                now = ClaimResult(res.claim, attained=value, certified=cert, witness=w, details=details,
                                  allowance=accuracy(options, cert) if res.claim == "envelope" else 0.0)
            out.append(ReplayedClaim(case=cf.label, claim=res.claim, stored=res.attained, replayed=now.attained,
                                     certified=now.reference, result=now))
    return out


def _check_witness_state(space: SearchSpace, cand: Candidate, where: str) -> None:
    """A witness's initial state has the spec's block sizes (a document of another spec
    is refused before anything runs)."""
    n_p, n_g, n_f, n_c = space.sizes
    for name, value, size in (("x_p0", cand.x_p0, n_p), ("x_g0", cand.x_g0, n_g), ("x_f0", cand.x_f0, n_f),
                              ("x_c0", cand.x_c0, n_c)):
        if value is not None and np.shape(value) != (size,):
            raise SpecError(f"has {name} of shape {np.shape(value)}", path=where, expected=f"{size} numbers")
    if cand.xi0 is not None and (space.thresholds is None or np.shape(cand.xi0) != space.thresholds.shape):
        raise SpecError(f"has xi0 of shape {np.shape(cand.xi0)}", path=where,
                        expected="no potentials for the baseline" if space.thresholds is None else
                        f"{space.thresholds.shape[0]} x 2 potentials")


def attach(certificate: Certificate, document: Falsification, source: str) -> Certificate:
    """``certificate`` with each case's :class:`~spikecert.certify.result.Attained` from
    ``document`` (matched by case; cases the document lacks keep none).

    Raises
    ------
    SpecError
        When the document is of another spec (sha256), or a claim's certified value
        differs from the certificate's (it falsified another certificate).
    """
    from ..certify.result import Attained

    if document.spec_sha256 and certificate.spec_sha256 and document.spec_sha256 != certificate.spec_sha256:
        raise SpecError(f"was written for another spec (sha256 {document.spec_sha256[:12]}, the certificate's "
                        f"{certificate.spec_sha256[:12]})", path=source, expected="a falsification of this spec")
    entries = []
    for b in certificate.bounds:
        cf = document.case(b.key)
        if cf is None:
            entries.append(b)
            continue
        ult, env, dwell = (cf.claim(n) for n in ("ultimate_bound", "envelope", "dwell_time"))
        if ult is not None and ult.certified is not None and b.ultimate_bound_xp is not None and \
                not math.isclose(ult.certified, b.ultimate_bound_xp, rel_tol=REPRODUCED_REL):
            raise SpecError(f"falsified another certificate: {b.label} has ultimate bound {ult.certified:.9g} there, "
                            f"{b.ultimate_bound_xp:.9g} here", path=source,
                            expected="a falsification made by this version of spikecert, with the same tolerances")
        ratio = None if env is None or env.attained is None or not env.certified else env.attained / env.certified
        entries.append(replace(b, attained=Attained(
            ultimate_bound=None if ult is None else ult.attained, envelope_ratio=ratio,
            dwell_time=None if dwell is None else dwell.attained,
            dwell_certified=None if dwell is None else dwell.certified, source=source,
            ultimate_allowance=0.0 if ult is None else ult.allowance,
            ultimate_settled=True if ult is None else ult.settled,
            ultimate_window_envelope=None if ult is None else ult.window_envelope)))
    return replace(certificate, bounds=tuple(entries))
