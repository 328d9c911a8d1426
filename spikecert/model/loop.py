"""The closed loop as data: plant, links, controller and the exogenous signals."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from ..errors import SpecError
from ._checks import _convert_hint, _type_found
from .encoders import AbstractEncoder
from .links import ACTUATOR, ROLES, SENSOR, ActuatorLink, Link, stacked_encoder
from .lowering import LoweredLoop
from .parts import Decoder, LTIController, ObserverController, Plant
from .signals import NO_SIGNAL, Signal

if TYPE_CHECKING:  # pragma: no cover
    from ..control_io import LinearLoop

__all__ = ["ClosedLoop", "SIGNALS"]

#: The signals of the loop a link carries: what one channel of it is, and the name of
#: its size (THEORY section 1).
SIGNALS: dict[str, tuple[str, str]] = {
    "y": ("plant output", "n_y"),
    "yhat": ("controller input", "n_yhat"),
    "uc": ("controller output", "n_u"),
    "u": ("plant input", "n_u"),
}


class _Unset:
    """A compatibility keyword of :class:`ClosedLoop` that was not given."""

    def __repr__(self) -> str:
        return "<not given>"


_UNSET: Any = _Unset()


@dataclass(frozen=True, init=False)
class ClosedLoop:
    """Plant, links, controller and the exogenous signals.

    ``links`` holds one :class:`~spikecert.model.links.Link` per role of
    :data:`~spikecert.model.ROLES`, in that order (a role not given is a direct
    link: its destination is its source signal).  At least one link spikes.  Neurons
    are stacked in the order of the links, sensor first (:attr:`spike_encoder`); a
    case's thresholds are the stacked ones.

    The keywords of version 0.2 build the same links: ``encoder`` and ``decoder`` the
    sensor link (``encoder`` None: y reaches the decoder or the controller continuously;
    ``decoder`` None: the controller reads y directly, only for a continuous link),
    ``actuator`` the actuator link (an :class:`ActuatorLink`; None: u = u_c).  Given
    beside ``links`` (as :func:`dataclasses.replace` does), they replace those parts of
    it.  ``encoder``, ``decoder`` and ``actuator`` are also read-only views of the links.
    """

    plant: Plant
    controller: LTIController | ObserverController
    links: tuple[Link, ...]
    noise: Signal
    disturbance: Signal
    name: str

    def __init__(self, plant: Plant, encoder: AbstractEncoder | None = _UNSET, decoder: Decoder | None = _UNSET,
                 controller: LTIController | ObserverController | None = None, noise: Signal | None = NO_SIGNAL,
                 disturbance: Signal | None = NO_SIGNAL, name: str = "closed loop",
                 actuator: ActuatorLink | None = _UNSET, *, links: tuple[Link, ...] | None = None) -> None:
        sets = object.__setattr__  # construction: every field is set once, here
        sets(self, "plant", plant)
        sets(self, "controller", controller)
        sets(self, "name", name)
        for key, value, n in (("noise", noise, "n_y"), ("disturbance", disturbance, "n_d")):
            if (value is None or value is NO_SIGNAL) and isinstance(plant, Plant):
                value = Signal.zero(getattr(plant, n))
            sets(self, key, value)
        self._check_part_types(encoder=encoder, decoder=decoder, actuator=actuator, links=links)
        sets(self, "links", self._links(links, encoder, decoder, actuator))
        self._check_sizes()
        self._check_one_encoder_kind()

    def _links(self, links: tuple[Link, ...] | None, encoder: Any, decoder: Any, actuator: Any) -> tuple[Link, ...]:
        """One link in the place of each role of ROLES, in that order: ``links``, with the
        compatibility keywords put in, broadcast encoders sized to their link's source.

        A link sits where its role's signals say (``source`` -> ``destination``): a role
        declared under another name with a declared role's signals takes that role's place
        (``Role("feedback", source="y", destination="yhat", ...)`` the sensor's)."""
        given = tuple(links or ())
        if len({lk.name for lk in given}) != len(given):
            raise SpecError("names a link twice", path="links", found=[lk.name for lk in given],
                            expected="one link per role")
        places = {(r.source, r.destination): name for name, r in ROLES.items()}
        placed: dict[str, Link] = {}
        for lk in given:
            place = places.get((lk.the_role.source, lk.the_role.destination))
            if place is None:
                raise SpecError(f"names {[lk.name]}", path="links",
                                expected=f"links named after their roles: {list(ROLES)} (or in the place of one: "
                                         f"the same source and destination signals)")
            if place in placed:
                raise SpecError(f"places {placed[place].name!r} and {lk.name!r} in one place", path="links",
                                expected=f"one link from {lk.the_role.source} to {lk.the_role.destination}")
            placed[place] = lk
        into_controller, into_plant = (places[(r.source, r.destination)] for r in (SENSOR, ACTUATOR))
        sensor = placed.get(into_controller)
        if encoder is not _UNSET or decoder is not _UNSET or sensor is None:
            old = sensor if sensor is not None else Link(into_controller)
            placed[into_controller] = Link(old.name, encoder=old.encoder if encoder is _UNSET else encoder,
                                           decoder=old.decoder if decoder is _UNSET else decoder, role=old.role,
                                           path="" if sensor is None or encoder is not _UNSET or decoder is not _UNSET
                                           else old.path)
        if actuator is not _UNSET:
            placed[into_plant] = Link(into_plant) if actuator is None else actuator.link()
        out = []
        for place in ROLES:
            lk = placed.get(place) or Link(place)
            if lk.encoder is not None and lk.encoder.broadcast and isinstance(self.plant, Plant):
                lk = Link(lk.name, encoder=lk.encoder.for_channels(self.signal_size(lk.the_role.source)),
                          decoder=lk.decoder, role=lk.role, path=lk.path)
            out.append(lk)
        return tuple(out)

    def _check_part_types(self, **given: Any) -> None:
        """Each part must be the model's own type: anything else would fail later as an
        AttributeError far from the mistake."""
        parts: tuple[tuple[str, type | tuple[type, ...], str], ...] = (
            ("plant", Plant, "a spikecert.model.Plant"),
            ("encoder", (AbstractEncoder, type(None), _Unset), "a spikecert.model.Encoder"),
            ("decoder", (Decoder, type(None), _Unset), "a spikecert.model.Decoder"),
            ("controller", (LTIController, ObserverController),
             "a spikecert.model.LTIController or ObserverController (or design_observer_controller(...))"),
            ("noise", Signal, "a spikecert.model.Signal (Signal.zero(n_y) for none)"),
            ("disturbance", Signal, "a spikecert.model.Signal (Signal.zero(n_d) for none)"),
            ("actuator", (ActuatorLink, type(None), _Unset), "a spikecert.model.ActuatorLink (None: u = u_c)"),
            ("links", (tuple, list, type(None)), "a tuple of spikecert.model.Link"),
        )
        for key, kind, expected in parts:
            value = given[key] if key in given else getattr(self, key)
            if isinstance(value, kind):
                continue
            raise SpecError(_type_found(value), path=key, expected=expected + _convert_hint(key, value))
        for k, lk in enumerate(given["links"] or ()):
            if not isinstance(lk, Link):
                raise SpecError(_type_found(lk), path=f"links[{k}]", expected="a spikecert.model.Link")
        if not isinstance(self.name, str):
            raise SpecError(_type_found(self.name), path="name", expected="a string")

    def signal_size(self, signal: str) -> int:
        """The number of channels of a signal of the loop (``SIGNALS``)."""
        p = self.plant
        if signal == "yhat":
            into = next((lk for lk in getattr(self, "links", ()) if lk.the_role.destination == "yhat"), None)
            return p.n_y if into is None or into.decoder is None else into.decoder.C.shape[0]
        return {"y": p.n_y, "uc": p.n_u, "u": p.n_u}[signal]

    def _check_sizes(self) -> None:
        p = self.plant
        if not any(lk.spiking for lk in self.links):
            raise SpecError("has no spiking link", path="links",
                            expected="a spiking link (" + " or ".join(lk.name for lk in self.links)
                                     + "; encoder + decoder), or several: spikecert certifies loops with spikes in "
                                       "them")
        for lk in self.links:
            word, size = SIGNALS[lk.the_role.source]
            n = self.signal_size(lk.the_role.source)
            if lk.encoder is not None and lk.encoder.n_y != n:
                raise SpecError(f"describes {lk.encoder.n_y} channels", path=lk.where("encoder"),
                                expected=f"one pair of neurons per {word} ({size} = {n})")
            f = lk.decoder
            if f is not None and f.B.shape[1] != n:
                raise SpecError(f"has {f.B.shape[1]} columns", path=lk.where("decoder.B"),
                                expected=f"{size} = {n} columns (one per encoded channel)")
            dest_word, dest_size = SIGNALS[lk.the_role.destination]
            if f is not None and lk.the_role.destination != "yhat" and f.C.shape[0] != self.signal_size(
                    lk.the_role.destination):
                m = self.signal_size(lk.the_role.destination)
                raise SpecError(f"has {f.C.shape[0]} rows", path=lk.where("decoder.C"),
                                expected=f"{dest_size} = {m} rows (the {dest_word}s)")
        if self.noise.n != p.n_y:
            raise SpecError(f"has {self.noise.n} channels", path="noise", expected=f"n_y = {p.n_y}")
        if self.disturbance.n != p.n_d:
            raise SpecError(f"has {self.disturbance.n} channels", path="disturbance",
                            expected=f"n_d = {p.n_d} (columns of plant.F)")
        c = self.controller
        n_yhat = self.signal_size("yhat")
        if isinstance(c, LTIController):
            if c.D.shape != (p.n_u, n_yhat):
                raise SpecError(f"is {c.D.shape[0]}x{c.D.shape[1]}", path="controller.D",
                                expected=f"n_u x n_yhat = {p.n_u}x{n_yhat}")
        else:
            filters = [lk for lk in self.state_order() if lk.decoder is not None or lk.the_role.listed_empty]
            n_aug = p.n_p + sum(0 if lk.decoder is None else lk.decoder.n_f for lk in filters)
            if c.K.shape != (p.n_u, n_aug):
                parts = " + ".join(["n_p"] + [f"n_{lk.the_role.symbol}" for lk in filters])
                raise SpecError(f"is {c.K.shape[0]}x{c.K.shape[1]}", path="controller.K",
                                expected=f"n_u x ({parts}) = {p.n_u}x{n_aug}")
            if c.L.shape[1] != n_yhat:
                raise SpecError(f"has {c.L.shape[1]} columns", path="controller.L",
                                expected=f"n_yhat = {n_yhat}")

    def _check_one_encoder_kind(self) -> None:
        """The spiking links of a loop share one encoder kind: their neurons are one stacked
        encoder (:attr:`spike_encoder`), which certify bounds and the simulator's kernel
        runs with one compiled scan/fire pair (:mod:`spikecert.model.encoders.base`)."""
        spiking = [(lk, lk.encoder) for lk in self.links if lk.encoder is not None]
        first, kind = spiking[0]
        for lk, enc in spiking[1:]:
            if type(enc) is not type(kind):
                raise SpecError(f"has an encoder of kind {enc.kind!r} and the {first.name} link one of kind "
                                f"{kind.kind!r}", path=lk.where("encoder"),
                                expected="one encoder kind for every spiking link of a loop (their neurons are "
                                         "one stacked encoder, certified and simulated as one)")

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

    # ----------------------------------------------------------------------- the links

    def link(self, name: str) -> Link:
        """The link named ``name`` (KeyError for another name)."""
        for lk in self.links:
            if lk.name == name:
                return lk
        raise KeyError(name)

    def link_into(self, destination: str) -> Link:
        """The link whose decoded signal is ``destination`` (``yhat``, ``u``)."""
        return next(lk for lk in self.links if lk.the_role.destination == destination)

    def state_order(self) -> tuple[Link, ...]:
        """The links in the order of their filter states in X = (x_p, filters, x_c): the
        series connection plant-input filter -> plant -> controller-input filter (THEORY
        section 7: X = (x_p, x_g, x_f, x_c))."""
        return tuple(self.link_into(dest) for dest in ("u", "yhat"))

    @property
    def spiking(self) -> tuple[Link, ...]:
        """Every spiking link, in stacking order (sensor first)."""
        return tuple(lk for lk in self.links if lk.spiking)

    @property
    def encoder(self) -> AbstractEncoder | None:
        """The sensor link's encoder (the keyword of version 0.2)."""
        return self.link_into(SENSOR.destination).encoder

    @property
    def decoder(self) -> Decoder | None:
        """The sensor link's decoder (the keyword of version 0.2)."""
        return self.link_into(SENSOR.destination).decoder

    @property
    def actuator(self) -> ActuatorLink | None:
        """The actuator link as the keyword of version 0.2 takes it (None: u = u_c)."""
        lk = self.link_into(ACTUATOR.destination)
        return None if lk.direct else ActuatorLink(encoder=lk.encoder, decoder=lk.decoder)

    @property
    def link_sizes(self) -> tuple[tuple[str, int], ...]:
        """(name, number of encoded channels) of every spiking link, in stacking order."""
        return tuple((lk.name, lk.encoder.n_y) for lk in self.spiking if lk.encoder is not None)

    @property
    def spike_encoder(self) -> AbstractEncoder:
        """Every neuron of every spiking link as one encoder (sensor channels first)."""
        return stacked_encoder(tuple(lk.encoder for lk in self.spiking if lk.encoder is not None))

    def with_threshold(self, delta: "float | ArrayLike") -> "ClosedLoop":
        """The same loop with the thresholds set to ``delta`` (a number for every neuron of
        every spiking link, or the stacked n x 2 per neuron, sensor rows first), keeping
        the amplitude ratios and the initial potentials as fractions of the threshold."""
        stacked = self.spike_encoder
        th_all = np.broadcast_to(np.asarray(delta, dtype=float), stacked.thresholds.shape).copy()
        links = []
        row = 0
        for lk in self.links:
            enc = lk.encoder
            if enc is not None:
                th = th_all[row:row + enc.n_y]
                row += enc.n_y
                enc = enc.with_thresholds(th, name=lk.where("encoder"))
                lk = Link(lk.name, encoder=enc, decoder=lk.decoder, role=lk.role, channel=lk.channel, path=lk.path)
            links.append(lk)
        return ClosedLoop(plant=self.plant, controller=self.controller, noise=self.noise,
                          disturbance=self.disturbance, name=self.name, links=tuple(links))

    def lower(self) -> "LoweredLoop":
        """The numeric closed loop: generic controller form, gain-absorbed decoders,
        and the target equilibrium (THEORY sections 1, 3 (check 0) and 7)."""
        return LoweredLoop.build(self)
