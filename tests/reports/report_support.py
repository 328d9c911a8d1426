"""Helpers of the report tests: :func:`synthetic_study_run` builds a real ``StudyRun``
around made-up trajectories (fast, with numbers the tests can assert, and an envelope
violation on demand).  A plain module (not conftest.py) so tests can import it by a
unique name.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from spikecert.cases import Case
from spikecert.simulate import RunSummary, StudyRun
from spikecert.simulate.results import BatchResult, EnvelopeCheck, Trajectory

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "examples" / "single_link_manipulator.toml"


def _traj(t, norm, spikes, env, wmax, spiking=True) -> Trajectory:
    n_y = len(spikes)
    counts = np.array([[len(s[0]), len(s[1])] for s in spikes], dtype=int).reshape(n_y, 2)
    z = np.zeros(n_y)
    return Trajectory(x_p0=np.zeros(4), spiking=spiking,
                      spike_times=tuple((np.asarray(a), np.asarray(b)) for a, b in spikes),
                      spike_counts=counts, window_max_norm=float(wmax), times=t, x_p=np.c_[norm, 0 * t, 0 * t, 0 * t],
                      x_p_norm=norm, xi_final=np.zeros((n_y, 2)), state_final=np.zeros(16), integral_y_final=z,
                      envelope=env, events=None, n_steps=10, n_rejected=0)


def _even(rng, horizon: float, n: int) -> np.ndarray:
    gap = horizon / max(n, 1)
    return rng.uniform(0, gap) + gap * np.arange(n)


def synthetic_study_run(cert, *, n_ic: int = 12, violate: float | None = None, seed: int = 1) -> StudyRun:
    """A real :class:`StudyRun` holding made-up trajectories for every bound of ``cert``.

    Measured norms sit at 0.3 x the predicted ultimate bound, except for the run with
    ``delta == violate``, which ends above its envelope (a violation).
    """
    rng = np.random.default_rng(seed)
    horizon, window = 10.0, (9.0, 10.0)
    t = np.linspace(0, horizon, 4001)
    runs, figure = [], []
    for b in cert.bounds:
        ult = b.ultimate_bound_xp or 1.0
        env = b.envelope
        trajs = []
        for k in range(n_ic):
            x0 = 2.0 + k * 0.5
            level = ult * 0.3
            if violate is not None and b.delta == violate and env is not None:
                level = 1.5 * float(env.at(horizon, x0))  # leaves the envelope at the end
            norm = x0 * np.exp(-0.8 * t) + level * (1 + 0.2 * np.sin(50 * t + k)) * (1 + 0.05 * k)
            rate = 0 if b.delta is None else 8.0 / b.delta
            # Evenly spaced (random phase): the synthetic run keeps the certified dwell time.
            spikes = [tuple(_even(rng, horizon, int(rate * w)) for w in (0.4, 0.05))
                      for _ in range(4)] if b.delta is not None else [(np.array([]), np.array([]))] * 4
            check = None
            if env is not None:
                margin = float(np.min(env.at(t, x0) - norm))
                check = EnvelopeCheck(envelope=env, x0_norm=x0, min_margin=margin, t_worst=float(t[-1]))
            wmax = float(norm[t >= window[0]].max())
            trajs.append(_traj(t, norm, spikes, check, wmax, spiking=b.delta is not None))
        batch = BatchResult.from_trajectories(trajs, horizon=horizon, window=window, continuous=b.delta is None,
                                              wall_time_s=0.01, options=dict(rtol=1e-9, atol=1e-11))
        case = Case(b.threshold, loop=None)  # type: ignore[arg-type]  # made-up runs have no loop
        runs.append(RunSummary(case=case, batch=batch, bound=b,
                               conservatism=(ult / batch.mean_window_max_norm) if b.ultimate_bound_xp else None))
        figure.append((case, trajs[0]))
    return StudyRun(name=cert.name, certificate=cert, runs=tuple(runs), figure=tuple(figure),
                    wall_time_s=0.05, command="spikecert simulate (synthetic)", horizon=horizon, window=window,
                    options=dict(rtol=1e-9, atol=1e-11))
