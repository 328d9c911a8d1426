"""Report figures as inline SVG: small functions of the typed certificate and simulation.

Every function takes the documents the report reads (a
:class:`~spikecert.certify.Certificate` and a
:class:`~spikecert.simulate.document.SimulationDocument`, both read back from their JSON
form), never live results, so a report rebuilt ``--from-json`` draws exactly the same
figures.  Each returns an SVG string ready to be inlined in HTML, or ``None`` when the
data it needs is absent (the report then says what is missing).  A series is named by
its case label (:func:`spikecert.cases.case_label`, the documents' ``case``).

Figures are drawn with :class:`matplotlib.figure.Figure` (no pyplot, no global state).
Series differ in colour *and* line style *and* marker, and the colours have distinct
luminance, so they stay distinguishable in greyscale and in print.
"""

from __future__ import annotations

import io
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..cases import CaseKey, Threshold, case_key, case_label

if TYPE_CHECKING:  # pragma: no cover - matplotlib is imported where a figure is drawn
    from matplotlib.figure import Figure
    from matplotlib.typing import RcKeyType

    from ..certify import BoundEntry, Certificate
    from ..simulate.document import FigureRecord, SimulationDocument

__all__ = [
    "SeriesStyle",
    "series_styles",
    "finite",
    "finite_values",
    "decimate_minmax",
    "pick_raster_record",
    "norm_plot",
    "raster_plot",
    "tradeoff_plot",
    "distribution_plot",
    "window_envelope",
    "MAX_PLOT_POINTS",
    "RASTER_SPIKE_BUDGET",
]

#: Points kept per curve after min/max decimation (each bucket keeps its min and max).
MAX_PLOT_POINTS = 1600
#: The raster shows the smallest threshold whose figure run has at most this many spikes.
RASTER_SPIKE_BUDGET = 3000

# Okabe-Ito colours ordered by luminance (greyscale levels ~0, 87, 119, 162, 110, 150).
_COLOURS = ("#0072B2", "#D55E00", "#E69F00", "#009E73", "#CC79A7", "#56B4E9")
_LINESTYLES = ("--", "-.", ":", (0, (5, 1, 1, 1, 1, 1)), (0, (8, 2)), (0, (1, 3)))
_MARKERS = ("s", "^", "D", "v", "P", "X")
_BOUND_COLOUR = "#8B0000"  # dark red, drawn dotted; envelope black dashed


@dataclass(frozen=True)
class SeriesStyle:
    """How one series (baseline or one threshold) is drawn everywhere; ``label`` is the
    case's :func:`~spikecert.cases.case_label`."""

    label: str
    colour: str
    linestyle: Any
    marker: str


def _order(threshold: Threshold | None) -> float:
    """Series order: the baseline first, then by the largest neuron threshold."""
    return -math.inf if threshold is None else max(v for row in threshold.key for v in row)


def series_styles(thresholds: Sequence[Threshold | None]) -> dict[CaseKey, SeriesStyle]:
    """One style per case key, ordered by threshold; the baseline is black and solid."""
    out = {case_key(None): SeriesStyle(case_label(None), "#000000", "-", "o")}
    ordered = sorted({t.key: t for t in thresholds if t is not None}.values(), key=_order)
    for k, t in enumerate(ordered):
        j = k % len(_COLOURS)
        out[case_key(t)] = SeriesStyle(case_label(t), _COLOURS[j], _LINESTYLES[j], _MARKERS[j])
    return out


# --------------------------------------------------------------------------- data access


def finite(value: float | None) -> float | None:
    """``value`` when it is a finite number, else None (what a plot or a cell can show)."""
    return value if value is not None and math.isfinite(value) else None


def finite_values(values: np.ndarray) -> np.ndarray:
    """The finite entries of ``values`` (a window norm is -inf for a trajectory stopped
    before the window)."""
    return values[np.isfinite(values)]


def _bounds_by_key(cert: Certificate | None) -> dict[CaseKey, BoundEntry]:
    """The certificate's bound entries by case key (a simulated case may have none when the
    certificate was made for other thresholds: then no bound is drawn for it)."""
    return {} if cert is None else {b.key: b for b in cert.bounds}


def _ultimate(bounds: dict[CaseKey, BoundEntry], key: CaseKey) -> float | None:
    b = bounds.get(key)
    return None if b is None else finite(b.ultimate_bound_xp)


def decimate_minmax(t: np.ndarray, y: np.ndarray, n_points: int = MAX_PLOT_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """Keep the min and the max of ``y`` in each of ``n_points // 2`` time buckets.

    The drawn band of a fast oscillation is preserved (a plain stride would alias it),
    and the first and last samples are kept.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.size <= n_points:
        return t, y
    n_b = max(1, n_points // 2)
    edges = np.linspace(0, t.size, n_b + 1).astype(int)
    idx = [0]
    for lo, hi in zip(edges[:-1], edges[1:]):
        if hi <= lo:
            continue
        seg = y[lo:hi]
        a, b = lo + int(np.nanargmin(seg)), lo + int(np.nanargmax(seg))
        idx.extend(sorted((a, b)))
    idx.append(t.size - 1)
    keep = np.unique(np.array(idx))
    return t[keep], y[keep]


def _spike_rows(rec: FigureRecord, signal_names: Mapping[str, Sequence[str]] | None = None,
                ) -> list[tuple[str, int, np.ndarray, int]]:
    """Raster rows ``(label, sign, times, total count)``: neuron (i,1) then (i,2) per channel,
    named by link (``y1 +`` a sensor neuron, ``u1 −`` a neuron of the plant-input link), or by the
    plant's output / input names (``signal_names``, a certificate's ``info.names``)."""
    names = rec.threshold.channel_names(signal_names) if rec.threshold is not None else []
    rows = []
    for i, chan in enumerate(rec.spike_times):
        name = names[i] if i < len(names) else f"y{i + 1}"
        for l, sign in ((0, +1), (1, -1)):
            rows.append((f"{name} {'+' if sign > 0 else '−'}", sign, chan[l], int(rec.spike_counts[i, l])))
    return rows


def pick_raster_record(sim: SimulationDocument | None) -> FigureRecord | None:
    """The figure run whose raster is shown: the smallest threshold with at most
    :data:`RASTER_SPIKE_BUDGET` spikes, else the one with the fewest (None: no spiking run)."""
    cands = [(_order(rec.threshold), rec.n_spikes, rec) for rec in (sim.figure if sim is not None else ())
             if rec.threshold is not None and rec.spike_times]
    if not cands:
        return None
    fits = [c for c in cands if 0 < c[1] <= RASTER_SPIKE_BUDGET]
    if fits:
        return min(fits, key=lambda c: c[0])[2]
    return min(cands, key=lambda c: (c[1] == 0, c[1]))[2]


# --------------------------------------------------------------------------- SVG output


def _figure(width: float, height: float) -> Figure:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    return fig


_RC: dict[RcKeyType, Any] = {
    "svg.fonttype": "none",  # text stays text: small, selectable, printed crisply
    "font.size": 9.5,
    "axes.titlesize": 10,
    "axes.labelsize": 9.5,
    "legend.fontsize": 8.5,
    "font.family": "sans-serif",
    "font.sans-serif": ["DejaVu Sans"],  # bundled with matplotlib: identical layout on every machine
    "axes.grid": True,
    "grid.color": "#d0d0d0",
    "grid.linewidth": 0.5,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "path.simplify": True,
}


def _svg(fig: Figure, name: str, title: str) -> str:
    """Serialise ``fig`` as an inline-ready <svg> whose ids are unique to ``name``."""
    import matplotlib

    buf = io.StringIO()
    with matplotlib.rc_context({**_RC, "svg.hashsalt": f"spikecert-{name}"}):
        fig.savefig(buf, format="svg", metadata={"Date": None, "Creator": None, "Format": None,
                                                 "Type": None})
    text = buf.getvalue()
    text = text[text.index("<svg"):]
    text = re.sub(r"<metadata>.*?</metadata>\s*", "", text, flags=re.S)
    prefix = f"{name}-"
    text = re.sub(r'\bid="([^"]+)"', lambda m: f'id="{prefix}{m.group(1)}"', text)
    text = re.sub(r'url\(#([^)]+)\)', lambda m: f"url(#{prefix}{m.group(1)})", text)
    text = re.sub(r'href="#([^"]+)"', lambda m: f'href="#{prefix}{m.group(1)}"', text)
    # every text gets a fallback: DejaVu Sans where installed, else the metrically closest Verdana
    text = re.sub(r"font-family: ?'DejaVu Sans'(?!,)", "font-family: 'DejaVu Sans', Verdana, sans-serif", text)
    text = text.replace("'DejaVu Sans', sans-serif", "'DejaVu Sans', Verdana, sans-serif")
    safe_title = title.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    text = text.replace("<svg ", f'<svg role="img" aria-label="{safe_title}" class="plot" ', 1)
    return text.strip()


#: The lower end of a log axis with no positive value to show.
LOG_AXIS_FLOOR = 1e-6


def _log_floor(values: Sequence[float | None]) -> float:
    pos = [v for v in values if v is not None and v > 0 and math.isfinite(v)]
    return min(pos) if pos else LOG_AXIS_FLOOR


# --------------------------------------------------------------------------- the figures


def norm_plot(sim: SimulationDocument | None, cert: Certificate | None) -> str | None:
    """|x_p(t)| of the figure run per threshold and baseline, with the certified
    envelope c exp(-sigma t)|X0| + b tested along it and the ultimate bound drawn over it
    (log scale)."""
    import matplotlib

    if sim is None:
        return None
    recs = sorted((r for r in sim.figure if r.times.size), key=lambda r: _order(r.threshold))
    if not recs:
        return None
    styles = series_styles([r.threshold for r in recs])
    bounds = _bounds_by_key(cert)
    window = sim.window
    n = len(recs)
    ncols = 1 if n == 1 else 2
    nrows = math.ceil(n / ncols)
    with matplotlib.rc_context(_RC):
        fig = _figure(9.6, 2.55 * nrows + 0.45)
        axes = np.atleast_1d(fig.subplots(nrows, ncols, sharex=True, sharey=True, squeeze=False)).ravel()
        lows: list[float | None] = []
        highs: list[float | None] = []
        for ax, rec in zip(axes, recs):
            st = styles[rec.key]
            t, y = decimate_minmax(rec.times, rec.x_p_norm)
            ypos = np.where(y > 0, y, np.nan)
            ax.axvspan(window[0], window[1], color="#eeeeee", zorder=0, lw=0)
            ax.plot(t, ypos, color=st.colour, lw=1.0, ls="-", label="measured |x_p(t)|", zorder=2)
            lows.append(np.nanmin(ypos) if np.isfinite(ypos).any() else None)
            highs.append(np.nanmax(ypos) if np.isfinite(ypos).any() else None)
            tested = rec.envelope
            if tested is not None and math.isfinite(tested.x0_norm):
                tt = np.linspace(float(t[0]), float(t[-1]), 200)
                e = np.asarray(tested.at(tt))
                ax.plot(tt, e, color="#000000", ls="--", lw=1.2, label="certified envelope", zorder=3)
                highs.append(float(e.max()))
            ult = _ultimate(bounds, rec.key)
            if ult is not None and ult > 0:
                ax.axhline(ult, color=_BOUND_COLOUR, ls=":", lw=1.6, label="ultimate bound", zorder=3)
                lows.append(ult)
            ax.set_title(rec.label, loc="left")
            ax.set_yscale("log")
        for ax in axes[len(recs):]:
            ax.set_visible(False)
        axes[0].set_xlim(0, sim.horizon)
        lo, hi = _log_floor(lows), max([h for h in highs if h] or [1.0])
        axes[0].set_ylim(lo / 3, hi * 3)
        for k, ax in enumerate(axes[:len(recs)]):
            if k % ncols == 0:
                ax.set_ylabel("|x_p(t)|")
            if k >= len(recs) - ncols:
                ax.set_xlabel("t [s]")
                ax.tick_params(labelbottom=True)
        handles, labels = [], []
        for ax in axes[:len(recs)]:
            for h, lab in zip(*ax.get_legend_handles_labels()):
                if lab not in labels:
                    handles.append(h)
                    labels.append(lab)
        from matplotlib.patches import Patch

        handles.append(Patch(color="#eeeeee"))
        labels.append(f"metric window [{window[0]:g}, {window[1]:g}]")
        fig.legend(handles, labels, loc="outside lower center", ncols=len(labels), frameon=False)
        return _svg(fig, "norms", "|x_p(t)| per threshold with certified envelope and ultimate bound")


def raster_plot(rec: FigureRecord | None, signal_names: Mapping[str, Sequence[str]] | None = None) -> str | None:
    """Spike raster of one figure run (:func:`pick_raster_record`): one row per neuron,
    positive neurons solid ticks, negative neurons dotted ticks in another colour."""
    import matplotlib

    if rec is None or rec.continuous or not rec.spike_times:
        return None
    rows = _spike_rows(rec, signal_names)
    t_end = float(rec.times[-1]) if rec.times.size else max((float(r[2].max()) for r in rows if r[2].size),
                                                             default=1.0)
    truncated = any(r[2].size < r[3] for r in rows)
    cap = rec.spikes_truncated_at
    with matplotlib.rc_context(_RC):
        fig = _figure(9.6, 0.42 * len(rows) + 1.3)
        ax = fig.subplots()
        ax.grid(False)
        n = len(rows)
        for k, (label, sign, times, total) in enumerate(rows):
            y = n - 1 - k
            if times.size:
                xs = np.repeat(times, 3)
                ys = np.tile(np.array([y - 0.38, y + 0.38, np.nan]), times.size)
                xs[2::3] = np.nan
                if sign > 0:
                    ax.plot(xs, ys, color="#0072B2", lw=0.8, ls="-", solid_capstyle="butt")
                else:
                    ax.plot(xs, ys, color="#D55E00", lw=1.1, ls=(0, (1.2, 0.8)))
            shown = f"{times.size} of {total}" if times.size < total else f"{total}"
            ax.annotate(f"{shown} spikes", (1.005, y), xycoords=("axes fraction", "data"), va="center",
                        fontsize=8, annotation_clip=False)
        ax.set_yticks(range(n), [r[0] for r in reversed(rows)])
        ax.set_ylim(-0.7, n - 0.3)
        ax.set_xlim(0, t_end)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("neuron (channel, sign)")
        links = rec.threshold.links if rec.threshold is not None else ()
        if len(links) > 1:  # a rule between the links' neurons, each block named
            top = n
            for name, count in links:
                ax.annotate(f"{name} link", (0.0, top - 0.45), xycoords=("axes fraction", "data"), fontsize=8,
                            va="top", ha="left", color="#555555",
                            bbox=dict(facecolor="white", edgecolor="none", pad=1.0))
                top -= 2 * count
                if top > 0:
                    ax.axhline(top - 0.5, color="#999999", lw=0.8)
        note = ""
        if truncated:
            note = f" (first {cap} spikes per neuron embedded)" if cap else " (spikes embedded are truncated)"
        if note:
            ax.set_title(note.strip(" ()"), loc="left", fontsize=8.5)
        from matplotlib.lines import Line2D

        fig.legend([Line2D([], [], color="#0072B2", lw=1.5), Line2D([], [], color="#D55E00", lw=1.5, ls=":")],
                   ["positive neuron (i,1): +α", "negative neuron (i,2): −α"], loc="outside lower center",
                   ncols=2, frameon=False)
        return _svg(fig, "raster", f"spike raster for {rec.label}")


def tradeoff_plot(sim: SimulationDocument | None) -> str | None:
    """Log-log trade-off, one point per threshold: mean spiking rate against the
    measured window norm (range over ICs as a bar) and against the predicted bound."""
    import matplotlib

    if sim is None:
        return None
    pts: list[tuple[float, float, float | None, Threshold, float | None, float | None]] = []
    base = None
    for r in sim.runs:
        meas = finite(r.mean_window_max_norm)
        if r.threshold is None:
            base = meas
            continue
        rate = finite(r.mean_spike_rate)
        if rate is None or rate <= 0 or meas is None or meas <= 0:
            continue
        norms = finite_values(r.window_max_norms)
        lo = float(norms.min()) if norms.size else None
        pts.append((rate, meas, finite(r.predicted_ultimate_bound), r.threshold, lo,
                    finite(r.worst_window_max_norm)))
    if not pts:
        return None
    pts.sort(key=lambda p: p[0])
    styles = series_styles([p[3] for p in pts])
    with matplotlib.rc_context(_RC):
        fig = _figure(5.4, 4.2)
        ax = fig.subplots()
        rates = [p[0] for p in pts]
        ax.plot(rates, [p[1] for p in pts], color="#333333", lw=1.0, ls="-", zorder=1)
        preds = [(p[0], p[2]) for p in pts if p[2] is not None and p[2] > 0]
        if preds:
            ax.plot(*zip(*preds), color=_BOUND_COLOUR, lw=1.0, ls="--", zorder=1)
        for rate, meas, pred, threshold, lo, hi in pts:
            st = styles[case_key(threshold)]
            if lo is not None and hi is not None and hi >= lo:
                ax.vlines(rate, lo, hi, color=st.colour, lw=2.5, alpha=0.45, zorder=1)
            ax.plot([rate], [meas], marker="o", color=st.colour, mec="black", ms=7, ls="none", zorder=3)
            if pred is not None and pred > 0:
                ax.plot([rate], [pred], marker="s", mfc="white", mec=st.colour, mew=1.8, ms=7, ls="none", zorder=3)
            ax.annotate(st.label, (rate, meas), textcoords="offset points", xytext=(-8, 8), ha="right", fontsize=8.5,
                        bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.8))
        if base is not None and base > 0:
            ax.axhline(base, color="#000000", ls="-.", lw=1.0, zorder=0)
        from matplotlib.lines import Line2D

        handles = [Line2D([], [], color="#333333", marker="o", mec="black", mfc="#999999", ls="-"),
                   Line2D([], [], color=_BOUND_COLOUR, marker="s", mfc="white", mec=_BOUND_COLOUR, ls="--"),
                   Line2D([], [], color="#999999", lw=2.5, alpha=0.6)]
        labels = ["measured mean window norm", "predicted ultimate bound", "range over initial conditions"]
        if base is not None and base > 0:
            handles.append(Line2D([], [], color="#000000", ls="-."))
            labels.append("continuous baseline (measured)")
        ax.legend(handles, labels, loc="best", frameon=True, framealpha=0.9)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("mean spiking rate, all neurons [spikes/s]")
        ax.set_ylabel("max |x_p| over the metric window")
        xs = np.array(rates)
        ax.set_xlim(xs.min() / 2.5, xs.max() * 2.5)
        return _svg(fig, "tradeoff", "spiking rate against measured window norm and predicted bound")


def window_envelope(bound: BoundEntry | None, window: tuple[float, float], x0_norm: float | None) -> float | None:
    """The largest value over the metric window of the certified envelope
    min_k c_k exp(-sigma_k t)|X0| + b_k for |X0| = ``x0_norm`` (the certificate's
    ``initial_deviation_max``: every simulated initial condition is at most that far
    from the target): what a window max of |x_p| is certified against, while the
    ultimate bound bounds only limsup |x_p|.  None without an envelope or |X0|."""
    if bound is None or bound.envelope is None or x0_norm is None or not math.isfinite(x0_norm):
        return None
    values = [float(bound.envelope.at(t, x0_norm)) for t in window]
    return finite(max(values))


def distribution_plot(sim: SimulationDocument | None, cert: Certificate | None) -> str | None:
    """Distribution over initial conditions of the window max norm per threshold
    (box plot plus every point), with the certified envelope over the window
    (:func:`window_envelope`) dashed and the predicted ultimate bound dotted beside it.

    A window max of 0 (a trajectory that never left the target, e.g. from the target
    itself) has no place on the log axis: it is drawn as a hollow triangle on the axis
    and counted in the legend; the box and whiskers are those of the positive values."""
    import matplotlib

    if sim is None:
        return None
    data = [(r, v) for r in sim.runs if (v := finite_values(r.window_max_norms)).size]
    data.sort(key=lambda x: _order(x[0].threshold))
    if not data:
        return None
    styles = series_styles([r.threshold for r, _ in data])
    bounds = _bounds_by_key(cert)
    x0_max = None if cert is None else finite(_float_or_none(cert.info.get("initial_deviation_max")))
    with matplotlib.rc_context(_RC):
        fig = _figure(5.4, 4.2)
        ax = fig.subplots()
        pos = np.arange(len(data))
        vals = [v[v > 0] for _, v in data]
        zeros = [int(np.count_nonzero(v == 0)) for _, v in data]
        bp = ax.boxplot([v if v.size else [np.nan] for v in vals], positions=pos, widths=0.55, whis=(0, 100),
                        showfliers=False, patch_artist=True, medianprops=dict(color="black", lw=1.8),
                        zorder=4, whiskerprops=dict(zorder=4), capprops=dict(zorder=4))
        for box, (r, _) in zip(bp["boxes"], data):
            box.set_facecolor("none")
            box.set_edgecolor(styles[r.key].colour)
            box.set_linewidth(1.4)
        rng = np.random.default_rng(0)  # deterministic jitter
        envelopes = []
        for k, ((r, _), v) in enumerate(zip(data, vals)):
            st = styles[r.key]
            ax.plot(k + rng.uniform(-0.2, 0.2, v.size), v, ls="none", marker=st.marker, ms=3.0,
                    mfc=st.colour, mec="none", alpha=0.45, zorder=3)
            ult = _ultimate(bounds, r.key)
            if ult is not None and ult > 0:
                ax.hlines(ult, k - 0.33, k + 0.33, color=_BOUND_COLOUR, ls=":", lw=2.0, zorder=4)
            env = window_envelope(bounds.get(r.key), sim.window, x0_max)
            if env is not None and env > 0:
                ax.hlines(env, k - 0.33, k + 0.33, color="#000000", ls="--", lw=1.4, zorder=4,
                          gid=f"window-envelope-{k}")
                envelopes.append(env)
        ax.set_yscale("log")
        lo, hi = ax.get_ylim()
        ax.set_ylim(lo, max([hi, *(e * 2 for e in envelopes)]))
        from matplotlib.lines import Line2D

        handles = [Line2D([], [], color="#000000", ls="--", lw=1.4)] if envelopes else []
        labels = [f"certified envelope over the window, |X0| ≤ {x0_max:.3g}"] if envelopes else []
        handles.append(Line2D([], [], color=_BOUND_COLOUR, ls=":", lw=2.0))
        labels.append("predicted ultimate bound (limsup only)")
        if any(zeros):
            for k, ((r, _), n_zero) in enumerate(zip(data, zeros)):
                if n_zero:  # at the bottom of the axis (axes coordinates), drawn over it
                    ax.plot([k], [0.0], transform=ax.get_xaxis_transform(), ls="none", marker="^", ms=7,
                            mfc="white", mec=styles[r.key].colour, mew=1.4, clip_on=False, zorder=6,
                            gid=f"window-zero-{k}")
                    ax.annotate(f"{n_zero} at 0", (k, 0.0), xycoords=("data", "axes fraction"),
                                textcoords="offset points", xytext=(6, 3), fontsize=7.5, annotation_clip=False)
            handles.append(Line2D([], [], ls="none", marker="^", ms=7, mfc="white", mec="#333333", mew=1.4))
            labels.append(f"window max 0 ({sum(zeros)} initial condition(s)): drawn on the axis")
        fig.legend(handles, labels, loc="outside lower center", ncols=1, frameon=False, fontsize=8)
        n_ic = max(v.size for _, v in data)
        ax.set_xticks(pos, [r.label for r, _ in data])
        ax.set_ylabel("max |x_p| over the metric window")
        ax.set_xlabel(f"{n_ic} initial conditions per run")
        ax.grid(axis="x", visible=False)
        return _svg(fig, "distribution", "distribution over initial conditions of the window norm")


def _float_or_none(value: Any) -> float | None:
    """A number of the certificate's free-form ``info`` (JSON: inf and nan are strings), or None."""
    try:
        return None if value is None or isinstance(value, bool) else float(value)
    except (TypeError, ValueError):
        return None
