"""The simulator's side of ``spikecert design``: measured spike rates of a design, and
the signal mass that predicts them (the measured-rate objective).

A neuron (i, l) fires about once per Delta_il of integrated input of its sign: over a
horizon H it fires about int_0^H (+-y_i)^+ dt / Delta_il times.  The *signal mass*
m_il = mean over the initial conditions of (1/H) int_0^H (+-y_i(t))^+ dt of the
continuous baseline (no spikes, no noise: the loop the spiking one approaches as the
thresholds shrink) turns the measured rate into sum_il w_i m_il / Delta_il, a convex
function of log Delta that :func:`.allocation.allocate` minimises under the certified
target.  The mass is a prediction for choosing thresholds and structures only; every
measured figure ``design`` prints comes from :func:`measure`, the ordinary simulator
run against certify's bound entry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..cases import Case
from ..certify.result import BoundEntry
from ..errors import SpecError
from ..model import Signal, Study

__all__ = ["Measured", "signal_mass", "measure", "MASS_INITIAL_CONDITIONS", "MASS_RECORD"]

#: Initial conditions of the baseline runs behind the signal mass (evenly subsampled).
MASS_INITIAL_CONDITIONS = 8
#: Samples per baseline run for the trapezoid integral of the signal mass.
MASS_RECORD = 4001


@dataclass(frozen=True)
class Measured:
    """What the simulator measured for one design from the spec's initial conditions:
    the objective's weighted spike rate (spikes / horizon, mean and max over the initial
    conditions), the envelope check and the window max of |x_p|."""

    rate: float
    rate_max: float
    initial_conditions: int
    envelope_violations: int
    worst_margin: float | None
    window_max: float
    horizon: float

    def to_dict(self) -> dict:
        return dict(rate=self.rate, rate_max=self.rate_max, initial_conditions=self.initial_conditions,
                    envelope_violations=self.envelope_violations, worst_margin=self.worst_margin,
                    window_max=self.window_max, horizon=self.horizon)


def _subsample(ics: np.ndarray, max_ics: int | None) -> np.ndarray:
    if max_ics is not None and len(ics) > max_ics:
        return ics[np.linspace(0, len(ics) - 1, max_ics).round().astype(int)]
    return ics


def _simulation(study: Study):
    sim = study.simulation
    if sim is None:
        raise SpecError("is missing", path="simulation", file=study.source,
                        expected="a [simulation] table (horizon, grid) to simulate the design")
    return sim


def signal_mass(study: Study, *, max_ics: int | None = MASS_INITIAL_CONDITIONS) -> np.ndarray:
    """m_il of the module docstring for the spec's loop (2 n_y, row-major as the
    thresholds)."""
    from ..simulate.simulator import simulate_one

    sim = _simulation(study)
    loop = study.loops[0]
    quiet = replace(loop, noise=Signal.zero(loop.plant.n_y))
    low = loop.lower()
    total = np.zeros(2 * loop.plant.n_y)
    ics = _subsample(sim.initial_conditions, max_ics)
    for x0 in ics:
        tr = simulate_one(quiet, x0, sim.x_f0, sim.x_c0, sim.horizon, sim.window, continuous=True,
                          n_record=MASS_RECORD, record_events=False)
        y = low.y0[None, :] + tr.x_p @ low.C_p.T
        t = tr.times
        pos = np.trapezoid(np.maximum(y, 0.0), t, axis=0)
        neg = np.trapezoid(np.maximum(-y, 0.0), t, axis=0)
        total += np.stack([pos, neg], axis=1).reshape(-1) / sim.horizon
    return total / len(ics)


def measure(study: Study, thresholds: np.ndarray, entry: BoundEntry, weights: np.ndarray, *,
            workers: int | None = None, max_ics: int | None = None) -> Measured:
    """Simulate ``study``'s loop at ``thresholds`` from the spec's initial conditions
    against certify's bound ``entry`` for it (the runner of ``spikecert simulate``)."""
    from ..simulate.simulator import SimulationOptions
    from ..simulate.study import run_case

    sim = _simulation(study)
    ics = _subsample(sim.initial_conditions, max_ics)
    case = Case.spiking(study.loops[0].with_threshold(thresholds))
    run, _opts, _z = run_case(case, entry, ics, sim.x_f0, sim.x_c0, sim.horizon, sim.window,
                              options=SimulationOptions(), workers=workers)
    b = run.batch
    per_ic = b.spike_counts.reshape(b.n_initial_conditions, -1) @ np.repeat(weights, 2) / b.horizon
    done = b.completed
    return Measured(rate=float(per_ic[done].mean()) if done.any() else math.nan,
                    rate_max=float(per_ic.max()), initial_conditions=int(b.n_initial_conditions),
                    envelope_violations=int(b.envelope_violations), worst_margin=b.worst_margin,
                    window_max=float(b.worst_window_max_norm), horizon=float(b.horizon))
