"""Result objects of the simulator (frozen dataclasses; arrays are read-only)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..cases import Envelope

__all__ = ["Envelope", "EnvelopeCheck", "SpikeEvents", "Trajectory", "BatchResult"]


@dataclass(frozen=True)
class EnvelopeCheck:
    """The envelope tested along one trajectory.

    Attributes
    ----------
    envelope
        The envelope (family) tested.
    x0_norm
        |X0|: deviation of the initial (x_p, x_f, x_c) from the target
        (:meth:`~spikecert.model.LoweredLoop.deviation`).
    min_margin
        min over the checked instants (step ends, spikes, grid points, window ends)
        of the family's bound :meth:`Envelope.at` minus |x_p(t)|.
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
    x_minus, x_plus
        The smooth state X = (x_p, x_g, x_f, x_c) just before and just after each jump
        (n_events x n), as the simulator held it: ``x_plus = x_minus + J Gamma`` with J
        the links' jump matrix (the columns ``raw_entry`` of
        :attr:`~spikecert.model.LoweredLoop.spiking`) and Gamma the signed amplitudes of
        the neurons that fired.
    """

    t: np.ndarray
    I: np.ndarray
    xi: np.ndarray
    x_minus: np.ndarray
    x_plus: np.ndarray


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
    stopped
        None when the trajectory reached the horizon; else why it stopped early (the
        Zeno guard, when the caller asked to record such stops instead of raising).
    t_end
        The time reached (the horizon unless ``stopped``).
    states
        The whole smooth state X = (x_p, x_g, x_f, x_c) at ``times`` (len(times) x n),
        when it was recorded (``simulate_one(record_state=True)``), else None.  Rows
        after ``t_end`` of a stopped trajectory were never reached (zeros).
    blocks
        ``(name, start, stop)`` of the blocks p, g, f, c of X
        (:meth:`~spikecert.model.LoweredLoop.slices`); empty for a made-up trajectory.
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
    stopped: str | None = None
    t_end: float | None = None
    states: np.ndarray | None = None
    blocks: tuple[tuple[str, int, int], ...] = ()

    @property
    def min_interspike(self) -> np.ndarray:
        """Smallest gap between consecutive spikes per neuron (n_y x 2; inf below two spikes)."""
        return np.array([[float(np.min(np.diff(st))) if len(st) > 1 else np.inf for st in chan]
                         for chan in self.spike_times]).reshape(len(self.spike_times), 2)

    @property
    def n_spikes(self) -> int:
        """Total spikes of all neurons."""
        return int(self.spike_counts.sum())


@dataclass(frozen=True)
class BatchResult:
    """Many initial conditions of one loop: per-initial-condition summaries in arrays
    (memory a few hundred bytes per initial condition, whatever the horizon), and full
    :class:`Trajectory` objects only for the ones asked to be kept.

    Attributes
    ----------
    horizon, window
        The simulated horizon and metric window.
    continuous
        True for the continuous baseline.
    x_p0
        Initial plant states (n_ic x n_p), in input order.
    spike_counts
        Spikes per neuron (n_ic x n_y x 2; zeros for the baseline).
    window_max_norms
        max |x_p(t)| over the metric window per initial condition (-inf for a trajectory
        stopped before the window).
    min_interspike
        Smallest gap between consecutive spikes per neuron (n_ic x n_y x 2; inf below
        two spikes).
    final_states
        (x_p, x_f, x_c) where each trajectory ended (n_ic x n).
    t_end
        Where each trajectory ended: the horizon, or the time a recorded Zeno-guard stop
        happened.
    stops
        ``(index, message)`` of every trajectory stopped by the Zeno guard (only when
        the batch was asked to record such stops instead of raising).
    envelope
        The envelope tested, or None.
    x0_norms, envelope_margins, envelope_t_worst
        Per initial condition |X0|, min over the checked instants of the envelope
        family's bound (min_k c_k exp(-sigma_k t)|X0| + b_k) minus |x_p(t)|, and where it
        occurs (None without envelope).
    resolution
        Smallest excess counted as a violation (the simulator's atol).
    kept_indices, kept
        The initial conditions whose full trajectories are kept, and those trajectories.
    wall_time_s
        Wall-clock time of the batch.
    options
        The :class:`~spikecert.simulate.simulator.SimulationOptions` used, as a dict.
    """

    horizon: float
    window: tuple[float, float]
    continuous: bool
    x_p0: np.ndarray
    spike_counts: np.ndarray
    window_max_norms: np.ndarray
    min_interspike: np.ndarray
    final_states: np.ndarray
    t_end: np.ndarray
    stops: tuple[tuple[int, str], ...]
    envelope: Envelope | None
    x0_norms: np.ndarray | None
    envelope_margins: np.ndarray | None
    envelope_t_worst: np.ndarray | None
    resolution: float
    kept_indices: tuple[int, ...]
    kept: tuple[Trajectory, ...]
    wall_time_s: float
    options: dict

    @classmethod
    def from_trajectories(cls, trajectories, *, horizon: float, window: tuple[float, float], continuous: bool,
                          wall_time_s: float = 0.0, options: dict | None = None) -> BatchResult:
        """A batch holding every one of ``trajectories`` (e.g. made-up ones in tests)."""
        trajs = tuple(trajectories)
        envs = [tr.envelope for tr in trajs]
        has_env = bool(trajs) and all(e is not None for e in envs)
        return cls(
            horizon=float(horizon), window=(float(window[0]), float(window[1])), continuous=continuous,
            x_p0=np.array([tr.x_p0 for tr in trajs], dtype=float),
            spike_counts=np.array([tr.spike_counts for tr in trajs], dtype=np.int64),
            window_max_norms=np.array([tr.window_max_norm for tr in trajs], dtype=float),
            min_interspike=np.array([tr.min_interspike for tr in trajs], dtype=float),
            final_states=np.array([tr.state_final for tr in trajs], dtype=float),
            t_end=np.array([horizon if tr.t_end is None else tr.t_end for tr in trajs], dtype=float),
            stops=tuple((k, tr.stopped) for k, tr in enumerate(trajs) if tr.stopped),
            envelope=envs[0].envelope if has_env else None,
            x0_norms=np.array([e.x0_norm for e in envs]) if has_env else None,
            envelope_margins=np.array([e.min_margin for e in envs]) if has_env else None,
            envelope_t_worst=np.array([e.t_worst for e in envs]) if has_env else None,
            resolution=float(envs[0].resolution) if has_env else 0.0,
            kept_indices=tuple(range(len(trajs))), kept=trajs, wall_time_s=float(wall_time_s),
            options=dict(options or {}))

    @property
    def n_initial_conditions(self) -> int:
        return int(self.x_p0.shape[0])

    @property
    def trajectories(self) -> tuple[Trajectory, ...]:
        """Every trajectory, in input order, when all were kept (``keep="all"``)."""
        if len(self.kept) != self.n_initial_conditions:
            raise ValueError(f"only {len(self.kept)} of {self.n_initial_conditions} trajectories were kept "
                             "(simulate_batch keep=...); use the per-initial-condition arrays "
                             "(window_max_norms, spike_counts, envelope_margins, ...) or .kept")
        return self.kept

    @property
    def completed(self) -> np.ndarray:
        """True where the trajectory reached the horizon."""
        done = np.ones(self.n_initial_conditions, dtype=bool)
        done[[k for k, _ in self.stops]] = False
        return done

    @property
    def spike_rates(self) -> np.ndarray:
        """Total spikes of all neurons / horizon, per initial condition."""
        return self.spike_counts.reshape(self.n_initial_conditions, -1).sum(axis=1) / self.horizon

    @property
    def mean_spike_rate(self) -> float:
        """Total spikes of all neurons / horizon, averaged over the initial conditions that
        reached the horizon (THEORY section 6)."""
        r = self.spike_rates[self.completed]
        return float(r.mean()) if r.size else math.nan

    @property
    def mean_window_max_norm(self) -> float:
        """Average over completed initial conditions of the window max norm."""
        w = self.window_max_norms[self.completed]
        return float(w.mean()) if w.size else math.nan

    @property
    def worst_window_max_norm(self) -> float:
        w = self.window_max_norms[self.completed]
        return float(w.max()) if w.size else math.nan

    @property
    def envelope_violated(self) -> np.ndarray:
        """Per initial condition: left the envelope by more than ``resolution``."""
        if self.envelope_margins is None:
            return np.zeros(self.n_initial_conditions, dtype=bool)
        return self.envelope_margins < -self.resolution

    @property
    def envelope_violations(self) -> int:
        """Number of trajectories leaving the envelope (0 when none was given)."""
        return int(self.envelope_violated.sum())

    @property
    def worst_margin(self) -> float | None:
        """Smallest envelope margin over all trajectories (None without envelope)."""
        m = self.envelope_margins
        return None if m is None or m.size == 0 else float(m.min())

    @property
    def min_interspike_measured(self) -> np.ndarray:
        """Smallest inter-spike time of each neuron over all trajectories (n_y x 2)."""
        return self.min_interspike.min(axis=0)
