"""The HTML page of a ``spikecert design`` document: the designed loop and its Pareto front.

:func:`render_design_report` reads the JSON document of ``spikecert design`` (a plain
mapping, as :func:`json.load` returns it) and turns it into one self-contained HTML page:
inline CSS scoped under :data:`WRAPPER_CLASS`, the front as inline SVG
(:func:`front_plot`) and no external reference.  Nothing is recomputed: every number on
the page is one of the document, and a part the document does not have (no simulation,
no spec threshold meeting the target, an unreachable front point) is named as missing
with its reason instead of being shown.  Non-finite numbers may be the strings ``"inf"``
and ``"nan"``; they are shown as such and left out of the plot.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

from .. import __version__
from . import plots as P
from .html import PLAIN_REASONS, _environment, _num, fmt

if TYPE_CHECKING:  # pragma: no cover - matplotlib is imported where the figure is drawn
    from markupsafe import Markup
    from matplotlib.axes import Axes

__all__ = ["render_design_report", "front_plot", "design_verdict", "DESIGN_FORMAT", "WRAPPER_CLASS",
           "NOT_SIMULATED", "NO_REFERENCE"]

#: The ``format`` field of the document this page reads.
DESIGN_FORMAT = "spikecert.design"
#: Every rule of the page's CSS is scoped under this class (the page can be embedded).
WRAPPER_CLASS = "sc-design"
#: Shown wherever a measured number would be, when the document has none.
NOT_SIMULATED = "not simulated"
#: Why there is no reference design (and no saving against it).
NO_REFERENCE = "no threshold of the spec meets the target"

#: Plot styles of the front's structures: (structure, legend name, colour, marker).
_STRUCTURES = (("spec", "spec structure", "#0072B2", "o"), ("designed", "designed structure", "#D55E00", "s"))
_OTHER_STRUCTURE = ("#555555", "^")
_REFERENCE_STYLE = ("#E69F00", "D", 10.0)
_CHOSEN_STYLE = ("#009E73", "*", 16.0)
_SPEC_POINT_COLOUR = "#444444"
_TARGET_COLOUR = "#8B0000"


# --------------------------------------------------------------------------- reading the document


def _map(value: Any) -> Mapping[str, Any]:
    """``value`` when it is a mapping, else an empty one (a null part of the document)."""
    return value if isinstance(value, Mapping) else {}


def _points(value: Any) -> list[Mapping[str, Any]]:
    """The mappings of a list of the document (a null or malformed list is empty)."""
    return [p for p in value if isinstance(p, Mapping)] if isinstance(value, list) else []


def _positive(value: Any) -> float | None:
    """A finite positive float (what a log axis can show), else None."""
    f = _num(value)
    return f if f is not None and f > 0 else None


def _certified_rate(point: Mapping[str, Any]) -> Any:
    return point.get("certified_rate")


def _measured_rate(point: Mapping[str, Any]) -> Any:
    return _map(point.get("measured")).get("rate")


def _simulated(point: Mapping[str, Any]) -> bool:
    return isinstance(point.get("measured"), Mapping)


# --------------------------------------------------------------------------- verdict and savings


def design_verdict(doc: Mapping[str, Any]) -> tuple[bool, str, list[str]]:
    """Whether the document reports a design, the verdict line, and what failed.

    Parameters
    ----------
    doc
        The ``spikecert design`` document.

    Returns
    -------
    tuple
        ``(designed, line, reasons)``: ``designed`` only when ``doc["ok"]``, the
        certificate is certified with its bounds, the chosen design meets the target and
        nothing else failed; ``reasons`` lists what did not hold (failed checks by id).
    """
    cert, chosen = _map(doc.get("certificate")), _map(doc.get("chosen"))
    failed = [str(f) for f in cert.get("failed") or () if f is not None] if isinstance(cert.get("failed"), list) else []
    reasons: list[str] = []
    if cert.get("certified") is not True or failed:
        reasons.append("the designed spec's certificate fails"
                       + (f": failed checks {', '.join(failed)}" if failed else ""))
    if cert.get("bounds_certified") is not True:
        reasons.append("no finite ultimate bound and envelope were certified for every case")
    if chosen.get("meets_target") is not True:
        reasons.append(f"the chosen design does not meet the target ({doc.get('target_text') or 'see spec'})")
    violations = _num(_map(chosen.get("measured")).get("envelope_violations"))
    if violations:
        reasons.append(f"{violations:g} simulated trajectory(ies) of the chosen design left the certified envelope")
    if doc.get("ok") is not True and not reasons:
        reasons.append("the document does not mark the design as ok")
    designed = doc.get("ok") is True and not reasons
    return designed, "DESIGNED: certified, meets the target" if designed else "NOT DESIGNED", reasons


def _ratio_text(value: Any) -> str:
    """A saving factor to 3 digits, "2.01× fewer" (or "1.04× more" when the design spikes more)."""
    r = _num(value)
    if r is None:
        return "∞× fewer" if value == "inf" else f"{fmt(value)}×"
    if r >= 1:
        return f"{r:.3g}× fewer"
    return f"{1 / r:.3g}× more" if r > 0 else f"{fmt(r)}×"


def _no_saving_reason(doc: Mapping[str, Any], kind: str) -> str:
    """Why the document has no saving of ``kind`` ('certified' or 'measured')."""
    ref, chosen = doc.get("reference"), _map(doc.get("chosen"))
    if kind == "measured" and not _simulated(chosen):
        return NOT_SIMULATED
    if not isinstance(ref, Mapping):
        return NO_REFERENCE
    if kind == "measured":
        return "the reference was not simulated" if not _simulated(ref) else "no positive measured rate to compare"
    return "no finite certified rate to compare"


def _saving(doc: Mapping[str, Any], kind: str) -> dict[str, Any]:
    """One headline card: the saving factor with the two rates it compares, or why there is none."""
    rate = _certified_rate if kind == "certified" else _measured_rate
    ref, chosen = _map(doc.get("reference")), _map(doc.get("chosen"))
    value = _map(doc.get("saving")).get(kind)
    has_chosen = kind == "certified" or _simulated(chosen)
    return dict(kind=kind, ratio=None if value is None else _ratio_text(value),
                before=fmt(rate(ref)) if value is not None else None,
                after=fmt(rate(chosen)) if has_chosen else NOT_SIMULATED,
                why=None if value is not None else _no_saving_reason(doc, kind))


# --------------------------------------------------------------------------- tables


def _measured_cell(point: Mapping[str, Any], key: str = "rate") -> Markup | str:
    """A measured number of ``point``, or :data:`NOT_SIMULATED`."""
    return fmt(_map(point.get("measured")).get(key)) if _simulated(point) else NOT_SIMULATED


def _design_row(name: str, point: Mapping[str, Any]) -> dict[str, Any]:
    """One row of the reference-against-chosen table."""
    return dict(name=name, label=point.get("label"), bound=fmt(point.get("ultimate_bound")),
                meets=fmt(point.get("meets_target")), certified=fmt(point.get("certified_rate")),
                measured=_measured_cell(point), measured_max=_measured_cell(point, "rate_max"),
                violations=_measured_cell(point, "envelope_violations"), thresholds=fmt(point.get("thresholds"), 3))


def _comparison(doc: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Reference, the spec's structure with allocated thresholds, and the chosen design (each when present)."""
    rows = []
    for key, name in (("reference", "reference"), ("start_allocated", "spec structure, allocated"),
                      ("chosen", "chosen design")):
        if isinstance(doc.get(key), Mapping):
            rows.append(_design_row(name, doc[key]))
    return rows


def _pair(row: Any, l: int) -> Any:
    """Entry ``l`` of a channel's (positive, negative) pair; a scalar holds for both neurons."""
    if isinstance(row, list):
        return row[l] if l < len(row) else None
    return row


def _neurons(point: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Per output channel: the thresholds and certified max rates of its positive and negative neuron."""
    thresholds, rates = point.get("thresholds"), point.get("max_spike_rate")
    if not isinstance(thresholds, list):
        return []
    rates = rates if isinstance(rates, list) else []
    return [dict(channel=i + 1, pos=fmt(_pair(row, 0)), neg=fmt(_pair(row, 1)),
                 rate_pos=fmt(_pair(rates[i], 0) if i < len(rates) else None),
                 rate_neg=fmt(_pair(rates[i], 1) if i < len(rates) else None))
            for i, row in enumerate(thresholds)]


def _structure(doc: Mapping[str, Any]) -> list[tuple[str, Markup, Markup]]:
    """The chosen structure, each with the freedom the problem allowed: (name, value, allowed)."""
    from markupsafe import Markup

    s, free = _map(_map(doc.get("chosen")).get("structure")), _map(doc.get("freedom"))
    poles = s.get("decoder_poles")
    if not isinstance(poles, list):  # a document of spikecert 0.2: the diagonal of a diagonal decoder's A
        poles = s.get("decoder_A_diagonal")
    return [("decoder poles (eigenvalues of the decoder's A)", fmt(poles),
             Markup("|pole| in ") + fmt(free.get("decoder_poles")) if free.get("decoder_poles") else fmt(None)),
            ("state-feedback poles", fmt(s.get("state_poles")), fmt(free.get("state_pole_scale"))),
            ("observer poles", fmt(s.get("observer_poles")), fmt(free.get("observer_pole_scale")))]


_BETTER = {"designed": "designed", "spec": "spec's design", "equal": "equal"}


def _tradeoff(doc: Mapping[str, Any]) -> dict[str, Any] | None:
    """The trade-off table: the spec's design against the designed loop, quantity by
    quantity (None when the document has none); a measured figure without a simulation
    says so."""
    trade = doc.get("tradeoff")
    if not isinstance(trade, Mapping):
        return None
    rows = []
    for r in _points(trade.get("rows")):
        measured = str(r.get("quantity", "")).startswith(("measured", "window"))
        rows.append(dict(name=r.get("name"), better=_BETTER.get(str(r.get("better")), "—"),
                         worse=r.get("better") == "spec",
                         spec=NOT_SIMULATED if r.get("spec") is None and measured else fmt(r.get("spec")),
                         designed=NOT_SIMULATED if r.get("designed") is None and measured else fmt(r.get("designed"))))
    return dict(label=trade.get("label") or "the spec's design", rows=rows,
                gains=[r["name"] for r in rows if r["better"] == "designed"],
                costs=[r["name"] for r in rows if r["worse"]])


def _front_rows(doc: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The front's points: numbers when reachable, the document's reason when not."""
    rows = []
    for p in _points(doc.get("front")):
        reachable = p.get("reachable") is not False
        rows.append(dict(structure=p.get("structure"), target=fmt(p.get("target")), reachable=reachable,
                         reason=p.get("reason") or "no reason given", bound=fmt(p.get("ultimate_bound")),
                         meets=fmt(p.get("meets_target")), certified=fmt(p.get("certified_rate")),
                         measured=_measured_cell(p), thresholds=fmt(p.get("thresholds"), 3)))
    return rows


def _spec_rows(doc: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The spec's own thresholds with certify's bound and rate, and the measured rate when simulated."""
    return [dict(label=p.get("label"), thresholds=fmt(p.get("thresholds"), 3), bound=fmt(p.get("ultimate_bound")),
                 meets=fmt(p.get("meets_target")), certified=fmt(p.get("certified_rate")),
                 measured=_measured_cell(p), violations=_measured_cell(p, "envelope_violations"))
            for p in _points(doc.get("spec_points"))]


_SEARCH_FIELDS = (("scored", "structures scored by the model"), ("in_reach", "in reach of the target (model)"),
                  ("exact", "given the exact stage"), ("exact_rejected", "rejected by the exact stage"),
                  ("structure_free", "structure free to change"), ("start_score", "model score, spec's structure"),
                  ("best_score", "best model score"))


def _search(doc: Mapping[str, Any]) -> list[tuple[str, Markup]]:
    """The search summary (only the fields the document has), with budget and seed."""
    s = _map(doc.get("search"))
    rows = [(name, fmt(s[key])) for key, name in _SEARCH_FIELDS if key in s]
    return rows + [(name, fmt(doc[key])) for key, name in (("budget", "budget"), ("seed", "seed")) if key in doc]


def _timings(doc: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Seconds per phase, each with its share of the wall time (the longest phase when there is none)."""
    phases = [(str(k), _num(v)) for k, v in _map(doc.get("timings")).items()]
    wall = _num(doc.get("wall_time_s")) or max((v for _, v in phases if v is not None), default=None)
    return [dict(phase=k, seconds=fmt(v, 3),
                 share=f"{0.0 if v is None or not wall else max(0.0, min(100.0, 100 * v / wall)):.1f}")
            for k, v in phases]


def _freedom(doc: Mapping[str, Any]) -> list[tuple[str, Markup]]:
    th = _map(_map(doc.get("freedom")).get("thresholds"))
    return [(f"thresholds {k}", fmt(v)) for k, v in th.items()]


# --------------------------------------------------------------------------- the plot


def _xy(points: Sequence[Mapping[str, Any]], rate: Callable[[Mapping[str, Any]], Any]) -> list[tuple[float, float]]:
    """(certified ultimate bound, rate) of the points where both are finite and positive, by bound."""
    out = []
    for p in points:
        x, y = _positive(p.get("ultimate_bound")), _positive(rate(p))
        if x is not None and y is not None:
            out.append((x, y))
    return sorted(out)


def _series(ax: Axes, xy: list[tuple[float, float]], label: str, colour: str, marker: str, measured: bool) -> None:
    """One front series: certified solid and filled, measured dashed and hollow."""
    if not xy:
        return
    xs, ys = zip(*xy)
    ax.plot(xs, ys, color=colour, marker=marker, ms=5.5, lw=1.3, ls="--" if measured else "-",
            mfc="white" if measured else colour, mec=colour, mew=1.3, label=label, zorder=3)


def _structure_style(name: str) -> tuple[str, str, str]:
    for key, legend, colour, marker in _STRUCTURES:
        if key == name:
            return legend, colour, marker
    return f"{name} structure", *_OTHER_STRUCTURE


def _front_series(ax: Axes, front: list[Mapping[str, Any]]) -> None:
    names = list(dict.fromkeys(str(p.get("structure")) for p in front))
    order = {key: k for k, (key, *_rest) in enumerate(_STRUCTURES)}
    for name in sorted(names, key=lambda n: order.get(n, len(order))):
        pts = [p for p in front if str(p.get("structure")) == name]
        legend, colour, marker = _structure_style(name)
        _series(ax, _xy(pts, _certified_rate), f"{legend}, certified rate", colour, marker, False)
        _series(ax, _xy(pts, _measured_rate), f"{legend}, measured rate", colour, marker, True)


def _spec_point_series(ax: Axes, points: list[Mapping[str, Any]]) -> None:
    for rate, name, fill in ((_certified_rate, "certified", _SPEC_POINT_COLOUR), (_measured_rate, "measured", "none")):
        xy = _xy(points, rate)
        if xy:
            ax.plot(*zip(*xy), ls="none", marker="o", ms=3.5, mfc=fill, mec=_SPEC_POINT_COLOUR, mew=1.0,
                    label=f"spec's own thresholds, {name} rate", zorder=4)


def _mark(ax: Axes, point: Mapping[str, Any], name: str, style: tuple[str, str, float], label: Any = None) -> None:
    """A marker named ``name`` on the plot (and ``name (label)`` in the legend) at a design's
    certified rate (filled) and measured rate (hollow)."""
    colour, marker, size = style
    legend = f"{name} ({label})" if label else name
    for rate, kind, fill in ((_certified_rate, "certified", colour), (_measured_rate, "measured", "white")):
        xy = _xy([point], rate)
        if not xy:
            continue
        ax.plot(*xy[0], ls="none", marker=marker, ms=size, mfc=fill, mec="black", mew=1.1,
                label=f"{legend}, {kind} rate", zorder=6)
        ax.annotate(name, xy[0], textcoords="offset points", xytext=(8, 6), fontsize=8.5, zorder=7,
                    bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.8))


def _axis_label(doc: Mapping[str, Any]) -> str:
    weights = doc.get("weights")
    uniform = isinstance(weights, list) and all(_num(w) == 1 for w in weights)
    return "spike rate, all neurons [spikes/s]" if uniform else "weighted spike rate (objective weights) [spikes/s]"


def front_plot(doc: Mapping[str, Any]) -> str | None:
    """The Pareto front, log-log: spike rate against certified ultimate bound, as inline SVG.

    Parameters
    ----------
    doc
        The ``spikecert design`` document.

    Returns
    -------
    str or None
        ``<svg>`` markup (ids prefixed ``design-front-``), or None when no point of the
        document has a finite positive bound and rate.
    """
    import matplotlib

    front = [p for p in _points(doc.get("front")) if p.get("reachable") is not False]
    spec_points = _points(doc.get("spec_points"))
    marks = [(p, name, style) for p, name, style in ((doc.get("reference"), "reference", _REFERENCE_STYLE),
                                                     (doc.get("chosen"), "chosen design", _CHOSEN_STYLE))
             if isinstance(p, Mapping)]
    everything = front + spec_points + [p for p, _, _ in marks]
    if not (_xy(everything, _certified_rate) or _xy(everything, _measured_rate)):
        return None
    with matplotlib.rc_context(P._RC):
        fig = P._figure(9.6, 5.0)
        ax = fig.subplots()
        _front_series(ax, front)
        _spec_point_series(ax, spec_points)
        for point, name, style in marks:
            _mark(ax, point, name, style, _map(point).get("label"))
        target = _positive(_map(doc.get("target")).get("ultimate_bound"))
        if target is not None:
            ax.axvline(target, color=_TARGET_COLOUR, ls=":", lw=1.6, label=f"target: limsup |x_p| ≤ {target:.4g}",
                       zorder=2)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("certified ultimate bound limsup |x_p|")
        ax.set_ylabel(_axis_label(doc))
        fig.legend(loc="outside right upper", frameon=False)
        return P._svg(fig, "design-front", "Pareto front: spike rate against certified ultimate bound")


# --------------------------------------------------------------------------- the page


def _verdict_context(doc: Mapping[str, Any]) -> dict[str, Any]:
    designed, line, reasons = design_verdict(doc)
    failed = _map(doc.get("certificate")).get("failed")
    plain = [(str(f), PLAIN_REASONS.get(str(f), "")) for f in failed] if isinstance(failed, list) else []
    return dict(designed=designed, verdict=line, reasons=reasons, failed=plain)


def _context(doc: Mapping[str, Any]) -> dict[str, Any]:
    from markupsafe import Markup

    svg = front_plot(doc)
    chosen = _map(doc.get("chosen"))
    front = _front_rows(doc)
    target = _map(doc.get("target"))
    return dict(
        **_verdict_context(doc), wrapper=WRAPPER_CLASS, version=__version__, not_simulated=NOT_SIMULATED,
        name=doc.get("name") or "design", spec=doc.get("spec"), sha=doc.get("spec_sha256"),
        target_text=doc.get("target_text") or "—", objective=doc.get("objective") or "—",
        weights=fmt(doc.get("weights")), doc_version=doc.get("version"),
        target_line=_positive(target.get("ultimate_bound")) is not None,
        savings=[_saving(doc, "certified"), _saving(doc, "measured")],
        chosen_bound=fmt(chosen.get("ultimate_bound")), chosen_meets=chosen.get("meets_target") is True,
        chosen_method=chosen.get("method"), certificate_bound=fmt(_map(doc.get("certificate")).get("ultimate_bound")),
        reference=isinstance(doc.get("reference"), Mapping), reference_label=_map(doc.get("reference")).get("label"),
        start_reason=doc.get("start_reason"), comparison=_comparison(doc), neurons=_neurons(chosen),
        tradeoff=_tradeoff(doc),
        structure=_structure(doc), svg=None if svg is None else Markup(svg), front=front,
        unreachable=sum(1 for r in front if not r["reachable"]), no_reference=NO_REFERENCE,
        front_measured=any(_simulated(p) for p in _points(doc.get("front"))), spec_points=_spec_rows(doc),
        search=_search(doc), freedom=_freedom(doc), timings=_timings(doc),
        wall=fmt(doc.get("wall_time_s"), 3) if doc.get("wall_time_s") is not None else None)


def render_design_report(doc: Mapping[str, Any]) -> str:
    """The HTML page of a ``spikecert design`` document.

    Parameters
    ----------
    doc
        The document as read from its JSON (``format`` ``"spikecert.design"``); any of
        ``measured``, ``reference``, ``start_allocated`` and the savings may be null.

    Returns
    -------
    str
        One self-contained HTML page: inline CSS scoped under :data:`WRAPPER_CLASS`, the
        front as inline SVG, no external URL.  Writing it to a file is the caller's job.

    Raises
    ------
    ValueError
        When ``doc`` is not a mapping of format ``"spikecert.design"``.
    """
    if not isinstance(doc, Mapping) or doc.get("format") != DESIGN_FORMAT:
        got = doc.get("format") if isinstance(doc, Mapping) else type(doc).__name__
        raise ValueError(f"not a {DESIGN_FORMAT} document (format: {got!r})")
    return _environment().get_template("design.html.j2").render(**_context(doc), fmt=fmt)

