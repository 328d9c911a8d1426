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

from ..errors import SpecError
from ._checks import _type_found
from .channels import IDEAL, AbstractChannel
from .encoders import AbstractEncoder, IntegrateAndFire, absorbed_gain
from .parts import Decoder

__all__ = ["LinkWords", "Role", "ROLES", "SENSOR", "ACTUATOR", "Link", "Encoder", "ActuatorLink", "LINKS",
           "BEYOND_SEED", "absorbed_gain", "stacked_encoder"]


@dataclass(frozen=True)
class LinkWords:
    """How the checks of one link's filter (:func:`spikecert.certify.registry.link_checks`)
    name the link in their titles, conditions and texts: part of its :class:`~spikecert.model.Role`.
    ``{name}`` and ``{Name}`` in a field are the link's name; a role declared without
    words gets the defaults.

    Attributes
    ----------
    prefix
        Of its check ids: "" for the sensor (the ids of version 1), else ``<name>.``.
    filter
        What titles call its filter ("Decoder": "Decoder A_f is Hurwitz").
    spike
        What titles call its spikes ("Spike amplitude equals threshold").
    section
        Before the THEORY item ("7 / ": THEORY 7 / 3.1).
    tail
        Ends the summaries of docs/cli.md's table.
    gain
        The encoder gain in the amplitude summary.
    zeros_note
        Ends the zeros condition.
    plain
        The plain texts of its four checks (Hurwitz, amplitude, rank, zeros).
    """

    prefix: str = "{name}."
    filter: str = "{Name} filter"
    spike: str = "{Name} spike"
    section: str = "7 / "
    tail: str = ", spiking {name} link"
    gain: str = "gain"
    zeros_note: str = ""
    plain: tuple[str, str, str, str] = (
        "The {name} link's spike decoder filter is not stable (A_{s} has an eigenvalue with non-negative real part), "
        "so the error introduced by spiking its signal is not forgotten and can grow without bound.",
        "The {name} link's spike amplitudes do not match its thresholds (alpha = Delta, or one common ratio per "
        "channel). With mismatched ratios the encoder is not a gain and the bounds do not apply.",
        "The {name} filter's input matrix B_{s} loses rank: some channel of the {name} link never reaches its "
        "filter state.",
        "The {name} filter has a zero in the closed right half plane, so some signals are blocked or "
        "inverted-unstably on their way through the {name} link.",
    )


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
    words
        How its checks name it (:class:`~spikecert.model.links.LinkWords`); their
        ``prefix`` "" makes its check ids, seed constants and bound keys those of version 1
        (:attr:`~spikecert.model.Role.unprefixed`).
    """

    name: str
    source: str
    destination: str
    symbol: str
    error: str
    superscript: str = ""
    residual: str = ""
    listed_empty: bool = False
    words: LinkWords = LinkWords()

    @property
    def unprefixed(self) -> bool:
        """Whether a link of this role keeps the names of version 1 (the sensor's): check
        ids without ``<name>.``, seed constants without ``<name>_``."""
        return self.words.prefix == ""

    def prefix(self, link: str, sep: str = ".") -> str:
        """What the names of a link ``link`` of this role start with: "" when
        :attr:`unprefixed`, else ``<link><sep>``."""
        return "" if self.unprefixed else f"{link}{sep}"


SENSOR = Role("sensor", source="y", destination="yhat", symbol="f", error="y_hat_e", residual="decoder",
              listed_empty=True, words=LinkWords(
                  prefix="", filter="Decoder", spike="Spike", section="", tail="", gain="gain kappa",
                  zeros_note=" (no invariant zeros in the closed right half-plane)",
                  plain=("The spike decoder filter is not stable (A_f has an eigenvalue with non-negative real part), "
                         "so the error introduced by spiking is not forgotten and can grow without bound.",
                         "The spike amplitudes do not match the thresholds (alpha = Delta, or one common ratio per "
                         "channel). With mismatched ratios the encoder is not a gain and the bounds do not apply.",
                         "The decoder input matrix B_f loses rank: some measured channel never reaches the filter "
                         "state, so the controller cannot see it.",
                         "The decoder filter has a zero in the closed right half plane, so some signals are blocked "
                         "or inverted-unstably on their way to the controller.")))
ACTUATOR = Role("actuator", source="uc", destination="u", symbol="g", error="u_hat_e", superscript="^u",
                residual="actuator", words=LinkWords(
                    filter="Actuator filter", spike="Actuator spike",
                    plain=("The actuator's spike decoder filter is not stable (A_g has an eigenvalue with non-negative "
                           "real part), so the error introduced by spiking the control signal is not forgotten and "
                           "can grow without bound.",
                           "The actuator link's spike amplitudes do not match its thresholds (alpha = Delta, or one "
                           "common ratio per channel). With mismatched ratios the encoder is not a gain and the "
                           "bounds do not apply.",
                           "The actuator filter's input matrix B_g loses rank: some control channel never reaches "
                           "the actuator.",
                           "The actuator filter has a zero in the closed right half plane, so some control signals "
                           "are blocked or inverted-unstably on their way to the plant.")))
#: What a loop outside the seed's structure (THEORY 1-6: the sensor link spiking alone, no
#: other filter; :attr:`spikecert.model.LoweredLoop.seed_structure`) has, in messages.
BEYOND_SEED = f"a spiking {ACTUATOR.name} link, an {ACTUATOR.name} filter or no {SENSOR.name} filter"
#: Every role, by name, in the order a loop lists its links (and stacks their neurons).
ROLES: dict[str, Role] = {r.name: r for r in (SENSOR, ACTUATOR)}
#: The names of the links, in the order their neurons are stacked (THEORY section 7).
LINKS = tuple(ROLES)


#: The integrate-and-fire encoder under its name of 0.2 (the only encoder kind then).
Encoder = IntegrateAndFire


@dataclass(frozen=True)
class Link:
    """One link of the loop: ``encoder`` (None: the source signal is fed continuously; an
    :class:`~spikecert.model.AbstractEncoder`), ``channel`` (what the spikes meet
    on their way, :data:`~spikecert.model.CHANNELS`; default the ideal one),
    ``decoder`` (None: the destination signal is the source itself; only for a continuous
    link, spikes need a filter to decode them) in its ``role`` (default: the role named
    ``name``, :data:`ROLES`).

    ``path`` is where the link is declared, for error messages (default ``links.<name>``;
    ``""`` for a sensor link given as ``ClosedLoop(encoder=..., decoder=...)``); it is not
    part of what the link is (not compared, not in a fingerprint).
    """

    name: str
    encoder: AbstractEncoder | None = None
    channel: AbstractChannel = IDEAL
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
        if self.encoder is not None and not isinstance(self.encoder, AbstractEncoder):
            raise SpecError(_type_found(self.encoder), path=self.where("encoder"),
                            expected="a spikecert.model.Encoder, or None for a continuous link")
        if not isinstance(self.channel, AbstractChannel):
            raise SpecError(_type_found(self.channel), path=self.where("channel"),
                            expected="a channel of spikecert.model.CHANNELS")
        if not self.channel.ideal:  # certify and simulate know the terms of the ideal channel only
            raise SpecError(f"is of kind {self.channel.kind!r}, which certify and simulate do not implement yet",
                            path=self.where("channel"), expected='the ideal channel ("ideal")')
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

    encoder: AbstractEncoder | None = None
    decoder: Decoder | None = None

    def __post_init__(self) -> None:
        self.link()  # the link's own checks, at the place the spec gives it

    def link(self) -> Link:
        """The link it declares."""
        return Link(ACTUATOR.name, encoder=self.encoder, decoder=self.decoder, role=ACTUATOR)

    @property
    def spiking(self) -> bool:
        return self.encoder is not None


def stacked_encoder(encoders: "tuple[AbstractEncoder, ...]") -> AbstractEncoder:
    """One encoder whose rows are the rows of ``encoders`` in order (the neurons of every
    spiking link, in the order of the loop's links: sensor channels first), of their one
    kind (:class:`~spikecert.model.ClosedLoop` refuses links of two kinds)."""
    if len(encoders) == 1:
        return encoders[0]
    kind = type(encoders[0])
    assert all(type(e) is kind for e in encoders), "a loop's spiking links share one encoder kind"
    return kind.stack(encoders)
