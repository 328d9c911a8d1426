"""What a certificate quantifies over, as a box the falsifier searches (issue 10; THEORY 8).

A certified bound of one case holds for

- every initial smooth state X0 = (x_p, x_g, x_f, x_c)(0) - X_eq: the envelope for every
  X0 (scaled by |X0|), the ultimate bound for every X0 (on a local certificate: every X0
  of its invariant set), the dwell time from t = 0 for |X0| up to the largest of the
  spec's initial conditions, R (THEORY 3.9).  The falsifier searches the ball |X0| <= R
  (a direction, searched on the unit cube and normalised, and a radius in [0, R]): the
  decoder, plant-input filter and controller states are searched with the plant's.  With
  ``--box`` it searches x_p(0) in that box instead, the rest of the state the spec's;
- every membrane potential xi(0) in [0, Delta] per neuron: the certificate's E-box is
  computed from the declared xi(0), but each kernel it is taken against has total
  integral zero, so its value depends on the box's width Delta_1 + Delta_2 only, the same
  for every xi(0) (THEORY 8); the potentials are searched as fractions of each case's
  thresholds;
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

from ..cases import Case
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
#: The blocks of X = (x_p, x_g, x_f, x_c), by their keys in LoweredLoop.slices(): the plant,
#: the filter into the plant (A_g), the filter into the controller (A_f), the controller.
_BLOCKS = ("p", "g", "f", "c")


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


@dataclass(frozen=True, eq=False)
class Candidate:
    """One point of the search: an initial hybrid state and, per bounded channel, the
    expression text of the signal it is driven by (None: the channel stays zero).

    ``x_g0``, ``x_f0``, ``x_c0`` and ``xi0`` None: the spec's (the plant-input filter at rest,
    the encoder's potentials); the evaluator completes them (:meth:`SearchSpace.complete`).
    ``z``: the point of the optimiser's box it was decoded from (None for a seed built
    otherwise)."""

    x_p0: np.ndarray
    signals: tuple[str | None, ...] = ()
    x_g0: np.ndarray | None = None
    x_f0: np.ndarray | None = None
    x_c0: np.ndarray | None = None
    xi0: np.ndarray | None = None
    z: np.ndarray | None = None

    def loop(self, base: ClosedLoop, channels: tuple[BoundedChannel, ...]) -> ClosedLoop:
        """``base`` with the bounded channels driven by this candidate's signals."""
        return with_signals(base, channels, self.signals)

    def same_as(self, other: Candidate) -> bool:
        """The same initial state and signals."""
        def eq(a, b):
            return (a is None and b is None) or (a is not None and b is not None and np.array_equal(a, b))
        return self.signals == other.signals and all(
            eq(getattr(self, k), getattr(other, k)) for k in ("x_p0", "x_g0", "x_f0", "x_c0", "xi0"))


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
    """What one case's search varies, and the fixed rest of the initial state.

    Attributes
    ----------
    x_eq
        The target X_eq = (0, x_g_eq, x_f_eq, x_c_eq) of the case's loop.
    blocks
        The blocks of X in the lowered loop's layout
        (:meth:`~spikecert.model.LoweredLoop.slices`: ``p``, ``g``, ``f``, ``c``).
    x_f0, x_c0
        The spec's decoder and controller initial states.
    radius
        R, the largest |X0| (deviation of the full smooth state from the target) of the
        spec's initial conditions: the dwell time from t = 0 is certified up to it, and
        the full-state search covers the ball |X0| <= R.
    thresholds
        The case's thresholds (n x 2, absolute), the range of the searched potentials
        xi(0) in [0, Delta]; None for the continuous baseline (nothing spikes).
    xi_frac0
        The spec's xi(0) as fractions of the thresholds.
    channels
        The bounded channels searched (see the module docstring).
    box
        (lo, hi) of x_p(0) with ``--box`` (the rest of the state then the spec's); None:
        the full state in the ball |X0| <= R.
    spec_states
        The spec's initial conditions as full deviations X0 (rows): the search's seeds.
    source
        Where the space comes from, in words.
    """

    x_eq: np.ndarray
    blocks: dict[str, slice]
    x_f0: np.ndarray
    x_c0: np.ndarray
    radius: float
    thresholds: np.ndarray | None
    xi_frac0: np.ndarray | None
    channels: tuple[BoundedChannel, ...]
    box: tuple[np.ndarray, np.ndarray] | None
    spec_states: np.ndarray
    source: str

    @classmethod
    def of(cls, study: Study, box: np.ndarray | None = None, case: Case | None = None) -> SearchSpace:
        """The search space of ``case`` (default: the study's first spiking case) of
        ``study``: the full state in the ball of the spec's initial conditions' largest
        |X0|, or x_p(0) in ``box`` (n_p x 2 rows lo, hi)."""
        sim = study.simulation
        if sim is None:
            raise SpecError("is missing", path="simulation", file=study.source,
                            expected="a [simulation] table (initial conditions, horizon, window) to search over")
        x0s = np.array(sim.initial_conditions, dtype=float)
        if sim.figure_initial_condition is not None:
            x0s = np.vstack([x0s, sim.figure_initial_condition])
        if case is None:
            case = (study.spiking_cases or study.cases)[0]
        loop = case.loop
        low = loop.lower()
        spec_states = np.array([low.deviation(x, sim.x_f0, sim.x_c0) for x in x0s])
        radius = float(np.max(np.linalg.norm(spec_states, axis=1)))
        declared = None
        if box is None:
            source = (f"every full initial state (x_p, x_g, x_f, x_c) with |X0| <= {radius:.6g} (the spec's largest "
                      "initial deviation) and every xi(0) in [0, Delta]")
        else:
            box = np.asarray(box, dtype=float)
            n_p = x0s.shape[1]
            if box.shape != (n_p, 2) or not np.all(np.isfinite(box)) or np.any(box[:, 0] > box[:, 1]):
                raise SpecError(f"has shape {box.shape}" if box.shape != (n_p, 2) else "is not a box",
                                path="--box", expected=f"{n_p} pairs lo <= hi of finite numbers (one per plant state)")
            declared = (box[:, 0].copy(), box[:, 1].copy())
            source = "a declared box of x_p(0), the rest of the initial state the spec's"
        thresholds = xi_frac0 = None
        if not case.continuous:
            enc = loop.spike_encoder
            thresholds = np.array(enc.thresholds, float)
            xi_frac0 = np.array(enc.initial_potential, float) / thresholds
        return cls(x_eq=np.array(low.x_eq, float), blocks=low.slices(), x_f0=np.asarray(sim.x_f0, float),
                   x_c0=np.asarray(sim.x_c0, float), radius=radius, thresholds=thresholds, xi_frac0=xi_frac0,
                   channels=bounded_channels(loop), box=declared, spec_states=spec_states, source=source)

    @property
    def sizes(self) -> tuple[int, int, int, int]:
        """(n_p, n_g, n_f, n_c): the sizes of the blocks of X."""
        return tuple(b.stop - b.start for b in (self.blocks[k] for k in _BLOCKS))

    @property
    def n(self) -> int:
        return int(sum(self.sizes))

    @property
    def lo(self) -> np.ndarray:
        """The box of x_p(0) (``--box``), or the ball's bounding box."""
        return self.box[0] if self.box is not None else np.full(self.sizes[0], -self.radius)

    @property
    def hi(self) -> np.ndarray:
        return self.box[1] if self.box is not None else np.full(self.sizes[0], self.radius)

    @property
    def free(self) -> np.ndarray:
        """Indices of the searched components of x_p(0) (all in the full-state search)."""
        return np.flatnonzero(self.hi > self.lo)

    @property
    def n_xi(self) -> int:
        """Searched potentials (none with ``--box`` or for the baseline)."""
        return 0 if self.box is not None or self.thresholds is None else self.thresholds.size

    @property
    def n_state(self) -> int:
        """Optimiser coordinates of the initial smooth state: the free x_p(0) components
        with ``--box``; a direction (n) and a radius (1) in the full-state search."""
        return len(self.free) if self.box is not None else self.n + 1

    @property
    def dim(self) -> int:
        """Search dimension: the state's coordinates, the potentials, then (omega, phase)
        per channel."""
        return self.n_state + self.n_xi + 2 * len(self.channels)

    def bounds(self) -> list[tuple[float, float]]:
        """The optimiser's box, in the order of :attr:`dim`."""
        if self.box is not None:
            out = [(float(self.lo[i]), float(self.hi[i])) for i in self.free]
        else:
            out = [(-1.0, 1.0)] * self.n + [(0.0, 1.0)]
        out += [(0.0, 1.0)] * self.n_xi
        for ch in self.channels:
            out += [(0.0, ch.omega_max), (0.0, 2 * math.pi)]
        return out

    def split(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(x_p, x_g, x_f, x_c) of an absolute state X."""
        x_p, x_g, x_f, x_c = (X[self.blocks[k]] for k in _BLOCKS)
        return x_p, x_g, x_f, x_c

    def state(self, deviation: np.ndarray, xi_frac: np.ndarray | None = None,
              signals: tuple[str | None, ...] = (), z: np.ndarray | None = None) -> Candidate:
        """The candidate at the deviation X0 from the target, with potentials ``xi_frac``
        (fractions of the thresholds; None: the spec's)."""
        x_p, x_g, x_f, x_c = self.split(self.x_eq + np.asarray(deviation, float))
        xi = None if xi_frac is None or self.thresholds is None else \
            np.clip(np.asarray(xi_frac, float).reshape(self.thresholds.shape), 0.0, 1.0) * self.thresholds
        return Candidate(x_p0=x_p, x_g0=x_g, x_f0=x_f, x_c0=x_c, xi0=xi, signals=signals, z=z)

    def decode(self, z: np.ndarray) -> Candidate:
        """The candidate of a point ``z`` of the optimiser's box."""
        z = np.asarray(z, float)
        k = self.n_state
        texts = tuple(bang_bang_text(ch.bound, float(z[k + self.n_xi + 2 * j]), float(z[k + self.n_xi + 2 * j + 1]))
                      for j, ch in enumerate(self.channels))
        if self.box is not None:
            x = self.lo.copy()
            x[self.free] = np.clip(z[:k], self.lo[self.free], self.hi[self.free])
            return Candidate(x_p0=x, signals=texts, z=z.copy())
        u = np.clip(z[:self.n], -1.0, 1.0)
        norm = float(np.linalg.norm(u))
        rho = float(np.clip(z[self.n], 0.0, 1.0))
        dev = np.zeros(self.n) if norm == 0 else u * (rho * self.radius / norm)
        xi = z[k:k + self.n_xi] if self.n_xi else None
        return self.state(dev, xi, texts, z.copy())

    def encode(self, deviation: np.ndarray, xi_frac: np.ndarray | None = None) -> np.ndarray | None:
        """The optimiser point of the full-state search at deviation X0 and potentials
        ``xi_frac`` (None: the spec's), channels at mid-range; None with ``--box``."""
        if self.box is not None:
            return None
        dev = np.asarray(deviation, float)
        peak = float(np.max(np.abs(dev))) if dev.size else 0.0
        u = dev / peak if peak > 0 else np.zeros(self.n)
        rho = min(1.0, float(np.linalg.norm(dev)) / self.radius) if self.radius > 0 else 0.0
        frac = self.xi_frac0 if xi_frac is None else xi_frac
        xi = [] if not self.n_xi or frac is None else list(np.ravel(frac))
        mid = [(a + b) / 2 for a, b in self.bounds()[self.n_state + self.n_xi:]]
        return np.array(list(u) + [rho] + xi + mid, float)

    def center(self) -> Candidate:
        """The middle of the space: the target (the box's middle with ``--box``), the
        spec's potentials."""
        if self.box is not None:
            return Candidate(x_p0=(self.lo + self.hi) / 2)
        return self.state(np.zeros(self.n))

    def corners(self, limit: int) -> np.ndarray:
        """Up to ``limit`` seeds in the optimiser's coordinates (channels at mid-range):
        with ``--box`` the vertices of the x_p(0) box, the far corners first; in the
        full-state search the spec's initial conditions (with their potentials)."""
        if limit <= 0:
            return np.zeros((0, self.dim))
        if self.box is None:
            seeds = [self.encode(x) for x in self.spec_states[:limit]]
            return np.array([z for z in seeds if z is not None], float).reshape(-1, self.dim)
        nf = len(self.free)
        if nf == 0:
            return np.zeros((0, self.dim))
        rows: list[list[float]] = []
        for k in range(min(2 ** nf, limit)):
            bits = [(k >> j) & 1 for j in range(nf)]
            rows.append([self.hi[i] if b else self.lo[i] for i, b in zip(self.free, bits)])
        pts = np.array(rows, float)
        mid = [(a + b) / 2 for a, b in self.bounds()[nf:]]
        pts = np.hstack([pts, np.tile(mid, (len(pts), 1))]) if mid else pts
        order = np.argsort(-np.linalg.norm(pts[:, :nf], axis=1), kind="stable")
        return pts[order]

    def complete(self, cand: Candidate) -> Candidate:
        """``cand`` with every part of its initial state explicit (the spec's where None)."""
        return replace(cand, x_g0=np.zeros(self.sizes[1]) if cand.x_g0 is None else cand.x_g0,
                       x_f0=self.x_f0 if cand.x_f0 is None else cand.x_f0,
                       x_c0=self.x_c0 if cand.x_c0 is None else cand.x_c0,
                       xi0=None if self.thresholds is None else
                       (self.xi_frac0 * self.thresholds if cand.xi0 is None else cand.xi0))

    def deviation(self, cand: Candidate) -> np.ndarray:
        """X0 = (x_p, x_g, x_f, x_c)(0) - X_eq of ``cand``."""
        c = self.complete(cand)
        X = np.empty(self.n)
        for k, part in zip(_BLOCKS, (c.x_p0, c.x_g0, c.x_f0, c.x_c0)):
            X[self.blocks[k]] = part
        return X - self.x_eq

    def describe(self) -> dict:
        """The space in the falsification document's words (JSON-ready)."""
        full = self.box is None
        return jsonable(dict(
            mode="full_state" if full else "box", source=self.source, radius=self.radius, dwell_radius=self.radius,
            x_eq=self.x_eq, blocks=dict(zip(("x_p", "x_g", "x_f", "x_c"), self.sizes)),
            x_p0_lo=None if full else self.lo, x_p0_hi=None if full else self.hi,
            x_f0=None if full else self.x_f0, x_c0=None if full else self.x_c0,
            initial_potentials=("every xi(0) in [0, Delta] per neuron (searched as fractions of the case's thresholds)"
                                if full else "the spec's"),
            bounded_channels=[dict(channel=ch.name, bound=ch.bound, omega_max=ch.omega_max,
                                   family="W tanh(K sin(omega t + phase)) and the time-reversed kernel sign",
                                   K=BANG_SHARPNESS) for ch in self.channels]))
