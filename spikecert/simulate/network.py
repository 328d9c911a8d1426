"""Simulate a network (THEORY 10.1): the stacked :class:`~spikecert.model.ClosedLoop` of
:meth:`~spikecert.model.network.Network.as_closed_loop` through the project's exact
event-driven simulator (:func:`~spikecert.simulate.simulate_one`: every neuron of every
link in one event loop), from the spec's initial plant states and potentials (the state
the certificates are for), measured per agent and per link against the compositional
and the monolithic certificates.

The measured figures: per agent and plant state the sup of |x_p,i| over [0, T] and over
the late window (the record, uniform in time, and the state just before and after every
spike: a lower estimate of the true sup, never above it), and of |x_p,k - x_p,mean| when
the agents have as many plant states (THEORY 10.6); per link the spike count and
each neuron's least inter-spike time.  ``sound`` is whether no all-time bound (state sup
and disagreement from t = 0, dwell time from t = 0) of either certificate is beaten; the late window is
held to no bound (a limsup bound is for t -> infinity) and printed beside the limsup.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from ..certify.network import NetworkCertificate
from ..certify.result import jsonable
from ..errors import SpecError
from ..model.network import Network
from .cases import ZENO_GUARD_SAFETY
from .simulator import SimulationOptions, simulate_one

__all__ = ["NETWORK_SIMULATION_FORMAT", "NETWORK_SIMULATION_VERSION", "NetworkRun", "Violation",
           "network_window", "simulate_network"]

NETWORK_SIMULATION_FORMAT = "spikecert.network-simulation"
NETWORK_SIMULATION_VERSION = 1


def network_window(horizon: float) -> tuple[float, float]:
    """The late window of a network run: the last tenth of the horizon."""
    return 0.9 * horizon, horizon


@dataclass(frozen=True)
class Violation:
    """A measured figure that beats a certified all-time bound: ``what`` ("state",
    "disagreement" or "dwell_time"), ``route`` (compositional / monolithic / loop
    certificate), the agent (state, disagreement) or link (dwell time), the index inside
    it, the measured figure and the bound."""

    what: str
    route: str
    where: int
    index: tuple[int, ...]
    measured: float
    bound: float


@dataclass(frozen=True)
class NetworkRun:
    """One simulated run of a network and its measured figures (module docstring):
    ``state_sup[k]`` / ``state_late[k]`` per agent and plant state, ``spikes[i]`` and
    ``min_interspike[i]`` (channels x 2) per link, ``disagreement[k]`` the measured sup of
    |x_p,k - x_p,mean| (agents with as many plant states, else None), ``violations`` of the
    certified all-time bounds (empty: ``sound``)."""

    name: str
    horizon: float
    window: tuple[float, float]
    state_sup: tuple[np.ndarray, ...]
    state_late: tuple[np.ndarray, ...]
    spikes: tuple[np.ndarray, ...]
    min_interspike: tuple[np.ndarray, ...]
    violations: tuple[Violation, ...]
    certificate: NetworkCertificate
    n_steps: int
    cpu_s: float
    stopped: str | None = None
    disagreement: tuple[np.ndarray, ...] | None = None

    @property
    def bounded(self) -> bool:
        """Whether any certificate gave all-time bounds to validate against."""
        c, m = self.certificate, self.certificate.monolithic
        return c.state_bound is not None or (m is not None and m.state_bound is not None)

    @property
    def sound(self) -> bool:
        return self.bounded and not self.violations and self.stopped is None

    def to_dict(self) -> dict:
        """The run as a JSON document (``spikecert.network-simulation`` v1,
        docs/schema/network-simulation.schema.json)."""
        from .. import __version__

        c, m = self.certificate, self.certificate.monolithic
        return jsonable({
            "format": NETWORK_SIMULATION_FORMAT, "version": NETWORK_SIMULATION_VERSION, "spikecert": __version__,
            "name": self.name, "verdict": "sound" if self.sound else "unsound" if self.bounded else "no_bounds",
            "horizon": self.horizon, "window": list(self.window), "stopped": self.stopped,
            "agents": [dict(sup=self.state_sup[k], late_sup=self.state_late[k],
                            disagreement=None if self.disagreement is None else self.disagreement[k],
                            disagreement_bound=None if c.disagreement is None else c.disagreement[k],
                            monolithic_disagreement_bound=None if m is None or m.disagreement is None
                            else m.disagreement[k],
                            bound=None if c.state_bound is None else c.state_bound[k],
                            limsup=None if c.state_limsup is None else c.state_limsup[k],
                            monolithic_bound=None if m is None or m.state_bound is None else m.state_bound[k],
                            monolithic_limsup=None if m is None or m.limsup is None else m.limsup[k])
                       for k in range(len(self.state_sup))],
            "links": [dict(spikes=self.spikes[i], min_interspike=self.min_interspike[i],
                           dwell_time=None if c.dwell_time is None else c.dwell_time[i],
                           monolithic_dwell_time=None if m is None or m.loop_dwell_time is None
                           else m.loop_dwell_time[i])
                      for i in range(len(self.spikes))],
            "violations": [dict(what=v.what, route=v.route, where=v.where, index=list(v.index), measured=v.measured,
                                bound=v.bound) for v in self.violations],
            "n_steps": self.n_steps, "cpu_s": self.cpu_s,
        })


def simulate_network(net: Network, cert: NetworkCertificate, *, horizon: float = 10.0,
                     options: SimulationOptions | None = None, n_record: int = 20001) -> NetworkRun:
    """Simulate ``net`` as one loop over [0, ``horizon``] from its agents' x0 and its
    links' initial potentials, and hold the run to ``cert`` (module docstring).

    Raises
    ------
    SpecError
        A horizon that is not a positive finite number (path ``--horizon``).
    """
    if not (np.isfinite(horizon) and horizon > 0):
        raise SpecError("is not a positive number of seconds", path="--horizon", found=horizon)
    options = SimulationOptions() if options is None else options
    # the Zeno guard above ZENO_GUARD_SAFETY times the fastest certified rate (cases.guard_rate's rule):
    # a run the certificates hold never trips it, so a stop is a beaten dwell time
    m = cert.monolithic
    dwells = [d for ds in (cert.dwell_time, None if m is None else m.loop_dwell_time) for d in ds or ()]
    least = min((float(d.min()) for d in dwells), default=math.inf)
    if 0 < least < math.inf:
        options = replace(options, max_spike_rate=max(options.max_spike_rate, ZENO_GUARD_SAFETY / least))
    window = network_window(horizon)
    nl = net.as_closed_loop()
    x0 = np.concatenate([a.x0 for a in net.agents])
    t0 = time.process_time()
    traj = simulate_one(nl.loop, x0, horizon=horizon, window=window, options=options, n_record=n_record,
                        record_events=True, on_zeno="record", case=net.name)
    cpu = time.process_time() - t0
    n_p = x0.shape[0]
    signed = traj.x_p
    times = traj.times
    if traj.events is not None and traj.events.t.size:
        signed = np.vstack([signed, traj.events.x_minus[:, :n_p], traj.events.x_plus[:, :n_p]])
        times = np.concatenate([times, traj.events.t, traj.events.t])
    x = np.abs(signed)
    sup, late_sup = x.max(axis=0), x[times >= window[0]].max(axis=0, initial=0.0)
    disagreement = None
    sizes = {a.n_p for a in net.agents}
    if net.n_agents > 1 and len(sizes) == 1:  # |x_k - x_mean| per plant state (THEORY 10.6)
        per = signed.reshape(signed.shape[0], net.n_agents, -1)
        d = np.abs(per - per.mean(axis=1, keepdims=True)).max(axis=0)
        disagreement = tuple(d[k] for k in range(net.n_agents))
    gaps = traj.min_interspike
    state_sup = tuple(sup[sl] for sl in nl.plant)
    state_late = tuple(late_sup[sl] for sl in nl.plant)
    spikes = tuple(traj.spike_counts[sl] for sl in nl.channels)
    min_gap = tuple(gaps[sl] for sl in nl.channels)
    return NetworkRun(name=net.name, horizon=float(horizon), window=window, state_sup=state_sup,
                      state_late=state_late, spikes=spikes, min_interspike=min_gap,
                      violations=tuple(_violations(cert, state_sup, min_gap, disagreement)), certificate=cert,
                      n_steps=traj.n_steps, cpu_s=cpu, stopped=traj.stopped, disagreement=disagreement)


def _violations(cert: NetworkCertificate, sup: tuple[np.ndarray, ...], gaps: tuple[np.ndarray, ...],
                disagreement: tuple[np.ndarray, ...] | None):
    """Every measured figure that beats an all-time bound of either route."""
    m = cert.monolithic
    if disagreement is not None:
        for route, bounds in (("compositional", cert.disagreement), ("monolithic", None if m is None else
                                                                    m.disagreement)):
            for k, b in enumerate(bounds or ()):
                for s in np.flatnonzero(disagreement[k] > b):
                    yield Violation("disagreement", route, k, (int(s),), float(disagreement[k][s]), float(b[s]))
    states = [("compositional", cert.state_bound), ("monolithic", None if m is None else m.state_bound)]
    dwells = [("compositional", cert.dwell_time), ("loop certificate", None if m is None else m.loop_dwell_time)]
    for route, bounds in states:
        for k, b in enumerate(bounds or ()):
            for s in np.flatnonzero(sup[k] > b):
                yield Violation("state", route, k, (int(s),), float(sup[k][s]), float(b[s]))
    for route, bounds in dwells:
        for i, d in enumerate(bounds or ()):
            for c, n in zip(*np.nonzero(gaps[i] < d)):
                yield Violation("dwell_time", route, i, (int(c), int(n)), float(gaps[i][c, n]), float(d[c, n]))
