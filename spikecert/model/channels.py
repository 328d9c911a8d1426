"""What happens to a link's spikes between its encoder and its decoder, on the receiving
side (THEORY section 9 for the channels beyond the ideal one): the contract of a channel
kind and the registry of kinds, like :data:`spikecert.model.ENCODERS`.

A channel kind must implement:

1. **What it delivers**: :attr:`AbstractChannel.ideal`, True when every spike reaches the
   decoder at once and unchanged (the link of THEORY sections 1-7); a channel that
   delays, jitters or loses spikes says False and brings its own terms (THEORY 9).
2. **The parameters it reads from a spec**: :attr:`AbstractChannel.spec_keys`.
3. **Its kernel code**: :attr:`AbstractChannel.kernel_code`, what the simulator
   dispatches on (the ideal channel: the decoder jumps at the spike).

A new kind is one module (a subclass of :class:`AbstractChannel`) and one line of
:data:`CHANNELS`; a link refuses a channel that is not ideal (:class:`~spikecert.model.links.Link`)
until certify and simulate implement its terms.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

__all__ = ["AbstractChannel", "IdealChannel", "IDEAL", "CHANNELS"]


class AbstractChannel:
    """The base of every channel kind: the contract of the module docstring."""

    kind: ClassVar[str]
    kernel_code: ClassVar[int]
    spec_keys: ClassVar[dict[str, str]] = {}

    @property
    def ideal(self) -> bool:  # pragma: no cover - the contract
        raise NotImplementedError


@dataclass(frozen=True)
class IdealChannel(AbstractChannel):
    """Every spike reaches the decoder at the instant it is fired, with its amplitude."""

    kind: ClassVar[str] = "ideal"
    kernel_code: ClassVar[int] = 0

    @property
    def ideal(self) -> bool:
        return True


#: The channel of a link that names none.
IDEAL = IdealChannel()
#: The channel kinds, by name.
CHANNELS: dict[str, type[AbstractChannel]] = {"ideal": IdealChannel}
