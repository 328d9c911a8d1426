"""The sweep page: one self-contained HTML page of a ``spikecert sweep`` table.

A sweep table has one row per (grid point, case): the point's index ``point``, one
column per swept axis, the case (``case``, ``continuous``, ``delta``), the certificate's
verdict and bounds and, when the sweep simulated, the measured metrics; ``error`` is the
message of a point that did not run (empty otherwise).  Parquet files carry the sweep's
description (spec, axes, whether it simulated) in the file metadata under
``METADATA_KEY`` (``"spikecert.sweep"``); a CSV file has none, and its axes are the columns between
``point`` and ``case``.

:func:`read_sweep_table` reads and validates a table, :func:`render_sweep_report`
draws the page (trade-off plot, heat maps for a 2-D grid, the Pareto front of certified
bound against spike rate, every row) and :func:`pareto_front` is the front itself.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import __version__
from .._optional import require
from ..errors import SpecError
from . import plots as P

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.colors import Normalize

#: A pandas DataFrame (pandas is optional and has no type information here).
DataFrame = Any

__all__ = ["SWEEP_FORMAT", "SWEEP_VERSION", "METADATA_KEY", "REQUIRED_COLUMNS", "SIMULATED_COLUMNS",
           "SweepMeta", "read_sweep_table", "read_sweep_bytes", "render_sweep_report", "pareto_front",
           "MAX_TABLE_ROWS"]

#: The ``format`` and ``version`` of the sweep metadata this page reads.
SWEEP_FORMAT = "spikecert.sweep"
SWEEP_VERSION = 1
#: The Parquet file-metadata key holding the sweep's JSON description.
METADATA_KEY = "spikecert.sweep"

_VERDICTS = ("certified", "stable_no_bounds", "not_certified")
_VALIDATION = ("sound", "unvalidated", "unsound")
_BOOL = ("continuous", "certified", "bounds_certified")
_FLOAT = ("delta", "ultimate_bound", "envelope_c", "envelope_sigma", "envelope_b", "dwell_time")
_SIM_FLOAT = ("mean_spike_rate", "mean_window_max", "worst_window_max", "worst_margin", "conservatism")
_SIM_INT = ("envelope_violations", "n_ics")

#: Columns every sweep table has (besides one per swept axis).
REQUIRED_COLUMNS = ("point", "case", "continuous", "delta", "verdict", "certified", "bounds_certified",
                    "failed_checks", *_FLOAT[1:], "error")
#: Columns a simulated sweep adds.
SIMULATED_COLUMNS = ("mean_spike_rate", "mean_window_max", "worst_window_max", "worst_margin",
                     "envelope_violations", "conservatism", "validation", "n_ics")

#: The table of all rows shows at most this many (the page says how many were left out).
MAX_TABLE_ROWS = 500
#: Heat-map cells are annotated with their value up to this many cells per side.
_ANNOTATE_CELLS = 12
#: At most this many heat maps per quantity (one per spiking case label).
_MAX_HEATMAPS = 6
#: Heat-map cell text size (points); above this many columns one point smaller, with 2 digits instead of 3.
_CELL_FONT = 7.5
_CELL_FONT_COLUMNS = 8
#: A tick label is written plainly unless that is this many characters longer than with an exponent.
_TICK_SLACK = 2
#: Characters of tick text the heat map's x axis holds side by side, and the most y ticks.
_X_TICK_CHARS = 60
_Y_TICKS = 14

_PARQUET_MAGIC = b"PAR1"


# --------------------------------------------------------------------------- reading


@dataclass(frozen=True)
class SweepMeta:
    """What a sweep table says about itself.

    Attributes
    ----------
    source
        The file it was read from (``<stdin>`` when piped).
    axes
        ``(name, values)`` per swept axis, in grid order.
    simulate
        Whether the sweep simulated (the table then has the ``SIMULATED_COLUMNS``).
    spec, spec_sha256, spikecert
        The spec file, its sha256 and the spikecert version of the sweep (None for a CSV).
    from_metadata
        True when read from the file's metadata; False when inferred (CSV).
    """

    source: str
    axes: tuple[tuple[str, tuple[Any, ...]], ...]
    simulate: bool
    spec: str | None = None
    spec_sha256: str | None = None
    spikecert: str | None = None
    from_metadata: bool = False
    extra: dict = field(default_factory=dict)

    @property
    def axis_names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.axes)

    @classmethod
    def from_dict(cls, meta: Mapping[str, Any], source: str = "<memory>") -> SweepMeta:
        """From the JSON of ``METADATA_KEY`` (``"spikecert.sweep"``) (format and version checked)."""
        where = f"metadata {METADATA_KEY!r}"
        if meta.get("format") != SWEEP_FORMAT:
            raise SpecError("is not a spikecert sweep", file=source, path=f"{where}.format", found=meta.get("format"),
                            expected=repr(SWEEP_FORMAT))
        if meta.get("version") != SWEEP_VERSION:
            raise SpecError("is a sweep format version this spikecert cannot read", file=source,
                            path=f"{where}.version", found=meta.get("version"),
                            expected=f"{SWEEP_VERSION} (spikecert {__version__})")
        axes = meta.get("axes")
        if not isinstance(axes, list) or not all(isinstance(a, Mapping) and isinstance(a.get("name"), str)
                                                 and isinstance(a.get("values"), list) for a in axes):
            raise SpecError("is malformed", file=source, path=f"{where}.axes", found=axes,
                            expected="a list of {name, values}")
        return cls(source=source, axes=tuple((a["name"], tuple(a["values"])) for a in axes),
                   simulate=bool(meta.get("simulate")), spec=meta.get("spec"), spec_sha256=meta.get("spec_sha256"),
                   spikecert=meta.get("spikecert"), from_metadata=True,
                   extra={k: v for k, v in meta.items()
                          if k not in ("format", "version", "axes", "simulate", "spec", "spec_sha256", "spikecert")})


def read_sweep_table(path: str | os.PathLike) -> tuple[DataFrame, SweepMeta]:
    """Read and validate the table of ``spikecert sweep``: Parquet (with its metadata) or CSV.

    The format is told by the content (a Parquet file begins with ``PAR1``), not the name.

    Parameters
    ----------
    path
        The ``.parquet`` or ``.csv`` file.

    Returns
    -------
    (DataFrame, SweepMeta)
        The rows, with the columns coerced to their types (``error`` and
        ``failed_checks`` empty strings when absent), and the sweep's description.

    Raises
    ------
    SpecError
        When the file cannot be read, its metadata is of another format or version, or
        a column is missing or malformed; the message names the file and the column.
    ~spikecert.errors.MissingDependency
        For a Parquet file when pyarrow is not installed (an ImportError naming
        ``pip install 'spikecert[sweep]'``).
    """
    name = os.fspath(path)
    try:
        raw = Path(name).read_bytes()
    except OSError as exc:
        raise SpecError(f"cannot be read: {exc.strerror}", file=name) from None
    return read_sweep_bytes(raw, name)


def read_sweep_bytes(raw: bytes, name: str) -> tuple[DataFrame, SweepMeta]:
    """:func:`read_sweep_table` of the bytes of a file (``name`` is how errors name it)."""
    if raw[:4] == _PARQUET_MAGIC:
        df, meta_json = _read_parquet(raw, name)
    else:
        raw, meta_json = _csv_metadata(raw)
        df = _read_csv(raw, name)
    if meta_json is not None:
        try:
            meta_dict = json.loads(meta_json)
        except json.JSONDecodeError as exc:
            raise SpecError(f"is not valid JSON: {exc.msg}", file=name, path=f"metadata {METADATA_KEY!r}") from None
        if not isinstance(meta_dict, dict):
            raise SpecError("is not a JSON object", file=name, path=f"metadata {METADATA_KEY!r}")
        meta = SweepMeta.from_dict(meta_dict, name)
    else:
        meta = _infer_meta(df, name)
    return _validate(df, meta), meta


def _read_parquet(raw: bytes, name: str) -> tuple[DataFrame, bytes | None]:
    pq = require("pyarrow.parquet", "sweep", f"{name}: reading a Parquet sweep table")
    pa = require("pyarrow", "sweep", f"{name}: reading a Parquet sweep table")

    try:
        table = pq.read_table(pa.BufferReader(raw))
    except (pa.ArrowException, OSError) as exc:
        raise SpecError(f"is not a readable Parquet file ({exc})", file=name) from None
    meta = (table.schema.metadata or {}).get(METADATA_KEY.encode())
    return table.to_pandas(), meta


def _csv_metadata(raw: bytes) -> tuple[bytes, bytes | None]:
    """A CSV written by ``spikecert sweep`` starts with its metadata line
    (:data:`spikecert.sweep.results.CSV_PREFIX` + JSON): (the table, the JSON) then; a plain
    CSV has none (its axes are inferred)."""
    from ..sweep.results import CSV_PREFIX

    prefix = CSV_PREFIX.encode()
    if not raw.startswith(prefix):
        return raw, None
    first, _, body = raw.partition(b"\n")
    return body, first[len(prefix):]


def _read_csv(raw: bytes, name: str) -> DataFrame:
    pd = require("pandas", "data", "a sweep table")

    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise SpecError("is neither Parquet nor UTF-8 CSV text", file=name) from None
    header = next(csv.reader(io.StringIO(text)), [])
    dup = sorted({c for c in header if header.count(c) > 1})
    if dup:
        raise SpecError(f"has the column {dup[0]!r} more than once", file=name, path=f"column {dup[0]!r}",
                        expected="one column per name (a swept axis named like a fixed column is that column)")
    try:
        return pd.read_csv(io.StringIO(text), keep_default_na=True, na_values=[""],
                           dtype={"error": str, "failed_checks": str, "case": str})
    except (pd.errors.ParserError, pd.errors.EmptyDataError, ValueError) as exc:
        raise SpecError(f"is neither Parquet nor a readable CSV table ({' '.join(str(exc).split())})", file=name,
                        expected="the table written by `spikecert sweep` (.parquet or .csv)") from None


def _infer_meta(df: DataFrame, name: str) -> SweepMeta:
    """A CSV's description: the axes are the columns between ``point`` and ``case``."""
    cols = list(df.columns)
    for col in ("point", "case"):
        if col not in cols:
            raise SpecError("is missing", file=name, path=f"column {col!r}",
                            expected="the table of `spikecert sweep` (columns point, <axes>, case, ...)")
    i, j = cols.index("point"), cols.index("case")
    if j < i:
        raise SpecError("comes before 'point'", file=name, path="column 'case'",
                        expected="the columns point, <axes>, case, ... in this order")
    axes = []
    for axis in cols[i + 1:j]:
        values = _axis_values(df, axis)
        axes.append((axis, tuple(values)))
    present = [c for c in SIMULATED_COLUMNS if c in cols]
    return SweepMeta(source=name, axes=tuple(axes), simulate=bool(present))


def _axis_values(df: DataFrame, axis: str) -> list[Any]:
    vals = df[axis].dropna().unique().tolist()
    try:
        return sorted(vals)
    except TypeError:
        return vals


def _validate(df: DataFrame, meta: SweepMeta) -> DataFrame:
    pd = require("pandas", "data", "a sweep table")

    name = meta.source
    need = list(REQUIRED_COLUMNS) + [a for a in meta.axis_names if a not in REQUIRED_COLUMNS]
    if meta.simulate:
        need += list(SIMULATED_COLUMNS)
    for col in need:
        if col not in df.columns:
            why = " (the sweep simulated)" if col in SIMULATED_COLUMNS else \
                " (a swept axis)" if col in meta.axis_names else ""
            raise SpecError(f"is missing{why}", file=name, path=f"column {col!r}",
                            expected="the table written by `spikecert sweep`")
    out = df.copy()
    for col in ("error", "failed_checks", "case", "verdict") + (("validation",) if meta.simulate else ()):
        out[col] = out[col].astype(object).where(out[col].notna(), "").astype(str)
    failed = out["error"].str.len() > 0
    for col in ("point",) + (_SIM_INT if meta.simulate else ()):
        num = pd.to_numeric(out[col], errors="coerce")
        if num[~failed].isna().any() or not np.all(np.mod(num.dropna(), 1) == 0):
            raise SpecError("is not an integer in every row", file=name, path=f"column {col!r}",
                            found=_first_bad(out[col], num), expected="an integer")
        out[col] = num.astype("Int64") if num.isna().any() else num.astype(int)
    for col in _FLOAT + (_SIM_FLOAT if meta.simulate else ()):
        num = pd.to_numeric(out[col], errors="coerce")
        if (num.isna() & out[col].notna()).any():
            raise SpecError("is not a number in every row", file=name, path=f"column {col!r}",
                            found=_first_bad(out[col], num), expected="a float (NaN for none, inf allowed)")
        out[col] = num.astype(float)
    for col in _BOOL:
        out[col] = _as_bool(out[col], failed, name, col)
    for col, allowed in (("verdict", _VERDICTS),) + ((("validation", _VALIDATION),) if meta.simulate else ()):
        bad = ~out[col].isin(allowed) & ~(failed | (out[col] == ""))
        if bad.any():
            raise SpecError("has an unknown value", file=name, path=f"column {col!r}",
                            found=out.loc[bad, col].iloc[0], expected=" or ".join(repr(v) for v in allowed))
    return out


def _first_bad(raw: Any, num: Any) -> Any:
    bad = raw[num.isna() & raw.notna()]
    return bad.iloc[0] if len(bad) else None


def _as_bool(col: Any, failed: Any, name: str, label: str) -> Any:
    truth = {"true": True, "false": False, "1": True, "0": False, "1.0": True, "0.0": False}

    def one(v: Any) -> Any:
        if isinstance(v, (bool, np.bool_)):
            return bool(v)
        if v is None or (isinstance(v, float) and math.isnan(v)):
            return None
        return truth.get(str(v).strip().lower())

    vals = col.map(one)
    bad = vals.isna() & ~failed
    if bad.any():
        raise SpecError("is not a boolean in every row", file=name, path=f"column {label!r}",
                        found=col[bad].iloc[0], expected="true or false")
    return vals.fillna(False).astype(bool)


# --------------------------------------------------------------------------- the Pareto front


def pareto_front(bound: Sequence[float] | np.ndarray, rate: Sequence[float] | np.ndarray) -> np.ndarray:
    """The non-dominated points of (``bound``, ``rate``), both to be minimised.

    Point *i* is dominated when some *j* has ``bound[j] <= bound[i]`` and ``rate[j] <=
    rate[i]`` with at least one strict; equal points do not dominate each other (all are
    kept).  A point with a NaN coordinate is never on the front and dominates nothing.

    Parameters
    ----------
    bound, rate
        Equal-length sequences of floats (``inf`` allowed).

    Returns
    -------
    numpy.ndarray
        A boolean mask, True on the front.
    """
    b = np.asarray(bound, dtype=float).ravel()
    r = np.asarray(rate, dtype=float).ravel()
    if b.shape != r.shape:
        raise ValueError(f"bound and rate differ in length ({b.size} and {r.size})")
    mask = np.zeros(b.size, dtype=bool)
    idx = np.flatnonzero(~(np.isnan(b) | np.isnan(r)))
    if not idx.size:
        return mask
    order = idx[np.lexsort((r[idx], b[idx]))]  # by bound, then rate
    best_before: float | None = None  # the least rate among strictly smaller bounds (None: none yet)
    k = 0
    while k < order.size:
        j = k
        while j < order.size and b[order[j]] == b[order[k]]:
            j += 1
        group = order[k:j]
        r_min = r[group[0]]  # sorted by rate within equal bounds
        if best_before is None or best_before > r_min:  # nothing with a smaller bound is as cheap
            mask[group[r[group] == r_min]] = True
        best_before = r_min if best_before is None else min(best_before, r_min)
        k = j
    return mask


# --------------------------------------------------------------------------- formatting


def _cell(x: Any, digits: int = 4) -> Any:
    """A table cell: :func:`~spikecert.reports.html.fmt`, with NaN and None as '—'."""
    from .html import fmt

    if x is None or type(x).__name__ == "NAType" or (isinstance(x, (float, np.floating)) and math.isnan(x)):
        return fmt(None)
    return fmt(x, digits)


def _short(x: Any, digits: int = 3, slack: int = 0) -> str:
    """A number in few characters for a tick label or a heat-map cell: ``digits``
    significant digits, plain or with an exponent without its padding, whichever is
    shorter (``1.23e-5``, not ``1.234e-05``; ``8.9e-4``, not ``0.00089``); plain when it
    is at most ``slack`` characters longer (``0.001`` rather than ``1e-3`` on an axis)."""
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, float, np.integer, np.floating)):
        return str(x)
    f = float(x)
    if not math.isfinite(f):
        return {math.inf: "∞", -math.inf: "−∞"}.get(f, "—")
    plain = f"{f:.{digits}g}"
    mant, exp = f"{f:.{digits - 1}e}".split("e")
    if "." in mant:
        mant = mant.rstrip("0").rstrip(".")
    short = f"{mant}e{int(exp)}"
    return plain if "e" not in plain and len(plain) <= len(short) + slack else short


def _axis_title(name: str) -> str:
    """A swept axis as a plot's axis label: its name, and what a threshold axis is."""
    return f"{name} (threshold Δ)" if _is_delta_axis(name) else name


def _tick_step(labels: Sequence[str], room_chars: float) -> int:
    """Every how many ticks a label is drawn so that none overlaps the next: the labels'
    width in characters against the room ``room_chars`` (characters the axis holds)."""
    widest = max((len(t) for t in labels), default=1) + 1
    return max(1, math.ceil(len(labels) * widest / max(room_chars, 1.0)))


def _is_delta_axis(name: str) -> bool:
    return name == "delta" or name.startswith("delta.")


def _numeric(values: Sequence[Any]) -> np.ndarray | None:
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        return None
    return arr


# --------------------------------------------------------------------------- per-point data


def _point_axes(df: DataFrame, meta: SweepMeta) -> dict[int, dict[str, Any]]:
    """Each point's axis values: the first non-missing value over its rows (a ``delta``
    axis is NaN on the baseline row)."""
    out: dict[int, dict[str, Any]] = {}
    for point, rows in df.groupby("point", sort=True):
        vals = {}
        for axis in meta.axis_names:
            col = rows[axis].dropna()
            vals[axis] = col.iloc[0] if len(col) else float("nan")
        out[int(point)] = vals
    return out


def _spiking(df: DataFrame) -> DataFrame:
    """The spiking cases of the points that ran."""
    return df[(~df["continuous"]) & (df["error"] == "")]


def _usable(df: DataFrame, meta: SweepMeta) -> np.ndarray:
    """Spiking rows with a finite positive certified bound (and rate when simulated)."""
    ok = df["bounds_certified"].to_numpy(bool) & np.isfinite(df["ultimate_bound"].to_numpy(float)) \
        & (df["ultimate_bound"].to_numpy(float) > 0)
    if meta.simulate:
        rate = df["mean_spike_rate"].to_numpy(float)
        ok &= np.isfinite(rate) & (rate > 0)
    return ok


def _colour_axes(meta: SweepMeta) -> list[str]:
    """The colourings of the trade-off plot: one per axis other than delta; the delta
    axes when only delta is swept; the case's ``delta`` when nothing else varies."""
    others = [a for a in meta.axis_names if not _is_delta_axis(a)]
    if others:
        return others
    deltas = [a for a in meta.axis_names if _is_delta_axis(a)]
    return deltas or ["delta"]


def _norm(values: np.ndarray) -> Normalize:
    from matplotlib.colors import LogNorm, Normalize

    v = values[np.isfinite(values)]
    if v.size and v.min() > 0 and v.max() / v.min() >= 10:
        return LogNorm(v.min(), v.max())
    lo, hi = (float(v.min()), float(v.max())) if v.size else (0.0, 1.0)
    return Normalize(lo, hi if hi > lo else lo + 1)


# --------------------------------------------------------------------------- figures


def tradeoff_figure(df: DataFrame, meta: SweepMeta, front: np.ndarray) -> str | None:
    """Certified ultimate bound (squares) and, when simulated, measured mean window max
    (circles) against the mean spike rate, log-log, one panel per colouring axis; the
    Pareto front ringed and joined.  Not simulated: the bound against the case's delta."""
    import matplotlib
    from matplotlib.lines import Line2D

    if not len(df):
        return None
    colourings = _colour_axes(meta)
    x_col = "mean_spike_rate" if meta.simulate else "delta"
    x = df[x_col].to_numpy(float)
    bound = df["ultimate_bound"].to_numpy(float)
    ok = np.isfinite(x) & (x > 0) & np.isfinite(bound) & (bound > 0) & df["bounds_certified"].to_numpy(bool)
    if not ok.any():
        return None
    meas = df["mean_window_max"].to_numpy(float) if meta.simulate else None
    n = len(colourings)
    with matplotlib.rc_context(P._RC):
        fig = P._figure(9.6 if n > 1 else 6.4, 4.3 * math.ceil(n / 2) if n > 1 else 4.6)
        axes = np.atleast_1d(fig.subplots(math.ceil(n / 2) if n > 1 else 1, 2 if n > 1 else 1, squeeze=False)).ravel()
        cmap = matplotlib.colormaps["viridis"]
        for ax, axis in zip(axes, colourings):
            cvals = _numeric(df[axis].tolist())
            numeric = cvals is not None and np.isfinite(cvals[ok]).any()
            if numeric:
                assert cvals is not None
                norm = _norm(cvals[ok])
                colours = [cmap(norm(c)) if math.isfinite(c) else "#999999" for c in cvals]
            else:
                labels = sorted({str(v) for v in df[axis]})
                colours = [P._COLOURS[labels.index(str(v)) % len(P._COLOURS)] for v in df[axis]]
            sel = np.flatnonzero(ok)
            ax.scatter(x[sel], bound[sel], c=[colours[i] for i in sel], marker="s", s=34, edgecolors="#333333",
                       linewidths=0.6, zorder=3)
            if meas is not None:
                m_ok = sel[np.isfinite(meas[sel]) & (meas[sel] > 0)]
                ax.scatter(x[m_ok], meas[m_ok], facecolors="white", edgecolors=[colours[i] for i in m_ok],
                           marker="o", s=30, linewidths=1.6, zorder=3)
            f_sel = np.flatnonzero(front & ok)
            if f_sel.size:
                o = f_sel[np.argsort(x[f_sel])]
                ax.plot(x[o], bound[o], color=P._BOUND_COLOUR, lw=1.0, ls="--", zorder=2)
                ax.scatter(x[o], bound[o], facecolors="none", edgecolors=P._BOUND_COLOUR, marker="o", s=150,
                           linewidths=1.6, zorder=4)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel("mean spiking rate, all neurons [spikes/s]" if meta.simulate else "threshold Δ of the case")
            ax.set_ylabel("|x_p|")
            ax.set_title(f"coloured by {axis}", loc="left")
            if numeric:
                from matplotlib.cm import ScalarMappable

                fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax, label=axis, shrink=0.85)
        for ax in axes[n:]:
            ax.set_visible(False)
        handles = [Line2D([], [], color="#777777", marker="s", mec="#333333", ls="none")]
        labels = ["certified ultimate bound"]
        if meas is not None:
            handles.append(Line2D([], [], color="#777777", marker="o", mfc="white", mew=1.6, ls="none"))
            labels.append("measured mean window max")
        if front.any():
            handles.append(Line2D([], [], color=P._BOUND_COLOUR, marker="o", mfc="none", ms=11, mew=1.6, ls="--"))
            labels.append("Pareto front (bound, rate)")
        fig.legend(handles, labels, loc="outside lower center", ncols=len(labels), frameon=False)
        return P._svg(fig, "sweep-tradeoff", "certified bound against spiking rate over the sweep")


def _heat_cells(df: DataFrame, meta: SweepMeta, value: str, a1: str, a2: str,
                points: dict[int, dict[str, Any]], case: str | None) -> tuple[np.ndarray, np.ndarray, list, list]:
    """(values, state, x values, y values): state 0 shown, 1 not certified / no value, 2 point failed."""
    v1, v2 = list(dict(meta.axes)[a1]), list(dict(meta.axes)[a2])
    vals = np.full((len(v2), len(v1)), np.nan)
    state = np.ones((len(v2), len(v1)), dtype=int)

    def where(axis_vals: list, v: Any) -> int | None:
        for k, w in enumerate(axis_vals):
            if w == v or (isinstance(w, float) and isinstance(v, float) and math.isclose(w, v)):
                return k
        return None

    for point, rows in df.groupby("point", sort=True):
        pv = points[int(point)]
        i, j = where(v2, pv[a2]), where(v1, pv[a1])
        if i is None or j is None:
            continue
        if (rows["error"] != "").any():
            state[i, j] = 2
            continue
        spk = rows[~rows["continuous"]]
        if case is not None:
            spk = spk[spk["case"] == case]
        if not len(spk):
            continue
        r = spk.iloc[0]
        ok = bool(r["bounds_certified"]) if value == "ultimate_bound" else True
        x = float(r[value])
        if ok and math.isfinite(x) and x > 0:
            vals[i, j], state[i, j] = x, 0
    return vals, state, v1, v2


def heatmap_figure(df: DataFrame, meta: SweepMeta, value: str, title: str, name: str,
                   case: str | None = None) -> str | None:
    """``value`` of the spiking case over the grid (axis 1 across, axis 2 up), log colour
    scale; cells without a value hatched grey, failed points cross-hatched."""
    import matplotlib
    from matplotlib.colors import LogNorm
    from matplotlib.patches import Patch, Rectangle

    if len(meta.axes) != 2:
        return None
    a1, a2 = meta.axis_names
    vals, state, v1, v2 = _heat_cells(df, meta, value, a1, a2, _point_axes(df, meta), case)
    with matplotlib.rc_context(P._RC):
        fig = P._figure(6.4, 4.6)
        ax = fig.subplots()
        ax.grid(False)
        finite = vals[state == 0]
        norm = None
        if finite.size:
            lo, hi = float(finite.min()), float(finite.max())
            norm = LogNorm(lo, hi if hi > lo else lo * 10)
            mesh = ax.pcolormesh(np.ma.masked_invalid(vals), cmap="viridis", norm=norm, edgecolors="white",
                                 linewidth=0.5)
            fig.colorbar(mesh, ax=ax, label=title)
        for i in range(vals.shape[0]):
            for j in range(vals.shape[1]):
                if state[i, j]:
                    ax.add_patch(Rectangle((j, i), 1, 1, facecolor="#e6e6e6" if state[i, j] == 1 else "#bdbdbd",
                                           edgecolor="#888888", hatch="///" if state[i, j] == 1 else "xx",
                                           lw=0.5))
                elif max(vals.shape) <= _ANNOTATE_CELLS and norm is not None:
                    light = norm(vals[i, j]) < 0.6
                    narrow = len(v1) > _CELL_FONT_COLUMNS  # fewer digits, smaller text
                    ax.text(j + 0.5, i + 0.5, _short(vals[i, j], 2 if narrow else 3), ha="center", va="center",
                            fontsize=_CELL_FONT - 1 if narrow else _CELL_FONT, color="white" if light else "black")
        ax.set_xlim(0, len(v1))
        ax.set_ylim(0, len(v2))
        x_labels, y_labels = [_short(v, slack=_TICK_SLACK) for v in v1], [_short(v, slack=_TICK_SLACK) for v in v2]
        # the x labels turn 45 degrees (a label then takes about 0.7 of its length across)
        turn = len(v1) * (max(map(len, x_labels), default=1) + 1) > _X_TICK_CHARS
        step1 = _tick_step(x_labels, _X_TICK_CHARS / (0.7 if turn else 1.0))
        step2 = max(1, math.ceil(len(v2) / _Y_TICKS))
        ax.set_xticks(np.arange(len(v1))[::step1] + 0.5, x_labels[::step1], rotation=45 if turn else 0,
                      ha="right" if turn else "center", rotation_mode="anchor" if turn else "default")
        ax.set_yticks(np.arange(len(v2))[::step2] + 0.5, y_labels[::step2])
        ax.set_xlabel(_axis_title(a1))
        ax.set_ylabel(_axis_title(a2))
        if case is not None:
            ax.set_title(case, loc="left")
        handles, labels = [], []
        if (state == 1).any():
            handles.append(Patch(facecolor="#e6e6e6", edgecolor="#888888", hatch="///"))
            labels.append("not certified / no value")
        if (state == 2).any():
            handles.append(Patch(facecolor="#bdbdbd", edgecolor="#888888", hatch="xx"))
            labels.append("point failed (error)")
        if handles:
            fig.legend(handles, labels, loc="outside lower center", ncols=len(labels), frameon=False)
        return P._svg(fig, name, f"{title} over {a1} and {a2}")


# --------------------------------------------------------------------------- context


def _front_mask(df: DataFrame, meta: SweepMeta) -> np.ndarray:
    """Pareto front over the spiking rows that ran with a certified bound (simulated only)."""
    mask = np.zeros(len(df), dtype=bool)
    if not meta.simulate:
        return mask
    ok = _usable(df, meta)
    if ok.any():
        mask[ok] = pareto_front(df["ultimate_bound"].to_numpy(float)[ok], df["mean_spike_rate"].to_numpy(float)[ok])
    return mask


def _columns(meta: SweepMeta) -> list[tuple[str, str]]:
    cols = [("point", "point"), *((a, a) for a in meta.axis_names if a != "delta"), ("case", "case"),
            ("delta", "Δ"), ("verdict", "verdict"), ("ultimate_bound", "ultimate bound |x_p|"),
            ("envelope_c", "c"), ("envelope_sigma", "σ"), ("envelope_b", "b"), ("dwell_time", "dwell time [s]")]
    if meta.simulate:
        cols += [("mean_spike_rate", "mean rate [1/s]"), ("mean_window_max", "mean window max"),
                 ("worst_window_max", "worst window max"), ("worst_margin", "worst margin"),
                 ("envelope_violations", "violations"), ("conservatism", "conservatism"),
                 ("validation", "validation"), ("n_ics", "ICs")]
    return cols + [("failed_checks", "failed checks"), ("error", "error")]


_TEXT_COLUMNS = ("case", "verdict", "validation", "failed_checks", "error")


def _cell_class(column: str) -> str:
    """The CSS class of a column's cells: numbers right-aligned, the case label unwrapped."""
    return "label" if column == "case" else "" if column in _TEXT_COLUMNS else "num"


def _row_cells(row: Mapping[str, Any], cols: list[tuple[str, str]]) -> list[Any]:
    return [_cell(row[c]) for c, _ in cols]


#: A point's verdict is the worst of its cases' (a point is certified only when every case is).
_POINT_VERDICTS = ("failed", "not_certified", "stable_no_bounds", "certified")


def _banner(df: DataFrame, meta: SweepMeta) -> dict[str, Any]:
    """The verdict banner: how many grid points are certified (every case of the point
    certified with bounds), stable without a bound, not certified or failed to run, and,
    when the sweep simulated, how many have a case that left its envelope."""
    counts = dict.fromkeys(_POINT_VERDICTS, 0)
    unsound = 0
    for _point, rows in df.groupby("point", sort=True):
        if (rows["error"] != "").any() or not rows["verdict"].isin(_VERDICTS).all():  # a row without a verdict
            verdict = "failed"  # did not run
        else:
            verdict = min(rows["verdict"], key=_POINT_VERDICTS.index)
        counts[verdict] += 1
        if meta.simulate and (rows["validation"] == "unsound").any():
            unsound += 1
    n = sum(counts.values())
    ok = counts["certified"] == n and not unsound
    if ok:
        title = f"ALL {n} POINTS CERTIFIED" if n != 1 else "THE POINT IS CERTIFIED"
    else:
        title = f"{counts['certified']} OF {n} POINTS CERTIFIED"
    parts = [f"{counts['certified']} certified", f"{counts['stable_no_bounds']} stable without a quantitative bound",
             f"{counts['not_certified']} not certified", f"{counts['failed']} failed to run"]
    if meta.simulate:
        parts.append(f"{unsound} unsound (a simulated trajectory left its certified envelope)" if unsound
                     else "no simulated trajectory left its certified envelope")
    return dict(ok=ok, title=title, counts=counts, unsound=unsound, points=n, sub="; ".join(parts))


def _context(df: DataFrame, meta: SweepMeta, max_rows: int) -> dict[str, Any]:
    from markupsafe import Markup

    df = df.sort_values(["point", "continuous", "delta"], ascending=[True, False, True],
                        kind="stable").reset_index(drop=True)
    points = _point_axes(df, meta)
    failed_rows = df[df["error"] != ""]
    failed = [dict(point=int(p), axes=[(a, _cell(points[int(p)][a])) for a in meta.axis_names],
                   error="; ".join(dict.fromkeys(rows["error"])))
              for p, rows in failed_rows.groupby("point", sort=True)]
    spk = _spiking(df).reset_index(drop=True)
    front = _front_mask(spk, meta)
    cols = _columns(meta)
    front_rows = spk[front].sort_values("mean_spike_rate", kind="stable") if front.any() else spk.iloc[:0]
    on_front = {(int(r["point"]), r["case"]) for _, r in front_rows.iterrows()}
    front_cols = [("point", "point"), *((a, a) for a in meta.axis_names), ("case", "case"),
                  ("ultimate_bound", "certified ultimate bound |x_p|"), ("mean_spike_rate", "mean rate [1/s]")]
    plots = []
    trade = tradeoff_figure(spk, meta, front)
    if meta.simulate:
        cap = ("One point per spiking case that ran, log-log. Squares: certified ultimate bound; open circles: "
               "measured max |x_p| over the metric window, averaged over the initial conditions; ringed and "
               "joined: the Pareto front of (certified bound, mean rate). ")
    else:
        cap = ("Not simulated: the sweep measured no spike rate, so the certified ultimate bound is drawn against "
               "the case's threshold Δ instead (larger Δ, fewer spikes), and there is no Pareto front. ")
    colourings = _colour_axes(meta)
    cap += ("One panel per swept parameter other than Δ, coloured by it." if any(not _is_delta_axis(a)
                                                                                 for a in meta.axis_names)
            else f"Coloured by {colourings[0]} (only Δ is swept).")
    cap += " Cases without a certified bound are not drawn."
    plots.append(dict(key="tradeoff", title="Trade-off: certified bound against "
                      + ("spiking rate" if meta.simulate else "threshold"),
                      caption=cap, svg=trade,
                      missing="no spiking case has a certified bound" + (" and a spike rate" if meta.simulate
                                                                         else "")))
    heat = []
    if len(meta.axes) == 2:
        labels = list(dict.fromkeys(spk["case"]))
        per_point = spk.groupby("point")["case"].nunique()
        cases: list[str | None] = [None] if (per_point <= 1).all() else labels[:_MAX_HEATMAPS]
        quantities = [("ultimate_bound", "certified ultimate bound |x_p|")]
        if meta.simulate:
            quantities.append(("mean_spike_rate", "mean spiking rate [1/s]"))
        for value, title in quantities:
            for k, case in enumerate(cases):
                svg = heatmap_figure(df, meta, value, title, f"sweep-heat-{value}-{k}", case)
                heat.append(dict(key=f"heat-{value}-{k}", title=title + (f", {case}" if case else ""), svg=svg))
        if len(labels) > len(cases) and cases != [None]:
            heat_note = f"Heat maps of the first {len(cases)} of {len(labels)} spiking cases."
        else:
            heat_note = ""
    else:
        heat_note = ""
    for p in plots + heat:
        if p["svg"] is not None:
            p["svg"] = Markup(p["svg"])
    shown = df.iloc[:max_rows]
    verdicts = {v: int((df.loc[df["error"] == "", "verdict"] == v).sum()) for v in _VERDICTS}
    return dict(
        meta=meta, version=__version__, title=Path(meta.spec).name if meta.spec else Path(meta.source).name,
        axes=[(a, [_cell(v) for v in vals]) for a, vals in meta.axes],
        n_points=int(df["point"].nunique()), n_rows=len(df), n_cases=int(df["case"].nunique()),
        n_failed=len(failed), failed=failed, verdicts=verdicts, banner=_banner(df, meta),
        plots=plots, heat=heat, heat_note=heat_note, two_d=len(meta.axes) == 2,
        front_header=[h for _, h in front_cols], front_num=[_cell_class(c) for c, _ in front_cols],
        row_num=[_cell_class(c) for c, _ in cols], front=[_row_cells(r, front_cols) for _, r in front_rows.iterrows()],
        header=[h for _, h in cols], rows=[dict(cells=_row_cells(r, cols), failed=bool(r["error"]),
                                               baseline=bool(r["continuous"]),
                                               front=(int(r["point"]), r["case"]) in on_front)
              for _, r in shown.iterrows()],
        truncated=len(df) > max_rows, max_rows=max_rows, single=len(colourings) == 1,
    )


def render_sweep_report(df: DataFrame, meta: SweepMeta | Mapping[str, Any], *,
                        max_rows: int = MAX_TABLE_ROWS) -> str:
    """The sweep page as one self-contained HTML string (inline CSS and SVG).

    Parameters
    ----------
    df, meta
        From :func:`read_sweep_table` (``meta`` may also be the metadata's JSON object).
    max_rows
        The table of all rows shows the first ``max_rows`` (and says so).

    Returns
    -------
    str
        The page: header (spec, sha256, axes, counts, failed points with their errors),
        trade-off plot, heat maps for a 2-D grid, the Pareto front of (certified bound,
        mean spike rate) and the rows.
    """
    from .html import _environment

    if not isinstance(meta, SweepMeta):
        meta = SweepMeta.from_dict(meta)
    df = _validate(df, meta)
    return _environment().get_template("sweep.html.j2").render(**_context(df, meta, max_rows))
