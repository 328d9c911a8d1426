"""A slow, independent reference simulator on :func:`scipy.integrate.solve_ivp`.

It exists to validate the compiled simulator (tests) and to time it (benchmarks), so
it is written to be obviously correct rather than fast: the membrane potentials are
ODE states (xi_i1' = max(0, y_i), xi_i2' = max(0, -y_i)), every neuron has a
terminal event xi - Delta (direction +1), and after each event the integration is
restarted with the jump x_f+ = x_f + B_f Gamma and the resets (THEORY section 1).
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
    """Spike times ``spike_times[i][l]`` per neuron, final (x_p, x_f, x_c) and xi."""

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
    n_p, n_f, n_c, n_y = d["n_p"], d["n_f"], d["n_c"], d["n_y"]
    thr = np.asarray(loop.encoder.thresholds, float).ravel()  # neuron k = 2 i + l
    amp = np.asarray(loop.encoder.amplitudes, float)
    B_raw = np.asarray(loop.decoder.B, float)
    # The controller's copy G_c (phi(H_c x_c) - phi(0)) of the plant nonlinearity, if it has one.
    ctrl_copy = None
    if lw.G_c is not None and lw.H_c is not None and nl is not None:
        ctrl_copy = (lw.G_c, lw.H_c, nl, nl.phi0())

    def rhs(t: float, z: np.ndarray) -> np.ndarray:
        xp, xf, xc = z[:n_p], z[n_p:n_p + n_f], z[n_p + n_f:n_p + n_f + n_c]
        yhat = lw.C_f @ xf
        u = lw.C_c @ xc + lw.D_c @ yhat + lw.u0
        psi = loop.plant.psi0() if nl is None else nl(xp)
        dxp = lw.A_p @ xp + lw.B_p @ u + lw.F_p @ loop.disturbance.values(t) + psi
        dxc = lw.A_c @ xc + lw.B_c @ yhat + lw.c0
        if ctrl_copy is not None:
            G_c, H_c, phi, phi0 = ctrl_copy
            dxc = dxc + G_c @ (phi.phi_values(H_c @ xc) - phi0)
        y = lw.C_p @ xp + lw.y0 + loop.noise.values(t)
        dxi = np.column_stack([np.maximum(0.0, y), np.maximum(0.0, -y)]).ravel()
        return np.concatenate([dxp, lw.A_f @ xf, dxc, dxi])

    events = [_ThresholdEvent(n_p + n_f + n_c + k, thr[k]) for k in range(2 * n_y)]
    z = np.concatenate([np.asarray(x_p0, float), np.broadcast_to(np.asarray(x_f0, float), n_f),
                        np.broadcast_to(np.asarray(x_c0, float), n_c),
                        np.asarray(loop.encoder.initial_potential, float).ravel()])
    spikes: list[list[float]] = [[] for _ in range(2 * n_y)]
    off = n_p + n_f + n_c

    def fire(t: float, z: np.ndarray) -> np.ndarray:
        z = z.copy()
        gamma = np.zeros(n_y)
        for k in np.flatnonzero(z[off:] >= thr * (1.0 - simultaneous_tol)):
            i, lo = divmod(int(k), 2)
            z[off + k] = max(z[off + k] - thr[k], 0.0)
            gamma[i] += amp[i, 0] if lo == 0 else -amp[i, 1]
            spikes[k].append(t)
        z[n_p:n_p + n_f] += B_raw @ gamma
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
