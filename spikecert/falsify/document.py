"""The falsification document: per case, each claim's attained and certified values and
its witness, a reproducible input that ``spikecert simulate --replay`` runs again
(issue 10).  JSON format ``spikecert.falsification``, version :data:`FALSIFY_VERSION`;
schema: docs/schema/falsification.schema.json.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from .. import __version__
from ..cases import Threshold, case_key, case_label
from ..certify.result import from_jsonable, jsonable
from ..errors import SpecError

__all__ = ["FALSIFY_FORMAT", "FALSIFY_VERSION", "REPLAY_FORMAT", "REPLAY_VERSION", "SETTLED_TRANSIENT", "ClaimResult",
           "ClaimDetails", "NotMeasured", "UltimateDetails", "EnvelopeDetails", "DwellDetails", "claim_details",
           "CaseFalsification", "Falsification", "Witness"]

FALSIFY_FORMAT = "spikecert.falsification"
#: Version 2 (issue 24): witnesses carry the full initial state (x_g0, xi0 added), and the
#: ultimate bound says whether its window settled.  Version 1 is refused with a message.
FALSIFY_VERSION = 2
#: The document ``spikecert simulate --replay --json`` writes (docs/schema/replay.schema.json).
REPLAY_FORMAT = "spikecert.replay"
REPLAY_VERSION = 1

ClaimName = Literal["ultimate_bound", "envelope", "dwell_time"]

#: An ultimate bound's window is settled when the transient the certified envelope still
#: allows at its start is at most this fraction of the bound (:class:`ClaimResult`).
SETTLED_TRANSIENT = 0.1

#: What each claim's two numbers are, for tables and the report.
CLAIM_TEXT = {
    "ultimate_bound": "limsup |x_p|: window max late in a long run against the certified ultimate bound when the "
                      "window is settled (the transient the envelope still allows there is at most 10% of the bound: "
                      "above it is a warning, a finite window cannot refute a limsup); refuted only beyond the "
                      "finite-time certified statement, the envelope over the window (envelope(t0, |X0|)), which a "
                      "window inside the transient is compared with",
    "envelope": "|x_p(t)| <= envelope(t) (the certified family's minimum over its terms "
                "c_k exp(-sigma_k t)|X0| + b_k): |x_p(t*)| against the envelope at t*, the worst time",
    "dwell_time": "inter-spike time >= certified dwell time from t = 0: the smallest measured against it",
}


@dataclass(frozen=True)
class Witness:
    """A reproducible input: the case, the full initial hybrid state (x_p, x_g, x_f, x_c
    and the membrane potentials xi, n x 2 in absolute units; None for the baseline), the
    signals of the bounded channels (expressions in the spec's syntax, by channel name),
    the horizon and window simulated, and where the claim came closest (``t``,
    ``neuron``)."""

    threshold: Threshold | None
    x_p0: np.ndarray
    x_f0: np.ndarray
    x_c0: np.ndarray
    signals: tuple[tuple[str, str], ...]
    horizon: float
    window: tuple[float, float]
    t: float | None = None
    neuron: tuple[int, int] | None = None
    x_g0: np.ndarray = field(default_factory=lambda: np.zeros(0))
    xi0: np.ndarray | None = None

    @property
    def label(self) -> str:
        return case_label(self.threshold)

    def to_dict(self) -> dict:
        return jsonable(dict(case=self.label, thresholds=None if self.threshold is None else self.threshold.array,
                             **({} if self.threshold is None else self.threshold.links_json()),
                             x_p0=self.x_p0, x_g0=self.x_g0, x_f0=self.x_f0, x_c0=self.x_c0, xi0=self.xi0,
                             signals=[dict(channel=c, expression=e) for c, e in self.signals],
                             horizon=self.horizon, window=list(self.window), t=self.t,
                             neuron=None if self.neuron is None else list(self.neuron)))

    @classmethod
    def from_dict(cls, data: dict, where: str) -> Witness:
        try:
            return cls(threshold=Threshold.from_json_fields(data),
                       x_p0=np.asarray(data["x_p0"], float), x_f0=np.asarray(data["x_f0"], float),
                       x_c0=np.asarray(data["x_c0"], float), x_g0=np.asarray(data["x_g0"], float),
                       xi0=None if data["xi0"] is None else np.asarray(data["xi0"], float),
                       signals=tuple((str(s["channel"]), str(s["expression"])) for s in data.get("signals", [])),
                       horizon=float(data["horizon"]), window=(float(data["window"][0]), float(data["window"][1])),
                       t=from_jsonable(data.get("t")),
                       neuron=None if data.get("neuron") is None else (int(data["neuron"][0]), int(data["neuron"][1])))
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise SpecError(f"is not a witness ({type(exc).__name__}: {exc})", path=where) from None


@dataclass(frozen=True)
class NotMeasured:
    """The details of a claim that measured nothing: ``reason`` says why (the claim does
    not apply, no candidate in the certified initial set, no neuron fired twice, ...)."""

    reason: str

    def to_dict(self) -> dict:
        return dict(reason=self.reason)


@dataclass(frozen=True)
class UltimateDetails:
    """The details of an ultimate bound's claim: the witness's initial deviation
    ``x0_norm`` and the transient the envelope still allows at the window's start
    (``transient``, :func:`spikecert.falsify.core.transient_allowance`); for a long rerun
    of the search's candidates, the search's own window max ``search_window_max`` and the
    number of ``reruns`` (None otherwise, and not written)."""

    x0_norm: float
    transient: float
    search_window_max: float | None = None
    reruns: int | None = None

    def to_dict(self) -> dict:
        search = {} if self.reruns is None else dict(search_window_max=self.search_window_max, reruns=self.reruns)
        return jsonable(search | dict(x0_norm=self.x0_norm, transient=self.transient))


@dataclass(frozen=True)
class EnvelopeDetails:
    """The details of an envelope claim: the largest |x_p(t)| / envelope(t) found
    (``ratio``), the witness's initial deviation ``x0_norm`` and the certified envelope
    (its document, :meth:`spikecert.cases.Envelope.to_dict`; None without one)."""

    ratio: float | None
    x0_norm: float | None
    envelope: dict | None

    def to_dict(self) -> dict:
        return jsonable(dict(ratio=self.ratio, x0_norm=self.x0_norm, envelope=self.envelope))


@dataclass(frozen=True)
class DwellDetails:
    """The details of a dwell-time claim: the neuron (channel, sign) of the smallest
    inter-spike time, 1-based as printed, and the witness's initial deviation."""

    neuron: tuple[int, ...]
    x0_norm: float | None

    def to_dict(self) -> dict:
        return jsonable(dict(neuron=list(self.neuron), x0_norm=self.x0_norm))


#: A claim's details, one record per claim (or :class:`NotMeasured`).
ClaimDetails = NotMeasured | UltimateDetails | EnvelopeDetails | DwellDetails


def claim_details(claim: str, data: dict) -> ClaimDetails | None:
    """The record of a claim's ``details`` table: None for an empty one,
    :class:`NotMeasured` where it has a ``reason``, else the claim's own record; keys it
    does not know are not kept."""
    if not data:
        return None
    if "reason" in data:
        return NotMeasured(str(data["reason"]))
    if claim == "ultimate_bound":
        return UltimateDetails(x0_norm=from_jsonable(data.get("x0_norm")),
                               transient=from_jsonable(data.get("transient")),
                               search_window_max=from_jsonable(data.get("search_window_max")),
                               reruns=data.get("reruns"))
    if claim == "envelope":
        return EnvelopeDetails(ratio=from_jsonable(data.get("ratio")), x0_norm=from_jsonable(data.get("x0_norm")),
                               envelope=data.get("envelope"))
    return DwellDetails(neuron=tuple(data.get("neuron") or ()), x0_norm=from_jsonable(data.get("x0_norm")))


@dataclass(frozen=True)
class ClaimResult:
    """One claim of one case: ``attained`` by the witness and ``certified``.

    For the upper bounds (``ultimate_bound``, ``envelope``) the truth lies in
    [attained, certified]; for ``dwell_time`` in [certified, attained].

    The ultimate bound bounds limsup |x_p|; it is measured over a finite window [t0, t1]
    of a long run.  A limsup is never refuted by a finite run: the only certified
    finite-time statement there is the envelope over the window, ``window_envelope`` =
    envelope(t0, |X0|) (the family is nonincreasing in t; it covers the noise response's
    own transient too, which the ultimate bound, an exact steady-state amplitude for a
    known sinusoid, does not).  So the claim is ``beaten`` (a soundness bug) only when the
    window max exceeds ``window_envelope`` by more than ``allowance``.  The window is
    ``settled`` when the transient the envelope still allows there, envelope(t0, |X0|) -
    b, is at most :data:`SETTLED_TRANSIENT` of the ultimate bound: the attained value is
    then reported against the ultimate bound (``reference`` = ``certified``, the interval
    [attained, certified]), and a value above it is ``above_limsup``: a warning (above
    the limsup bound in a finite window; a longer horizon tells a late transient from a
    violation), never a proven bug.  A window inside the transient (or without a
    certified envelope) cannot test a limsup: its attained value is reported against the
    envelope over the window (``reference`` = ``window_envelope``; None without an
    envelope: nothing to compare).  The envelope and the dwell time hold at every t:
    always settled.

    ``gap`` is the factor between ``attained`` and ``reference`` (>= 1 when the witness
    stays within it); ``beaten`` says the witness refutes the certificate (a soundness
    bug): it goes beyond ``refuted_against`` (the window envelope for the ultimate bound,
    ``reference`` otherwise) by more than ``allowance``.  The allowance is the
    simulator's accuracy as the tool estimates it (its atol plus 1e-7 of the value,
    :func:`spikecert.falsify.core.accuracy`: a heuristic tied to the integrator's
    tolerances, not a proven bound on the integration error, THEORY 8); the dwell time has
    none (spike times are located to rounding, and ``simulate`` compares them exactly
    too).

    ``details``: the claim's own numbers (:class:`UltimateDetails`, :class:`EnvelopeDetails`,
    :class:`DwellDetails`), or why nothing was measured (:class:`NotMeasured`); None where
    none were recorded (a result built by hand), written as an empty table."""

    claim: ClaimName
    attained: float | None
    certified: float | None
    witness: Witness | None
    details: ClaimDetails | None = None
    allowance: float = 0.0
    settled: bool = True
    window_envelope: float | None = None

    @property
    def reference(self) -> float | None:
        """What ``attained`` is compared with: ``certified``, or for an ultimate bound
        measured inside the transient the envelope over its window."""
        return self.certified if self.settled else self.window_envelope

    @property
    def refuted_against(self) -> float | None:
        """What ``attained`` must exceed (by more than ``allowance``) to refute the
        certificate: for the ultimate bound the envelope over the window, the only
        finite-time certified statement (a limsup cannot be refuted by a finite run);
        ``reference`` for the other claims."""
        return self.window_envelope if self.claim == "ultimate_bound" else self.reference

    @property
    def above_limsup(self) -> bool:
        """A settled ultimate bound's window max above the certified limsup bound (beyond
        the allowance): a warning, not a refutation (a finite window can show a late
        transient, e.g. the noise response's own); confirm with a longer horizon."""
        a, u = self.attained, self.certified
        return (self.claim == "ultimate_bound" and self.settled and a is not None and u is not None
                and a > u + self.allowance)

    @property
    def gap(self) -> float | None:
        a, c = self.attained, self.reference
        if a is None or c is None:
            return None
        num, den = (a, c) if self.claim == "dwell_time" else (c, a)
        if den == 0:
            return math.inf if num > 0 else 1.0
        return num / den

    @property
    def x0_norm(self) -> float | None:
        """The witness's initial deviation |X0| (None where nothing was measured)."""
        return None if self.details is None or isinstance(self.details, NotMeasured) else self.details.x0_norm

    @property
    def beaten(self) -> bool:
        a, c = self.attained, self.refuted_against
        if a is None or c is None:
            return False
        return a < c if self.claim == "dwell_time" else a > c + self.allowance

    @property
    def interval(self) -> tuple[float, float] | None:
        """[lower, upper] bracket of the true worst case (of the window, for an ultimate
        bound whose window is not settled)."""
        a, c = self.attained, self.reference
        if a is None or c is None:
            return None
        return (c, a) if self.claim == "dwell_time" else (a, c)

    def to_dict(self) -> dict:
        return jsonable(dict(claim=self.claim, attained=self.attained, certified=self.certified,
                             settled=self.settled, window_envelope=self.window_envelope, compared_with=self.reference,
                             gap=self.gap, allowance=self.allowance, beaten=self.beaten,
                             above_limsup=self.above_limsup,
                             witness=None if self.witness is None else self.witness.to_dict(),
                             details={} if self.details is None else self.details.to_dict()))

    @classmethod
    def from_dict(cls, data: dict, where: str) -> ClaimResult:
        if data.get("claim") not in CLAIM_TEXT:
            raise SpecError("is not a known claim", path=f"{where}.claim", found=data.get("claim"),
                            expected=" | ".join(CLAIM_TEXT))
        w = data.get("witness")
        return cls(claim=data["claim"], attained=from_jsonable(data.get("attained")),
                   certified=from_jsonable(data.get("certified")),
                   witness=None if w is None else Witness.from_dict(w, f"{where}.witness"),
                   details=claim_details(data["claim"], data.get("details") or {}),
                   allowance=float(from_jsonable(data.get("allowance", 0.0))),
                   settled=bool(data.get("settled", True)),
                   window_envelope=from_jsonable(data.get("window_envelope")))


@dataclass(frozen=True)
class CaseFalsification:
    """Every claim of one case, and the search that produced them."""

    threshold: Threshold | None
    claims: tuple[ClaimResult, ...]
    evaluations: int
    wall_time_s: float

    @property
    def label(self) -> str:
        return case_label(self.threshold)

    @property
    def key(self):
        return case_key(self.threshold)

    def claim(self, name: str) -> ClaimResult | None:
        return next((c for c in self.claims if c.claim == name), None)

    def to_dict(self) -> dict:
        return jsonable(dict(case=self.label, delta=None if self.threshold is None else self.threshold.to_json(),
                             thresholds=None if self.threshold is None else self.threshold.array,
                             **({} if self.threshold is None else self.threshold.links_json()),
                             claims=[c.to_dict() for c in self.claims], evaluations=self.evaluations,
                             wall_time_s=self.wall_time_s))

    @classmethod
    def from_dict(cls, data: dict, where: str) -> CaseFalsification:
        return cls(threshold=Threshold.from_json_fields(data),
                   claims=tuple(ClaimResult.from_dict(c, f"{where}.claims[{k}]")
                                for k, c in enumerate(data.get("claims", []))),
                   evaluations=int(data.get("evaluations", 0)), wall_time_s=float(data.get("wall_time_s", 0.0)))


@dataclass(frozen=True)
class Falsification:
    """A falsify run of one spec: settings, search space and per-case claims."""

    name: str
    spec_sha256: str | None
    spec_path: str | None
    command: str
    seed: int
    budget: int
    horizon: float
    long_horizon: float
    window: tuple[float, float]
    t_after: float
    space: dict
    cases: tuple[CaseFalsification, ...]
    wall_time_s: float

    @property
    def beaten(self) -> list[tuple[CaseFalsification, ClaimResult]]:
        """Every (case, claim) a witness refutes."""
        return [(c, cl) for c in self.cases for cl in c.claims if cl.beaten]

    @property
    def above_limsup(self) -> list[tuple[CaseFalsification, ClaimResult]]:
        """Every (case, ultimate bound) whose settled window max is above the certified
        limsup bound without refuting it (:attr:`ClaimResult.above_limsup`): warnings."""
        return [(c, cl) for c in self.cases for cl in c.claims if cl.above_limsup and not cl.beaten]

    @property
    def status(self) -> str:
        return "counterexample" if self.beaten else "no_counterexample"

    def case(self, key) -> CaseFalsification | None:
        return next((c for c in self.cases if c.key == key), None)

    def to_dict(self) -> dict:
        return jsonable(dict(format=FALSIFY_FORMAT, version=FALSIFY_VERSION, spikecert=__version__, name=self.name,
                             spec_sha256=self.spec_sha256, spec_path=self.spec_path, command=self.command,
                             seed=self.seed, budget=self.budget, horizon=self.horizon, long_horizon=self.long_horizon,
                             window=list(self.window), envelope_after=self.t_after, search_space=self.space,
                             claims_measured=CLAIM_TEXT, status=self.status,
                             cases=[c.to_dict() for c in self.cases], wall_time_s=self.wall_time_s))

    @classmethod
    def from_dict(cls, data: Any, source: str = "falsification") -> Falsification:
        if not isinstance(data, dict) or data.get("format") != FALSIFY_FORMAT:
            raise SpecError("is not a falsification document", path=source,
                            expected=f'a JSON object with "format": "{FALSIFY_FORMAT}" (spikecert falsify --json)')
        if data.get("version") == 1:
            raise SpecError("has version 1 (spikecert 0.2): its witnesses lack the full initial state (the "
                            "potentials, the plant-input filter) and its ultimate bounds do not say whether their "
                            "window settled", path=source,
                            expected=f"version {FALSIFY_VERSION}: run spikecert falsify again")
        if data.get("version") != FALSIFY_VERSION:
            raise SpecError(f"has version {data.get('version')!r}", path=source,
                            expected=f"version {FALSIFY_VERSION} (written by this spikecert's falsify)")
        try:
            return cls(name=str(data["name"]), spec_sha256=data.get("spec_sha256"), spec_path=data.get("spec_path"),
                       command=str(data.get("command", "")), seed=int(data["seed"]), budget=int(data["budget"]),
                       horizon=float(data["horizon"]), long_horizon=float(data["long_horizon"]),
                       window=(float(data["window"][0]), float(data["window"][1])),
                       t_after=float(data["envelope_after"]), space=data.get("search_space") or {},
                       cases=tuple(CaseFalsification.from_dict(c, f"{source}: cases[{k}]")
                                   for k, c in enumerate(data["cases"])),
                       wall_time_s=float(data.get("wall_time_s", 0.0)))
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise SpecError(f"is not a falsification document ({type(exc).__name__}: {exc})", path=source) from None
