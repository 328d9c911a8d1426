"""The links of the loop (THEORY sections 1 and 7): a :class:`Link` carries one signal of the
loop to another through an encoder (spikes; None: continuously) and a decoder filter
(None: directly), in the :class:`Role` it declares.

A role is a declaration, not a code path: what the link encodes (``source``, a signal of
the loop: ``y`` the plant outputs, ``uc`` the controller outputs), where its decoded
signal goes (``destination``: ``yhat`` the controller input, ``u`` the plant input), and
the names documents give its parts.  :data:`ROLES` lists them, in the order the links of a
loop are listed and their neurons stacked (the sensor's first).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from .._matrix import as_float_array, frozen
from ..errors import SpecError
from ._checks import _type_found
from .parts import Decoder

__all__ = ["Role", "ROLES", "SENSOR", "ACTUATOR", "Link", "Encoder", "ActuatorLink", "LINKS", "absorbed_gain",
           "stacked_encoder"]


@dataclass(frozen=True)
class Role:
    """What a link carries and what documents call its parts.

    Attributes
    ----------
    name
        The role's name, and the name of the link that has it in a spec (``links.<name>``).
    source, destination
        The signal of the loop the link encodes, and the signal its decoded output
        becomes: ``y`` (plant outputs), ``yhat`` (controller input), ``uc`` (controller
        outputs), ``u`` (plant input).
    symbol
        The letter of its filter in documents: A_f, x_f, n_f for ``f``.
    error
        The name of its decoded spike error (``y_hat_e``: the sensor's, at y_hat).
    superscript
        Marks its neurons' alpha and Delta in check texts (``^u``: alpha^u).
    residual
        The name of its filter's residual in the equilibrium check.
    listed_empty
        Whether documents list its filter's size when it has none (the sensor's n_f,
        listed since version 1).
    """

    name: str
    source: str
    destination: str
    symbol: str
    error: str
    superscript: str = ""
    residual: str = ""
    listed_empty: bool = False


SENSOR = Role("sensor", source="y", destination="yhat", symbol="f", error="y_hat_e", residual="decoder",
              listed_empty=True)
ACTUATOR = Role("actuator", source="uc", destination="u", symbol="g", error="u_hat_e", superscript="^u",
                residual="actuator")
#: Every role, by name, in the order a loop lists its links (and stacks their neurons).
ROLES: dict[str, Role] = {r.name: r for r in (SENSOR, ACTUATOR)}
#: The names of the links, in the order their neurons are stacked (THEORY section 7).
LINKS = tuple(ROLES)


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
class Link:
    """One link of the loop: ``encoder`` (None: the source signal is fed continuously),
    ``decoder`` (None: the destination signal is the source itself; only for a continuous
    link, spikes need a filter to decode them) in its ``role`` (default: the role named
    ``name``, :data:`ROLES`).

    ``path`` is where the link is declared, for error messages (default ``links.<name>``;
    ``""`` for a sensor link given as ``ClosedLoop(encoder=..., decoder=...)``); it is not
    part of what the link is (not compared, not in a fingerprint).
    """

    name: str
    encoder: Encoder | None = None
    decoder: Decoder | None = None
    role: Role | None = None
    path: str | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if self.role is None:
            if self.name not in ROLES:
                raise SpecError("is not a role of a link", path="links", found=self.name,
                                expected=f"a link named after its role ({', '.join(ROLES)}), or role=Role(...)")
            object.__setattr__(self, "role", ROLES[self.name])
        if self.path is None:
            object.__setattr__(self, "path", f"links.{self.name}")
        if self.encoder is not None and not isinstance(self.encoder, Encoder):
            raise SpecError(_type_found(self.encoder), path=self.where("encoder"),
                            expected="a spikecert.model.Encoder, or None for a continuous link")
        if self.decoder is not None and not isinstance(self.decoder, Decoder):
            s = self.the_role.symbol
            raise SpecError(_type_found(self.decoder), path=self.where("decoder"),
                            expected=f"a spikecert.model.Decoder (A_{s}, B_{s}, C_{s}), or None for a direct feed")
        if self.encoder is not None and self.decoder is None:
            s = self.the_role.symbol
            raise SpecError("is spiking but has no decoder", path=self.where("decoder"),
                            expected=f"the filter (A_{s}, B_{s}, C_{s}) that decodes the spikes of the {self.name} "
                                     "link")

    @property
    def the_role(self) -> Role:
        """The link's role (never None once built)."""
        assert self.role is not None  # set in __post_init__
        return self.role

    def where(self, part: str) -> str:
        """The path of one of its parts in errors: ``links.actuator.decoder``."""
        return f"{self.path}.{part}" if self.path else part

    @property
    def spiking(self) -> bool:
        return self.encoder is not None

    @property
    def direct(self) -> bool:
        """No encoder and no filter: the destination is the source signal itself."""
        return self.encoder is None and self.decoder is None


@dataclass(frozen=True)
class ActuatorLink:
    """The controller-to-plant link of a :class:`ClosedLoop` built with
    ``actuator=ActuatorLink(...)`` (THEORY section 7): a :class:`Link` in the role
    :data:`ACTUATOR`, as the loop's keyword takes it.

    ``encoder`` turns the controller output u_c into spikes (2 n_u neurons); ``None``
    feeds u_c continuously.  ``decoder`` is the actuator filter
    x_g' = A_g x_g + B_g u_s, u = C_g x_g (``None``: u = u_c, only for a continuous
    link: spikes need a filter to decode them).
    """

    encoder: Encoder | None = None
    decoder: Decoder | None = None

    def __post_init__(self) -> None:
        self.link()  # the link's own checks, at the place the spec gives it

    def link(self) -> Link:
        """The link it declares."""
        return Link(ACTUATOR.name, encoder=self.encoder, decoder=self.decoder, role=ACTUATOR)

    @property
    def spiking(self) -> bool:
        return self.encoder is not None


def stacked_encoder(encoders: "tuple[Encoder, ...]") -> Encoder:
    """One encoder whose rows are the rows of ``encoders`` in order (the neurons of every
    spiking link, in the order of the loop's links: sensor channels first)."""
    if len(encoders) == 1:
        return encoders[0]
    return Encoder(thresholds=np.vstack([e.thresholds for e in encoders]),
                   amplitudes=np.vstack([e.amplitudes for e in encoders]),
                   initial_potential=np.vstack([e.initial_potential for e in encoders]))
