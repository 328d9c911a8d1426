"""What a certificate quantifies over, as a box the falsifier searches (issue 10).

A certified bound of one case holds for

- every initial plant state the spec declares: the search box is the bounding box of the
  spec's initial conditions (the figure run's included), or a box the caller declares;
  the dwell time valid from t = 0 holds for deviations |X0| up to the largest of the
  spec's initial conditions (THEORY 3.9), so the falsifier compares dwell times only
  for candidates within that radius;
- the spec's x_f(0), x_c(0) and membrane potentials xi(0): the E-box of THEORY section 2
  is computed from the declared xi(0) (:meth:`~spikecert.model.Encoder.error_box`), so
  they are fixed, not searched;
- every noise and disturbance signal of a channel declared only by a bound sup|s_i| <= W_i
  (no expression): those channels are searched as bang-bang signals
  ``W tanh(K sin(omega t + phase))`` (|s| < W everywhere, K = :data:`BANG_SHARPNESS`) with
  omega in [0, omega_max], omega_max twice the fastest closed-loop mode, and as the
  time-reversed sign of the LTI kernel (:mod:`spikecert.falsify.worst`).  Channels with a
  known expression are simulated as declared.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..certify.result import jsonable
from ..errors import SpecError
from ..expr import parse_expr
from ..model import ClosedLoop, Signal, Study

__all__ = ["BANG_SHARPNESS", "BoundedChannel", "Candidate", "SearchSpace", "bang_bang_text"]

#: Steepness K of the bang-bang witness W tanh(K sin(omega t + phase)): within 1 % of +-W
#: outside a fraction 2.6 / K of each half period.
BANG_SHARPNESS = 40.0

#: omega_max = this factor times the largest |eigenvalue| of the continuous closed loop.
OMEGA_RANGE_FACTOR = 2.0


def bang_bang_text(bound: float, omega: float, phase: float) -> str:
    """The expression of t of a bang-bang witness signal, in the spec's syntax."""
    return f"{bound!r}*tanh({BANG_SHARPNESS!r}*sin({omega!r}*t + {phase!r}))"


@dataclass(frozen=True)
class BoundedChannel:
    """A channel known only by a bound: ``signal`` "noise" or "disturbance", its index,
    the bound W, and the largest frequency searched."""

    signal: str
    index: int
    bound: float
    omega_max: float

    @property
    def name(self) -> str:
        return f"{self.signal}[{self.index}]"


@dataclass(frozen=True)
class Candidate:
    """One point of the search: an initial plant state and, per bounded channel, the
    expression text of the signal it is driven by (None: the channel stays zero)."""

    x_p0: np.ndarray
    signals: tuple[str | None, ...] = ()

    def loop(self, base: ClosedLoop, channels: tuple[BoundedChannel, ...]) -> ClosedLoop:
        """``base`` with the bounded channels driven by this candidate's signals."""
        return with_signals(base, channels, self.signals)


def with_signals(base: ClosedLoop, channels: tuple[BoundedChannel, ...], texts: tuple[str | None, ...]) -> ClosedLoop:
    """``base`` with channel k of ``channels`` driven by the expression ``texts[k]``."""
    if not any(texts):
        return base
    exprs = {"noise": list(base.noise.expressions), "disturbance": list(base.disturbance.expressions)}
    for ch, text in zip(channels, texts):
        if text is not None:
            exprs[ch.signal][ch.index] = parse_expr(text, names=("t",), path=f"witness signal {ch.name}")
    return replace(base, noise=Signal(tuple(exprs["noise"]), base.noise.bounds),
                   disturbance=Signal(tuple(exprs["disturbance"]), base.disturbance.bounds))


def bounded_channels(loop: ClosedLoop) -> tuple[BoundedChannel, ...]:
    """The channels of ``loop`` known only by a positive declared bound."""
    omega_max = OMEGA_RANGE_FACTOR * float(np.max(np.abs(np.linalg.eigvals(loop.lower().linear_blocks()["A"]))))
    out = []
    for name, sig in (("noise", loop.noise), ("disturbance", loop.disturbance)):
        for i, (expr, bound) in enumerate(zip(sig.expressions, sig.bounds)):
            if expr is None and bound is not None and bound > 0:
                out.append(BoundedChannel(name, i, float(bound), max(omega_max, 1.0)))
    return tuple(out)


@dataclass(frozen=True)
class SearchSpace:
    """The box of initial plant states searched, the fixed rest of the initial state,
    and the bounded channels.

    Attributes
    ----------
    lo, hi
        The box of x_p(0) (n_p each); components with lo = hi are fixed.
    x_f0, x_c0
        The spec's decoder and controller initial states.
    radius
        The largest |X0| (deviation of (x_p, x_f, x_c) from the target) of the spec's
        initial conditions: the dwell time from t = 0 is certified up to it.
    channels
        The bounded channels searched (see the module docstring).
    source
        Where the box comes from, in words.
    """

    lo: np.ndarray
    hi: np.ndarray
    x_f0: np.ndarray
    x_c0: np.ndarray
    radius: float
    channels: tuple[BoundedChannel, ...]
    source: str

    @classmethod
    def of(cls, study: Study, box: np.ndarray | None = None) -> SearchSpace:
        """The search space of ``study``: its initial conditions' bounding box, or ``box``
        (n_p x 2 rows lo, hi)."""
        sim = study.simulation
        if sim is None:
            raise SpecError("is missing", path="simulation", file=study.source,
                            expected="a [simulation] table (initial conditions, horizon, window) to search over")
        x0s = np.array(sim.initial_conditions, dtype=float)
        if sim.figure_initial_condition is not None:
            x0s = np.vstack([x0s, sim.figure_initial_condition])
        loop = study.loops[0]
        low = loop.lower()
        radius = float(max(np.linalg.norm(low.deviation(x, sim.x_f0, sim.x_c0)) for x in x0s))
        if box is None:
            lo, hi, source = x0s.min(axis=0), x0s.max(axis=0), "the bounding box of the spec's initial conditions"
        else:
            box = np.asarray(box, dtype=float)
            n_p = x0s.shape[1]
            if box.shape != (n_p, 2) or not np.all(np.isfinite(box)) or np.any(box[:, 0] > box[:, 1]):
                raise SpecError(f"has shape {box.shape}" if box.shape != (n_p, 2) else "is not a box",
                                path="--box", expected=f"{n_p} pairs lo <= hi of finite numbers (one per plant state)")
            lo, hi, source = box[:, 0].copy(), box[:, 1].copy(), "a declared box"
        return cls(lo=lo, hi=hi, x_f0=np.asarray(sim.x_f0, float), x_c0=np.asarray(sim.x_c0, float),
                   radius=radius, channels=bounded_channels(loop), source=source)

    @property
    def free(self) -> np.ndarray:
        """Indices of the searched components of x_p(0)."""
        return np.flatnonzero(self.hi > self.lo)

    @property
    def dim(self) -> int:
        """Search dimension: free x_p(0) components, then (omega, phase) per channel."""
        return len(self.free) + 2 * len(self.channels)

    def bounds(self) -> list[tuple[float, float]]:
        """The optimiser's box, in the order of :attr:`dim`."""
        out = [(float(self.lo[i]), float(self.hi[i])) for i in self.free]
        for ch in self.channels:
            out += [(0.0, ch.omega_max), (0.0, 2 * math.pi)]
        return out

    def decode(self, z: np.ndarray) -> Candidate:
        """The candidate of a point ``z`` of the optimiser's box."""
        x = self.lo.copy()
        nf = len(self.free)
        x[self.free] = np.clip(z[:nf], self.lo[self.free], self.hi[self.free])
        texts = tuple(bang_bang_text(ch.bound, float(z[nf + 2 * k]), float(z[nf + 2 * k + 1]))
                      for k, ch in enumerate(self.channels))
        return Candidate(x_p0=x, signals=texts)

    def corners(self, limit: int) -> np.ndarray:
        """Up to ``limit`` vertices of the x_p(0) box (the far corners first), in the
        optimiser's coordinates (channels at mid-range)."""
        nf = len(self.free)
        if nf == 0 or limit <= 0:
            return np.zeros((0, self.dim))
        rows = []
        for k in range(min(2 ** nf, limit)):
            bits = [(k >> j) & 1 for j in range(nf)]
            rows.append([self.hi[i] if b else self.lo[i] for i, b in zip(self.free, bits)])
        pts = np.array(rows, float)
        mid = [(a + b) / 2 for a, b in self.bounds()[nf:]]
        pts = np.hstack([pts, np.tile(mid, (len(pts), 1))]) if mid else pts
        order = np.argsort(-np.linalg.norm(pts[:, :nf], axis=1), kind="stable")
        return pts[order]

    def describe(self) -> dict:
        """The space in the falsification document's words (JSON-ready)."""
        return jsonable(dict(x_p0_lo=self.lo, x_p0_hi=self.hi, x_f0=self.x_f0, x_c0=self.x_c0, source=self.source,
                    dwell_radius=self.radius,
                    initial_potentials="the spec's (the certified error box is computed from them)",
                    bounded_channels=[dict(channel=ch.name, bound=ch.bound, omega_max=ch.omega_max,
                                           family="W tanh(K sin(omega t + phase)) and the time-reversed kernel sign",
                                           K=BANG_SHARPNESS) for ch in self.channels]))
