"""Typed records of a bound entry: the tight constants (``tight``) and the route's numbers
(``details``) of :class:`~spikecert.certify.BoundEntry` (issue 25).

One record per kind, built where it is computed (:mod:`spikecert.certify.routes`) and read
by attribute (like python-control's ``TimeResponseData``):

- the tight constants: :class:`SpikeError` (a spiking link's decoded spike error),
  :class:`EboxTight` (the E-box route's), :class:`LmiTight` (the ISS-LMI route's), and
  :class:`Tight`, the entry's, which holds them;
- the numbers of the routes: :class:`LimsupRefinement`, :class:`EboxDetails`,
  :class:`RegionInvariance`, :class:`LmiDetails`, :class:`RouteSummary`,
  :class:`FamilySummary`, and :class:`BoundDetails`, the entry's, which holds them.

Each record's ``to_dict`` is its part of the certificate JSON document (version 2, the
keys and their order as they were when these were free-form dicts; a field that is None
writes no key unless its docstring says otherwise), and ``from_dict`` reads it back (from
a certificate document, the certificate cache, ``certify --attained``): keys it does not
know are not kept.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..model.links import ROLES

__all__ = ["SpikeError", "EboxTight", "LmiTight", "Tight", "LimsupRefinement", "LostCharge", "EboxDetails",
           "RegionInvariance", "LmiDetails", "RouteSummary", "FamilySummary", "BoundDetails"]


def _json(value: Any) -> Any:
    from .result import jsonable  # result.py imports this module

    return jsonable(value)


def _read(value: Any) -> Any:
    """A number (or list of numbers) of a document: "inf", "-inf", "nan" back to floats."""
    from .result import from_jsonable  # result.py imports this module

    return from_jsonable(value)


def _array(value: Any) -> np.ndarray | None:
    return None if value is None else np.asarray(_read(value), dtype=float)


def _kept(pairs: Mapping[str, Any]) -> dict:
    """The pairs whose value is not None, in order."""
    return {k: v for k, v in pairs.items() if v is not None}


# --------------------------------------------------------------------------- tight constants


@dataclass(frozen=True)
class SpikeError:
    """A spiking link's decoded spike error, bounded componentwise at its destination
    (THEORY 2, ``spikecert.certify.bounds.spike_error_bound``).

    Attributes
    ----------
    error
        The role's name of the error (``error`` of :class:`spikecert.model.Role`:
        ``y_hat_e`` for the sensor link, ``u_hat_e`` for the link into the plant); the keys
        of the document are ``<error>_bound`` and ``<error>_norm``.
    bound
        sup_t |e_i(t)| per component (zero for the continuous baseline).
    norm
        The Euclidean norm of ``bound``.
    """

    error: str
    bound: np.ndarray
    norm: float

    def to_dict(self) -> dict:
        return _json({f"{self.error}_bound": self.bound, f"{self.error}_norm": self.norm})

    @classmethod
    def all_in(cls, data: Mapping[str, Any]) -> tuple[SpikeError, ...]:
        """Every spike error of a ``tight`` table (each ``<error>_norm`` with its
        ``<error>_bound``), in the table's order."""
        errors = [k[:-len("_norm")] for k in data if k.endswith("_norm") and k[:-len("_norm")] + "_bound" in data]
        return tuple(cls(e, np.asarray(_read(data[f"{e}_bound"]), dtype=float), _read(data[f"{e}_norm"]))
                     for e in errors)


@dataclass(frozen=True)
class EboxTight:
    """The E-box route's tight constants of one case (THEORY 4, ``ebox_route``), each per
    component of x_p unless said otherwise.

    Attributes
    ----------
    x_p_spike_part
        The spike error's part of the bound (the E-box response).
    x_p_noise_limsup, x_p_noise_sup
        The noise's part, as t -> infinity and for all t.
    x_p_disturbance_limsup, x_p_disturbance_sup
        The disturbance's part, likewise.
    x_p_equilibrium_offset_sup
        The target's constant offset's part (THEORY 3.0); None without an offset.
    x_p_spike_part_refined
        The spike part after the limsup refinements (THEORY 4.2); None where none applied.
    y_deviation_limsup
        The refinement's limsup bound on |y - y_0| per output; None where none applied.
    x_p_componentwise_limsup
        The ultimate bound per component; None where the small-gain closure failed.
    y_reach_all
        A bound on |y_i(t)| for all t, per encoded row (LTI loops with initial
        conditions; the dwell time from t = 0); None otherwise.
    sector_terms_limsup
        limsup |z_k| of the sector terms (nonlinear loops whose closure holds); None
        for an LTI loop.
    """

    x_p_spike_part: np.ndarray
    x_p_noise_limsup: np.ndarray
    x_p_noise_sup: np.ndarray
    x_p_disturbance_limsup: np.ndarray
    x_p_disturbance_sup: np.ndarray
    x_p_equilibrium_offset_sup: np.ndarray | None = None
    x_p_spike_part_refined: np.ndarray | None = None
    y_deviation_limsup: np.ndarray | None = None
    x_p_componentwise_limsup: np.ndarray | None = None
    y_reach_all: np.ndarray | None = None
    sector_terms_limsup: np.ndarray | None = None

    #: The keys of the document, in order (the field names).
    KEYS = ("x_p_spike_part", "x_p_noise_limsup", "x_p_noise_sup", "x_p_disturbance_limsup", "x_p_disturbance_sup",
            "x_p_equilibrium_offset_sup", "x_p_spike_part_refined", "y_deviation_limsup", "x_p_componentwise_limsup",
            "y_reach_all", "sector_terms_limsup")

    def to_dict(self) -> dict:
        return _json(_kept({k: getattr(self, k) for k in self.KEYS}))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> EboxTight:
        return cls(**{k: _array(data.get(k)) for k in cls.KEYS})  # type: ignore[arg-type]


@dataclass(frozen=True)
class LmiTight:
    """The ISS-LMI route's tight constants of one case (THEORY 4, ``lmi_route``).

    Attributes
    ----------
    controller_input
        The spike error of the link into the controller input (zero where that link does
        not spike or for the baseline).
    filtered_noise_limsup, filtered_noise_sup
        The prefiltered noise at the controller input, per component, as t -> infinity
        and for all t.
    others
        Each other spiking link's spike error at its destination.
    s_reach_lim
        limsup bound of each encoded row (loops not of the seed's structure, THEORY 7);
        None otherwise.
    y_reach_all
        A bound on each encoded row for all t (with initial conditions); None otherwise.
    """

    controller_input: SpikeError
    filtered_noise_limsup: np.ndarray
    filtered_noise_sup: np.ndarray
    others: tuple[SpikeError, ...] = ()
    s_reach_lim: np.ndarray | None = None
    y_reach_all: np.ndarray | None = None

    @property
    def spike_errors(self) -> tuple[SpikeError, ...]:
        """The controller input's spike error, then the others."""
        return (self.controller_input, *self.others)

    def to_dict(self) -> dict:
        return _json(self.controller_input.to_dict() | dict(filtered_noise_limsup=self.filtered_noise_limsup,
                                                            filtered_noise_sup=self.filtered_noise_sup)
                     | {k: v for e in self.others for k, v in e.to_dict().items()}
                     | _kept(dict(s_reach_lim=self.s_reach_lim, y_reach_all=self.y_reach_all)))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> LmiTight:
        """The LMI's part of a ``tight`` table (which has ``filtered_noise_limsup``): the
        spike error of the role whose destination is the controller input
        (:data:`spikecert.model.ROLES`) is ``controller_input`` (the first one where
        none is), the others follow in the table's order."""
        errors = SpikeError.all_in(data)
        into = {r.error for r in ROLES.values() if r.destination == "yhat"}  # the controller input's
        first = next((e for e in errors if e.error in into), errors[0])
        others = [e for e in errors if e is not first]
        return cls(controller_input=first,
                   filtered_noise_limsup=np.asarray(_read(data["filtered_noise_limsup"]), float),
                   filtered_noise_sup=np.asarray(_read(data["filtered_noise_sup"]), float), others=tuple(others),
                   s_reach_lim=_array(data.get("s_reach_lim")), y_reach_all=_array(data.get("y_reach_all")))


@dataclass(frozen=True)
class Tight:
    """The tight constants of one case (``tight`` of :class:`~spikecert.certify.BoundEntry`):
    what each route used and every spiking
    link's spike error.  Empty (every field None) where no route ran.

    Attributes
    ----------
    ebox
        The E-box route's constants (:class:`EboxTight`); None where it did not run.
    lmi
        The ISS-LMI route's constants (:class:`LmiTight`); None where it did not run (an
        LTI loop).
    spike_errors
        Every spiking link's spike error (:class:`SpikeError`), in the loop's order;
        empty for the baseline.  In a document read back, those of a loop the LMI route
        ran for are in :attr:`LmiTight.spike_errors
        <spikecert.certify.records.LmiTight.spike_errors>` (the same numbers, written
        once).

    Notes
    -----
    The document's ``tight`` table is the LMI route's constants, then the E-box route's
    (a key of both takes the E-box route's value in the LMI's place), then the spike
    errors (likewise).
    """

    ebox: EboxTight | None = None
    lmi: LmiTight | None = None
    spike_errors: tuple[SpikeError, ...] = ()

    def spike_error(self, error: str) -> SpikeError | None:
        """The spike error named ``error`` (``y_hat_e``, ``u_hat_e``, ...), or None."""
        every = (*self.spike_errors, *(() if self.lmi is None else self.lmi.spike_errors))
        return next((e for e in every if e.error == error), None)

    def spike_norm(self, error: str) -> float | None:
        """The norm of the spike error named ``error``, or None where there is none."""
        found = self.spike_error(error)
        return None if found is None else found.norm

    @property
    def y_reach_all(self) -> np.ndarray | None:
        """The bound on each encoded row for all t: the E-box route's where it has one,
        else the LMI route's (None when neither has one)."""
        if self.ebox is not None and self.ebox.y_reach_all is not None:
            return self.ebox.y_reach_all
        return None if self.lmi is None else self.lmi.y_reach_all

    def to_dict(self) -> dict:
        out: dict = {}
        for part in (self.lmi, self.ebox, *self.spike_errors):
            if part is not None:
                out.update(part.to_dict())
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Tight:
        """The record of a ``tight`` table: the LMI's part where it has
        ``filtered_noise_limsup``, the E-box route's where it has ``x_p_spike_part``."""
        lmi = LmiTight.from_dict(data) if "filtered_noise_limsup" in data else None
        ebox = EboxTight.from_dict(data) if "x_p_spike_part" in data else None
        if lmi is not None and ebox is not None and lmi.y_reach_all is not None:
            ebox = EboxTight(**{k: getattr(ebox, k) for k in EboxTight.KEYS if k != "y_reach_all"})
        return cls(ebox=ebox, lmi=lmi, spike_errors=() if lmi is not None else SpikeError.all_in(data))


# --------------------------------------------------------------------------- details


@dataclass(frozen=True)
class LimsupRefinement:
    """The limsup refinements of the E-box route's ultimate bound (THEORY 4.2).

    Attributes
    ----------
    applied
        Whether a refinement applied; when not, ``reason`` says why and no other field
        is written.
    reason
        Why none applied (None when one did).
    offset_channels
        The outputs (1-based) that keep one sign once the transient has decayed (fire
        periodically), with per channel ``lower_bound_abs_y`` (a lower bound on |y|),
        ``period_bound`` and ``derivative_bound``.
    rate_channels
        The outputs (1-based) whose spikes are rate-limited, with per channel
        ``limsup_abs_y_bound``.
    rounds
        The fixed-point rounds.
    ebox_ultimate_bound
        The ultimate bound before the refinements.
    """

    applied: bool
    reason: str | None = None
    offset_channels: tuple[int, ...] = ()
    lower_bound_abs_y: tuple[float, ...] = ()
    period_bound: tuple[float, ...] = ()
    derivative_bound: tuple[float, ...] = ()
    rate_channels: tuple[int, ...] = ()
    limsup_abs_y_bound: tuple[float, ...] = ()
    rounds: int | None = None
    ebox_ultimate_bound: float | None = None

    _APPLIED = ("offset_channels", "lower_bound_abs_y", "period_bound", "derivative_bound", "rate_channels",
                "limsup_abs_y_bound", "rounds", "ebox_ultimate_bound")

    def to_dict(self) -> dict:
        if not self.applied:
            return _json(dict(applied=False, reason=self.reason))
        return _json(dict(applied=True) | {k: getattr(self, k) for k in self._APPLIED})

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> LimsupRefinement:
        if not data.get("applied"):
            return cls(applied=False, reason=data.get("reason"))
        lists = {k: tuple(_read(data.get(k) or ())) for k in cls._APPLIED[:6]}
        return cls(applied=True, **lists, rounds=data.get("rounds"),  # type: ignore[arg-type]
                   ebox_ultimate_bound=_read(data.get("ebox_ultimate_bound")))


@dataclass(frozen=True)
class LostCharge:
    """The clamped refractory encoder's lost charge in one case (THEORY 9.1.4,
    :func:`spikecert.certify.linkterms.clamp_terms`).

    Attributes
    ----------
    status
        The all-time fixed point's status: "closed", "diverged", "not converged", "not
        strict" (:class:`~spikecert.certify.linkterms.FixedPoint`), or why it was not
        computed.
    rounds
        Its rounds.
    margin
        min (Y - Phi(Y)) / Y of its verification (> 0 closes); None when not verified.
    initial_radius
        The initial set's radius |X0|max it was closed for.
    certified_radius
        The largest radius whose fixed point closes (bisection); None when not computed.
    y_all, y_limsup
        Per encoded row: the all-time bound on |S X| (the closed fixed point) and the
        limsup bound iterated down from it; None without a closure.
    x_p_all, x_p_limsup
        The lost charge's part of the all-time and limsup bounds per component of x_p.
    """

    status: str
    rounds: int = 0
    margin: float | None = None
    initial_radius: float | None = None
    certified_radius: float | None = None
    y_all: np.ndarray | None = None
    y_limsup: np.ndarray | None = None
    x_p_all: np.ndarray | None = None
    x_p_limsup: np.ndarray | None = None

    KEYS = ("status", "rounds", "margin", "initial_radius", "certified_radius", "y_all", "y_limsup", "x_p_all",
            "x_p_limsup")

    @property
    def closed(self) -> bool:
        return self.status == "closed"

    def to_dict(self) -> dict:
        return _json(_kept({k: getattr(self, k) for k in self.KEYS}))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> LostCharge:
        def num(key: str) -> float | None:
            return None if data.get(key) is None else float(_read(data[key]))
        return cls(status=str(data["status"]), rounds=int(data.get("rounds", 0)), margin=num("margin"),
                   initial_radius=num("initial_radius"), certified_radius=num("certified_radius"),
                   **{k: _array(data.get(k)) for k in ("y_all", "y_limsup", "x_p_all", "x_p_limsup")})


@dataclass(frozen=True)
class EboxDetails:
    """The E-box route's numbers of one case.

    Attributes
    ----------
    peak_route
        The route in words (the refinements used), or why its small-gain closure failed.
    limsup_refinement
        The refinements (:class:`LimsupRefinement`); None where none was tried.
    lost_charge
        A clamped refractory encoder's lost charge (:class:`LostCharge`); None for
        every other encoder.
    """

    peak_route: str
    limsup_refinement: LimsupRefinement | None = None
    lost_charge: LostCharge | None = None

    def to_dict(self) -> dict:
        return ({} if self.limsup_refinement is None else {"limsup_refinement": self.limsup_refinement.to_dict()}) \
            | ({} if self.lost_charge is None else {"lost_charge": self.lost_charge.to_dict()}) \
            | {"peak_route": self.peak_route}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> EboxDetails:
        ref = data.get("limsup_refinement")
        lost = data.get("lost_charge")
        return cls(peak_route=str(data["peak_route"]),
                   limsup_refinement=None if ref is None else LimsupRefinement.from_dict(ref),
                   lost_charge=None if lost is None else LostCharge.from_dict(lost))


@dataclass(frozen=True)
class RegionInvariance:
    """Whether trajectories stay where a Lipschitz constant proven on a region holds
    (THEORY 4, the ``region_invariance`` check; ``routes._region_invariance``).

    Attributes
    ----------
    proven
        Whether they do.
    detail
        What was found, in words.
    advice
        What to try (where it is not proven for a reason the user can change); None
        otherwise.
    level
        c_max: the largest level of V = X'PX whose ellipsoid lies inside every region;
        None (with every field below) where no verified solution was found.
    ultimate_level
        b_V, the level of the ultimate set.
    initial_level_max
        The largest V(0) over the spec's initial conditions (0 without any).
    limiting
        The region that limits ``level``.
    initial_ball_radius
        The radius of the ball |X0| < r inside the certified initial set.
    decay_rate
        lambda of the solution used.
    P
        Its matrix P: the certified initial set is {X0 : X0'P X0 < level}.
    regions
        The regions, in words.
    """

    proven: bool
    detail: str
    advice: str | None = None
    level: float | None = None
    ultimate_level: float | None = None
    initial_level_max: float | None = None
    limiting: str | None = None
    initial_ball_radius: float | None = None
    decay_rate: float | None = None
    P: np.ndarray | None = None
    regions: str | None = None

    _FOUND = ("level", "ultimate_level", "initial_level_max", "limiting", "initial_ball_radius", "decay_rate", "P",
              "regions")

    def to_dict(self) -> dict:
        found = {} if self.level is None else {k: getattr(self, k) for k in self._FOUND}
        return _json(found | dict(proven=self.proven, detail=self.detail) | _kept(dict(advice=self.advice)))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RegionInvariance:
        found = {k: _read(data.get(k)) for k in cls._FOUND if k != "P"}
        return cls(proven=bool(data["proven"]), detail=str(data.get("detail", "")), advice=data.get("advice"),
                   P=_array(data.get("P")), **found)


@dataclass(frozen=True)
class LmiDetails:
    """The ISS-LMI route's numbers of one case (THEORY 4).

    Attributes
    ----------
    region_invariance
        Whether trajectories stay in the regions of local Lipschitz constants
        (:class:`RegionInvariance`); None where every constant holds on the whole line.
    decay_rate
        lambda of the solution used; None (with every field below, and nothing but
        ``region_invariance`` written) where the route has no bound: no verified
        solution, or the region assumption not proven.
    mu
        Its input gains mu_g.
    output_gain, p_max
        Its output gain and lambda_max(P).
    lmi
        The verification's message.
    solves
        The decay rates tried.
    lmi_ultimate_bound
        The route's ultimate bound.
    transient_solutions
        The further solutions tried for the envelope's transient.
    """

    region_invariance: RegionInvariance | None = None
    decay_rate: float | None = None
    mu: np.ndarray | None = None
    output_gain: float | None = None
    p_max: float | None = None
    lmi: str | None = None
    solves: int | None = None
    lmi_ultimate_bound: float | None = None
    transient_solutions: int | None = None

    def to_dict(self) -> dict:
        inv = None if self.region_invariance is None else self.region_invariance.to_dict()
        if self.decay_rate is None:
            return {} if inv is None else {"region_invariance": inv}
        return _json(dict(decay_rate=self.decay_rate, mu=self.mu, output_gain=self.output_gain, p_max=self.p_max,
                          lmi=self.lmi, solves=self.solves, region_invariance=inv,
                          lmi_ultimate_bound=self.lmi_ultimate_bound, transient_solutions=self.transient_solutions))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> LmiDetails:
        inv = data.get("region_invariance")
        return cls(region_invariance=None if inv is None else RegionInvariance.from_dict(inv),
                   decay_rate=_read(data.get("decay_rate")), mu=_array(data.get("mu")),
                   output_gain=_read(data.get("output_gain")), p_max=_read(data.get("p_max")), lmi=data.get("lmi"),
                   solves=data.get("solves"), lmi_ultimate_bound=_read(data.get("lmi_ultimate_bound")),
                   transient_solutions=data.get("transient_solutions"))


@dataclass(frozen=True)
class RouteSummary:
    """What one bound route found for one case (written whether or not it won).

    Attributes
    ----------
    route
        Its name in :data:`spikecert.certify.routes.ROUTES`.
    ultimate_bound_xp
        Its ultimate bound; None where it gives none.
    has_envelope
        Whether it gives an envelope.
    failure
        Why it gives no bound or envelope; None when it gives both (or the E-box
        route's ultimate bound alone, for a nonlinear loop).
    """

    route: str
    ultimate_bound_xp: float | None
    has_envelope: bool
    failure: str | None

    def to_dict(self) -> dict:
        return _json(dict(route=self.route, ultimate_bound_xp=self.ultimate_bound_xp, has_envelope=self.has_envelope,
                          failure=self.failure))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RouteSummary:
        return cls(route=str(data["route"]), ultimate_bound_xp=_read(data.get("ultimate_bound_xp")),
                   has_envelope=bool(data.get("has_envelope")), failure=data.get("failure"))


@dataclass(frozen=True)
class FamilySummary:
    """The envelope family of one case at a few times (``routes.FAMILY_REPORT_TIMES`` and
    t_ref), for the largest initial deviation.

    Attributes
    ----------
    terms
        The family's number of terms.
    x0_norm
        |X0|max (1 without initial conditions).
    times
        The times (s).
    family, primary
        The family's value and its primary term's at each time.
    """

    terms: int
    x0_norm: float
    times: tuple[float, ...]
    family: tuple[float, ...]
    primary: tuple[float, ...]

    def to_dict(self) -> dict:
        return _json(dict(terms=self.terms, x0_norm=self.x0_norm, times=self.times, family=self.family,
                          primary=self.primary))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> FamilySummary:
        return cls(terms=int(data["terms"]), x0_norm=_read(data["x0_norm"]), times=tuple(_read(data["times"])),
                   family=tuple(_read(data["family"])), primary=tuple(_read(data["primary"])))


@dataclass(frozen=True)
class BoundDetails:
    """The numbers of the routes of one case (``details`` of
    :class:`~spikecert.certify.BoundEntry`), and why it has no bound.

    Attributes
    ----------
    ebox
        The E-box route's (:class:`EboxDetails`); None where it did not run.
    lmi
        The ISS-LMI route's (:class:`LmiDetails`); None where it did not run.
    routes
        What each route found (:class:`RouteSummary`), in the order they ran; None
        where none ran (an assumption failed, or the analysis had no sound number).
    reason
        Why a bound, an envelope or a dwell time is missing; None when nothing is.
    overflow
        The thresholds that make the bounds overflow floating point, in words; None
        otherwise.
    envelope_family
        The envelope family at a few times (:class:`FamilySummary`); None without an
        envelope.

    Notes
    -----
    The document's ``details`` table is the E-box route's keys, the LMI route's, then
    ``routes``, ``reason``, ``overflow`` and ``envelope_family``.
    """

    ebox: EboxDetails | None = None
    lmi: LmiDetails | None = None
    routes: tuple[RouteSummary, ...] | None = None
    reason: str | None = None
    overflow: str | None = None
    envelope_family: FamilySummary | None = None

    @property
    def region_invariance(self) -> RegionInvariance | None:
        """The LMI route's region invariance (None where it has none)."""
        return None if self.lmi is None else self.lmi.region_invariance

    @property
    def limsup_refinement(self) -> LimsupRefinement | None:
        """The E-box route's limsup refinements (None where none was tried)."""
        return None if self.ebox is None else self.ebox.limsup_refinement

    def to_dict(self) -> dict:
        out = ({} if self.ebox is None else self.ebox.to_dict()) | ({} if self.lmi is None else self.lmi.to_dict())
        if self.routes is not None:
            out["routes"] = [r.to_dict() for r in self.routes]
        out |= _kept(dict(reason=self.reason, overflow=self.overflow))
        if self.envelope_family is not None:
            out["envelope_family"] = self.envelope_family.to_dict()
        return _json(out)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> BoundDetails:
        """The record of a ``details`` table: the E-box route's part where it has
        ``peak_route``, the LMI route's where it has ``decay_rate`` or
        ``region_invariance``."""
        routes, family = data.get("routes"), data.get("envelope_family")
        lmi = "decay_rate" in data or "region_invariance" in data
        return cls(ebox=EboxDetails.from_dict(data) if "peak_route" in data else None,
                   lmi=LmiDetails.from_dict(data) if lmi else None,
                   routes=None if routes is None else tuple(RouteSummary.from_dict(r) for r in routes),
                   reason=data.get("reason"), overflow=data.get("overflow"),
                   envelope_family=None if family is None else FamilySummary.from_dict(family))
