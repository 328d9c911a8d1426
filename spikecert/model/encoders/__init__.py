"""Encoders behind one contract (:mod:`.base`), and the registry of their kinds, like
scipy's ``METHODS``: ``ENCODERS[kind]`` is the class a spec's ``encoder.kind`` names.

A new encoder kind is one module here (a subclass of :class:`AbstractEncoder`) and one
line of :data:`ENCODERS`; a kind with a compiled scan/fire pair of its own adds it to
:data:`spikecert.simulate.simulator.KERNEL_ENCODERS` under its ``kernel_code``, which is
all the simulator needs to run it (:mod:`.base`, item 5).
"""

from __future__ import annotations

from ...errors import SpecError
from .base import AbstractEncoder as AbstractEncoder
from .base import ErrorFunctional as ErrorFunctional
from .base import absorbed_gain as absorbed_gain
from .iaf import IntegrateAndFire as IntegrateAndFire
from .leaky import LeakyIntegrateAndFire as LeakyIntegrateAndFire
from .refractory import ClampedIntegrateAndFire as ClampedIntegrateAndFire
from .refractory import RefractoryIntegrateAndFire as RefractoryIntegrateAndFire

__all__ = ["AbstractEncoder", "IntegrateAndFire", "RefractoryIntegrateAndFire", "ClampedIntegrateAndFire",
           "ENCODERS", "DEFAULT_ENCODER",
           "encoder_kind", "absorbed_gain",
           "ErrorFunctional", "LeakyIntegrateAndFire"]

#: The encoder kinds, by the name a spec gives (``encoder.kind``).
ENCODERS: dict[str, type[AbstractEncoder]] = {"iaf": IntegrateAndFire,
                                              "iaf-refractory": RefractoryIntegrateAndFire,
                                              "lif": LeakyIntegrateAndFire}
ENCODERS["iaf-clamp"] = ClampedIntegrateAndFire
#: The kind of an encoder table without ``kind``.
DEFAULT_ENCODER = "iaf"


def encoder_kind(name: object, *, path: str = "encoder.kind") -> type[AbstractEncoder]:
    """The encoder class of kind ``name`` (SpecError naming ``path`` for another name)."""
    if not isinstance(name, str) or name not in ENCODERS:
        raise SpecError("is not a known encoder kind", path=path, found=name,
                        expected=" or ".join(f'"{k}"' for k in ENCODERS))
    return ENCODERS[name]
