"""The sweep table: its columns, its rows assembled from task summaries, Parquet and CSV.

One row per (point, case): ``point``, one column per axis (named by the axis), then
:data:`COLUMNS`.  Every number is a real float (``nan`` when missing, ``inf`` as a
float), never a string; ``continuous``, ``certified`` and ``bounds_certified`` are
nullable booleans and ``envelope_violations``, ``n_ics`` nullable integers (missing in
the row of a failed point).  A failed point is one row: its point and axis values, the
``error`` message, the rest missing.

A ``delta`` axis is also the ``delta`` column: it then holds the point's threshold in
every row of the point, the baseline's too (tell them apart by ``continuous``);
otherwise ``delta`` is the case's uniform threshold (nan for the baseline or per-neuron
thresholds).

Files (:func:`write_sweep`, :func:`read_sweep`): ``.parquet`` (pyarrow) with the
metadata as the file-level key ``spikecert.sweep``; ``.csv`` (or ``'-'``, standard
output) whose first line is ``# spikecert.sweep {metadata JSON}``.  The metadata:
``format`` ``spikecert.sweep``, ``version`` 1, ``spec`` (its path), ``spec_sha256``,
``axes`` (``[{name, values}]``), ``simulate``, ``spikecert`` (the version).
"""

from __future__ import annotations

import io
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import SpecError

if TYPE_CHECKING:  # pragma: no cover
    from .grid import Axis
    from .run import SweepPlan

__all__ = ["SWEEP_FORMAT", "SWEEP_VERSION", "METADATA_KEY", "CSV_PREFIX", "COLUMNS", "SIMULATION_COLUMNS", "CaseChunk",
           "TaskResult", "assemble", "metadata_of", "write_sweep", "read_sweep", "sweep_bytes"]

SWEEP_FORMAT = "spikecert.sweep"
SWEEP_VERSION = 1
METADATA_KEY = "spikecert.sweep"
CSV_PREFIX = "# spikecert.sweep "

# The columns after point and the axes, with their dtypes (pandas names).
CERTIFICATE_COLUMNS: dict[str, str] = {
    "case": "object", "continuous": "boolean", "delta": "float64", "verdict": "object", "certified": "boolean",
    "bounds_certified": "boolean", "failed_checks": "object", "ultimate_bound": "float64",
    "envelope_c": "float64", "envelope_sigma": "float64", "envelope_b": "float64", "dwell_time": "float64",
}
SIMULATION_COLUMNS: dict[str, str] = {
    "mean_spike_rate": "float64", "mean_window_max": "float64", "worst_window_max": "float64",
    "worst_margin": "float64", "envelope_violations": "Int64", "conservatism": "float64", "validation": "object",
    "n_ics": "Int64",
}
COLUMNS = (*CERTIFICATE_COLUMNS, *SIMULATION_COLUMNS, "error")


@dataclass(frozen=True)
class CaseChunk:
    """One case simulated from one chunk of a point's initial conditions: the
    per-initial-condition summaries the case's figures are computed from."""

    window_max_norms: tuple[float, ...]
    spike_rates: tuple[float, ...]
    completed: tuple[bool, ...]
    envelope_margins: tuple[float, ...] | None
    resolution: float
    stops: int
    min_interspike: tuple[float, ...] | None  # per neuron, min over the chunk (None: baseline)
    dwell_bound: tuple[float, ...] | None  # the certified dwell time per neuron (None: none)
    reason: str | None  # why the case is not validated (None: it can be)


@dataclass(frozen=True)
class TaskResult:
    """What one task sends back: the certificate's row of each case, and (when it
    simulated) one :class:`CaseChunk` per case; or the ``error`` that stopped it."""

    point: int
    chunk: int
    cases: tuple[dict[str, Any], ...] = ()
    chunks: tuple[CaseChunk, ...] = ()
    n_ics: int = 0
    error: str = ""


def metadata_of(spec: str | None, sha256: str | None, axes: Sequence[Axis], simulate: bool) -> dict[str, Any]:
    """The sweep document's metadata (stored in the Parquet file, the CSV's first line)."""
    from .. import __version__

    return dict(format=SWEEP_FORMAT, version=SWEEP_VERSION, spec=spec, spec_sha256=sha256,
                axes=[a.to_dict() for a in axes], simulate=bool(simulate), spikecert=__version__)


def _simulated(chunks: Sequence[CaseChunk]) -> dict[str, Any]:
    """The simulation columns of one case from its chunks, in chunk order (the figures
    of :class:`~spikecert.simulate.RunSummary` over the concatenated initial conditions)."""
    import numpy as np

    w = np.concatenate([np.asarray(c.window_max_norms, dtype=float) for c in chunks])
    rates = np.concatenate([np.asarray(c.spike_rates, dtype=float) for c in chunks])
    done = np.concatenate([np.asarray(c.completed, dtype=bool) for c in chunks])
    first = chunks[0]
    margins = None if first.envelope_margins is None else \
        np.concatenate([np.asarray(c.envelope_margins, dtype=float) for c in chunks])
    violations = 0 if margins is None else int((margins < -first.resolution).sum())
    dwell_beaten = False
    if first.min_interspike is not None and first.dwell_bound is not None:
        measured = np.min(np.asarray([c.min_interspike for c in chunks], dtype=float), axis=0)
        dwell_beaten = bool(np.any(measured < np.asarray(first.dwell_bound, dtype=float)))
    stops = sum(c.stops for c in chunks)
    mean = float(w[done].mean()) if done.any() else math.nan
    if violations or dwell_beaten or stops:
        status = "unsound"
    else:
        status = "unvalidated" if first.reason else "sound"
    return dict(
        mean_spike_rate=math.nan if first.min_interspike is None or not done.any() else float(rates[done].mean()),
        mean_window_max=mean, worst_window_max=float(w[done].max()) if done.any() else math.nan,
        worst_margin=math.nan if margins is None or margins.size == 0 else float(margins.min()),
        envelope_violations=violations, validation=status)


def assemble(p: SweepPlan, results: Sequence[TaskResult]) -> Any:
    """The table of a sweep from its tasks' results (any order): sorted by point, then
    case; a point any of whose tasks failed is one row with the first error."""
    from .._optional import require

    pd = require("pandas", "sweep", "a sweep's table")
    by_point: dict[int, list[TaskResult]] = {}
    for r in results:
        by_point.setdefault(r.point, []).append(r)
    simulate = bool(p.metadata["simulate"])
    axis_names = [a.name for a in p.axes]
    rows = []
    for k, values in enumerate(p.points):
        parts = sorted(by_point.get(k, []), key=lambda r: r.chunk)
        errors = [r.error for r in parts if r.error]
        head: dict[str, Any] = dict(point=k, **values)
        if errors or not parts:
            rows.append(dict(head, error=errors[0] if errors else "the point was not run"))
            continue
        for j, case in enumerate(parts[0].cases):
            row = dict(head)
            row.update({key: value for key, value in case.items() if key not in axis_names})
            if simulate:
                sim = _simulated([r.chunks[j] for r in parts])
                ult = row["ultimate_bound"]
                mean = sim["mean_window_max"]
                sim["conservatism"] = ult / mean if not math.isnan(ult) and math.isfinite(mean) and mean > 0 \
                    else math.nan
                sim["n_ics"] = parts[0].n_ics
                row.update(sim)
            row["error"] = ""
            rows.append(row)
    return _typed(pd.DataFrame(rows), p.axes, simulate, pd, p.metadata)


def _typed(df: Any, axes: Sequence[Axis], simulate: bool, pd: Any, metadata: dict[str, Any]) -> Any:
    """``df`` with every column, in order, of its dtype."""
    dtypes: dict[str, str] = {"point": "int64"}
    for a in axes:
        dtypes[a.name] = "int64" if a.kind == "ics" else "float64"
    for name, dtype in {**CERTIFICATE_COLUMNS, **(SIMULATION_COLUMNS if simulate else {}), "error": "object"}.items():
        dtypes.setdefault(name, dtype)
    out = pd.DataFrame(index=range(len(df)))
    for name, dtype in dtypes.items():
        col = df[name] if name in df else pd.Series([None] * len(df), dtype="object")
        if dtype == "object":
            out[name] = col.where(col.notna(), "").astype(str).astype(object)
        elif dtype == "float64":
            out[name] = pd.to_numeric(col, errors="raise").astype("float64")
        else:  # int64, and the nullable Int64 and boolean
            out[name] = (col if dtype == "boolean" else pd.to_numeric(col, errors="raise")).astype(dtype)
    out.attrs[METADATA_KEY] = metadata
    return out


def _metadata_axes(metadata: dict[str, Any]) -> list[Axis]:
    from .grid import Axis

    return [Axis(name=a["name"], kind="ics" if a["name"] == "ics" else "parameter", values=tuple(a["values"]))
            for a in metadata.get("axes", [])]


def sweep_bytes(df: Any, kind: str, metadata: dict[str, Any] | None = None) -> bytes:
    """The table as a Parquet (``kind='parquet'``) or CSV document."""
    meta = dict(metadata if metadata is not None else df.attrs.get(METADATA_KEY, {}))
    text = json.dumps(meta, allow_nan=False, sort_keys=True)
    if kind == "parquet":
        from .._optional import require

        pa = require("pyarrow", "sweep", "a Parquet sweep table")
        pq = require("pyarrow.parquet", "sweep", "a Parquet sweep table")
        table = pa.Table.from_pandas(df, preserve_index=False)
        table = table.replace_schema_metadata({**(table.schema.metadata or {}), METADATA_KEY.encode(): text.encode()})
        buf = io.BytesIO()
        pq.write_table(table, buf)
        return buf.getvalue()
    out = io.StringIO()
    out.write(CSV_PREFIX + text + "\n")
    df.to_csv(out, index=False, na_rep="nan", lineterminator="\n")
    return out.getvalue().encode()


def _kind(path: str | Path) -> str:
    name = str(path)
    if name == "-" or name.lower().endswith(".csv"):
        return "csv"
    if name.lower().endswith(".parquet"):
        return "parquet"
    raise SpecError("has an unknown suffix", path=name, expected="a .parquet or .csv file, or '-' (CSV to stdout)")


def write_sweep(df: Any, path: str | Path, metadata: dict[str, Any] | None = None) -> None:
    """Write the table to ``path``: Parquet for ``.parquet``, CSV for ``.csv`` or
    ``'-'`` (standard output); atomically (:func:`spikecert.export.write_atomic`).
    ``metadata``: default ``df.attrs["spikecert.sweep"]``."""
    from ..export import write_output

    write_output(path, sweep_bytes(df, _kind(path), metadata))


def read_sweep(path: str | Path) -> tuple[Any, dict[str, Any]]:
    """The table and metadata written by :func:`write_sweep` (``.parquet`` or ``.csv``),
    with the dtypes it was written with.

    Raises
    ------
    SpecError
        When the file cannot be read or is not a sweep table.
    """
    from .._optional import require

    pd = require("pandas", "sweep", "reading a sweep table")
    kind = _kind(path)
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise SpecError(f"cannot be read: {exc.strerror}", file=str(path)) from None
    if kind == "parquet":
        pq = require("pyarrow.parquet", "sweep", f"{path}: reading a Parquet sweep table")
        try:
            table = pq.read_table(io.BytesIO(raw))
        except Exception as exc:  # pyarrow's errors (ArrowInvalid, OSError) of a corrupt file
            raise SpecError(f"is not a Parquet file ({exc})", file=str(path)) from None
        text = (table.schema.metadata or {}).get(METADATA_KEY.encode())
        if text is None:
            raise SpecError(f"has no {METADATA_KEY} metadata", file=str(path),
                            expected="a table written by spikecert sweep --out")
        metadata = json.loads(text)
        df = table.to_pandas()
    else:
        text_all = raw.decode("utf-8", errors="replace")
        first, _, body = text_all.partition("\n")
        if not first.startswith(CSV_PREFIX):
            raise SpecError(f"does not begin with {CSV_PREFIX.strip()!r}", file=str(path),
                            expected="a table written by spikecert sweep --out")
        metadata = json.loads(first[len(CSV_PREFIX):])
        df = pd.read_csv(io.StringIO(body), keep_default_na=False, na_values=["nan"], dtype=str)
    if metadata.get("format") != SWEEP_FORMAT:
        raise SpecError("is not a sweep table", file=str(path), found=metadata.get("format"),
                        expected=SWEEP_FORMAT)
    if kind == "csv":
        for name, dtype in {**CERTIFICATE_COLUMNS, **SIMULATION_COLUMNS}.items():
            if name in df and dtype == "boolean":
                df[name] = df[name].map({"True": True, "False": False}).astype("boolean")
    df = _typed(df, _metadata_axes(metadata), bool(metadata.get("simulate")), pd, metadata)
    return df, metadata
