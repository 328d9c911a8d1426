"""A spec as loaded: the loops of its thresholds and the simulation settings, and the one
rule for the metric window of a run of another horizon."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike

from .._matrix import as_matrix, as_vector
from ..cases import Case, Threshold
from ..errors import SpecError
from .fingerprint import loop_fingerprint
from .loop import ClosedLoop

__all__ = ["DEFAULT_HORIZON", "DEFAULT_WINDOW_START", "window_for", "metric_window", "SimulationSettings", "Study"]


#: A spec's [simulation] table without ``horizon`` runs this long (s) ...
DEFAULT_HORIZON = 10.0
#: ... and without ``window`` measures over [DEFAULT_WINDOW_START * horizon, horizon].
DEFAULT_WINDOW_START = 0.9


def window_for(window: tuple[float, float], horizon: float, new_horizon: float) -> tuple[float, float]:
    """The metric window of a run of ``new_horizon`` instead of ``horizon``.

    A window that ends at the end of the run (the spec's "last part of the run", the
    default [0.9 T, T]) moves with it, keeping its place as a fraction of the run
    ([9, 10] of 10 s is [90, 100] of 100 s); a window inside the run stays where it is while
    it fits, else it becomes the last tenth."""
    w0, w1 = float(window[0]), float(window[1])
    T = float(new_horizon)
    if T == float(horizon):
        return (w0, w1)
    if w1 == float(horizon):
        return (w0 / float(horizon) * T, T)
    return (w0, w1) if w1 <= T else (DEFAULT_WINDOW_START * T, T)


def metric_window(simulation: "SimulationSettings | None", horizon: float) -> tuple[float, float]:
    """The metric window of a run of ``horizon`` seconds of a study whose settings are
    ``simulation``: :func:`window_for` the spec's window, or the last tenth of the run
    without a [simulation] table.  The one rule of every command that runs a study over
    another horizon (``simulate --horizon``, ``sweep``, ``falsify``, ``check --validate``,
    ``report``)."""
    T = float(horizon)
    if simulation is None:
        return (DEFAULT_WINDOW_START * T, T)
    return window_for(simulation.window, simulation.horizon, T)


@dataclass(frozen=True)
class SimulationSettings:
    """What ``simulate`` runs: horizon, metric window, initial conditions."""

    horizon: float
    window: tuple[float, float]
    initial_conditions: np.ndarray  # (n_ic, n_p)
    x_f0: np.ndarray
    x_c0: np.ndarray
    figure_initial_condition: np.ndarray | None = None


@dataclass(frozen=True)
class Study:
    """A spec as loaded: the closed loop for each threshold to analyse, and settings.

    ``loops[k]`` is the loop at the k-th threshold of the spec.  :attr:`cases` is the
    list every stage works through: the continuous baseline, then one
    :class:`~spikecert.cases.Case` per loop, built once here.
    """

    name: str
    loops: tuple[ClosedLoop, ...]
    simulation: SimulationSettings | None
    source: str | None = None
    sha256: str | None = None
    resolved: dict = field(default_factory=dict)
    cases: tuple[Case, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.loops:
            raise SpecError("has no loop", path="analysis.thresholds", file=self.source,
                            expected="at least one threshold to analyse")
        spiking = [Case.spiking(loop) for loop in self.loops]
        seen: dict = {}
        for k, case in enumerate(spiking):
            if case.key in seen:
                raise SpecError(f"lists {case.label} twice (entries {seen[case.key]} and {k})",
                                path="analysis.thresholds", file=self.source,
                                expected="each threshold once")
            seen[case.key] = k
        object.__setattr__(self, "cases", (Case.continuous_of(self.loops[0]), *spiking))

    @classmethod
    def from_loop(cls, loop: ClosedLoop, simulation: SimulationSettings | None = None) -> "Study":
        """The study of one loop built in Python: its own thresholds and the baseline.

        Its ``sha256`` is :func:`loop_fingerprint` of the loop (a loop has no file), so a
        certificate of one loop is told apart from another's."""
        return cls(name=loop.name, loops=(loop,), simulation=simulation, sha256=loop_fingerprint(loop))

    @property
    def thresholds(self) -> tuple[Threshold, ...]:
        """The thresholds of the spiking cases, in the spec's order."""
        return tuple(c.threshold for c in self.cases if c.threshold is not None)

    @property
    def deltas(self) -> tuple:
        """The thresholds in the user's form: a number when all neurons are equal, else
        the per-neuron n_y x 2 tuple (for tables and comparisons in tests)."""
        return tuple(t.key if t.uniform is None else t.uniform for t in self.thresholds)

    @property
    def spiking_cases(self) -> tuple[Case, ...]:
        return self.cases[1:]

    def with_simulation(self, *, initial_conditions: ArrayLike | None = None, horizon: float | None = None,
                        window: "tuple[float, float] | None" = None, x_f0: ArrayLike | None = None,
                        x_c0: ArrayLike | None = None) -> "Study":
        """The same study with these simulation settings in place of the spec's (the
        Python API's ``certify`` / ``simulate`` keywords).  What is not given keeps the
        spec's value, else the default of a spec's ``[simulation]`` table without it:
        horizon 10 s, the window its last tenth (also when the spec's window no longer
        fits the horizon), x_p(0) = 0, x_f(0) = 0, x_c(0) = 0.  With nothing given, the
        study itself.

        Raises
        ------
        SpecError
            For a horizon that is not positive, a window outside [0, horizon], initial
            conditions that are not rows of n_p numbers, x_f0 / x_c0 of the wrong size.
        """
        given = (initial_conditions, horizon, window, x_f0, x_c0)
        if all(v is None for v in given):
            return self
        base = self.simulation
        low = self.loops[0].lower()
        dims = low.dims
        n_p, n_f, n_c = dims["n_p"], dims["n_f"], dims["n_c"]
        T = float(horizon) if horizon is not None else base.horizon if base is not None else DEFAULT_HORIZON
        if not (math.isfinite(T) and T > 0):
            raise SpecError("must be finite and positive", path="horizon", found=horizon)
        if window is not None:
            win = as_vector(window, size=2, name="window")
            if not 0 <= win[0] < win[1] <= T:
                raise SpecError("is not inside [0, horizon]", path="window", found=win.tolist(),
                                expected=f"[t0, t1] with 0 <= t0 < t1 <= {T:g}")
            w = (float(win[0]), float(win[1]))
        else:
            w = metric_window(base, T)
        fig = None if base is None else base.figure_initial_condition
        if initial_conditions is not None:
            ics = as_matrix(np.atleast_2d(np.asarray(initial_conditions, dtype=float)), shape=(None, n_p),
                            name="initial_conditions")
            if not np.all(np.isfinite(ics)):
                raise SpecError("has a value that is not finite", path="initial_conditions",
                                expected="finite initial plant states")
            fig = None
        else:
            ics = base.initial_conditions if base is not None else np.zeros((1, n_p))

        def start(value: ArrayLike | None, n: int, name: str, kept: np.ndarray | None) -> np.ndarray:
            if value is None:
                return kept if kept is not None else np.zeros(n)
            full = np.full(n, np.asarray(value, dtype=float)) if np.ndim(value) == 0 else value
            return as_vector(full, size=n, name=name)

        sim = SimulationSettings(horizon=T, window=w, initial_conditions=ics,
                                 x_f0=start(x_f0, n_f, "x_f0", None if base is None else base.x_f0),
                                 x_c0=start(x_c0, n_c, "x_c0", None if base is None else base.x_c0),
                                 figure_initial_condition=fig)
        return replace(self, simulation=sim)

    def initial_deviations(self) -> np.ndarray | None:
        """The deviation X0 from the target of every initial condition of the study, the
        figure run included (rows); None without simulation settings."""
        sim = self.simulation
        if sim is None:
            return None
        low = self.loops[0].lower()
        x0s = list(sim.initial_conditions)
        if sim.figure_initial_condition is not None:
            x0s.append(sim.figure_initial_condition)
        return np.array([low.deviation(x0, sim.x_f0, sim.x_c0) for x0 in x0s])

    def initial_deviation_max(self) -> float | None:
        """max |X0| over :meth:`initial_deviations` (a certificate's ``initial_deviation_max``)."""
        x0s = self.initial_deviations()
        return None if x0s is None else float(max(float(np.linalg.norm(x)) for x in x0s))

    def with_thresholds(self, deltas: "list[float] | None") -> "Study":
        """The same study at other thresholds (all neurons equal, e.g. ``--delta``); the
        amplitude ratios and initial potentials keep their fractions of the threshold.
        ``None`` returns the study itself."""
        if deltas is None:
            return self
        return replace(self, loops=tuple(self.loops[0].with_threshold(d) for d in deltas))
