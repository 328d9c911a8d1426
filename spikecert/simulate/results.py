"""Result objects of the simulator (frozen dataclasses; arrays are read-only)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = ["Envelope", "EnvelopeCheck", "SpikeEvents", "Trajectory", "BatchResult"]


class Envelope(NamedTuple):
    """A predicted envelope |x_p(t)| <= c exp(-sigma t) |X0| + b (THEORY section 4)."""

    c: float
    sigma: float
    b: float


@dataclass(frozen=True)
class EnvelopeCheck:
    """The envelope tested along one trajectory.

    Attributes
    ----------
    envelope
        The (c, sigma, b) tested.
    x0_norm
        |X0|: deviation of the initial (x_p, x_f, x_c) from the target
        (:meth:`~spikecert.model.LoweredLoop.deviation`).
    min_margin
        min over the recorded instants of c exp(-sigma t)|X0| + b - |x_p(t)|.
    t_worst
        Where ``min_margin`` occurs.
    resolution
        The simulator's absolute tolerance: the smallest excess counted as a violation.
    """

    envelope: Envelope
    x0_norm: float
    min_margin: float
    t_worst: float
    resolution: float = 0.0

    @property
    def violated(self) -> bool:
        """True when the trajectory leaves the envelope by more than the simulator's
        absolute accuracy ``resolution`` (its atol): an excess below what the
        integrator resolves cannot be told from round-off (e.g. |x_p| ~ 1e-17 at an
        exact equilibrium against an envelope that decays to b = 0)."""
        return self.min_margin < -self.resolution


@dataclass(frozen=True)
class SpikeEvents:
    """One row per jump instant (THEORY section 2 invariant data).

    Attributes
    ----------
    t
        Jump times (a jump fires every neuron that crosses at that instant).
    I
        int_0^t y_i per channel at each jump (shape n_events x n_y).
    xi
        Membrane potentials just after each jump (n_events x n_y x 2).
    """

    t: np.ndarray
    I: np.ndarray
    xi: np.ndarray


@dataclass(frozen=True)
class Trajectory:
    """One simulated trajectory.

    Attributes
    ----------
    x_p0
        Initial plant state.
    spiking
        False for the continuous baseline (no spikes).
    spike_times
        ``spike_times[i][l]``: all spike times of neuron (i, l+1) (l = 0 positive,
        l = 1 negative), float64.
    spike_counts
        n_y x 2 counts.
    window_max_norm
        max of |x_p(t)| over the metric window: every step end, spike instant, window
        end and metric-grid point (spacing <= ``grid_dt``) inside it.
    times, x_p, x_p_norm
        Decimated record, uniform in time, from the dense output.
    xi_final
        Membrane potentials at the horizon (n_y x 2).
    state_final
        (x_p, x_f, x_c) at the horizon.
    integral_y_final
        int_0^T y_i per channel.
    envelope
        The envelope check, when an envelope was given.
    events
        Jump records, when requested.
    n_steps, n_rejected
        Accepted (including steps cut at a spike) and rejected integrator steps.
    """

    x_p0: np.ndarray
    spiking: bool
    spike_times: tuple[tuple[np.ndarray, np.ndarray], ...]
    spike_counts: np.ndarray
    window_max_norm: float
    times: np.ndarray
    x_p: np.ndarray
    x_p_norm: np.ndarray
    xi_final: np.ndarray
    state_final: np.ndarray
    integral_y_final: np.ndarray
    envelope: EnvelopeCheck | None
    events: SpikeEvents | None
    n_steps: int
    n_rejected: int

    @property
    def n_spikes(self) -> int:
        """Total spikes of all neurons."""
        return int(self.spike_counts.sum())


@dataclass(frozen=True)
class BatchResult:
    """Many initial conditions of one loop.

    Attributes
    ----------
    trajectories
        One :class:`Trajectory` per initial condition, in input order.
    horizon, window
        The simulated horizon and metric window.
    continuous
        True for the continuous baseline.
    mean_spike_rate
        Total spikes of all neurons / horizon, averaged over initial conditions
        (THEORY section 6).
    mean_window_max_norm, worst_window_max_norm
        Average and max over initial conditions of ``window_max_norm``.
    envelope_violations
        Number of trajectories leaving the envelope (0 when none was given).
    worst_margin
        Smallest envelope margin over all trajectories (None without envelope).
    wall_time_s
        Wall-clock time of the batch.
    options
        The :class:`~spikecert.simulate.simulator.SimulationOptions` used, as a dict.
    """

    trajectories: tuple[Trajectory, ...]
    horizon: float
    window: tuple[float, float]
    continuous: bool
    mean_spike_rate: float
    mean_window_max_norm: float
    worst_window_max_norm: float
    envelope_violations: int
    worst_margin: float | None
    wall_time_s: float
    options: dict
