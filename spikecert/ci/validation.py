"""Short simulations that test a certificate's envelopes (``spikecert check --validate``).

For every threshold whose certificate has an envelope |x_p(t)| <= min_k c_k exp(-sigma_k t)|X0| + b_k
(THEORY section 4), a few initial conditions of the spec's ``[simulation]`` table are
simulated over a short horizon by :func:`spikecert.simulate.simulate_batch`, which
evaluates the envelope margin along every trajectory (step ends, spikes and a dense
grid).  Any trajectory leaving the envelope fails the validation: the certificate would
then be wrong, so this is a guard on spikecert itself as much as on the design.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from ..errors import SimulationError

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np

    from ..certify import Certificate
    from ..model import Study
    from ..simulate.study import RunSummary

__all__ = ["DEFAULT_VALIDATE_HORIZON", "DEFAULT_VALIDATE_INITIAL", "ThresholdValidation", "Validation",
           "validate"]

#: Default simulated horizon (s) of ``--validate``; the spec's own horizon if shorter.
DEFAULT_VALIDATE_HORIZON = 2.0
#: Default number of initial conditions per threshold.
DEFAULT_VALIDATE_INITIAL = 3

VStatus = Literal["pass", "fail", "skip"]


@dataclass(frozen=True)
class ThresholdValidation:
    """The envelope of one threshold tested by simulation.

    Attributes
    ----------
    delta
        The case label (:func:`spikecert.cases.case_label`).
    status
        ``pass``, ``fail`` (a violation, or the simulator stopped) or ``skip`` (no
        finite envelope to test).
    n_initial
        Trajectories simulated.
    violations
        Trajectories leaving the envelope.
    worst_margin
        Smallest envelope bound minus |x_p(t)| seen (negative = violation).
    detail
        What was found, in words.
    """

    delta: str
    status: VStatus
    n_initial: int
    violations: int
    worst_margin: float | None
    detail: str

    def to_dict(self) -> dict:
        return {"delta": self.delta, "status": self.status, "n_initial": self.n_initial,
                "violations": self.violations, "worst_margin": self.worst_margin, "detail": self.detail}


@dataclass(frozen=True)
class Validation:
    """All thresholds of one spec; ``status`` is ``fail`` when any threshold failed."""

    status: VStatus
    horizon: float
    entries: tuple[ThresholdValidation, ...]
    wall_time_s: float

    @property
    def detail(self) -> str:
        return "; ".join(f"{e.delta}: {e.detail}" for e in self.entries) or "nothing to validate"

    def to_dict(self) -> dict:
        return {"status": self.status, "horizon": self.horizon, "wall_time_s": self.wall_time_s,
                "entries": [e.to_dict() for e in self.entries]}


def _pick_initial(study: Study, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Up to ``n`` initial plant states spread over the spec's grid (largest |x_p0| kept)."""
    import numpy as np

    n_p = study.loops[0].plant.n_p
    sim = study.simulation
    if sim is None or sim.initial_conditions is None or len(sim.initial_conditions) == 0:
        return np.zeros((1, n_p)), np.asarray(0.0), np.asarray(0.0)
    ics = np.asarray(sim.initial_conditions, dtype=float)
    order = np.argsort(np.linalg.norm(ics, axis=1), kind="stable")
    if len(order) > n:
        order = order[np.unique(np.round(np.linspace(0, len(order) - 1, n)).astype(int))]
    return ics[order], np.asarray(sim.x_f0, float), np.asarray(sim.x_c0, float)


def _entry(run: RunSummary, horizon: float) -> ThresholdValidation:
    """One case's verdict from its run: the envelope, the dwell time and the Zeno guard,
    exactly as ``simulate`` judges them (:attr:`RunSummary.status`)."""
    n = run.batch.n_initial_conditions
    worst = run.batch.worst_margin
    problems = []
    if run.violations:
        problems.append(f"{len(run.violations)} of {n} trajectories leave the envelope (worst margin {worst:.4g})")
    for v in run.dwell_violations:
        problems.append(f"neuron {tuple(v['neuron'])} fires {v['measured']:.4g} s apart, below the certified "
                        f"dwell time {v['bound']:.4g} s")
    for k, message in run.batch.stops:
        problems.append(f"trajectory {k} stopped: {message}")
    if problems:
        return ThresholdValidation(run.label, "fail", n, len(run.violations), worst,
                                   "; ".join(problems) + f" within {horizon:g} s")
    if run.status == "unvalidated":
        return ThresholdValidation(run.label, "skip", n, 0, worst, run.reason or "not validated")
    return ThresholdValidation(run.label, "pass", n, 0, worst,
                               f"{n} trajectories inside the envelope over {horizon:g} s (worst margin {worst:.4g})"
                               + ("" if run.case.continuous else ", inter-spike times above the certified dwell time"))


def validate(study: Study, cert: Certificate, *, n_initial: int = DEFAULT_VALIDATE_INITIAL,
             horizon: float = DEFAULT_VALIDATE_HORIZON, max_work: float | None = None) -> Validation:
    """Simulate a few initial conditions per threshold and test the certified envelopes.

    Parameters
    ----------
    study
        The loaded spec (loops per threshold, ``[simulation]`` settings).
    cert
        Its certificate (from :func:`spikecert.certify.certify` on the same study).
    n_initial
        Initial conditions per threshold (spread over the spec's list, sorted by |x_p0|).
    horizon
        Simulated time; the spec's horizon when that is shorter.
    max_work
        The work limit (``SimulationOptions.max_work``; None: its default): a validation
        estimated above it, from the certified spike rates, is refused before it starts.

    Returns
    -------
    Validation

    Raises
    ------
    SpecError
        For a validation whose estimated work exceeds ``max_work``.

    Notes
    -----
    A :class:`~spikecert.errors.SimulationError` (Zeno guard, non-finite state) fails the
    threshold it occurred at, with the simulator's message.
    """
    from ..cases import MissingBoundError
    from ..model import metric_window
    from ..simulate import SimulationOptions
    from ..simulate.cases import WorkEstimate, check_work, short_number
    from ..simulate.study import case_work, run_case

    t0 = time.perf_counter()
    options = SimulationOptions() if max_work is None else SimulationOptions(max_work=max_work)
    if study.simulation is not None:
        horizon = min(horizon, float(study.simulation.horizon))
    ics, x_f0, x_c0 = _pick_initial(study, max(1, int(n_initial)))
    entries: list[ThresholdValidation | None] = []  # in the order of the cases; None: to simulate
    runs = []
    for case in study.cases:
        try:
            bound = cert.bound(case)
        except MissingBoundError:
            entries.append(ThresholdValidation(case.label, "skip", 0, 0, None, "not in the certificate"))
            continue
        if bound.envelope is None:
            entries.append(ThresholdValidation(case.label, "skip", 0, 0, None, "no finite envelope certified"))
            continue
        runs.append((len(entries), case, bound))
        entries.append(None)
    work = sum((case_work(case, bound, horizon=horizon, trajectories=len(ics), options=options)
                for _, case, bound in runs), WorkEstimate())
    check_work(work, options.max_work, f"--validate: horizon {short_number(horizon, 6)} s x {work.trajectories} "
               f"trajectories: {len(ics)} initial conditions x {len(runs)} cases",
               shorten="--validate-horizon, --validate-initial")
    for k, case, bound in runs:
        try:
            run, _, _ = run_case(case, bound, ics, x_f0, x_c0, horizon, metric_window(study.simulation, horizon),
                                 options=options, n_record=2)
        except SimulationError as exc:
            entries[k] = ThresholdValidation(case.label, "fail", len(ics), 0, None, f"simulation stopped: {exc}")
            continue
        entries[k] = _entry(run, horizon)
    done = [e for e in entries if e is not None]
    statuses = {e.status for e in done}
    # A case that could not be simulated against an envelope leaves the spec unvalidated:
    # "pass" only when every case was checked against its envelope.
    overall: VStatus = "fail" if "fail" in statuses else ("skip" if "skip" in statuses or not done else "pass")
    return Validation(status=overall, horizon=float(horizon), entries=tuple(done),
                      wall_time_s=time.perf_counter() - t0)
