"""Run a whole study: every threshold and the continuous baseline, validated against
the certificate (THEORY sections 4 and 6).

For every trajectory the certified envelope |x_p(t)| <= min_k c_k exp(-sigma_k t)|X0| + b_k is
checked at every recorded instant (the simulator does it in the kernel); a
violation is reported with the initial condition, the time and the amount.  The
measured inter-spike times are checked against the dwell-time bound valid from
t = 0 (THEORY 3.9).  The
conservatism of the ultimate bound is reported as predicted / measured window max.

Each case, and the study, has a validation status: ``sound`` (an envelope, and for a
spiking case a dwell time, were certified and nothing beat them), ``unvalidated`` (the
certificate has nothing to check this case against; the reason is kept) or ``unsound``.
A case the certificate has no bound entry for is an error (:class:`MissingBoundError`).
Per initial condition only summaries are kept (:class:`BatchResult` arrays); full
trajectories are the figure runs (with ``record_arcs``, the whole state and every jump
recorded: a hybrid arc, :func:`~spikecert.simulate.arc.hybrid_arc`).
"""

from __future__ import annotations

import math
import os
import shlex
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from .. import __version__
from ..cases import Case, MissingBoundError
from ..certify import BoundEntry, Certificate
from ..certify.result import jsonable
from ..errors import SpecError
from ..model import ClosedLoop, SimulationSettings, Study, window_for
from .cases import WorkEstimate, certified_dwell_time, check_work, estimate_work, guard_rate, short_number
from .results import BatchResult, Trajectory
from .simulator import SimulationOptions, largest_step, simulate_batch, simulate_one

__all__ = ["RunSummary", "StudyRun", "run_case", "run_study", "simulate", "check_certificate_covers",
           "case_work", "check_study_work", "MAX_RASTER_SPIKES", "LOOSE_CONSERVATISM", "MissingBoundError",
           "ValidationStatus"]

#: The simulation JSON document: its name and version (bumped on any incompatible change).
SIMULATION_FORMAT = "spikecert.simulation"
SIMULATION_VERSION = 2

MAX_RASTER_SPIKES = 2000  # spikes per neuron kept in the JSON/report of a figure run
#: A conservatism (predicted ultimate bound / mean window max) above this gets a note in
#: the tables, as one below 1 does: the runs reached a small part of the certified worst case.
LOOSE_CONSERVATISM = 1e3


ValidationStatus = Literal["sound", "unvalidated", "unsound"]


@dataclass(frozen=True)
class RunSummary:
    """One case (a threshold, or the continuous baseline) over all initial conditions.

    ``status`` is ``sound`` only when the case had a certified envelope (and, when it
    spikes, a certified dwell time) and no trajectory beat either; ``unvalidated`` when
    there was nothing to validate against (``reason`` says why); ``unsound`` when a
    certified bound was beaten.
    """

    case: Case
    batch: BatchResult
    bound: BoundEntry | None
    conservatism: float | None  # predicted ultimate bound / mean measured window max

    @property
    def label(self) -> str:
        return self.case.label

    @property
    def delta(self) -> float | list | None:
        """The threshold in the user's form (None for the baseline)."""
        return None if self.case.threshold is None else self.case.threshold.to_json()

    @property
    def min_interspike_measured(self) -> np.ndarray | None:
        """Smallest gap between consecutive spikes of each neuron over all trajectories
        (n_y x 2; inf where a neuron fired fewer than twice); None for the baseline."""
        if self.batch.continuous or self.batch.n_initial_conditions == 0:
            return None
        return self.batch.min_interspike_measured

    @property
    def dwell_bound(self) -> np.ndarray | None:
        """The certified inter-spike time valid from t = 0 (n_y x 2), None if none."""
        return None if self.batch.continuous else certified_dwell_time(self.bound)

    @property
    def dwell_violations(self) -> list[dict]:
        """Neurons whose measured inter-spike time is below the certified bound valid from
        t = 0 (THEORY 3.9; a violation is a bug, like an envelope violation).  A trajectory
        stopped by the Zeno guard (sized above the certified rate) is always one."""
        bound = self.dwell_bound
        measured = self.min_interspike_measured
        if bound is None or measured is None:
            return []
        bound = np.broadcast_to(bound, measured.shape)
        return [dict(neuron=[i + 1, l + 1], measured=float(measured[i, l]), bound=float(bound[i, l]))
                for i in range(bound.shape[0]) for l in range(2) if measured[i, l] < bound[i, l]]

    @property
    def violations(self) -> list[dict]:
        """Every trajectory that left the envelope: which, where, by how much."""
        b = self.batch
        if b.envelope_margins is None or b.envelope_t_worst is None:
            return []
        t_worst, margins = b.envelope_t_worst, b.envelope_margins
        return [dict(initial_condition=int(k), x_p0=b.x_p0[k].tolist(), t=float(t_worst[k]), excess=-float(margins[k]))
                for k in np.flatnonzero(b.envelope_violated)]

    @property
    def status(self) -> ValidationStatus:
        if self.violations or self.dwell_violations or self.batch.stops:
            return "unsound"
        return "unvalidated" if self.reason else "sound"

    @property
    def reason(self) -> str | None:
        """Why the case is not validated (None when it is): no envelope, no dwell time."""
        reason = None if self.bound is None else self.bound.details.reason
        if self.bound is None or self.bound.envelope is None:
            why = reason or "the certificate has no envelope for this case"
            return f"no certified envelope ({why})"
        if not self.batch.continuous and self.dwell_bound is None:
            why = reason or "the certificate has no dwell time valid from t = 0"
            return f"no certified dwell time ({why})"
        return None

    def to_dict(self) -> dict:
        b = self.batch
        return jsonable(dict(
            delta=self.delta,
            case=self.label,
            thresholds=None if self.case.threshold is None else self.case.threshold.array,
            **({} if self.case.threshold is None else self.case.threshold.links_json()),
            status=self.status,
            reason=self.reason,
            n_initial_conditions=b.n_initial_conditions,
            mean_spike_rate=None if b.continuous else b.mean_spike_rate,
            mean_window_max_norm=b.mean_window_max_norm,
            worst_window_max_norm=b.worst_window_max_norm,
            predicted_ultimate_bound=None if self.bound is None else self.bound.ultimate_bound_xp,
            envelope=None if self.bound is None or self.bound.envelope is None else self.bound.envelope.to_dict(),
            envelope_violations=b.envelope_violations if b.envelope is not None else None,
            worst_margin=b.worst_margin,
            conservatism=self.conservatism,
            wall_time_s=b.wall_time_s,
            window_max_norms=b.window_max_norms,
            spike_rates=b.spike_rates,
            violations=self.violations,
            stopped_by_zeno_guard=[dict(initial_condition=k, message=m) for k, m in b.stops],
            zeno_guard_rate=b.options.get("max_spike_rate"),
            min_interspike_measured=self.min_interspike_measured,
            min_interspike_bound_from_t0=None if self.bound is None else self.bound.dwell_time_from_t0,
            dwell_violations=self.dwell_violations,
        ))


@dataclass(frozen=True)
class StudyRun:
    """Simulation of a study and its validation against the certificate.

    ``status``: ``sound`` when every case is sound, ``unsound`` when any certified
    bound was beaten (a case, or the figure run), else ``unvalidated``.
    """

    name: str
    certificate: Certificate
    runs: tuple[RunSummary, ...]
    figure: tuple[tuple[Case, Trajectory], ...]
    wall_time_s: float
    command: str
    horizon: float
    window: tuple[float, float]
    options: dict
    study: Study | None = field(default=None, repr=False, compare=False)
    initial_conditions: np.ndarray | None = field(default=None, repr=False, compare=False)  # x_p(0) of the runs

    @property
    def figure_violations(self) -> list[str]:
        """Cases whose figure trajectory left its envelope or was stopped by the guard."""
        return [case.label for case, tr in self.figure
                if (tr.envelope is not None and tr.envelope.violated) or tr.stopped]

    @property
    def status(self) -> ValidationStatus:
        statuses = {r.status for r in self.runs}
        if "unsound" in statuses or self.figure_violations:
            return "unsound"
        return "unvalidated" if "unvalidated" in statuses or not self.runs else "sound"

    @property
    def sound(self) -> bool:
        """True only when ``status`` is ``sound``."""
        return self.status == "sound"

    def to_frame(self, table: str = "cases") -> Any:
        """A pandas DataFrame: ``cases`` (one row per case, measured beside certified) or
        ``initial_conditions`` (one row per case and initial condition), real floats
        (:mod:`spikecert.frames`; needs ``spikecert[data]``)."""
        from ..frames import run_frame

        return run_frame(self, table)

    def to_xarray(self) -> Any:
        """The per-(case, initial condition) results as an xarray Dataset
        (:func:`spikecert.frames.run_xarray`; needs ``spikecert[data]``)."""
        from ..frames import run_xarray

        return run_xarray(self)

    def _repr_html_(self) -> str:
        """The notebook display: status, per-case table, |x_p(t)| against the envelope
        (:mod:`spikecert.reports.notebook`)."""
        from ..reports.notebook import run_html

        return run_html(self)

    @property
    def unvalidated(self) -> list[dict]:
        return [dict(case=r.label, reason=r.reason) for r in self.runs if r.status == "unvalidated"]

    def to_dict(self) -> dict:
        """The simulation JSON document (``spikecert simulate --json``; format
        ``spikecert.simulation``, docs/schema/simulation.schema.json)."""
        margins = [r.batch.worst_margin for r in self.runs if r.batch.worst_margin is not None]
        figures = []
        for case, tr in self.figure:
            spikes = [[np.asarray(st[l])[:MAX_RASTER_SPIKES].tolist() for l in range(2)] for st in tr.spike_times]
            figures.append(dict(delta=None if case.threshold is None else case.threshold.to_json(),
                                case=case.label, thresholds=None if case.threshold is None else case.threshold.array,
                                **({} if case.threshold is None else case.threshold.links_json()),
                                x_p0=tr.x_p0, times=tr.times,
                                x_p_norm=tr.x_p_norm, spike_times=spikes, spike_counts=tr.spike_counts,
                                spikes_truncated_at=MAX_RASTER_SPIKES, stopped=tr.stopped,
                                envelope=None if tr.envelope is None else dict(
                                    c=tr.envelope.envelope.c, sigma=tr.envelope.envelope.sigma,
                                    b=tr.envelope.envelope.b, x0_norm=tr.envelope.x0_norm,
                                    min_margin=tr.envelope.min_margin)))
        return jsonable(dict(
            format=SIMULATION_FORMAT, version=SIMULATION_VERSION, spikecert=__version__,
            name=self.name, spec_sha256=self.certificate.spec_sha256, spec_path=self.certificate.spec_path,
            horizon=self.horizon, window=self.window, command=self.command,
            wall_time_s=self.wall_time_s, options=self.options,
            runs=[r.to_dict() for r in self.runs],
            validation=dict(status=self.status, sound=self.sound, unvalidated=self.unvalidated,
                            worst_margin=min(margins) if margins else None,
                            envelope_violations=sum(r.batch.envelope_violations for r in self.runs),
                            trajectories=sum(r.batch.n_initial_conditions for r in self.runs)),
            figure=figures,
        ))


def case_work(case: Case, bound: BoundEntry | None, *, horizon: float, trajectories: int,
              options: SimulationOptions) -> WorkEstimate:
    """The work of ``trajectories`` runs of ``case`` over ``horizon`` at the certified spike
    rates of ``bound`` (None: the steps alone), at the largest step of its loop
    (:func:`~spikecert.simulate.cases.estimate_work`)."""
    return estimate_work(bound, horizon=horizon, max_step=largest_step(case.loop, case.continuous, options),
                         trajectories=trajectories)


def run_case(case: Case, bound: BoundEntry, ics: np.ndarray, x_f0: np.ndarray, x_c0: np.ndarray, horizon: float,
             window: tuple[float, float], *, options: SimulationOptions, workers: int | None = None,
             progress: Callable[[int], None] | None = None, n_record: int = 2000,
             ) -> tuple[RunSummary, SimulationOptions, str]:
    """Simulate one case from ``ics`` against its certified bound; the one runner of
    ``simulate`` and ``check --validate``.

    The Zeno guard never trips below a rate the certificate allows; beyond it, a
    certified case records the stop (a dwell violation) instead of aborting.  A run whose
    work, estimated from the certified spike rates, exceeds ``options.max_work`` is
    refused before it starts (:func:`~spikecert.simulate.cases.check_work`).

    Returns
    -------
    (RunSummary, options used, on_zeno policy)
        The options and policy, for a figure run of the same case.
    """
    check_work(case_work(case, bound, horizon=horizon, trajectories=len(ics), options=options),
               options.max_work, f"{case.label}: horizon {short_number(horizon, 6)} s x {len(ics)} trajectories")
    dwell = None if case.continuous else certified_dwell_time(bound)
    opts = replace(options, max_spike_rate=guard_rate(options.max_spike_rate, bound)) if dwell is not None \
        else options
    on_zeno = "raise" if dwell is None else "record"
    batch = simulate_batch(case.loop, ics, x_f0, x_c0, horizon, window, continuous=case.continuous,
                           envelope=bound.envelope, workers=workers, options=opts, keep=None, on_zeno=on_zeno,
                           case=case.label, n_record=n_record,
                           progress=(lambda done, total: progress(1)) if progress else None)
    ult = bound.ultimate_bound_xp
    mean = batch.mean_window_max_norm
    cons = ult / mean if ult is not None and math.isfinite(mean) and mean > 0 else None
    return RunSummary(case=case, batch=batch, bound=bound, conservatism=cons), opts, on_zeno


def run_study(
    study: Study,
    certificate: Certificate,
    *,
    deltas: list[float] | None = None,
    continuous: bool = True,
    workers: int | None = None,
    progress: Callable[[int], None] | None = None,
    horizon: float | None = None,
    max_ics: int | None = None,
    options: SimulationOptions | None = None,
    record_arcs: bool = False,
) -> StudyRun:
    """Simulate every threshold (and the baseline) from the spec's initial conditions.

    Parameters
    ----------
    study, certificate
        The loaded spec and its certificate (bounds are looked up per threshold).
    deltas
        Thresholds to run (all neurons equal); default: the spec's.
    continuous
        Also run the continuous baseline.
    workers
        Threads (default: all cores).
    progress
        Called with 1 after each finished trajectory.
    horizon, max_ics
        Shorten or lengthen the run: horizon override (a window at the end of the run
        moves with it, one inside it stays while it fits: :func:`spikecert.model.window_for`)
        and the first ``max_ics`` initial
        conditions (evenly subsampled).
    record_arcs
        Record the figure runs as hybrid arcs: the whole state X, and the state before
        and after every jump (for :func:`~spikecert.simulate.arc.hybrid_arc` and
        :func:`spikecert.export.simulation_to_mat`).  Off by default: the jump records
        grow with the number of spikes (about 25 numbers a jump).

    Raises
    ------
    SpecError
        When the spec has no [simulation] table, or the results would not fit the memory
        limit, or the work estimated from the certified spike rates exceeds
        ``options.max_work`` (both checked before starting).
    MissingBoundError
        When a case (a threshold or the baseline) has no bound entry in the certificate.
    SimulationError
        When a trajectory stops (non-finite state; the Zeno guard in a case without a
        certified dwell time).
    """
    t0 = time.perf_counter()
    options = options or SimulationOptions()
    plan = _plan(study, certificate, deltas=deltas, continuous=continuous, horizon=horizon, max_ics=max_ics)
    _check_plan_work(plan, options)
    sim, T, window, ics = plan.simulation, plan.horizon, plan.window, plan.initial_conditions
    cases, bounds = plan.cases, plan.bounds
    x_fig = sim.figure_initial_condition if sim.figure_initial_condition is not None else ics[0]
    runs, figure = [], []
    for case, bound in zip(cases, bounds):
        run, opts, on_zeno = run_case(case, bound, ics, sim.x_f0, sim.x_c0, T, window, options=options,
                                      workers=workers, progress=progress)
        runs.append(run)
        figure.append((case, simulate_one(case.loop, x_fig, sim.x_f0, sim.x_c0, T, window,
                                          continuous=case.continuous, envelope=bound.envelope, options=opts,
                                          n_record=4001, record_events=record_arcs, record_state=record_arcs,
                                          on_zeno=on_zeno, case=case.label)))
    return StudyRun(name=study.name, certificate=certificate, runs=tuple(runs), figure=tuple(figure),
                    wall_time_s=time.perf_counter() - t0, command=" ".join(shlex.quote(a) for a in sys.argv),
                    horizon=T, window=window, options=asdict(options), study=study, initial_conditions=ics)


@dataclass(frozen=True)
class _Plan:
    """What :func:`run_study` will run: the horizon and window, the initial conditions,
    the cases and their bounds."""

    simulation: SimulationSettings
    horizon: float
    window: tuple[float, float]
    initial_conditions: np.ndarray
    cases: list[Case]
    bounds: list[BoundEntry]


def _plan(study: Study, certificate: Certificate, *, deltas: list[float] | None, continuous: bool,
          horizon: float | None, max_ics: int | None) -> _Plan:
    sim = study.simulation
    if sim is None:
        raise SpecError("is missing", path="simulation", file=study.source,
                        expected="a [simulation] table (horizon, window, grid) to simulate")
    T = sim.horizon if horizon is None else float(horizon)
    ics = sim.initial_conditions
    if max_ics is not None and len(ics) > max_ics:
        ics = ics[np.linspace(0, len(ics) - 1, max_ics).round().astype(int)]
    cases = [c for c in study.with_thresholds(deltas).cases if continuous or not c.continuous]
    # Every case's bound first: a case the certificate has no bound for is an error, before
    # any simulation (never "sound" without an envelope).
    bounds = [certificate.bound(case) for case in cases]
    return _Plan(simulation=sim, horizon=T, window=window_for(sim.window, sim.horizon, T), initial_conditions=ics,
                 cases=cases, bounds=bounds)


def _check_plan_work(plan: _Plan, options: SimulationOptions) -> WorkEstimate:
    """The whole run's work (each case's initial conditions and its figure run), refused
    above ``options.max_work`` (:func:`~spikecert.simulate.cases.check_work`)."""
    T, n_ics = plan.horizon, len(plan.initial_conditions)
    work = sum((case_work(case, bound, horizon=T, trajectories=n_ics + 1, options=options)
                for case, bound in zip(plan.cases, plan.bounds)), WorkEstimate())
    check_work(work, options.max_work, f"horizon {short_number(T, 6)} s x {work.trajectories} trajectories: "
               f"{n_ics} initial conditions and a figure run, x {len(plan.cases)} cases")
    return work


def check_study_work(study: Study, certificate: Certificate, *, deltas: list[float] | None = None,
                     continuous: bool = True, horizon: float | None = None, max_ics: int | None = None,
                     options: SimulationOptions | None = None) -> WorkEstimate:
    """The work :func:`run_study` with these arguments will do, estimated from the
    certified spike rates (:func:`~spikecert.simulate.cases.estimate_work`); what
    :func:`run_study` checks first, for a caller that wants to refuse the run before
    other work (the CLI: before it compiles the kernels).

    Raises
    ------
    SpecError
        As :func:`run_study` before it simulates: no [simulation] table, a case without a
        bound, a work estimate above ``options.max_work``.
    """
    plan = _plan(study, certificate, deltas=deltas, continuous=continuous, horizon=horizon, max_ics=max_ics)
    return _check_plan_work(plan, options or SimulationOptions())


def simulate(
    source: Study | ClosedLoop | str | os.PathLike,
    certificate: Certificate | None = None,
    *,
    deltas: list | None = None,
    initial_conditions: ArrayLike | None = None,
    horizon: float | None = None,
    window: tuple[float, float] | None = None,
    x_f0: ArrayLike | None = None,
    x_c0: ArrayLike | None = None,
    continuous: bool = True,
    workers: int | None = None,
    max_ics: int | None = None,
    progress: Callable[[int], None] | None = None,
    options: SimulationOptions | None = None,
) -> StudyRun:
    """Simulate a spec file, a loaded spec or a loop built in Python, and validate every
    trajectory against its certificate (``spikecert.simulate(...)``, the CLI's ``simulate``).

    Parameters
    ----------
    source
        A spec file's path, a :class:`~spikecert.model.Study` or a
        :class:`~spikecert.model.ClosedLoop` (e.g. :meth:`ClosedLoop.from_control`).
    certificate
        Its certificate (:func:`spikecert.certify`); certified here when not given.  A
        certificate of another spec is refused (its sha256 differs), one without a bound
        for a simulated case raises :class:`MissingBoundError`.
    deltas
        Thresholds to run instead of the source's (a number for every neuron, or the
        stacked n x 2 per neuron), as in ``certify``.
    initial_conditions
        x_p(0), one row per initial condition (n_ic x n_p, or one vector).  Default: the
        spec's ``[simulation]`` ones; for a loop built in Python, x_p(0) = 0 (as in a spec
        without a grid).
    horizon, window
        Default: the spec's, else 10 s and its last tenth.  With another horizon than the
        spec's, a window at the end of the run moves with it
        (:func:`spikecert.model.window_for`).
    x_f0, x_c0
        Initial decoder and controller states (a number or a vector); default: the
        spec's, else 0.
    continuous, workers, max_ics, progress, options
        As for :func:`run_study`.

    Returns
    -------
    StudyRun
        ``status`` / ``sound``, one :class:`RunSummary` per case, the figure runs.

    Raises
    ------
    SpecError
        For a source of another type, initial conditions of the wrong shape, a
        certificate of another spec.
    """
    from ..certify.core import as_study, certify

    study = as_study(source).with_thresholds(deltas).with_simulation(
        initial_conditions=initial_conditions, horizon=horizon, window=window, x_f0=x_f0, x_c0=x_c0)
    if certificate is None:
        certificate = certify(study)
    else:
        check_certificate_covers(certificate, study)
    return run_study(study, certificate, continuous=continuous, workers=workers, progress=progress,
                     max_ics=max_ics, options=options)


def check_certificate_covers(certificate: Certificate, study: Study) -> None:
    """A certificate given to :func:`simulate` must be of this spec or loop, and made for
    initial conditions at least as far from the target as these: its dwell time from
    t = 0 (and, for a nonlinear loop, its region invariance) holds only up to there."""
    if certificate.spec_sha256 and study.sha256 and certificate.spec_sha256 != study.sha256:
        what = study.source or "this loop"
        raise SpecError("was made from another spec or loop (sha256 differs)", path="certificate",
                        found=certificate.spec_sha256[:16], expected=f"the certificate of {what}")
    reach = study.initial_deviation_max()
    covered = certificate.info.get("initial_deviation_max")
    if reach is not None and (covered is None or reach > float(covered)):
        made = "no initial conditions" if covered is None else f"initial deviations up to |X(0)| = {float(covered):.6g}"
        raise SpecError(f"was made for {made}; these initial conditions reach |X(0)| = {reach:.6g}", path="certificate",
                        expected="a certificate made for these initial conditions: spikecert.certify(loop, "
                                 "initial_conditions=...) with the same ones, or certificate=None to certify here")
