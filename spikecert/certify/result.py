"""Structured certificate results: one :class:`CheckResult` per condition."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

from ..cases import Case, CaseKey, Envelope, MissingBoundError, Threshold, case_key, case_label
from .records import BoundDetails, Tight

__all__ = ["NON_FINITE_TEXT", "from_jsonable", "CERTIFICATE_READ_VERSIONS",
           "CERTIFICATE_FORMAT", "CERTIFICATE_VERSION", "Status", "Verdict", "VERDICT_TEXT", "CheckResult",
           "BoundEntry", "Certificate", "jsonable"]

Status = Literal["pass", "fail", "warn", "skip"]


#: How :func:`jsonable` writes non-finite floats (JSON has no inf or NaN).
NON_FINITE_TEXT = ("inf", "-inf", "nan")


def jsonable(value: Any) -> Any:
    """Convert numpy scalars/arrays, complex and non-finite floats to JSON-safe values."""
    import numpy as np

    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, complex) or isinstance(value, np.complexfloating):
        c = complex(value)
        return {"re": jsonable(c.real), "im": jsonable(c.imag)} if c.imag else jsonable(c.real)
    if isinstance(value, (float, np.floating)):
        f = float(value)
        if math.isnan(f):
            return "nan"
        if math.isinf(f):
            return "inf" if f > 0 else "-inf"
        return f
    return value


@dataclass(frozen=True)
class CheckResult:
    """The outcome of one condition of THEORY section 3.

    Attributes
    ----------
    id
        Stable identifier, e.g. ``decoder_hurwitz``.
    title
        Human-readable name.
    status
        ``pass``, ``fail``, ``warn`` (holds with a caveat) or ``skip`` (does not apply;
        ``detail`` says why).
    margin
        The numeric margin (positive = satisfied), or ``None`` where none applies.
    detail
        What was found, in words and numbers.
    condition
        The condition implemented, with its THEORY reference.
    data
        Extra numbers (eigenvalues, zeros, gains, ...), JSON-serialisable.
    witness
        What re-derives the result without search (``spikecert verify``, THEORY "The
        checker"), e.g. the LMI solution of ``iss_lmi``; written to the certificate's
        ``witnesses`` block, not to the check's entry.  Empty where the check has none.
    """

    id: str
    title: str
    status: Status
    margin: float | None
    detail: str
    condition: str
    data: dict = field(default_factory=dict)
    witness: dict = field(default_factory=dict, compare=False, repr=False)

    def to_dict(self) -> dict:
        return jsonable({k: v for k, v in asdict(self).items() if k != "witness"})

    @classmethod
    def from_dict(cls, data: dict, witness: dict | None = None) -> CheckResult:
        return cls(id=data["id"], title=data["title"], status=data["status"], margin=from_jsonable(data.get("margin")),
                   detail=data.get("detail", ""), condition=data.get("condition", ""), data=data.get("data") or {},
                   witness=witness or {})


@dataclass(frozen=True)
class Attained:
    """What a falsify run attained for one case: the lower ends of its two-sided
    certificate (issue 10; :mod:`spikecert.falsify`).

    ``ultimate_bound``: a window max of |x_p| late in a long run (the truth limsup lies in
    [this, the certified bound]); ``envelope_ratio``: the largest |x_p(t)| / envelope(t)
    found after the falsification's ``envelope_after`` (in [this, 1]);
    ``dwell_time``: the smallest measured inter-spike time of the neuron closest to its
    certified dwell time, with that certified value (the truth lies in [certified, this]).
    None where the run measured nothing.  ``source``: the falsification document.
    ``ultimate_allowance``: how far ``ultimate_bound`` may exceed the certified envelope
    over its window, ``ultimate_window_envelope``, and be no counterexample (the
    simulator's accuracy; a limsup is refuted only beyond that finite-time statement,
    THEORY 8).  ``ultimate_settled``: whether that window was settled (the envelope's
    remaining transient at most 10% of the bound): then ``ultimate_bound`` is shown
    against the ultimate bound, and a value above it is a warning (above the limsup bound
    in a finite window); when it was not, the window lies inside the transient, cannot
    test the limsup, and ``ultimate_bound`` is shown against the envelope over the window.
    """

    ultimate_bound: float | None
    envelope_ratio: float | None
    dwell_time: float | None
    dwell_certified: float | None
    source: str
    ultimate_allowance: float = 0.0
    ultimate_settled: bool = True
    ultimate_window_envelope: float | None = None

    def ultimate_reference(self, certified: float | None) -> float | None:
        """What ``ultimate_bound`` is compared with: the certified bound ``certified`` in a
        settled window, else the envelope over the window."""
        return certified if self.ultimate_settled else self.ultimate_window_envelope

    @property
    def ultimate_beaten(self) -> bool:
        """``ultimate_bound`` beyond the envelope over its window by more than the
        allowance: a counterexample (the rule of
        :attr:`spikecert.falsify.document.ClaimResult.beaten`)."""
        a, env = self.ultimate_bound, self.ultimate_window_envelope
        return a is not None and env is not None and a > env + self.ultimate_allowance

    def ultimate_above_limsup(self, certified: float | None) -> bool:
        """A settled window's ``ultimate_bound`` above the certified limsup bound
        ``certified`` by more than the allowance: a warning, not a refutation (the rule of
        :attr:`spikecert.falsify.document.ClaimResult.above_limsup`)."""
        a = self.ultimate_bound
        return self.ultimate_settled and a is not None and certified is not None \
            and a > certified + self.ultimate_allowance

    def to_dict(self) -> dict:
        return jsonable(dict(ultimate_bound=self.ultimate_bound, envelope_ratio=self.envelope_ratio,
                             dwell_time=self.dwell_time, dwell_certified=self.dwell_certified, source=self.source,
                             ultimate_allowance=self.ultimate_allowance, ultimate_settled=self.ultimate_settled,
                             ultimate_window_envelope=self.ultimate_window_envelope))

    @classmethod
    def from_dict(cls, data: dict) -> Attained:
        return cls(ultimate_bound=from_jsonable(data.get("ultimate_bound")),
                   envelope_ratio=from_jsonable(data.get("envelope_ratio")),
                   dwell_time=from_jsonable(data.get("dwell_time")),
                   dwell_certified=from_jsonable(data.get("dwell_certified")), source=str(data.get("source", "")),
                   ultimate_allowance=float(from_jsonable(data.get("ultimate_allowance", 0.0))),
                   ultimate_settled=bool(data.get("ultimate_settled", True)),
                   ultimate_window_envelope=from_jsonable(data.get("ultimate_window_envelope")))


@dataclass(frozen=True)
class BoundEntry:
    """The certified bounds of one case (``threshold`` None = continuous baseline).

    Attributes
    ----------
    threshold
        The case's thresholds; None for the continuous baseline.
    ultimate_bound_xp
        limsup |x_p(t)| <= this, or None when no sound bound was found
        (``details.reason`` says why).
    envelope
        |x_p(t)| <= min_k c_k exp(-sigma_k t)|X0| + b_k for all t >= 0 (a primary term
        and optional further ones, :class:`~spikecert.cases.Envelope`), or None.
    min_interspike_time, max_spike_rate
        Per neuron (n_y x 2), once the transient has decayed; None for the baseline.
    dwell_time_from_t0
        Per neuron, the minimum inter-spike time valid from t = 0 for the spec's
        initial conditions (THEORY 3.9); None when there is none.
    seed
        The seed's constants.
    tight
        The tight constants used (:class:`~spikecert.certify.records.Tight`).
    method
        The route in words.
    details
        The routes' numbers, and why a bound is missing
        (:class:`~spikecert.certify.records.BoundDetails`).
    attained
        What a falsify run attained (:class:`Attained`), when one was attached
        (``spikecert certify --attained``).
    """

    threshold: Threshold | None
    ultimate_bound_xp: float | None
    envelope: Envelope | None
    min_interspike_time: list | None = None
    max_spike_rate: list | None = None
    dwell_time_from_t0: list | None = None
    seed: dict = field(default_factory=dict)
    tight: Tight = field(default_factory=Tight)
    method: str = ""
    details: BoundDetails = field(default_factory=BoundDetails)
    attained: Attained | None = None

    @property
    def key(self) -> CaseKey:
        return case_key(self.threshold)

    @property
    def label(self) -> str:
        return case_label(self.threshold)

    @property
    def continuous(self) -> bool:
        return self.threshold is None

    @property
    def delta(self) -> float | list | None:
        """The threshold in the user's form (None for the baseline)."""
        return None if self.threshold is None else self.threshold.to_json()

    def to_dict(self) -> dict:
        """The entry as one element of the certificate JSON document's ``bounds`` list."""
        return jsonable({
            "case": self.label,
            "delta": self.delta,
            "thresholds": None if self.threshold is None else self.threshold.array,
            **({} if self.threshold is None else self.threshold.links_json()),
            "ultimate_bound_xp": self.ultimate_bound_xp,
            "envelope": None if self.envelope is None else self.envelope.to_dict(),
            "min_interspike_time": self.min_interspike_time,
            "max_spike_rate": self.max_spike_rate,
            "dwell_time_from_t0": self.dwell_time_from_t0,
            "seed": self.seed,
            "tight": self.tight.to_dict(),
            "method": self.method,
            "details": self.details.to_dict(),
        } | ({} if self.attained is None else {"attained": self.attained.to_dict()}))

    @classmethod
    def from_dict(cls, data: dict) -> BoundEntry:
        """The entry of a certificate JSON document (:meth:`to_dict`'s inverse for every
        typed field; ``seed`` is kept as read, ``tight`` and ``details`` become their
        records, :meth:`Tight.from_dict <spikecert.certify.records.Tight.from_dict>` and
        :meth:`BoundDetails.from_dict <spikecert.certify.records.BoundDetails.from_dict>`)."""
        env = data.get("envelope")
        return cls(threshold=Threshold.from_json_fields(data),
                   ultimate_bound_xp=from_jsonable(data.get("ultimate_bound_xp")),
                   envelope=None if env is None else _envelope(env),
                   min_interspike_time=from_jsonable(data.get("min_interspike_time")),
                   max_spike_rate=from_jsonable(data.get("max_spike_rate")),
                   dwell_time_from_t0=from_jsonable(data.get("dwell_time_from_t0")),
                   seed=data.get("seed") or {}, tight=Tight.from_dict(data.get("tight") or {}),
                   method=data.get("method", ""), details=BoundDetails.from_dict(data.get("details") or {}),
                   attained=None if data.get("attained") is None else Attained.from_dict(data["attained"]))


def _envelope(data: dict) -> Envelope:
    """The envelope of a bound entry: the primary term and the optional "terms" list,
    numbers through :func:`from_jsonable`."""
    env = {k: from_jsonable(v) for k, v in data.items() if k != "terms"}
    terms = data.get("terms")
    if isinstance(terms, list):
        env["terms"] = [{k: from_jsonable(v) for k, v in t.items()} if isinstance(t, dict) else t for t in terms]
    return Envelope.from_dict(env)


def from_jsonable(value: Any) -> Any:
    """:func:`jsonable`'s inverse for numbers: the strings it writes for non-finite
    floats ("inf", "-inf", "nan") back to floats, in nested lists too; anything else as is."""
    if isinstance(value, list):
        return [from_jsonable(v) for v in value]
    if isinstance(value, str) and value in NON_FINITE_TEXT:
        return float(value)
    return value


#: The certificate JSON document: its name and version (bumped on any incompatible change).
#: Version 3 adds the ``witnesses`` block (``spikecert verify``); version 2 documents are
#: still read (:data:`CERTIFICATE_READ_VERSIONS`), without witnesses.
CERTIFICATE_FORMAT = "spikecert.certificate"
CERTIFICATE_VERSION = 3
CERTIFICATE_READ_VERSIONS = (2, 3)

Verdict = Literal["certified", "stable_no_bounds", "not_certified"]

VERDICT_TEXT: dict[str, str] = {
    "certified": "CERTIFIED",
    "stable_no_bounds": "STABLE, NO QUANTITATIVE BOUND",
    "not_certified": "NOT CERTIFIED",
}


@dataclass(frozen=True)
class Certificate:
    """All checks and bounds for one spec.

    Attributes
    ----------
    certified
        Every assumption of the design method holds (every check but ``bounds``
        passes or warns): the loop is practically ISS.
    bounds_certified
        Every requested case (each threshold and the continuous baseline) has a
        finite, sound ultimate bound, envelope and (for thresholds) dwell time:
        the ``bounds`` check passes.  A certificate is a pass (:attr:`passed`) only
        with both.
    """

    name: str
    certified: bool
    checks: tuple[CheckResult, ...]
    bounds: tuple[BoundEntry, ...]
    tolerances: dict
    solver: dict
    versions: dict
    spec_sha256: str | None
    spec_path: str | None
    wall_time_s: float
    info: dict = field(default_factory=dict)
    bounds_certified: bool = False

    @property
    def passed(self) -> bool:
        """Certified with quantitative bounds: the only state that is a pass."""
        return self.certified and self.bounds_certified

    @property
    def verdict(self) -> Verdict:
        """``certified`` (with bounds), ``stable_no_bounds`` or ``not_certified``."""
        if not self.certified:
            return "not_certified"
        return "certified" if self.bounds_certified else "stable_no_bounds"

    @property
    def verdict_text(self) -> str:
        return VERDICT_TEXT[self.verdict]

    @property
    def no_bound_reason(self) -> str | None:
        """Why a certificate of verdict ``stable_no_bounds`` has no quantitative bound
        (None for the other verdicts): what each case lacks and which route refused it,
        each distinct reason once with the cases it applies to, from the ``bounds``
        check.  Shown beside the verdict, where a passing ``iss_lmi`` (stability, a
        qualitative result) would otherwise read as a contradiction."""
        if self.verdict != "stable_no_bounds":
            return None
        bounds = next((c for c in self.checks if c.id == "bounds"), None)
        groups = None if bounds is None else bounds.data.get("by_case")
        if groups:
            said = "; ".join(f"{', '.join(g['cases'])}: {g['problem']}" for g in groups)
        else:  # a certificate of spikecert 0.2 has no "by_case"; a hand-made one perhaps no bounds check
            said = "see the bounds check" if bounds is None else bounds.detail
        iss = any(c.id == "iss_lmi" and c.status == "pass" for c in self.checks)
        return ("every assumption holds" + (" (iss_lmi passes: the loop is ISS, a qualitative result)" if iss else "")
                + f", but a quantitative bound is missing: {said}")

    def to_frame(self, table: str = "bounds") -> Any:
        """A pandas DataFrame of the ``bounds`` (one row per case) or the ``checks``,
        with real floats (:mod:`spikecert.frames`; needs ``spikecert[data]``)."""
        from ..frames import certificate_frame

        return certificate_frame(self, table)

    def _repr_html_(self) -> str:
        """The notebook display: verdict, checks, bounds (:mod:`spikecert.reports.notebook`)."""
        from ..reports.notebook import certificate_html

        return certificate_html(self)

    def check(self, check_id: str) -> CheckResult:
        for c in self.checks:
            if c.id == check_id:
                return c
        raise KeyError(check_id)

    def bound(self, case: Case | Threshold | float | list | None) -> BoundEntry:
        """The bound entry of a case (a :class:`~spikecert.cases.Case`, its threshold, a
        number or n_y x 2 thresholds, or None for the baseline), matched by its exact key.

        Raises
        ------
        MissingBoundError
            When the certificate has no entry for it: naming the case and the cases it has.
        """
        if not (case is None or isinstance(case, (Case, Threshold))):  # a number or an n_y x 2 array
            n_y = (self.info.get("dims") or {}).get("n_y")
            case = Threshold.of(case, None if n_y is None else int(n_y))
        key = case_key(case)
        for b in self.bounds:
            if b.key == key:
                return b
        has = ", ".join(b.label for b in self.bounds) or "none"
        raise MissingBoundError(
            f"{case_label(case)} has no bound in the certificate (it has: {has})",
            file=self.spec_path, path="cases",
            expected="thresholds that were certified: certify with the same thresholds as are simulated "
                     "(e.g. the same --delta values)")

    def failed(self) -> list[CheckResult]:
        return [c for c in self.checks if c.status == "fail"]

    def to_dict(self) -> dict:
        """The certificate JSON document (``docs/schema/certificate.schema.json``)."""
        return jsonable({
            "format": CERTIFICATE_FORMAT,
            "version": CERTIFICATE_VERSION,
            "name": self.name,
            "certified": self.certified,
            "bounds_certified": self.bounds_certified,
            "verdict": self.verdict,
            "checks": [c.to_dict() for c in self.checks],
            "bounds": [b.to_dict() for b in self.bounds],
            "tolerances": self.tolerances,
            "solver": self.solver,
            "versions": self.versions,
            "spec_sha256": self.spec_sha256,
            "spec_path": self.spec_path,
            "wall_time_s": self.wall_time_s,
            "info": self.info,
            "witnesses": {c.id: c.witness for c in self.checks if c.witness},
        })

    @classmethod
    def from_dict(cls, data: dict) -> Certificate:
        """A certificate read back from its JSON document (:meth:`to_dict`).

        Raises
        ------
        ValueError
            When ``data`` is not a certificate document of a version read here (``format``
            and ``version`` say what it is; versions 2 and 3 are read).
        """
        fmt, ver = data.get("format"), data.get("version")
        if fmt != CERTIFICATE_FORMAT or ver not in CERTIFICATE_READ_VERSIONS:
            raise ValueError(f"is a {fmt!r} document version {ver!r}, not {CERTIFICATE_FORMAT!r} "
                             f"version {CERTIFICATE_VERSION}")
        witnesses = data.get("witnesses") or {}
        return cls(name=data["name"], certified=bool(data["certified"]),
                   bounds_certified=bool(data.get("bounds_certified", False)),
                   checks=tuple(CheckResult.from_dict(c, witnesses.get(c["id"])) for c in data["checks"]),
                   bounds=tuple(BoundEntry.from_dict(b) for b in data["bounds"]),
                   tolerances=data.get("tolerances") or {}, solver=data.get("solver") or {},
                   versions=data.get("versions") or {}, spec_sha256=data.get("spec_sha256"),
                   spec_path=data.get("spec_path"), wall_time_s=float(data.get("wall_time_s") or 0.0),
                   info=data.get("info") or {})
