"""The integrate-and-fire encoder (THEORY sections 1-3): two neurons per channel, each
integrating its part of the signal and firing a spike of its amplitude at its threshold.
The first implementation of the contract of :mod:`spikecert.model.encoders`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from ..._matrix import as_float_array, frozen
from ...errors import SpecError
from .base import AbstractEncoder

__all__ = ["IntegrateAndFire"]


@dataclass(frozen=True, init=False)
class IntegrateAndFire(AbstractEncoder):
    """Two integrate-and-fire neurons per output channel (THEORY section 1): the encoder
    kind ``"iaf"`` of :data:`~spikecert.model.ENCODERS`, and the only one of 0.2.

    Arrays are n_y x 2: column 0 is the positive neuron (i,1), column 1 the
    negative neuron (i,2).  ``initial_potential`` is in absolute units, in [0, Delta].
    The amplitudes default to the thresholds, the initial potentials to zero.

    A single number for ``thresholds`` (``Encoder(thresholds=0.01)``) means every neuron
    of the link: the encoder is ``broadcast`` and :class:`ClosedLoop` gives it one pair of
    neurons per channel of its link (amplitudes and initial potentials, when given, must
    then be numbers too).
    """

    thresholds: np.ndarray
    amplitudes: np.ndarray
    initial_potential: np.ndarray
    broadcast: bool

    kind: ClassVar[str] = "iaf"
    kernel_code: ClassVar[int] = 0
    spec_keys: ClassVar[dict[str, str]] = {
        "threshold": "Delta per neuron, used when [analysis] has no thresholds",
        "amplitude_ratio": "alpha / Delta per neuron (default 1)",
        "initial_potential": "xi(0) as a fraction of the threshold, in [0, 1] (default 0)",
    }

    def __init__(self, thresholds: ArrayLike, amplitudes: ArrayLike | None = None,
                 initial_potential: ArrayLike | None = None, *, name: str = "encoder") -> None:
        pairs = "n_y x 2 numbers (positive, negative neuron per channel)"
        scalar = np.ndim(thresholds) == 0
        if scalar:
            for key, given in (("amplitudes", amplitudes), ("initial_potential", initial_potential)):
                if given is not None and np.ndim(given) != 0:
                    raise SpecError(f"has shape {np.shape(given)}", path=f"{name}.{key}",
                                    expected="one number, like the thresholds (or n_y x 2 arrays for both)")
        th = np.atleast_2d(as_float_array(thresholds, name=f"{name}.thresholds", expected=pairs))
        if scalar:
            th = np.full((1, 2), float(th.flat[0]))
        if th.ndim != 2 or th.shape[1] != 2:
            raise SpecError(f"has shape {th.shape}", path=f"{name}.thresholds",
                            expected="n_y x 2 (positive, negative neuron per channel)")
        if not np.all(np.isfinite(th)):
            raise SpecError("has a threshold that is not finite", path=f"{name}.thresholds",
                            found=th.tolist(), expected="positive thresholds")
        if np.any(th <= 0):
            raise SpecError("has a threshold <= 0", path=f"{name}.thresholds",
                            expected="positive thresholds")
        amp = th if amplitudes is None else as_float_array(amplitudes, name=f"{name}.amplitudes", expected=pairs)
        if scalar and amplitudes is not None:
            amp = np.full((1, 2), float(amp.flat[0]))
        if amp.shape != th.shape or np.any(~np.isfinite(amp)) or np.any(amp <= 0):
            raise SpecError("must be positive with the shape of the thresholds",
                            path=f"{name}.amplitudes", found=amp.tolist())
        xi0 = np.zeros_like(th) if initial_potential is None else \
            as_float_array(initial_potential, name=f"{name}.initial_potential", expected=pairs)
        if scalar and initial_potential is not None:
            xi0 = np.full((1, 2), float(xi0.flat[0]))
        if xi0.shape != th.shape:
            raise SpecError(f"has shape {xi0.shape}", path=f"{name}.initial_potential",
                            expected=f"shape {th.shape}")
        if not np.all(np.isfinite(xi0)):  # NaN passes both comparisons below
            raise SpecError("has a potential that is not finite", path=f"{name}.initial_potential",
                            found=xi0.tolist(), expected="0 <= xi(0) <= Delta")
        if np.any(xi0 < 0) or np.any(xi0 > th):
            raise SpecError("is outside [0, threshold]", path=f"{name}.initial_potential",
                            found=xi0.tolist(), expected="0 <= xi(0) <= Delta")
        object.__setattr__(self, "thresholds", frozen(th))
        object.__setattr__(self, "amplitudes", frozen(amp))
        object.__setattr__(self, "initial_potential", frozen(xi0))
        object.__setattr__(self, "broadcast", scalar)

    def for_channels(self, n: int) -> "IntegrateAndFire":
        """A broadcast encoder with one pair of neurons per channel of ``n`` (itself when it
        is not broadcast)."""
        if not self.broadcast:
            return self
        rows = (n, 2)
        return type(self)(thresholds=np.broadcast_to(self.thresholds, rows),
                       amplitudes=np.broadcast_to(self.amplitudes, rows),
                       initial_potential=np.broadcast_to(self.initial_potential, rows))

    def error_box(self) -> tuple[np.ndarray, np.ndarray]:
        """The box [lo, hi] that E_i(t) = int_0^t (y_i - y_s,i) lives in, for all t >= 0.

        E_i(t) = (xi_i1(t) - xi_i1(0)) - (xi_i2(t) - xi_i2(0)) with xi in [0, Delta]
        (THEORY section 2), in threshold units (amplitude = threshold).
        """
        xi0 = self.initial_potential
        d1, d2 = self.thresholds[:, 0], self.thresholds[:, 1]
        lo = -xi0[:, 0] - (d2 - xi0[:, 1])
        hi = (d1 - xi0[:, 0]) + xi0[:, 1]
        return lo, hi

    def dwell_time(self, pos: np.ndarray, neg: np.ndarray) -> np.ndarray:
        """Delta_il / sup y_i^+- per neuron (THEORY 3.9): a neuron integrates its input
        from 0 to its threshold between two spikes, so with its input bounded by ``pos``
        (the positive neuron's, per channel) and ``neg`` (the negative one's) it fires at
        most every threshold / bound seconds (inf for a bound of 0: it never fires)."""
        th = self.thresholds
        with np.errstate(divide="ignore"):
            return np.stack([th[:, 0] / pos, th[:, 1] / neg], axis=1)

    def input_bound(self, dwell: np.ndarray) -> np.ndarray:
        """The input bound Y per neuron whose dwell time (:meth:`dwell_time`) is ``dwell``
        (n_y x 2): Delta / dwell, its inverse (0 for a neuron that never fires)."""
        with np.errstate(divide="ignore"):
            return self.thresholds / np.asarray(dwell, dtype=float)

    @classmethod
    def from_spec(cls, thresholds: np.ndarray, ratio: np.ndarray, initial_fraction: np.ndarray,
                  **params: Any) -> "IntegrateAndFire":
        """The encoder of a spec's encoder table at ``thresholds``: amplitudes ``ratio``
        times the thresholds, initial potentials ``initial_fraction`` of them (``params``:
        a subclass's ``read_params``)."""
        return cls(thresholds=thresholds, amplitudes=thresholds * ratio,
                   initial_potential=thresholds * initial_fraction, **params)

    def with_thresholds(self, thresholds: np.ndarray, *, name: str = "encoder") -> "IntegrateAndFire":
        """The same encoder at other thresholds: the amplitude ratios and initial
        potentials keep their fractions of the threshold (``name``: its place in errors)."""
        return type(self)(thresholds=thresholds, amplitudes=thresholds * self.ratios,
                          initial_potential=thresholds * self.initial_potential / self.thresholds, name=name)
