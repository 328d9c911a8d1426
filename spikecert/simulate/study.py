"""Run a whole study: every threshold and the continuous baseline, validated against
the certificate (THEORY sections 4 and 6).

For every trajectory the certified envelope |x_p(t)| <= c exp(-sigma t)|X0| + b is
checked at every recorded instant (the simulator does it in the kernel); a
violation is reported with the initial condition, the time and the amount.  The
measured inter-spike times are checked against the dwell-time bound valid from
t = 0 (THEORY 3.9).  The
conservatism of the ultimate bound is reported as predicted / measured window max.
"""

from __future__ import annotations

import shlex
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from ..certify import BoundEntry, Certificate
from ..certify.result import jsonable
from ..errors import SpecError
from ..model import Study
from .results import BatchResult, Envelope, Trajectory
from .simulator import SimulationOptions, simulate_batch, simulate_one

__all__ = ["RunSummary", "StudyRun", "run_study", "MAX_RASTER_SPIKES"]

MAX_RASTER_SPIKES = 2000  # spikes per neuron kept in the JSON/report of a figure run


@dataclass(frozen=True)
class RunSummary:
    """One threshold (``delta`` None = continuous baseline) over all initial conditions."""

    delta: float | None
    batch: BatchResult
    bound: BoundEntry | None
    conservatism: float | None  # predicted ultimate bound / mean measured window max

    @property
    def min_interspike_measured(self) -> np.ndarray | None:
        """Smallest gap between consecutive spikes of each neuron over all trajectories
        (n_y x 2; inf where a neuron fired fewer than twice); None for the baseline."""
        if self.batch.continuous or not self.batch.trajectories:
            return None
        n_y = len(self.batch.trajectories[0].spike_times)
        out = np.full((n_y, 2), np.inf)
        for tr in self.batch.trajectories:
            for i in range(n_y):
                for l in range(2):
                    st = np.asarray(tr.spike_times[i][l])
                    if st.size > 1:
                        out[i, l] = min(out[i, l], float(np.min(np.diff(st))))
        return out

    @property
    def dwell_violations(self) -> list[dict]:
        """Neurons whose measured inter-spike time is below the certified bound valid from
        t = 0 (THEORY 3.9; a violation is a bug, like an envelope violation)."""
        bound = None if self.bound is None else self.bound.details.get("min_interspike_time_from_t0")
        measured = self.min_interspike_measured
        if bound is None or measured is None:
            return []
        bound = np.asarray(bound, dtype=float)
        return [dict(neuron=[i + 1, l + 1], measured=float(measured[i, l]), bound=float(bound[i, l]))
                for i in range(bound.shape[0]) for l in range(2) if measured[i, l] < bound[i, l]]

    @property
    def violations(self) -> list[dict]:
        """Every trajectory that left the envelope: which, where, by how much."""
        out = []
        for k, tr in enumerate(self.batch.trajectories):
            if tr.envelope is not None and tr.envelope.violated:
                out.append(dict(initial_condition=k, x_p0=tr.x_p0.tolist(), t=tr.envelope.t_worst,
                                excess=-tr.envelope.min_margin))
        return out

    def to_dict(self) -> dict:
        b = self.batch
        return jsonable(dict(
            delta=self.delta,
            n_initial_conditions=len(b.trajectories),
            mean_spike_rate=None if b.continuous else b.mean_spike_rate,
            mean_window_max_norm=b.mean_window_max_norm,
            worst_window_max_norm=b.worst_window_max_norm,
            predicted_ultimate_bound=None if self.bound is None else self.bound.ultimate_bound_xp,
            envelope=None if self.bound is None else self.bound.envelope,
            envelope_violations=b.envelope_violations,
            worst_margin=b.worst_margin,
            conservatism=self.conservatism,
            wall_time_s=b.wall_time_s,
            window_max_norms=[t.window_max_norm for t in b.trajectories],
            spike_rates=[t.n_spikes / b.horizon for t in b.trajectories],
            violations=self.violations,
            min_interspike_measured=self.min_interspike_measured,
            min_interspike_bound_from_t0=None if self.bound is None else self.bound.details.get(
                "min_interspike_time_from_t0"),
            dwell_violations=self.dwell_violations,
        ))


@dataclass(frozen=True)
class StudyRun:
    """Simulation of a study and its validation against the certificate."""

    name: str
    certificate: Certificate
    runs: tuple[RunSummary, ...]
    figure: tuple[tuple[float | None, Trajectory], ...]
    sound: bool
    wall_time_s: float
    command: str
    horizon: float
    window: tuple[float, float]
    options: dict

    def to_dict(self) -> dict:
        margins = [r.batch.worst_margin for r in self.runs if r.batch.worst_margin is not None]
        figures = []
        for delta, tr in self.figure:
            spikes = [[np.asarray(st[l])[:MAX_RASTER_SPIKES].tolist() for l in range(2)] for st in tr.spike_times]
            figures.append(dict(delta=delta, x_p0=tr.x_p0, times=tr.times, x_p_norm=tr.x_p_norm,
                                spike_times=spikes, spike_counts=tr.spike_counts,
                                spikes_truncated_at=MAX_RASTER_SPIKES,
                                envelope=None if tr.envelope is None else dict(
                                    c=tr.envelope.envelope.c, sigma=tr.envelope.envelope.sigma,
                                    b=tr.envelope.envelope.b, x0_norm=tr.envelope.x0_norm,
                                    min_margin=tr.envelope.min_margin)))
        return jsonable(dict(
            name=self.name, spec_sha256=self.certificate.spec_sha256, spec_path=self.certificate.spec_path,
            horizon=self.horizon, window=self.window, command=self.command,
            wall_time_s=self.wall_time_s, options=self.options,
            runs=[r.to_dict() for r in self.runs],
            validation=dict(sound=self.sound, worst_margin=min(margins) if margins else None,
                            envelope_violations=sum(r.batch.envelope_violations for r in self.runs),
                            trajectories=sum(len(r.batch.trajectories) for r in self.runs)),
            figure=figures,
        ))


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
        Shorten the run (e.g. for CI): horizon override (the window is clipped to
        its last tenth when it no longer fits) and the first ``max_ics`` initial
        conditions (evenly subsampled).

    Raises
    ------
    SpecError
        When the spec has no [simulation] table.
    """
    t0 = time.perf_counter()
    sim = study.simulation
    if sim is None:
        raise SpecError("is missing", path="simulation", file=study.source,
                        expected="a [simulation] table (horizon, window, grid) to simulate")
    T = sim.horizon if horizon is None else float(horizon)
    window = sim.window if sim.window[1] <= T else (0.9 * T, T)
    ics = sim.initial_conditions
    if max_ics is not None and len(ics) > max_ics:
        ics = ics[np.linspace(0, len(ics) - 1, max_ics).round().astype(int)]
    if deltas is None:
        cases = list(zip(study.deltas, study.loops))
    else:
        cases = [(float(d), study.loops[0].with_threshold(d)) for d in deltas]
    if continuous:
        cases = [(None, study.loops[0])] + cases
    options = options or SimulationOptions()
    runs, figure = [], []
    for delta, loop in cases:
        try:
            bound = certificate.bound(delta)
        except KeyError:
            bound = None
        env = None
        if bound is not None and bound.envelope is not None:
            env = Envelope(c=bound.envelope["c"], sigma=bound.envelope["sigma"], b=bound.envelope["b"])
        batch = simulate_batch(loop, ics, sim.x_f0, sim.x_c0, T, window, continuous=delta is None, envelope=env,
                               workers=workers, options=options,
                               progress=(lambda done, total: progress(1)) if progress else None)
        ult = None if bound is None else bound.ultimate_bound_xp
        cons = ult / batch.mean_window_max_norm if ult is not None and batch.mean_window_max_norm > 0 else None
        runs.append(RunSummary(delta=delta, batch=batch, bound=bound, conservatism=cons))
        x_fig = sim.figure_initial_condition if sim.figure_initial_condition is not None else ics[0]
        figure.append((delta, simulate_one(loop, x_fig, sim.x_f0, sim.x_c0, T, window, continuous=delta is None,
                                           envelope=env, options=options, n_record=4001, record_events=False)))
    sound = all(r.batch.envelope_violations == 0 and not r.dwell_violations for r in runs) and all(
        tr.envelope is None or not tr.envelope.violated for _, tr in figure)
    return StudyRun(name=study.name, certificate=certificate, runs=tuple(runs), figure=tuple(figure), sound=sound,
                    wall_time_s=time.perf_counter() - t0, command=" ".join(shlex.quote(a) for a in sys.argv),
                    horizon=T, window=window, options=asdict(options))
