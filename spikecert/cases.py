"""The cases of a study, as every stage sees them.

A *case* is one loop that is certified, simulated, validated and reported: the
continuous baseline (no spikes) or the spiking loop at one set of encoder thresholds.
The types here are the hand-off between the stages:

- :class:`Threshold`: the per-neuron thresholds (n_y x 2), with a stable, hashable
  :attr:`~Threshold.key` (the exact float values) and the one function that turns them
  into text (:meth:`Threshold.text`);
- :class:`Case`: a threshold or the baseline, with its loop; :func:`case_label` is the
  case in words everywhere (tables, messages, JSON ``case`` fields);
- :class:`Envelope`: a certified |x_p(t)| <= min_k c_k exp(-sigma_k t) |X0| + b_k (a
  primary term and optional further ones).

Cases are built once, from the study (:meth:`spikecert.model.Study.cases`) or from a
loop built in Python; ``certify`` keys its bounds by :attr:`Case.key`, and
``simulate``, ``check --validate``, baselines and the report look the bounds up by the
same key (:meth:`spikecert.certify.Certificate.bound`).  A case with no bound is an
error (:class:`MissingBoundError`), never a silent pass.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Union

import numpy as np

from .errors import SpecError

if TYPE_CHECKING:  # pragma: no cover
    from .model import ClosedLoop

__all__ = ["Threshold", "Case", "CaseKey", "Envelope", "MissingBoundError", "case_label", "by_case", "cases_text",
           "CONTINUOUS"]

#: The key and label of the continuous baseline.
CONTINUOUS = "continuous"

ThresholdKey = tuple[tuple[float, float], ...]
#: A case's key: ``"continuous"`` or the exact per-neuron thresholds.
CaseKey = Union[str, ThresholdKey]


class MissingBoundError(SpecError):
    """A case asked for has no bound entry in the certificate."""


@dataclass(frozen=True)
class Threshold:
    """Encoder thresholds Delta_il, one per neuron (n_y x 2: positive, negative neuron).

    Two thresholds are equal exactly when every neuron's value is (no tolerance: a
    certificate's bound holds for the thresholds it was computed for).  Build one with
    :meth:`of`, which accepts a number (all neurons), an n_y x 2 nested list or array,
    or a Threshold.
    """

    #: The thresholds as exact floats, ((Delta_i1, Delta_i2), ...): hashable, and the identity of the case.
    key: ThresholdKey
    links: tuple[tuple[str, int], ...] = field(default=(), compare=False)

    def __post_init__(self) -> None:
        arr = np.asarray(self.key, dtype=float)
        if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] == 0:
            raise SpecError(f"has shape {arr.shape}", path="thresholds",
                            expected="n_y x 2 thresholds (positive, negative neuron per channel)")
        if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
            raise SpecError("has a threshold that is not a positive number", path="thresholds",
                            found=arr.tolist(), expected="positive, finite thresholds")

    @classmethod
    def of(cls, value: Any, n_y: int | None = None, *, links: tuple[tuple[str, int], ...] = ()) -> Threshold:
        """A threshold from a number (broadcast to ``n_y`` channels), an n_y x 2 array or
        nested list, or a Threshold (returned as is when its shape fits).  ``links``
        names the spiking links the rows belong to, ((name, rows), ...) in stacking
        order (for the text only: two thresholds with equal values are equal)."""
        if isinstance(value, Threshold):
            if n_y is not None and value.n_y != n_y:
                raise SpecError(f"describes {value.n_y} channels", path="thresholds",
                                expected=f"n_y = {n_y} channels")
            return value
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise SpecError(f"is not a number or an array of numbers: {value!r}", path="thresholds",
                            expected="a positive number or n_y x 2 positive numbers") from None
        if arr.ndim == 0:
            if n_y is None:
                raise SpecError("is a single number but the number of channels is not known", path="thresholds",
                                expected="n_y x 2 thresholds")
            arr = np.full((n_y, 2), float(arr))
        elif arr.ndim != 2 or arr.shape[1] != 2 or (n_y is not None and arr.shape[0] != n_y):
            raise SpecError(f"has shape {arr.shape}", path="thresholds",
                            expected=f"{'n_y' if n_y is None else n_y} x 2 (positive, negative neuron per channel)")
        return cls(tuple((float(a), float(b)) for a, b in arr), links=tuple(links))

    @property
    def n_y(self) -> int:
        return len(self.key)

    @property
    def array(self) -> np.ndarray:
        """The thresholds as a read-only n_y x 2 float array."""
        arr = np.array(self.key, dtype=float)
        arr.setflags(write=False)
        return arr

    @property
    def uniform(self) -> float | None:
        """The common value when every neuron has the same threshold, else None."""
        first = self.key[0][0]
        return first if all(v == first for row in self.key for v in row) else None

    def text(self) -> str:
        """The thresholds as a table cell: ``0.01`` (all neurons equal) or the per-neuron
        list ``[[0.001, 0.002], [0.01, 0.01]]``.  The only place a threshold becomes text;
        exact (shortest round-trip digits), so two thresholds have the same text only when
        they are equal.  With two spiking links and unequal values, each link's part
        is named by its link: ``sensor 0.001, <other link> 0.1``."""
        u = self.uniform
        if u is not None:
            return _number_text(u)
        if len(self.links) > 1 and sum(n for _, n in self.links) == len(self.key):
            parts, row = [], 0
            for name, n in self.links:
                parts.append(f"{name} {_rows_text(self.key[row:row + n])}")
                row += n
            return ", ".join(parts)
        return _rows_text(self.key)

    def per_link(self) -> dict[str, np.ndarray]:
        """The thresholds of each spiking link (name -> rows x 2); one entry ``links``
        does not name the rows (a threshold built from numbers alone): ``{"": all}``."""
        arr = self.array
        if not self.links or sum(n for _, n in self.links) != len(self.key):
            return {"": arr}
        out, row = {}, 0
        for name, n in self.links:
            out[name] = arr[row:row + n]
            row += n
        return out

    def to_json(self) -> float | list[list[float]]:
        """The user's form: one number when all neurons are equal, else n_y x 2 lists."""
        u = self.uniform
        return u if u is not None else [list(row) for row in self.key]

    def channel_names(self, names: Mapping[str, Sequence[str]] | None = None) -> list[str]:
        """A name per encoded channel: ``y1, y2, ...`` for a link encoding the plant outputs,
        ``u1, ...`` for one encoding the controller outputs (the plant's inputs); ``y`` when the rows are
        not named by link.  ``names`` (``outputs`` / ``inputs`` lists, as
        :meth:`~spikecert.model.Plant.names` and a certificate's ``info.names`` give them)
        replaces the defaults where it has a name for the channel."""
        links = self.links if self.links and sum(n for _, n in self.links) == len(self.key) else \
            (("sensor", len(self.key)),)
        given = names or {}
        out = []
        from .model.links import ROLES  # the model imports this module

        for name, n in links:  # named after the signal the link encodes: y (plant outputs), u_c (inputs)
            kind, prefix = ("inputs", "u") if name in ROLES and ROLES[name].source == "uc" else ("outputs", "y")
            listed = list(given.get(kind) or ())
            out += [listed[i] if i < len(listed) else f"{prefix}{i + 1}" for i in range(n)]
        return out

    def links_json(self) -> dict[str, Any]:
        """``{"links": [[name, rows], ...]}`` when the rows belong to two spiking links
        (JSON documents write it beside ``thresholds``, so :meth:`from_json_fields` can
        name each link's part again), else ``{}``."""
        if len(self.links) > 1:
            return {"links": [[name, n] for name, n in self.links]}
        return {}

    @classmethod
    def from_json_fields(cls, data: Mapping[str, Any]) -> Threshold | None:
        """The threshold of a JSON entry's ``thresholds`` (None: the baseline) and its
        optional ``links`` (:meth:`links_json`)."""
        th = data.get("thresholds")
        if th is None:
            return None
        links = data.get("links") or ()
        try:
            pairs = tuple((str(name), int(n)) for name, n in links)
        except (TypeError, ValueError):
            raise SpecError(f"is not a list of [name, rows] pairs: {links!r}", path="links") from None
        return cls.of(th, links=pairs)

    def __str__(self) -> str:
        return self.text()


def _rows_text(rows: ThresholdKey) -> str:
    """One number when every neuron of ``rows`` is equal, else the n x 2 list."""
    first = rows[0][0]
    if all(v == first for row in rows for v in row):
        return _number_text(first)
    return "[" + ", ".join("[" + ", ".join(_number_text(v) for v in row) + "]" for row in rows) + "]"


def _number_text(value: float) -> str:
    """Shortest text that reads back as exactly ``value`` (``0.01``, ``1``, ``1e-05``)."""
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def case_label(case: Case | Threshold | None) -> str:
    """The case in words: ``continuous`` or ``Delta = <Threshold.text>``.  Every table
    row, message and JSON ``case`` field of spikecert comes from here."""
    if isinstance(case, Case):
        case = case.threshold
    return CONTINUOUS if case is None else f"Delta = {case.text()}"


def by_case(said: Iterable[tuple[str, str]]) -> list[tuple[tuple[str, ...], str]]:
    """What is said of each case, grouped: every distinct text once, with the labels of
    all the cases it is said of, in first-seen order.

    Parameters
    ----------
    said
        ``(case label, text)`` pairs, e.g. one reason or one piece of advice per case.

    Returns
    -------
    list of (labels, text)
        One entry per distinct text.  A text that holds for every case (a solver's
        failure, an analysis-wide error, the same advice) is said once, naming them.
    """
    groups: dict[str, list[str]] = {}
    for label, text in said:
        labels = groups.setdefault(text, [])
        if label not in labels:
            labels.append(label)
    return [(tuple(labels), text) for text, labels in groups.items()]


def cases_text(said: Iterable[tuple[str, str]], *, sep: str = "; ") -> str:
    """:func:`by_case` as one line: ``label, label: text; label: other text``."""
    return sep.join(f"{', '.join(labels)}: {text}" for labels, text in by_case(said))


def case_key(case: Case | Threshold | None) -> CaseKey:
    """The key a certificate's bounds are stored under."""
    if isinstance(case, Case):
        return case.key
    return CONTINUOUS if case is None else case.key


@dataclass(frozen=True)
class Case:
    """One loop of a study: the continuous baseline (``threshold`` None: the same loop
    with the encoder and its spike error removed) or the spiking loop at ``threshold``.

    ``loop`` is the loop with these thresholds (for the baseline: the study's first
    loop, whose thresholds do not enter).
    """

    threshold: Threshold | None
    loop: ClosedLoop = field(compare=False, repr=False)

    @classmethod
    def continuous_of(cls, loop: ClosedLoop) -> Case:
        return cls(None, loop)

    @classmethod
    def spiking(cls, loop: ClosedLoop) -> Case:
        """The case of ``loop`` at its own encoder thresholds."""
        return cls(Threshold.of(loop.spike_encoder.thresholds, links=loop.link_sizes), loop)

    @property
    def continuous(self) -> bool:
        return self.threshold is None

    @property
    def key(self) -> CaseKey:
        """The case's identity: ``"continuous"`` or the threshold's :attr:`Threshold.key`."""
        return case_key(self.threshold)

    @property
    def label(self) -> str:
        return case_label(self.threshold)

    def text(self) -> str:
        """The table cell: ``continuous`` or the threshold's text."""
        return CONTINUOUS if self.threshold is None else self.threshold.text()


EnvelopeTerm = tuple[float, float, float]


def _term(value: Any, where: str) -> EnvelopeTerm:
    """One term (c, sigma, b) as floats, checked: finite, c >= 0 and b >= 0."""
    try:
        c, sigma, b = value
    except (TypeError, ValueError):
        raise ValueError(f"envelope {where} = {value!r} is not a (c, sigma, b) triple") from None
    out = []
    for name, v in (("c", c), ("sigma", sigma), ("b", b)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) \
                or not math.isfinite(float(v)):
            raise ValueError(f"envelope {where} {name} = {v!r} is not a finite number")
        out.append(float(v))
    if out[0] < 0 or out[2] < 0:
        raise ValueError(f"envelope {where} c = {out[0]}, b = {out[2]}: both must be >= 0")
    return out[0], out[1], out[2]


@dataclass(frozen=True)
class Envelope:
    """A certified envelope of |x_p(t)| for all t >= 0 (THEORY section 4.1), X0 the
    initial deviation from the target: a finite family of terms, each by itself a
    certified envelope c_k exp(-sigma_k t)|X0| + b_k, and the bound is their minimum
    (:meth:`at`).

    ``c``, ``sigma``, ``b`` are the *primary* term (certify's choice: the term tightest
    where simulations are compared); ``terms`` holds the further terms, possibly none.
    A reader that uses only the primary term stays sound (it is a certified envelope on
    its own), only less tight.  In the families certify builds every further term has
    b_k >= b (LTI: all share b), so ``b`` is also the family's limit as t -> inf and
    ``at(t, x0) - b`` the transient it still allows.  Every number is finite and every c_k, b_k >= 0 (a
    bound that overflowed is no envelope: certify drops it).
    """

    c: float
    sigma: float
    b: float
    terms: tuple[EnvelopeTerm, ...] = ()

    def __post_init__(self) -> None:
        c, sigma, b = _term((self.c, self.sigma, self.b), "term")
        object.__setattr__(self, "c", c)
        object.__setattr__(self, "sigma", sigma)
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "terms", tuple(_term(t, f"terms[{k}]") for k, t in enumerate(self.terms)))

    @property
    def family(self) -> tuple[EnvelopeTerm, ...]:
        """Every term, the primary first."""
        return ((self.c, self.sigma, self.b),) + self.terms

    def at(self, t: float | np.ndarray, x0_norm: float) -> float | np.ndarray:
        """The bound on |x_p(t)| from an initial deviation of norm ``x0_norm``: the
        minimum over the terms (the minimum of valid bounds is a valid bound).  With no
        further terms exactly c exp(-sigma t) x0_norm + b."""
        t = np.asarray(t)
        value = self.c * np.exp(-self.sigma * t) * x0_norm + self.b
        for c, sigma, b in self.terms:
            value = np.minimum(value, c * np.exp(-sigma * t) * x0_norm + b)
        return value

    def as_tuple(self) -> tuple[float, float, float]:
        """The primary term (c, sigma, b)."""
        return (self.c, self.sigma, self.b)

    def to_dict(self) -> dict[str, Any]:
        """{"c", "sigma", "b"} of the primary term, and "terms" (a list of such objects)
        only when there are further terms."""
        out: dict[str, Any] = {"c": self.c, "sigma": self.sigma, "b": self.b}
        if self.terms:
            out["terms"] = [{"c": c, "sigma": sigma, "b": b} for c, sigma, b in self.terms]
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Envelope:
        """:meth:`to_dict`'s inverse (the "terms" list is optional)."""
        terms = data.get("terms") or ()
        if not isinstance(terms, (list, tuple)) or not all(isinstance(t, Mapping) for t in terms):
            raise ValueError(f"envelope terms = {terms!r} is not a list of {{c, sigma, b}} objects")
        try:
            return cls(c=data["c"], sigma=data["sigma"], b=data["b"],
                       terms=tuple((t["c"], t["sigma"], t["b"]) for t in terms))
        except KeyError as exc:
            raise ValueError(f"envelope has no {exc.args[0]!r}") from None
