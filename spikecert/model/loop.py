"""The closed loop as data: plant, links, controller and the exogenous signals."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from ..errors import SpecError
from ._checks import _convert_hint, _type_found
from .links import ActuatorLink, Encoder, stacked_encoder
from .lowering import LoweredLoop
from .parts import Decoder, LTIController, ObserverController, Plant
from .signals import NO_SIGNAL, Signal

if TYPE_CHECKING:  # pragma: no cover
    from ..control_io import LinearLoop

__all__ = ["ClosedLoop"]


@dataclass(frozen=True)
class ClosedLoop:
    """Plant, links, controller and the exogenous signals.

    The sensor link is ``encoder`` (None: y reaches the decoder or the controller
    continuously) and ``decoder`` (None: the controller reads y directly; only for a
    continuous sensor link).  The actuator link is ``actuator`` (None: u = u_c).  At
    least one link spikes.  Neurons are stacked sensor first, then actuator
    (:attr:`spike_encoder`); a case's thresholds are the stacked ones.
    """

    plant: Plant
    encoder: Encoder | None
    decoder: Decoder | None
    controller: LTIController | ObserverController
    noise: Signal = NO_SIGNAL
    disturbance: Signal = NO_SIGNAL
    name: str = "closed loop"
    actuator: ActuatorLink | None = None

    def __post_init__(self) -> None:
        self._fill_defaults()
        self._check_part_types()
        p, f, a = self.plant, self.decoder, self.actuator
        if self.encoder is None and (a is None or not a.spiking):
            raise SpecError("has no spiking link", path="links",
                            expected="a spiking sensor link (encoder + decoder), a spiking actuator link, or both: "
                                     "spikecert certifies loops with spikes in them")
        if self.encoder is not None:
            if f is None:
                raise SpecError("is spiking but has no decoder", path="decoder",
                                expected="the sensor decoder filter (A_f, B_f, C_f) that decodes the spikes")
            if self.encoder.n_y != p.n_y:
                raise SpecError(f"describes {self.encoder.n_y} channels", path="encoder",
                                expected=f"one pair of neurons per plant output (n_y = {p.n_y})")
        if f is not None and f.B.shape[1] != p.n_y:
            raise SpecError(f"has {f.B.shape[1]} columns", path="decoder.B",
                            expected=f"n_y = {p.n_y} columns (one per encoded channel)")
        if a is not None:
            if a.encoder is not None and a.encoder.n_y != p.n_u:
                raise SpecError(f"describes {a.encoder.n_y} channels", path="links.actuator.encoder",
                                expected=f"one pair of neurons per controller output (n_u = {p.n_u})")
            g = a.decoder
            if g is not None and g.B.shape[1] != p.n_u:
                raise SpecError(f"has {g.B.shape[1]} columns", path="links.actuator.decoder.B",
                                expected=f"n_u = {p.n_u} columns (one per controller output)")
            if g is not None and g.C.shape[0] != p.n_u:
                raise SpecError(f"has {g.C.shape[0]} rows", path="links.actuator.decoder.C",
                                expected=f"n_u = {p.n_u} rows (the plant inputs)")
        if self.noise.n != p.n_y:
            raise SpecError(f"has {self.noise.n} channels", path="noise", expected=f"n_y = {p.n_y}")
        if self.disturbance.n != p.n_d:
            raise SpecError(f"has {self.disturbance.n} channels", path="disturbance",
                            expected=f"n_d = {p.n_d} (columns of plant.F)")
        c = self.controller
        n_yhat = p.n_y if f is None else f.C.shape[0]
        n_f = 0 if f is None else f.n_f
        n_g = 0 if a is None or a.decoder is None else a.decoder.n_f
        if isinstance(c, LTIController):
            if c.D.shape != (p.n_u, n_yhat):
                raise SpecError(f"is {c.D.shape[0]}x{c.D.shape[1]}", path="controller.D",
                                expected=f"n_u x n_yhat = {p.n_u}x{n_yhat}")
        else:
            n_aug = p.n_p + n_g + n_f
            if c.K.shape != (p.n_u, n_aug):
                parts = "n_p + n_g + n_f" if n_g else "n_p + n_f"
                raise SpecError(f"is {c.K.shape[0]}x{c.K.shape[1]}", path="controller.K",
                                expected=f"n_u x ({parts}) = {p.n_u}x{n_aug}")
            if c.L.shape[1] != n_yhat:
                raise SpecError(f"has {c.L.shape[1]} columns", path="controller.L",
                                expected=f"n_yhat = {n_yhat}")

    def _fill_defaults(self) -> None:
        """No noise / no disturbance when not given (or None); broadcast encoders sized to
        their link (:meth:`Encoder.for_channels`)."""
        p = self.plant
        if not isinstance(p, Plant):
            return  # _check_part_types says what is wrong
        for key, n in (("noise", p.n_y), ("disturbance", p.n_d)):
            if getattr(self, key) is None or getattr(self, key) is NO_SIGNAL:
                object.__setattr__(self, key, Signal.zero(n))
        if isinstance(self.encoder, Encoder):
            object.__setattr__(self, "encoder", self.encoder.for_channels(p.n_y))
        a = self.actuator
        if isinstance(a, ActuatorLink) and isinstance(a.encoder, Encoder) and a.encoder.broadcast:
            object.__setattr__(self, "actuator", replace(a, encoder=a.encoder.for_channels(p.n_u)))

    @classmethod
    def from_control(cls, plant: object, decoder: object, controller: object, *,
                     thresholds: "ArrayLike | None", **options: Any) -> "ClosedLoop":
        """Build a loop from python-control systems: :func:`spikecert.control_io.loop_from_control`,
        which documents every option."""
        from ..control_io import loop_from_control

        return loop_from_control(plant, decoder, controller, thresholds=thresholds, **options)

    def continuous_baseline(self) -> "LinearLoop":
        """The continuous baseline (every link fed continuously) about the target, as a
        linear system with inputs (w, d) and output x_p (:meth:`LinearLoop.to_control`)."""
        from ..control_io import linear_loop

        return linear_loop(self, spike_error=False)

    def error_system(self) -> "LinearLoop":
        """The lowered closed loop with the spike errors of every spiking link as inputs
        (e, w, d) and output x_p, about the target (THEORY sections 2 and 7)."""
        from ..control_io import linear_loop

        return linear_loop(self, spike_error=True)

    def _check_part_types(self) -> None:
        """Each part must be the model's own type: anything else would fail later as an
        AttributeError far from the mistake."""
        parts: tuple[tuple[str, type | tuple[type, ...], str], ...] = (
            ("plant", Plant, "a spikecert.model.Plant"),
            ("encoder", (Encoder, type(None)), "a spikecert.model.Encoder"),
            ("decoder", (Decoder, type(None)), "a spikecert.model.Decoder"),
            ("controller", (LTIController, ObserverController),
             "a spikecert.model.LTIController or ObserverController (or design_observer_controller(...))"),
            ("noise", Signal, "a spikecert.model.Signal (Signal.zero(n_y) for none)"),
            ("disturbance", Signal, "a spikecert.model.Signal (Signal.zero(n_d) for none)"),
            ("actuator", (ActuatorLink, type(None)), "a spikecert.model.ActuatorLink (None: u = u_c)"),
        )
        for key, kind, expected in parts:
            value = getattr(self, key)
            if isinstance(value, kind):
                continue
            raise SpecError(_type_found(value), path=key, expected=expected + _convert_hint(key, value))
        if not isinstance(self.name, str):
            raise SpecError(_type_found(self.name), path="name", expected="a string")

    @property
    def spiking_links(self) -> tuple[tuple[str, Encoder], ...]:
        """(name, encoder) of every spiking link, sensor first."""
        out: list[tuple[str, Encoder]] = []
        if self.encoder is not None:
            out.append(("sensor", self.encoder))
        if self.actuator is not None and self.actuator.encoder is not None:
            out.append(("actuator", self.actuator.encoder))
        return tuple(out)

    @property
    def link_sizes(self) -> tuple[tuple[str, int], ...]:
        """(name, number of encoded channels) of every spiking link, in stacking order."""
        return tuple((name, enc.n_y) for name, enc in self.spiking_links)

    @property
    def spike_encoder(self) -> Encoder:
        """Every neuron of every spiking link as one encoder (sensor channels first)."""
        return stacked_encoder(tuple(enc for _, enc in self.spiking_links))

    def with_threshold(self, delta: "float | ArrayLike") -> "ClosedLoop":
        """The same loop with the thresholds set to ``delta`` (a number for every neuron of
        every spiking link, or the stacked n x 2 per neuron, sensor rows first), keeping
        the amplitude ratios and the initial potentials as fractions of the threshold."""
        stacked = self.spike_encoder
        th_all = np.broadcast_to(np.asarray(delta, dtype=float), stacked.thresholds.shape).copy()
        new: dict[str, Encoder] = {}
        row = 0
        for name, enc in self.spiking_links:
            th = th_all[row:row + enc.n_y]
            row += enc.n_y
            new[name] = Encoder(thresholds=th, amplitudes=th * enc.ratios,
                                initial_potential=th * enc.initial_potential / enc.thresholds)
        actuator = self.actuator
        if actuator is not None and "actuator" in new:
            actuator = ActuatorLink(encoder=new["actuator"], decoder=actuator.decoder)
        return replace(self, encoder=new.get("sensor"), actuator=actuator)

    def lower(self) -> "LoweredLoop":
        """The numeric closed loop: generic controller form, gain-absorbed decoders,
        and the target equilibrium (THEORY sections 1, 3 (check 0) and 7)."""
        return LoweredLoop.build(self)
