"""A slow, independent reference simulator on :func:`scipy.integrate.solve_ivp`.

It exists to validate the compiled simulator (tests) and to time it (benchmarks), so
it is written to be obviously correct rather than fast: the membrane potentials are
ODE states (xi_i1' = max(0, y_i), xi_i2' = max(0, -y_i)), every neuron has a
terminal event xi - Delta (direction +1), and after each event the integration is
restarted with the jumps (each spiking link's filter x+ = x + B Gamma at its spikes:
x_f+ = x_f + B_f Gamma at the sensor link's) and the resets (THEORY sections 1 and 7).
The loop's equations are written out here, not taken from the lowered form the simulator
uses (only the controller's generic form is).
Signals and nonlinearities are evaluated with :meth:`Expr.evaluate`, not with the
compiled programs.  Each restart starts below every threshold, and each potential is
nondecreasing, so the first crossing of a restart is the only one scipy must find.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.integrate import solve_ivp

from ..errors import SimulationError
from ..model import ClosedLoop

__all__ = ["ReferenceResult", "reference_simulate"]


@dataclass(frozen=True)
class ReferenceResult:
    """Spike times ``spike_times[i][l]`` per neuron (stacked in the order of the links:
    sensor channels first), final (x_p, x_g, x_f, x_c) and xi."""

    spike_times: tuple[tuple[np.ndarray, np.ndarray], ...]
    state_final: np.ndarray
    xi_final: np.ndarray
    n_restarts: int


@dataclass(frozen=True)
class _ThresholdEvent:
    """The terminal event z[index] - threshold of :func:`scipy.integrate.solve_ivp`,
    located when it crosses upwards (a membrane potential reaching its threshold)."""

    index: int
    threshold: float
    terminal: bool = True
    direction: float = 1.0

    def __call__(self, t: float, z: np.ndarray) -> float:
        return z[self.index] - self.threshold


def reference_simulate(loop: ClosedLoop, x_p0: ArrayLike, x_f0: ArrayLike, x_c0: ArrayLike, horizon: float, *,
                       rtol: float = 1e-12, atol: float = 1e-12, method: str = "DOP853",
                       simultaneous_tol: float = 1e-9) -> ReferenceResult:
    """Simulate the spiking loop with restarted terminal events.

    Parameters
    ----------
    loop, x_p0, x_f0, x_c0, horizon
        As :func:`spikecert.simulate.simulate_one`.
    rtol, atol, method
        Passed to :func:`scipy.integrate.solve_ivp` (tolerances on every state,
        the membrane potentials included).
    simultaneous_tol
        Neurons within ``simultaneous_tol * Delta`` of their threshold at an event
        fire with it.
    """
    lw = loop.lower()
    nl = loop.plant.nonlinearity
    d = lw.dims
    n_p, n_c = d["n_p"], d["n_c"]
    enc = loop.spike_encoder  # every spiking link's neurons, in the order of the links (sensor channels first)
    if np.any(np.asarray(getattr(enc, "refractory", 0.0)) > 0):  # not the ideal encoder: never simulate it as one
        raise SimulationError("the reference simulator has no refractory windows (THEORY 9.1) yet; the compiled "
                              "simulator (spikecert.simulate.simulate_one) has them")
    if np.any(np.asarray(getattr(enc, "leak", 0.0)) > 0):  # THEORY 9.2: never simulate a leaky neuron as the ideal one
        raise SimulationError("the reference simulator has no leaky potentials (THEORY 9.2) yet: a leaky encoder "
                              "(leak > 0) is not simulated")
    n_y = enc.n_y
    thr = np.asarray(enc.thresholds, float).ravel()  # neuron k = 2 i + l
    amp = np.asarray(enc.amplitudes, float)
    sensor, to_u = loop.link_into("yhat"), loop.link_into("u")
    # The filters' places in z = (x_p, x_g, x_f, x_c, xi): the plant input's, then the controller input's.
    place, at = {}, n_p
    for lk in (to_u, sensor):
        n = 0 if lk.decoder is None else lk.decoder.n_f
        place[lk.name] = slice(at, at + n)
        at += n
    i_c = at
    off = i_c + n_c
    # The controller's copy G_c (phi(H_c x_c) - phi(0)) of the plant nonlinearity, if it has one.
    ctrl_copy = None
    if lw.G_c is not None and lw.H_c is not None and nl is not None:
        ctrl_copy = (lw.G_c, lw.H_c, nl, nl.phi0())

    def decoded(lk, x: np.ndarray, s: np.ndarray) -> np.ndarray:
        """A link's destination: its filter's output, or its source itself."""
        return s if lk.decoder is None else lk.decoder.C @ x

    def flow(lk, x: np.ndarray, s: np.ndarray) -> np.ndarray:
        """A link's filter: fed its source continuously, or only its spikes (the jumps)."""
        if lk.decoder is None:
            return np.zeros(0)
        return lk.decoder.A @ x if lk.spiking else lk.decoder.A @ x + lk.decoder.B @ s

    def rhs(t: float, z: np.ndarray) -> np.ndarray:
        xp, xc = z[:n_p], z[i_c:off]
        xs, xa = z[place[sensor.name]], z[place[to_u.name]]
        y = lw.C_p @ xp + lw.y0 + loop.noise.values(t)
        yhat = decoded(sensor, xs, y)
        uc = lw.C_c @ xc + lw.D_c @ yhat + lw.u0
        u = decoded(to_u, xa, uc)
        psi = loop.plant.psi0() if nl is None else nl(xp)
        dxp = lw.A_p @ xp + lw.B_p @ u + lw.F_p @ loop.disturbance.values(t) + psi
        dxc = lw.A_c @ xc + lw.B_c @ yhat + lw.c0
        if ctrl_copy is not None:
            G_c, H_c, phi, phi0 = ctrl_copy
            dxc = dxc + G_c @ (phi.phi_values(H_c @ xc) - phi0)
        signals = {"y": y, "uc": uc}
        s = np.concatenate([signals[lk.the_role.source] for lk in loop.spiking])
        dxi = np.column_stack([np.maximum(0.0, s), np.maximum(0.0, -s)]).ravel()
        return np.concatenate([dxp, flow(to_u, xa, uc), flow(sensor, xs, y), dxc, dxi])

    events = [_ThresholdEvent(off + k, thr[k]) for k in range(2 * n_y)]
    z = np.zeros(off + 2 * n_y)
    z[:n_p] = np.asarray(x_p0, float)
    z[place[sensor.name]] = np.broadcast_to(np.asarray(x_f0, float), z[place[sensor.name]].shape)
    z[i_c:off] = np.broadcast_to(np.asarray(x_c0, float), n_c)
    z[off:] = np.asarray(enc.initial_potential, float).ravel()
    spikes: list[list[float]] = [[] for _ in range(2 * n_y)]

    def fire(t: float, z: np.ndarray) -> np.ndarray:
        z = z.copy()
        gamma = np.zeros(n_y)
        for k in np.flatnonzero(z[off:] >= thr * (1.0 - simultaneous_tol)):
            i, lo = divmod(int(k), 2)
            z[off + k] = max(z[off + k] - thr[k], 0.0)
            gamma[i] += amp[i, 0] if lo == 0 else -amp[i, 1]
            spikes[k].append(t)
        row = 0
        for lk in loop.spiking:  # each link's filter jumps by its raw B Gamma
            assert lk.encoder is not None and lk.decoder is not None  # a spiking link
            z[place[lk.name]] += lk.decoder.B @ gamma[row:row + lk.encoder.n_y]
            row += lk.encoder.n_y
        return z

    t = 0.0
    restarts = 0
    if np.any(z[off:] >= thr):
        z = fire(0.0, z)
    while t < horizon:
        sol = solve_ivp(rhs, (t, horizon), z, method=method, rtol=rtol, atol=atol, events=events)
        if sol.status == -1:
            raise SimulationError(f"reference solve_ivp failed at t = {t}: {sol.message}")
        if sol.status == 0:
            z = sol.y[:, -1]
            break
        t_ev = min(te[0] for te in sol.t_events if te.size)
        k_ev = next(k for k, te in enumerate(sol.t_events) if te.size and te[0] == t_ev)
        z = sol.y_events[k_ev][0].copy()
        z[off + k_ev] = thr[k_ev]  # the located crossing is the threshold
        z = fire(t_ev, z)
        t = t_ev
        restarts += 1
    spike_times = tuple((np.array(spikes[2 * i]), np.array(spikes[2 * i + 1])) for i in range(n_y))
    return ReferenceResult(spike_times=spike_times, state_final=z[:off].copy(),
                           xi_final=z[off:].reshape(n_y, 2).copy(), n_restarts=restarts)
