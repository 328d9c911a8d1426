"""Notebook displays: the ``_repr_html_`` of :class:`~spikecert.certify.Certificate` and
:class:`~spikecert.simulate.StudyRun`.

A compact view (verdict, the checks, one row per case, one plot as inline SVG), not the
report page: the full page is :func:`spikecert.reports.report` (``spikecert.report``).  The CSS is scoped to one
element id per display (every rule starts with ``#<id>``), so nothing leaks into the
notebook's own styles, and the SVG ids are prefixed the same way.
"""

from __future__ import annotations

import math
import re
import uuid
from html import escape
from typing import TYPE_CHECKING, Any

import numpy as np

from ..frames import extreme

if TYPE_CHECKING:  # pragma: no cover
    from ..certify.result import Certificate
    from ..simulate.study import StudyRun

__all__ = ["certificate_html", "run_html"]

_STATUS_COLOUR = {"pass": "#1a7f37", "fail": "#cf222e", "warn": "#9a6700", "skip": "#6e7781",
                  "sound": "#1a7f37", "unsound": "#cf222e", "unvalidated": "#9a6700"}
_VERDICT_COLOUR = {"certified": "#1a7f37", "stable_no_bounds": "#9a6700", "not_certified": "#cf222e"}
_DETAIL_CHARS = 160  # a check's detail is cut here in the display (the report shows it whole)

_CSS = """
#{id} {{ font-family: system-ui, -apple-system, 'Segoe UI', sans-serif; font-size: 13px; line-height: 1.35;
        color: #1f2328; max-width: 980px; overflow-x: auto; }}
#{id} .sc-head {{ display: flex; gap: .6em; align-items: baseline; margin: .2em 0 .5em; }}
#{id} .sc-badge {{ color: #fff; border-radius: 4px; padding: .1em .5em; font-weight: 600; }}
#{id} table {{ border-collapse: collapse; margin: .3em 0 .8em; }}
#{id} th, #{id} td {{ border-bottom: 1px solid #d0d7de; padding: .2em .6em; text-align: right;
        vertical-align: top; }}
#{id} th {{ background: #f6f8fa; font-weight: 600; }}
#{id} td.sc-l, #{id} th.sc-l {{ text-align: left; }}
#{id} .sc-status {{ font-weight: 600; }}
#{id} details {{ margin: .2em 0; }}
#{id} summary {{ cursor: pointer; color: #0969da; }}
#{id} svg {{ max-width: 100%; height: auto; }}
#{id} .sc-scroll {{ overflow-x: auto; max-width: 100%; }}
"""


def _num(x: Any, digits: int = 4) -> str:
    if x is None:
        return "—"
    try:
        v = float(x)
    except (TypeError, ValueError):
        return escape(str(x))
    if math.isnan(v):
        return "—"
    if math.isinf(v):
        return "∞" if v > 0 else "−∞"
    return f"{v:.{digits}g}"


def _status(text: str) -> str:
    colour = _STATUS_COLOUR.get(text, "#1f2328")
    return f'<span class="sc-status" style="color:{colour}">{escape(text)}</span>'


def _scope_css(css: str, ident: str) -> str:
    """Every selector of ``css`` put under ``#ident`` (an inline SVG's own ``<style>``, e.g.
    matplotlib's ``*{stroke-linejoin: round}``, would otherwise apply to the whole page)."""
    return re.sub(r"([^{}]+)\{", lambda m: ", ".join(f"#{ident} {sel.strip()}" for sel in m.group(1).split(",")
                                                      if sel.strip()) + " {", css)


def _wrap(body: str) -> str:
    ident = f"spikecert-{uuid.uuid4().hex[:12]}"
    body = body.replace("sc-svg-", ident + "-")
    body = re.sub(r"(<style[^>]*>)(.*?)(</style>)", lambda m: m.group(1) + _scope_css(m.group(2), ident) + m.group(3),
                  body, flags=re.S)
    return f'<div id="{ident}"><style>{_CSS.format(id=ident)}</style>{body}</div>'


def _scroll(table: str) -> str:
    """A table in its own wrapper that scrolls sideways when it is wider than the cell
    (a notebook's output area clips what is wider than it)."""
    return f'<div class="sc-scroll">{table}</div>'


def _bounds_rows(cert: Certificate) -> str:
    rows = []
    for b in cert.bounds:
        env = b.envelope
        rows.append(f'<tr><td class="sc-l">{escape(b.label)}</td><td>{_num(b.ultimate_bound_xp)}</td>'
                    f"<td>{_num(None if env is None else env.c)}</td>"
                    f"<td>{_num(None if env is None else env.sigma)}</td>"
                    f"<td>{_num(None if env is None else env.b)}</td>"
                    f"<td>{_num(extreme(b.min_interspike_time, np.min))}</td>"
                    f'<td>{_num(extreme(b.max_spike_rate, np.max))}</td><td class="sc-l">{escape(b.method)}</td></tr>')
    return _scroll('<table><tr><th class="sc-l">case</th><th>limsup |x_p| ≤</th><th>c</th><th>σ</th><th>b</th>'
                   '<th>min ISI [s]</th><th>max rate [1/s]</th><th class="sc-l">method</th></tr>' + "".join(rows)
                   + "</table>")


def _checks_rows(cert: Certificate) -> str:
    rows = []
    for c in cert.checks:
        detail = c.detail if len(c.detail) <= _DETAIL_CHARS else c.detail[:_DETAIL_CHARS] + "…"
        rows.append(f'<tr><td class="sc-l">{escape(c.id)}</td><td class="sc-l">{_status(c.status)}</td>'
                    f'<td>{_num(c.margin)}</td><td class="sc-l">{escape(detail)}</td></tr>')
    return _scroll('<table><tr><th class="sc-l">check</th><th class="sc-l">status</th><th>margin</th>'
                   '<th class="sc-l">detail</th></tr>' + "".join(rows) + "</table>")


def certificate_html(cert: Certificate) -> str:
    """The display of a certificate: verdict, counts, the bounds per case, the checks
    (folded when all pass), the certified envelopes as an SVG plot."""
    counts: dict[str, int] = {}
    for c in cert.checks:
        counts[c.status] = counts.get(c.status, 0) + 1
    summary = ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))
    colour = _VERDICT_COLOUR.get(cert.verdict, "#1f2328")
    failed = any(c.status == "fail" for c in cert.checks)
    plot = _envelope_plot(cert)
    body = (f'<div class="sc-head"><span class="sc-badge" style="background:{colour}">{escape(cert.verdict_text)}'
            f"</span><b>{escape(cert.name)}</b><span>checks: {escape(summary)}; certify "
            f"{cert.wall_time_s:.2f} s</span></div>"
            + (f"<p>why: {escape(cert.no_bound_reason)}</p>" if cert.no_bound_reason else "")
            + f"{_bounds_rows(cert)}"
            f'<details{" open" if failed else ""}><summary>the {len(cert.checks)} checks</summary>'
            f"{_checks_rows(cert)}</details>"
            + (f"<details><summary>certified envelopes for |X(0)| = 1</summary>{plot}</details>" if plot else ""))
    return _wrap(body)


def _envelope_plot(cert: Certificate) -> str | None:
    """The certified envelope min_k c_k exp(-sigma_k t) + b_k of every case for |X(0)| = 1."""
    from .plots import _RC, _figure, _svg

    enveloped = [b for b in cert.bounds if b.envelope is not None]
    if not enveloped:
        return None
    import matplotlib

    sigmas = [s for b in enveloped for (_c, s, _b) in b.envelope.terms if s > 0] if enveloped else []  # type: ignore[union-attr]
    t_end = 5.0 / max(sigmas) if sigmas else 10.0
    t = np.linspace(0.0, t_end, 400)
    with matplotlib.rc_context(_RC):
        fig = _figure(6.4, 2.6)
        ax = fig.subplots()
        for b in enveloped:
            env = b.envelope
            assert env is not None
            curve = np.min([c * np.exp(-s * t) + bb for (c, s, bb) in env.terms], axis=0)
            ax.plot(t, curve, lw=1.2, label=b.label)
        ax.set_yscale("log")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("bound on |x_p(t)|")
        ax.legend(loc="upper right")
        return _svg(fig, "sc-svg-env", "certified envelopes for a unit initial deviation")


def run_html(run: StudyRun) -> str:
    """The display of a simulation: status, one row per case (measured beside
    certified), |x_p(t)| of the figure runs against their envelopes as an SVG plot."""
    from ..simulate.document import SimulationDocument
    from .plots import norm_plot

    rows = []
    for r in run.runs:
        b = r.batch
        isi = r.min_interspike_measured
        dwell = r.dwell_bound
        rows.append(f'<tr><td class="sc-l">{escape(r.label)}</td><td class="sc-l">{_status(r.status)}</td>'
                    f"<td>{b.n_initial_conditions}</td>"
                    f'<td>{"—" if b.continuous else _num(b.mean_spike_rate)}</td>'
                    f"<td>{_num(b.mean_window_max_norm)}</td><td>{_num(b.worst_window_max_norm)}</td>"
                    f"<td>{_num(None if r.bound is None else r.bound.ultimate_bound_xp)}</td>"
                    f"<td>{_num(r.conservatism, 3)}</td><td>{b.envelope_violations}</td>"
                    f"<td>{_num(b.worst_margin, 3)}</td>"
                    f"<td>{_num(None if isi is None else float(np.min(isi)), 3)} / "
                    f"{_num(None if dwell is None else float(np.min(dwell)), 3)}</td></tr>")
    table = _scroll('<table><tr><th class="sc-l">case</th><th class="sc-l">validation</th><th>ICs</th>'
                    "<th>mean spike rate [1/s]</th><th>mean window max|x_p|</th><th>worst window max|x_p|</th>"
                    "<th>certified limsup</th><th>conservatism</th><th>envelope violations</th><th>worst margin</th>"
                    "<th>min ISI measured / certified [s]</th></tr>" + "".join(rows) + "</table>")
    reasons = "".join(f"<li>{escape(u['case'])}: {escape(str(u['reason']))}</li>" for u in run.unvalidated)
    doc = SimulationDocument.from_dict(run.to_dict())
    plot = norm_plot(doc, run.certificate)
    plot = None if plot is None else plot.replace('id="norms-', 'id="sc-svg-norms-').replace(
        "url(#norms-", "url(#sc-svg-norms-").replace('href="#norms-', 'href="#sc-svg-norms-')
    w0, w1 = run.window
    body = (f'<div class="sc-head"><span class="sc-badge" style="background:{_STATUS_COLOUR.get(run.status)}">'
            f"{escape(run.status)}</span><b>{escape(run.name)}</b><span>horizon {run.horizon:g} s, window "
            f"[{w0:g}, {w1:g}], {run.wall_time_s:.2f} s</span></div>{table}"
            + (f"<p>not validated:</p><ul>{reasons}</ul>" if reasons else "")
            + (f"<details open><summary>|x_p(t)| of the figure runs against the certified envelope</summary>{plot}"
               "</details>" if plot else ""))
    return _wrap(body)
