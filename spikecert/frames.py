"""Tidy tables of certificates and simulation results: pandas DataFrames and xarray Datasets.

``Certificate.to_frame()`` and ``StudyRun.to_frame()`` / ``to_xarray()`` call these.
Every number is a float (``inf`` is ``float("inf")``, a missing value ``nan``), never the
strings the JSON documents write for non-finite values, so columns are numeric.  pandas
and xarray are optional (``pip install 'spikecert[data]'``): without them a
:class:`~spikecert.errors.MissingDependency` (an ImportError) says so.

Tables
------
certificate ``bounds``
    One row per case (the continuous baseline first): the certified ultimate bound on
    limsup |x_p|, the envelope's leading term (c, sigma, b), the smallest certified
    dwell time and largest spike rate over the neurons, the bound's method.
certificate ``checks``
    One row per check: id, status, margin, title, detail, condition.
run ``cases``
    One row per simulated case: the measured figures beside the certified ones (what
    ``spikecert simulate`` prints).
run ``initial_conditions``
    One row per (case, initial condition): x_p(0) (columns named by the plant's state
    names), the window max of |x_p|, spikes, spike rate, the smallest envelope margin.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from ._optional import require

if TYPE_CHECKING:  # pragma: no cover
    from .certify.result import Certificate
    from .simulate.study import StudyRun

__all__ = ["real", "extreme", "delta_of",
           "certificate_frame", "run_frame", "run_xarray", "CERTIFICATE_TABLES", "RUN_TABLES"]

CERTIFICATE_TABLES = ("bounds", "checks")
RUN_TABLES = ("cases", "initial_conditions")


def real(value: Any) -> float:
    """A real float: None -> nan, the JSON strings 'inf' / '-inf' / 'nan' -> their floats."""
    if value is None:
        return math.nan
    if isinstance(value, str):
        return float(value)
    return float(value)


def extreme(value: Any, pick: Any) -> float:
    """min or max over a nested list of numbers (nan for None or an empty list)."""
    if value is None:
        return math.nan
    flat = np.asarray([real(v) for v in np.ravel(np.asarray(value, dtype=object))], dtype=float)
    return float(pick(flat)) if flat.size else math.nan


def delta_of(threshold: Any) -> float:
    """The uniform threshold as a float (nan for the baseline or a per-neuron threshold)."""
    if threshold is None or threshold.uniform is None:
        return math.nan
    return float(threshold.uniform)


def _table(name: str, allowed: tuple[str, ...]) -> None:
    if name not in allowed:
        raise ValueError(f"unknown table {name!r}: expected one of {', '.join(allowed)}")


def certificate_frame(cert: Certificate, table: str = "bounds") -> Any:
    """The certificate as a DataFrame: ``bounds`` (one row per case) or ``checks``."""
    pd = require("pandas", "data", "Certificate.to_frame()")
    _table(table, CERTIFICATE_TABLES)
    if table == "checks":
        return pd.DataFrame([dict(id=c.id, status=c.status, margin=real(c.margin), title=c.title, detail=c.detail,
                                  condition=c.condition) for c in cert.checks])
    rows = []
    for b in cert.bounds:
        env = b.envelope
        rows.append(dict(
            case=b.label, continuous=b.continuous, delta=delta_of(b.threshold),
            ultimate_bound_xp=real(b.ultimate_bound_xp),
            envelope_c=real(None if env is None else env.c),
            envelope_sigma=real(None if env is None else env.sigma),
            envelope_b=real(None if env is None else env.b),
            min_interspike_time=extreme(b.min_interspike_time, np.min),
            max_spike_rate=extreme(b.max_spike_rate, np.max), method=b.method))
    return pd.DataFrame(rows)


def run_frame(run: StudyRun, table: str = "cases") -> Any:
    """The simulation as a DataFrame: ``cases`` (one row per case) or
    ``initial_conditions`` (one row per case and initial condition)."""
    pd = require("pandas", "data", "StudyRun.to_frame()")
    _table(table, RUN_TABLES)
    if table == "cases":
        rows = []
        for r in run.runs:
            b = r.batch
            isi = r.min_interspike_measured
            dwell = r.dwell_bound
            rows.append(dict(
                case=r.label, continuous=b.continuous, delta=delta_of(r.case.threshold), status=r.status,
                initial_conditions=b.n_initial_conditions,
                mean_spike_rate=math.nan if b.continuous else real(b.mean_spike_rate),
                mean_window_max=real(b.mean_window_max_norm), worst_window_max=real(b.worst_window_max_norm),
                predicted_ultimate=real(None if r.bound is None else r.bound.ultimate_bound_xp),
                conservatism=real(r.conservatism), envelope_violations=int(b.envelope_violations),
                worst_margin=real(b.worst_margin),
                min_isi_measured=math.nan if isi is None else float(np.min(isi)),
                min_isi_certified=math.nan if dwell is None else float(np.min(dwell)),
                wall_time_s=float(b.wall_time_s)))
        return pd.DataFrame(rows)
    data = run_xarray_data(run)
    frames = []
    for k, case in enumerate(data["case"]):
        cols: dict[str, Any] = dict(case=case, initial_condition=np.arange(data["x_p0"].shape[0]))
        for j, state in enumerate(data["state"]):
            cols[f"x_p0[{state}]"] = data["x_p0"][:, j]
        for key in ("window_max_norm", "spike_count", "spike_rate", "envelope_margin"):
            cols[key] = data[key][k]
        frames.append(pd.DataFrame(cols))
    return pd.concat(frames, ignore_index=True)


def run_xarray_data(run: StudyRun) -> dict[str, Any]:
    """The per-(case, initial condition) arrays of ``run`` (numpy), with their labels."""
    cases = [r.label for r in run.runs]
    n_ic = run.runs[0].batch.n_initial_conditions if run.runs else 0
    study = run.study
    n_p = 0 if run.initial_conditions is None else np.shape(run.initial_conditions)[1]
    names = study.loops[0].plant.names()["states"] if study is not None else [f"x{i + 1}" for i in range(n_p)]
    x_p0 = np.full((n_ic, len(names)), math.nan) if run.initial_conditions is None else \
        np.asarray(run.initial_conditions, dtype=float)
    shape = (len(cases), n_ic)
    window = np.full(shape, math.nan)
    count = np.full(shape, math.nan)
    rate = np.full(shape, math.nan)
    margin = np.full(shape, math.nan)
    for k, r in enumerate(run.runs):
        b = r.batch
        window[k] = b.window_max_norms
        if not b.continuous:
            count[k] = np.asarray(b.spike_counts, dtype=float).reshape(n_ic, -1).sum(axis=1)
            rate[k] = b.spike_rates
        if b.envelope_margins is not None:
            margin[k] = b.envelope_margins
    return dict(case=cases, state=names, x_p0=x_p0, window_max_norm=window, spike_count=count, spike_rate=rate,
                envelope_margin=margin)


def run_xarray(run: StudyRun) -> Any:
    """The per-(case, initial condition) results as an xarray Dataset (dims ``case``,
    ``initial_condition``; coordinate ``x_p0`` over ``initial_condition`` x ``state``)."""
    xr = require("xarray", "data", "StudyRun.to_xarray()")
    d = run_xarray_data(run)
    dims = ("case", "initial_condition")
    return xr.Dataset(
        {key: (dims, d[key]) for key in ("window_max_norm", "spike_count", "spike_rate", "envelope_margin")},
        coords=dict(case=d["case"], state=d["state"], initial_condition=np.arange(d["x_p0"].shape[0]),
                    x_p0=(("initial_condition", "state"), d["x_p0"])),
        attrs=dict(name=run.name, horizon=run.horizon, window=list(run.window), status=run.status))
