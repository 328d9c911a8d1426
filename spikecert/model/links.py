"""The spiking links: the integrate-and-fire encoder, the actuator link, and the neurons
of every spiking link stacked (THEORY sections 1 and 7)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .._matrix import as_float_array, frozen
from ..errors import SpecError
from ._checks import _type_found
from .parts import Decoder

__all__ = ["Encoder", "ActuatorLink", "LINKS", "absorbed_gain", "stacked_encoder"]


def absorbed_gain(ratios: np.ndarray) -> np.ndarray:
    """kappa_i, the gain of channel i's encoder that the decoder absorbs (B_f diag(kappa),
    THEORY section 1): the mean of the channel's two amplitude/threshold ratios, exact when
    they are equal (check amplitude_threshold).  The one place kappa is computed."""
    return np.asarray(ratios, dtype=float).mean(axis=1)


@dataclass(frozen=True, init=False)
class Encoder:
    """Two integrate-and-fire neurons per output channel (THEORY section 1).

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

    def for_channels(self, n: int) -> "Encoder":
        """A broadcast encoder with one pair of neurons per channel of ``n`` (itself when it
        is not broadcast)."""
        if not self.broadcast:
            return self
        rows = (n, 2)
        return Encoder(thresholds=np.broadcast_to(self.thresholds, rows),
                       amplitudes=np.broadcast_to(self.amplitudes, rows),
                       initial_potential=np.broadcast_to(self.initial_potential, rows))

    @property
    def n_y(self) -> int:
        return self.thresholds.shape[0]

    @property
    def ratios(self) -> np.ndarray:
        """alpha / Delta per neuron."""
        return self.amplitudes / self.thresholds

    @property
    def gain(self) -> np.ndarray:
        """kappa per channel: the gain the decoder absorbs (:func:`absorbed_gain`)."""
        return absorbed_gain(self.ratios)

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


@dataclass(frozen=True)
class ActuatorLink:
    """The controller-to-actuator link (THEORY section 7).

    ``encoder`` turns the controller output u_c into spikes (2 n_u neurons); ``None``
    feeds u_c continuously.  ``decoder`` is the actuator filter
    x_g' = A_g x_g + B_g u_s, u = C_g x_g (``None``: u = u_c, only for a continuous
    link: spikes need a filter to decode them).
    """

    encoder: Encoder | None = None
    decoder: Decoder | None = None

    def __post_init__(self) -> None:
        if self.encoder is not None and not isinstance(self.encoder, Encoder):
            raise SpecError(_type_found(self.encoder), path="links.actuator.encoder",
                            expected="a spikecert.model.Encoder, or None for a continuous link")
        if self.decoder is not None and not isinstance(self.decoder, Decoder):
            raise SpecError(_type_found(self.decoder), path="links.actuator.decoder",
                            expected="a spikecert.model.Decoder (A_g, B_g, C_g), or None for a direct feed")
        if self.encoder is not None and self.decoder is None:
            raise SpecError("is spiking but has no decoder", path="links.actuator.decoder",
                            expected="the actuator filter (A_g, B_g, C_g) that decodes the spikes")

    @property
    def spiking(self) -> bool:
        return self.encoder is not None


#: The names of the links, in the order their neurons are stacked (THEORY section 7).
LINKS = ("sensor", "actuator")


def stacked_encoder(encoders: "tuple[Encoder, ...]") -> Encoder:
    """One encoder whose rows are the rows of ``encoders`` in order (the neurons of every
    spiking link: sensor channels first, then actuator channels)."""
    if len(encoders) == 1:
        return encoders[0]
    return Encoder(thresholds=np.vstack([e.thresholds for e in encoders]),
                   amplitudes=np.vstack([e.amplitudes for e in encoders]),
                   initial_potential=np.vstack([e.initial_potential for e in encoders]))
