"""Certificate baselines: the figures a design must not get worse on, saved and compared.

A baseline file holds, for one spec, the figures of its certificate that a change of
the design can make better or worse:

* ``margin:<check id>``: the numeric margin of every check that has one (larger is
  better; THEORY section 3);
* ``ultimate_bound_xp@<Delta>``: the predicted ultimate bound on |x_p| per threshold
  (smaller is better; THEORY sections 2 and 4);
* ``envelope_b@<Delta>``: the offset b of the envelope |x_p(t)| <= c exp(-sigma t)|x(0)| + b
  (smaller is better);
* ``min_interspike_time@<Delta>``: the smallest guaranteed inter-spike time over all
  neurons (larger is better; THEORY 3.9).

``<Delta>`` is ``continuous`` for the baseline without spikes, else the threshold's text
(:meth:`spikecert.cases.Threshold.text`: exact digits, per-neuron as nested lists).
:func:`compare` reports a figure as *regressed* when it got worse by more than
``max_regression`` relative to the saved value (default 10 %), *worse* when it got worse
by less, *improved* when it got better; changes below :data:`NOISE_RTOL` /
:data:`NOISE_ATOL` are numerical noise and count as unchanged.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from ..errors import SpecError

if TYPE_CHECKING:  # pragma: no cover
    from ..certify import Certificate

__all__ = [
    "BASELINE_FORMAT",
    "BASELINE_VERSION",
    "DEFAULT_MAX_REGRESSION",
    "NOISE_ATOL",
    "NOISE_RTOL",
    "Figure",
    "FigureChange",
    "BaselineComparison",
    "baseline_key",
    "baseline_file",
    "figures",
    "baseline_payload",
    "read_baseline",
    "compare",
    "format_comparison",
]

BASELINE_FORMAT = "spikecert-baseline"
BASELINE_VERSION = 1

#: Default allowed relative worsening of a figure before it counts as a regression.
DEFAULT_MAX_REGRESSION = 0.1
#: A change |new - old| <= NOISE_ATOL + NOISE_RTOL |old| is numerical noise (unchanged).
NOISE_ATOL = 1e-9
NOISE_RTOL = 1e-6

Better = Literal["higher", "lower"]
Verdict = Literal["regressed", "worse", "improved", "unchanged", "added", "removed"]


@dataclass(frozen=True)
class Figure:
    """One compared number of a certificate.

    Attributes
    ----------
    key
        Stable identifier, e.g. ``margin:iss_lmi`` or ``ultimate_bound_xp@0.01``.
    value
        The number (may be ``inf``), or ``None`` when the certificate has none (a
        check without margin, a bound that could not be computed).
    better
        ``higher`` (margins, dwell times) or ``lower`` (bounds).
    """

    key: str
    value: float | None
    better: Better


def _number(value) -> float | None:
    """A float from a certificate or baseline value (``"inf"`` strings included)."""
    if value is None or isinstance(value, bool):
        return None
    if isinstance(value, str):
        try:
            return float(value)  # "inf", "-inf", "nan"
        except ValueError:
            return None
    try:
        f = float(value)
    except (TypeError, ValueError):
        return None
    return None if math.isnan(f) else f


def _min_isi(isi) -> float | None:
    if isi is None:
        return None
    numbers = [_number(v) for row in isi for v in (row if isinstance(row, (list, tuple)) else [row])]
    values = [v for v in numbers if v is not None]
    return min(values) if values else None


def figures(cert: Certificate) -> dict[str, Figure]:
    """The compared figures of ``cert``, keyed by :attr:`Figure.key` (see module notes)."""
    out: dict[str, Figure] = {}
    for c in cert.checks:
        out[f"margin:{c.id}"] = Figure(f"margin:{c.id}", _number(c.margin), "higher")
    for b in cert.bounds:
        label = "continuous" if b.threshold is None else b.threshold.text()
        out[f"ultimate_bound_xp@{label}"] = Figure(f"ultimate_bound_xp@{label}", _number(b.ultimate_bound_xp),
                                                   "lower")
        out[f"envelope_b@{label}"] = Figure(f"envelope_b@{label}", None if b.envelope is None else b.envelope.b,
                                                  "lower")
        if not b.continuous:
            out[f"min_interspike_time@{label}"] = Figure(f"min_interspike_time@{label}",
                                                         _min_isi(b.min_interspike_time), "higher")
    return out


def baseline_key(spec_path: str | Path) -> Path:
    """Where a spec's baseline lives below the baseline directory.

    The spec's path relative to the working directory, with ``.json`` for its suffix
    (``designs/arm.toml`` -> ``designs/arm.json``); a spec outside the working directory
    keeps its absolute path without the root.  Write and compare from the same directory
    (the repository root).
    """
    path = Path(spec_path)
    resolved = path.resolve()
    try:
        rel = resolved.relative_to(Path.cwd().resolve())
    except ValueError:
        rel = Path(*resolved.parts[1:])
    return rel.with_suffix(".json")


def baseline_file(directory: str | Path, spec_path: str | Path) -> Path:
    """The baseline file of ``spec_path`` inside ``directory``."""
    return Path(directory) / baseline_key(spec_path)


def _json_number(value: float | None):
    if value is None:
        return None
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return value


def baseline_payload(cert: Certificate, spec_path: str | Path) -> dict:
    """The JSON document saved for ``cert`` (format ``spikecert-baseline`` version 1)."""
    return {
        "format": BASELINE_FORMAT,
        "version": BASELINE_VERSION,
        "spec": Path(spec_path).as_posix(),
        "name": cert.name,
        "spec_sha256": cert.spec_sha256,
        "certified": cert.certified,
        "spikecert": cert.versions.get("spikecert") if isinstance(cert.versions, dict) else None,
        "checks": {c.id: c.status for c in cert.checks},
        "figures": {f.key: {"value": _json_number(f.value), "better": f.better}
                    for f in figures(cert).values()},
    }


def read_baseline(path: str | Path) -> dict:
    """Read and validate a baseline file.

    Raises
    ------
    SpecError
        When the file is not a spikecert baseline of a supported version.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise SpecError(f"cannot be read: {exc.strerror}", file=str(path)) from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SpecError(f"is not valid JSON: {exc}", file=str(path),
                        expected="a baseline written by spikecert check --write-baseline") from None
    if not isinstance(data, dict) or data.get("format") != BASELINE_FORMAT:
        raise SpecError("is not a spikecert baseline", file=str(path), path="format",
                        found=data.get("format") if isinstance(data, dict) else type(data).__name__,
                        expected=f"{BASELINE_FORMAT!r} (write one with spikecert check --write-baseline DIR)")
    if data.get("version") != BASELINE_VERSION:
        raise SpecError("is not a supported baseline version", file=str(path), path="version",
                        found=data.get("version"), expected=f"{BASELINE_VERSION}")
    figs = data.get("figures")
    if not isinstance(figs, dict) or not all(isinstance(v, dict) and v.get("better") in ("higher", "lower")
                                            for v in figs.values()):
        raise SpecError("is malformed", file=str(path), path="figures",
                        expected='a table {key: {"value": number | null, "better": "higher" | "lower"}}')
    return data


@dataclass(frozen=True)
class FigureChange:
    """One figure compared with its baseline value.

    Attributes
    ----------
    key, better
        As in :class:`Figure`.
    old, new
        Saved and current values (``None``: not available).
    relative
        (new - old) / |old| when defined (finite, nonzero ``old``), else ``None``.
    verdict
        ``regressed`` (worse beyond the allowance, or a figure that is no longer
        available), ``worse`` (within the allowance), ``improved``, ``unchanged``
        (within numerical noise), ``added`` (not in the baseline) or ``removed`` (in the
        baseline, no longer computed, e.g. a threshold dropped from the spec).
    """

    key: str
    better: Better
    old: float | None
    new: float | None
    relative: float | None
    verdict: Verdict

    def to_dict(self) -> dict:
        return {"key": self.key, "better": self.better, "old": _json_number(self.old),
                "new": _json_number(self.new), "relative": _json_number(self.relative),
                "verdict": self.verdict}


@dataclass(frozen=True)
class BaselineComparison:
    """A certificate against its saved baseline.

    ``missing`` is true when no baseline file exists for the spec (a note, not a
    failure); ``changes`` then is empty.
    """

    baseline: Path
    max_regression: float
    missing: bool = False
    changes: tuple[FigureChange, ...] = ()
    status_changes: tuple[tuple[str, str | None, str | None], ...] = ()
    spec_changed: bool | None = None
    notes: tuple[str, ...] = field(default_factory=tuple)

    def by_verdict(self, *verdicts: str) -> list[FigureChange]:
        return [c for c in self.changes if c.verdict in verdicts]

    @property
    def regressed(self) -> bool:
        """True when some figure regressed beyond the allowance."""
        return bool(self.by_verdict("regressed"))

    @property
    def improved(self) -> bool:
        """True when some figure improved and none regressed."""
        return not self.regressed and bool(self.by_verdict("improved"))

    def summary(self) -> str:
        if self.missing:
            return f"no baseline ({self.baseline} does not exist): nothing compared"
        counts = {v: len(self.by_verdict(v)) for v in ("regressed", "worse", "improved", "added", "removed",
                                                     "unchanged")}
        parts = [f"{n} {v}" for v, n in counts.items() if n]
        head = "REGRESSED" if self.regressed else ("improved" if self.improved else "no regression")
        limit = f"limit {100 * self.max_regression:g}%"
        return f"baseline {head}: " + ", ".join(parts or ["no figures"]) + f" ({limit})"

    def to_dict(self) -> dict:
        return {"baseline": str(self.baseline), "missing": self.missing, "max_regression": self.max_regression,
                "regressed": self.regressed, "improved": self.improved, "spec_changed": self.spec_changed,
                "changes": [c.to_dict() for c in self.changes if c.verdict != "unchanged"],
                "unchanged": len(self.by_verdict("unchanged")),
                "status_changes": [{"check": k, "old": o, "new": n} for k, o, n in self.status_changes],
                "notes": list(self.notes)}


def _relative(old: float | None, new: float | None) -> float | None:
    if old is None or new is None or old == 0 or not math.isfinite(old) or not math.isfinite(new):
        return None
    return (new - old) / abs(old)


def _judge(old: float | None, new: float | None, better: Better, max_regression: float) -> Verdict:
    if old is None and new is None:
        return "unchanged"
    if new is None:
        return "regressed"  # a figure the design used to have is gone (e.g. no bound any more)
    if old is None:
        return "improved"
    if old == new:
        return "unchanged"
    sign = 1.0 if better == "higher" else -1.0
    gain = sign * (new - old)  # > 0: better
    if math.isinf(old) or math.isinf(new):
        if math.isinf(old) and math.isinf(new):
            return "unchanged" if old == new else ("improved" if gain > 0 else "regressed")
        return "improved" if gain > 0 else "regressed"
    if abs(new - old) <= NOISE_ATOL + NOISE_RTOL * abs(old):
        return "unchanged"
    if gain > 0:
        return "improved"
    return "regressed" if -gain > NOISE_ATOL + max_regression * abs(old) else "worse"


def compare(cert: Certificate, baseline: dict, *, max_regression: float = DEFAULT_MAX_REGRESSION,
            source: str | Path = "<baseline>") -> BaselineComparison:
    """Compare ``cert`` with a baseline document (from :func:`read_baseline`).

    Parameters
    ----------
    cert
        The current certificate.
    baseline
        The saved document.
    max_regression
        Allowed relative worsening of a figure (0.1 = 10 %).
    source
        The baseline file, for messages.
    """
    if not (isinstance(max_regression, (int, float)) and math.isfinite(max_regression) and max_regression >= 0):
        raise SpecError("must be a finite number >= 0", path="--max-regression", found=max_regression,
                        expected="a relative allowance such as 0.1 (= 10 %)")
    now = figures(cert)
    saved = baseline["figures"]
    changes = []
    for key, fig in now.items():
        if key not in saved:
            changes.append(FigureChange(key, fig.better, None, fig.value, None, "added"))
            continue
        old = _number(saved[key].get("value"))
        changes.append(FigureChange(key, fig.better, old, fig.value, _relative(old, fig.value),
                                    _judge(old, fig.value, fig.better, max_regression)))
    for key, entry in saved.items():
        if key not in now:
            changes.append(FigureChange(key, entry["better"], _number(entry.get("value")), None, None, "removed"))
    old_status = baseline.get("checks") or {}
    new_status = {c.id: c.status for c in cert.checks}
    status_changes = tuple((k, old_status.get(k), new_status.get(k))
                           for k in sorted(set(old_status) | set(new_status))
                           if old_status.get(k) != new_status.get(k))
    old_sha = baseline.get("spec_sha256")
    spec_changed = None if old_sha is None or cert.spec_sha256 is None else old_sha != cert.spec_sha256
    return BaselineComparison(baseline=Path(source), max_regression=float(max_regression),
                              changes=tuple(changes), status_changes=status_changes, spec_changed=spec_changed)


def _fmt(value: float | None) -> str:
    if value is None:
        return "-"
    return format(value, ".6g")


def _percent(rel: float) -> str:
    pct = 100 * rel
    return f"{pct:+.1f}%" if abs(pct) >= 0.1 else f"{pct:+.2g}%"


def _describe_key(key: str) -> str:
    if key.startswith("margin:"):
        return f"margin of {key[len('margin:'):]}"
    name, _, label = key.partition("@")
    where = "continuous baseline" if label == "continuous" else f"Delta = {label}"
    return f"{name} ({where})"


def format_comparison(comp: BaselineComparison, *, include_unchanged: bool = False) -> list[str]:
    """Human-readable lines: a summary, then one line per changed figure.

    Each change reads ``VERDICT  figure  old -> new  (relative change)``; figures where
    larger is better are marked ``(higher is better)``.
    """
    lines = [comp.summary()]
    if comp.missing:
        return lines
    order = {"regressed": 0, "worse": 1, "improved": 2, "removed": 3, "added": 4, "unchanged": 5}
    shown = [c for c in comp.changes if include_unchanged or c.verdict != "unchanged"]
    shown.sort(key=lambda c: (order[c.verdict], c.key))
    width = max((len(_describe_key(c.key)) for c in shown), default=0)
    for c in shown:
        rel = "" if c.relative is None else f"  ({_percent(c.relative)})"
        sense = "higher is better" if c.better == "higher" else "lower is better"
        lines.append(f"  {c.verdict.upper():<9}  {_describe_key(c.key):<{width}}  "
                     f"{_fmt(c.old)} -> {_fmt(c.new)}{rel}  [{sense}]")
    for check, old, new in comp.status_changes:
        lines.append(f"  STATUS     {check}: {old or '-'} -> {new or '-'}")
    return lines

