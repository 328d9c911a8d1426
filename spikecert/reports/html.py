"""The self-contained HTML report: data model, rendering and writing.

A report is built from plain dicts (the JSON forms of ``certify`` and ``simulate``), so
``spikecert report --from-json`` produces the same page as a fresh run without
recomputing anything.  :class:`ReportData` holds those dicts plus what the spec file
says (parameters resolved, simulation settings, source text);
:func:`render_report` turns it into one HTML string with inline CSS, inline SVG
plots (:mod:`spikecert.reports.plots`) and no external reference.
"""

from __future__ import annotations

import copy
import datetime as _dt
import hashlib
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..certify.registry import CHECKS
from . import plots as P

__all__ = ["ReportData", "spec_summary", "figure_record", "render_report", "fmt", "PLAIN_REASONS", "STATUS_ORDER"]

#: Failed checks first, then warnings; the rest keep THEORY order.
STATUS_ORDER = {"fail": 0, "warn": 1}

#: What a failed check means, in plain words (shown above the technical detail): from
#: each check's declaration.
PLAIN_REASONS = {c.id: c.plain for c in CHECKS}

_SPEC_TEXT_LIMIT = 200_000


# --------------------------------------------------------------------------- data


@dataclass(frozen=True)
class ReportData:
    """Everything a report shows, as JSON-able dicts.

    Attributes
    ----------
    certificate
        ``Certificate.to_dict()``.
    simulation
        ``StudyRun.to_dict()``, or ``None`` when nothing was simulated.
    spec
        :func:`spec_summary` of the spec file (may be ``{}``).
    command
        The exact command line that produced the report.
    created
        ISO 8601 date-time of the report (UTC).
    timings
        Seconds per phase (``certify``, ``simulate``, ...), as measured by the caller.
    sources
        Where the data came from (``computed`` or the JSON file paths).
    simulation_error
        Why the simulation stopped, when it did (the page says so instead of plots).
    """

    certificate: dict
    simulation: dict | None = None
    spec: dict = field(default_factory=dict)
    command: str = ""
    created: str = ""
    timings: dict = field(default_factory=dict)
    sources: dict = field(default_factory=dict)
    simulation_error: str | None = None

    @classmethod
    def from_results(cls, certificate: Any, study_run: Any = None, *, study: Any = None, command: str = "",
                     timings: dict | None = None, simulation_error: str | None = None) -> "ReportData":
        """Build from live objects: a ``Certificate`` and optionally a ``StudyRun``.

        Fields the report needs that ``StudyRun.to_dict()`` does not carry (per-IC
        window norms, figure records) are filled in from the objects, decimated.
        """
        cert = certificate.to_dict() if hasattr(certificate, "to_dict") else dict(certificate)
        sim = None
        if study_run is not None:
            sim = study_run.to_dict() if hasattr(study_run, "to_dict") else dict(study_run)
            sim = _enrich(sim, study_run)
        return cls._make(cert, sim, study=study, command=command, timings=timings,
                         sources=dict(kind="computed"), simulation_error=simulation_error)

    @classmethod
    def from_json(cls, certificate: dict, simulation: dict | None = None, *, study: Any = None, command: str = "",
                  timings: dict | None = None, sources: dict | None = None) -> "ReportData":
        """Build from saved ``certify --json`` / ``simulate --json`` dicts (nothing recomputed)."""
        return cls._make(copy.deepcopy(certificate), copy.deepcopy(simulation), study=study, command=command,
                         timings=timings, sources=dict(kind="json", **(sources or {})))

    @classmethod
    def _make(cls, cert: dict, sim: dict | None, *, study, command, timings, sources,
              simulation_error: str | None = None) -> "ReportData":
        spec = spec_summary(study) if study is not None else {}
        if sim is not None:
            sim.setdefault("window", (spec.get("simulation") or {}).get("window"))
            x0 = (spec.get("simulation") or {}).get("figure_x0_norm")
            for _delta, rec in P.figure_records(sim):
                if x0 is not None and rec.get("x0_norm") is None and not (rec.get("envelope") or {}).get("x0_norm"):
                    rec["x0_norm"] = x0
        t = dict(timings or {})
        t.setdefault("certify_s", cert.get("wall_time_s"))
        if sim is not None:
            t.setdefault("simulate_s", sim.get("wall_time_s"))
        created = _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat().replace("+00:00", "Z")
        return cls(certificate=cert, simulation=sim, spec=spec, command=command, created=created, timings=t,
                   sources=sources, simulation_error=simulation_error)

    # ------------------------------------------------------------------ verdict

    @property
    def certified(self) -> bool:
        return bool(self.certificate.get("certified"))

    @property
    def bounds_certified(self) -> bool:
        """Every case has a finite ultimate bound and envelope (the certificate's field;
        derived from its bound entries for older JSON)."""
        if "bounds_certified" in self.certificate:
            return bool(self.certificate["bounds_certified"])
        bounds = self.certificate.get("bounds") or []
        return self.certified and bool(bounds) and all(
            b.get("envelope") and b.get("ultimate_bound_xp") is not None for b in bounds)

    @property
    def unenveloped(self) -> list[str]:
        """Labels of the cases that have no certified envelope."""
        return [P.delta_label(b.get("delta")) for b in self.certificate.get("bounds") or [] if not b.get("envelope")]

    @property
    def validation_status(self) -> str | None:
        """'sound', 'unsound' or 'unvalidated' from the simulation; None when not simulated.
        'sound' needs an envelope for every simulated case: no envelope, no verdict."""
        if self.simulation is None:
            return None
        val = self.simulation.get("validation") or {}
        status = val.get("status")
        if status is None:
            runs = self.simulation.get("runs") or []
            if any(int(r.get("envelope_violations") or 0) for r in runs) or val.get("sound") is False and any(
                    r.get("envelope") for r in runs):
                status = "unsound"
            elif any(not r.get("envelope") for r in runs) or self.unenveloped:
                status = "unvalidated"
            else:
                status = "sound" if val.get("sound", self.simulation.get("sound", True)) else "unsound"
        return str(status)

    @property
    def sound(self) -> bool | None:
        """True only when every simulated case was checked against its envelope and none
        was left; None when not simulated."""
        status = self.validation_status
        return None if status is None else status == "sound"

    @property
    def ok(self) -> bool:
        """Certified with bounds, and sound wherever it was simulated (the CLI's exit 0)."""
        return (self.certified and self.bounds_certified and self.validation_status in (None, "sound")
                and self.simulation_error is None)


def _enrich(sim: dict, study_run: Any) -> dict:
    """Fill what the report reads from the objects where ``to_dict()`` lacks it:
    per-IC window norms, metric window, figure records (decimated)."""
    runs_obj = list(getattr(study_run, "runs", ()) or ())
    runs = sim.setdefault("runs", [])
    for k, obj in enumerate(runs_obj[:len(runs)]):
        batch = getattr(obj, "batch", None)
        if batch is not None and P.per_ic_norms(runs[k]) is None:
            runs[k]["window_max_norms"] = [float(tr.window_max_norm) for tr in batch.trajectories]
    if sim.get("window") is None and runs_obj and getattr(runs_obj[0], "batch", None) is not None:
        sim["window"] = list(runs_obj[0].batch.window)
        sim.setdefault("horizon", float(runs_obj[0].batch.horizon))
    if not P.figure_records(sim):
        sim["figure"] = [figure_record(delta, tr) for delta, tr in (getattr(study_run, "figure", ()) or ())]
    return sim


def figure_record(delta: Any, traj: Any, *, n_points: int = P.MAX_PLOT_POINTS, spike_cap: int = 2000) -> dict:
    """A decimated JSON record of one figure trajectory (what the plots read)."""
    t, y = P.decimate_minmax(np.asarray(traj.times), np.asarray(traj.x_p_norm), n_points)
    spikes = [[np.asarray(s, dtype=float)[:spike_cap].tolist() for s in chan] for chan in traj.spike_times]
    env = getattr(traj, "envelope", None)
    return dict(delta=delta, times=t.tolist(), x_p_norm=y.tolist(), spike_times=spikes,
                spike_counts=np.asarray(traj.spike_counts).astype(int).tolist(), spike_cap=spike_cap,
                x0_norm=float(env.x0_norm) if env is not None else None,
                window_max_norm=float(traj.window_max_norm))


def spec_summary(study: Any) -> dict:
    """What the report shows of a loaded spec: source text, resolved parameters,
    thresholds, simulation settings and the lowered matrices of the first loop."""
    out: dict[str, Any] = dict(name=study.name, path=study.source, sha256=study.sha256,
                               parameters=dict((study.resolved or {}).get("parameters", {})),
                               deltas=[_jsonable(d) for d in study.deltas])
    if study.source and Path(study.source).is_file():
        raw = Path(study.source).read_bytes()
        out["sha256_file"] = hashlib.sha256(raw).hexdigest()
        text = raw.decode("utf-8", errors="replace")
        out["text"] = text if len(text) <= _SPEC_TEXT_LIMIT else text[:_SPEC_TEXT_LIMIT] + "\n... (truncated)"
    low = study.loops[0].lower() if study.loops else None
    sim = study.simulation
    if sim is not None:
        s = dict(horizon=float(sim.horizon), window=[float(v) for v in sim.window],
                 n_initial_conditions=int(len(sim.initial_conditions)), x_f0=_jsonable(sim.x_f0),
                 x_c0=_jsonable(sim.x_c0))
        if sim.figure_initial_condition is not None:
            s["figure_x0"] = _jsonable(sim.figure_initial_condition)
            if low is not None:
                dev = low.deviation(np.asarray(sim.figure_initial_condition, dtype=float), sim.x_f0, sim.x_c0)
                s["figure_x0_norm"] = float(np.linalg.norm(dev))
        out["simulation"] = s
    if low is not None:
        mats = {}
        for key in ("A_p", "B_p", "F_p", "C_p", "y0", "A_f", "B_f", "C_f", "A_c", "B_c", "C_c", "D_c", "u0", "c0"):
            val = getattr(low, key, None)
            if val is not None and np.size(val):
                mats[key] = np.asarray(val, dtype=float).tolist()
        nl = low.nonlinearity
        if nl is not None:
            mats["psi"] = ("psi(x) = psi_0 + G (phi(H x) - phi(0)), phi = "
                           + ", ".join(str(e) for e in nl.phi)
                           + f", Lipschitz {np.asarray(nl.lipschitz).tolist()}")
        out["matrices"] = mats
        out["dims"] = dict(low.dims)
    return out


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (tuple, list)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


# --------------------------------------------------------------------------- formatting


def fmt(x: Any, digits: int = 4) -> "markupsafe.Markup":  # noqa: F821
    """A number for a table cell, as safe HTML: 4 significant digits, '—' for none,
    ∞ for inf, a power of ten as ×10<sup>k</sup>; strings are escaped."""
    from markupsafe import Markup, escape

    if x is None:
        return Markup("—")
    if isinstance(x, str):
        return Markup({"inf": "∞", "-inf": "−∞", "nan": "NaN"}.get(x)) if x in ("inf", "-inf", "nan") \
            else escape(x)
    if isinstance(x, (bool, np.bool_)):
        return Markup("yes" if x else "no")
    if isinstance(x, (int, np.integer)):
        return Markup(str(int(x)))
    if isinstance(x, (float, np.floating)):
        f = float(x)
        if math.isnan(f):
            return Markup("NaN")
        if math.isinf(f):
            return Markup("∞" if f > 0 else "−∞")
        if f == 0:
            return Markup("0")
        if 1e-3 <= abs(f) < 1e5:
            return Markup(f"{f:.{digits}g}".replace("-", "−"))
        mant, exp = f"{f:.{digits - 1}e}".split("e")
        mant = mant.rstrip("0").rstrip(".") if "." in mant else mant
        return Markup(f"{mant.replace('-', '−')}×10<sup>{int(exp)}</sup>")
    if isinstance(x, dict) and "re" in x:
        im = float(x.get("im", 0) or 0)
        return Markup(f"{fmt(x['re'], digits)} {'+' if im >= 0 else '−'} {fmt(abs(im), digits)}j")
    if isinstance(x, (list, tuple)):
        return Markup("[") + Markup(", ").join(fmt(v, digits) for v in x) + Markup("]")
    return escape(str(x))


def _num(x: Any) -> float | None:
    return P._num(x)


def _nested_min(value: Any) -> float | None:
    vals = [v for v in (_num(z) for z in _flatten(value)) if v is not None]
    return min(vals) if vals else None


def _nested_max(value: Any) -> float | None:
    vals = [v for v in (_num(z) for z in _flatten(value)) if v is not None]
    return max(vals) if vals else None


def _flatten(value: Any):
    if isinstance(value, (list, tuple)):
        for v in value:
            yield from _flatten(v)
    elif value is not None:
        yield value


def _matrix_text(value: Any) -> str:
    if isinstance(value, str):
        return value
    arr = np.asarray(value, dtype=float)
    with np.printoptions(precision=5, suppress=True, linewidth=110):
        return np.array2string(arr, separator=", ")


# --------------------------------------------------------------------------- context


def _checks(cert: dict) -> list[dict]:
    rows = []
    for k, c in enumerate(cert.get("checks", [])):
        data = c.get("data") or {}
        data_text = json.dumps(data, indent=1, default=str) if data else ""
        if len(data_text) > 6000:
            data_text = data_text[:6000] + "\n... (truncated)"
        rows.append(dict(
            id=c.get("id", "?"), title=c.get("title", c.get("id", "?")), status=c.get("status", "?"),
            margin=fmt(c.get("margin")), detail=c.get("detail", ""), condition=c.get("condition", ""),
            plain=PLAIN_REASONS.get(c.get("id"), "This condition of the certificate does not hold.")
            if c.get("status") == "fail" else "",
            data=data_text, order=(STATUS_ORDER.get(c.get("status"), 2), k)))
    rows.sort(key=lambda r: r["order"])
    return rows


def _bounds(cert: dict, styles: dict) -> list[dict]:
    rows = []
    n_y = (cert.get("info") or {}).get("dims", {}).get("n_y")
    for b in cert.get("bounds", []):
        env = b.get("envelope") or {}
        seed, tight = b.get("seed") or {}, b.get("tight") or {}
        isi, rate = b.get("min_interspike_time"), b.get("max_spike_rate")
        seed_y = _num(seed.get("y_hat_e_bound"))
        xp_spike = tight.get("x_p_spike_part")
        xp_spike = float(np.linalg.norm([_num(v) or 0.0 for v in _flatten(xp_spike)])) if xp_spike is not None else None
        tight_y = _num(tight.get("y_hat_e_norm"))
        neurons = []
        if isinstance(isi, list):
            for i, row in enumerate(isi):
                for l, val in enumerate(row if isinstance(row, list) else [row]):
                    r = rate[i][l] if isinstance(rate, list) and i < len(rate) and l < len(rate[i]) else None
                    neurons.append(dict(neuron=f"({i + 1},{l + 1}) {'+' if l == 0 else '−'}", isi=fmt(val),
                                        rate=fmt(r)))
        key = P.delta_key(b.get("delta"))
        rows.append(dict(
            delta=P.delta_label(b.get("delta")), key=key, baseline=b.get("delta") is None,
            ultimate=fmt(b.get("ultimate_bound_xp")), c=fmt(env.get("c")), sigma=fmt(env.get("sigma")),
            b=fmt(env.get("b")), isi=fmt(_nested_min(isi)), rate=fmt(_nested_max(rate)),
            seed_y=fmt(seed_y), tight_y=fmt(tight_y), xp_spike=fmt(xp_spike),
            ratio=fmt(seed_y / tight_y) if seed_y and tight_y else "—",
            gamma_z=fmt(seed.get("gamma_z")), c_z=fmt(seed.get("c_z")), gamma_s=fmt(seed.get("gamma_s")),
            alpha_norm=fmt(seed.get("alpha_norm")), method=b.get("method", ""),
            reason=(b.get("details") or {}).get("reason", ""), neurons=neurons,
            tight_parts=[(k, fmt(v)) for k, v in tight.items()],
            style=styles.get(key)))
    return rows, n_y


def _validation(sim: dict | None, cert: dict, spec: dict) -> dict | None:
    if sim is None:
        return None
    violations = []
    bounds = {P.delta_key(b.get("delta")): b for b in cert.get("bounds", [])}
    rows, total, viol, margins = [], 0, 0, []
    for r in sim.get("runs", []):
        n = int(r.get("n_initial_conditions") or len(P.per_ic_norms(r) if P.per_ic_norms(r) is not None else []))
        v = int(r.get("envelope_violations") or 0)
        total += n
        viol += v
        wm = _num(r.get("worst_margin"))
        if wm is not None:
            margins.append(wm)
        pred = _num(r.get("predicted_ultimate_bound"))
        if pred is None:
            pred = _num(bounds.get(P.delta_key(r.get("delta")), {}).get("ultimate_bound_xp"))
        meas = _num(r.get("mean_window_max_norm"))
        cons = _num(r.get("conservatism"))
        if cons is None and pred is not None and meas:
            cons = pred / meas
        worst = _num(r.get("worst_window_max_norm"))
        for v in r.get("violations") or []:
            if isinstance(v, dict):
                violations.append(dict(delta=P.delta_label(r.get("delta")), ic=v.get("initial_condition"),
                                       x_p0=fmt(v.get("x_p0")), t=fmt(v.get("t")), excess=fmt(v.get("excess"))))
        rows.append(dict(
            delta=P.delta_label(r.get("delta")), n=n, rate=fmt(r.get("mean_spike_rate")), mean=fmt(meas),
            worst=fmt(worst), pred=fmt(pred), cons=fmt(cons, 3), cons_low=cons is not None and cons < 1,
            above=(pred is not None and worst is not None and worst > pred),
            viol=v, margin=fmt(wm), wall=fmt(r.get("wall_time_s"), 3)))
    val = sim.get("validation") or {}
    worst_margin = _num(val.get("worst_margin"))
    if worst_margin is None and margins:
        worst_margin = min(margins)
    per_ic = []
    series = [(P.delta_label(r.get("delta")), P.per_ic_norms(r)) for r in sim.get("runs", [])]
    series = [(lab, v) for lab, v in series if v is not None]
    if series:
        n_max = max(v.size for _, v in series)
        per_ic = [[k] + [fmt(v[k]) if k < v.size else "—" for _, v in series] for k in range(n_max)]
    status = val.get("status")
    sound = val.get("sound", sim.get("sound")) if status is None else status == "sound"
    if sound is None:
        sound = viol == 0 and all(r.get("envelope") for r in sim.get("runs", []))
    no_env = [P.delta_label(r.get("delta")) for r in sim.get("runs", []) if not r.get("envelope")]
    if status is None:
        status = "sound" if sound else ("unvalidated" if viol == 0 and no_env else "unsound")
    spec_sim = spec.get("simulation") or {}
    n_spec, n_run = spec_sim.get("n_initial_conditions"), max((r["n"] for r in rows), default=0)
    notes = []
    if n_spec and n_run and n_run < n_spec:
        notes.append(f"Only {n_run} of the {n_spec} initial conditions of the spec were simulated (--max-ics).")
    h_spec, h_run = _num(spec_sim.get("horizon")), _num(sim.get("horizon"))
    if h_spec and h_run and abs(h_spec - h_run) > 1e-12 * h_spec:
        notes.append(f"Horizon {h_run:g} s instead of {h_spec:g} s as in the spec (--horizon).")
    return dict(rows=rows, total=total, violations=viol, worst_margin=fmt(worst_margin), sound=bool(sound),
                status=status, no_envelope=no_env,
                per_ic_header=[lab for lab, _ in series], per_ic=per_ic, violation_rows=violations[:200],
                n_violation_rows=len(violations), wall=fmt(sim.get("wall_time_s"), 3), horizon=sim.get("horizon"),
                window=sim.get("window"), notes=notes)


def _plots(data: ReportData) -> list[dict]:
    sim, cert = data.simulation, data.certificate
    raster_delta = P.pick_raster_delta(sim)
    specs = [
        ("norms", "|x_p(t)| against the certified envelope",
         "One run from the spec's figure initial condition per threshold, and the continuous baseline. "
         "Solid: measured |x_p(t)|; dashed: certified envelope c·exp(−σt)|X0| + b; dotted: predicted ultimate "
         "bound. Log scale; the measured curve must stay below the dashed one."
         + (f" No envelope is drawn for {', '.join(data.unenveloped)}: none was certified." if data.unenveloped
            else ""),
         lambda: P.norm_plot(sim, cert)),
        ("raster", "Spike raster" + (f", {P.delta_label(raster_delta)}, figure initial condition"
                                     if raster_delta is not None else ""),
         f"Spike times of every neuron for {P.delta_label(raster_delta) if raster_delta is not None else '—'} "
         f"(the smallest threshold whose figure run has at most {P.RASTER_SPIKE_BUDGET} spikes). Positive "
         "neurons (i,1): solid blue ticks; negative neurons (i,2): dotted orange ticks.",
         lambda: P.raster_plot(sim, raster_delta)),
        ("tradeoff", "Trade-off: spiking rate against accuracy",
         "One point per threshold, log-log. Circles: measured max |x_p| over the metric window, averaged over "
         "the initial conditions (bar: range over them); squares: predicted ultimate bound.",
         lambda: P.tradeoff_plot(sim, cert)),
        ("distribution", "Window norm over initial conditions",
         "Max |x_p| over the metric window for every initial condition (box: quartiles, whiskers: min/max), with "
         "the predicted ultimate bound dotted.",
         lambda: P.distribution_plot(sim, cert)),
    ]
    out = []
    for key, title, caption, fn in specs:
        svg = fn() if sim is not None else None
        if sim is None:
            missing = (f"the simulation stopped ({data.simulation_error})" if data.simulation_error
                       else "not simulated (--no-simulate)")
        else:
            missing = "the simulation data needed for this plot is not in the input"
        out.append(dict(key=key, title=title, caption=caption, svg=svg, missing=missing))
    return out


def _context(data: ReportData) -> dict:
    cert, sim = data.certificate, data.simulation
    deltas = [b.get("delta") for b in cert.get("bounds", [])]
    styles = P.series_styles(deltas)
    checks = _checks(cert)
    failed = [c for c in checks if c["status"] == "fail"]
    warned = [c for c in checks if c["status"] == "warn"]
    t0 = time.perf_counter()
    plots = _plots(data)
    t_plots = time.perf_counter() - t0
    bounds, n_y = _bounds(cert, styles)
    validation = _validation(sim, cert, data.spec or {})
    versions = dict(cert.get("versions") or {})
    spec = {**dict(path=None, text=None, simulation=None, deltas=None, sha256=None), **(data.spec or {})}
    sha = cert.get("spec_sha256") or spec.get("sha256")
    timings = {k: v for k, v in data.timings.items() if v is not None}
    timings["plots_s"] = t_plots
    tim_rows = [(k.removesuffix("_s").replace("_", " "), fmt(v, 3) + " s") for k, v in timings.items()
                if isinstance(v, (int, float))]
    sim_options = None
    if sim is not None:
        sim_options = sim.get("options") or next((r.get("options") for r in sim.get("runs", []) if r.get("options")),
                                                 None)
    if not data.certified:
        verdict_class, verdict = "bad", "NOT CERTIFIED"
        sub = f"{len(failed)} check(s) failed (listed below and first in the certificate table)"
    elif not data.bounds_certified:
        verdict_class, verdict = "bad", "STABLE, NO QUANTITATIVE BOUND"
        no_ult = [P.delta_label(b.get("delta")) for b in cert.get("bounds") or []
                  if b.get("ultimate_bound_xp") is None]
        parts = ([f"no envelope for {', '.join(data.unenveloped)}"] if data.unenveloped else []) + (
            [f"no ultimate bound for {', '.join(no_ult)}"] if no_ult else [])
        sub = ("every assumption holds, but " + ("; ".join(parts) or "some bound is missing")
               + " was certified: nothing to validate a simulation against")
    elif data.simulation_error:
        verdict_class, verdict = "bad", "CERTIFIED, BUT THE SIMULATION STOPPED"
        sub = data.simulation_error
    elif data.sound is None:
        verdict_class, verdict, sub = "ok", "CERTIFIED", "not validated by simulation (--no-simulate)"
    elif data.validation_status == "sound":
        verdict_class, verdict, sub = "ok", "CERTIFIED", "and the simulation agrees: no envelope violation"
    elif data.validation_status == "unvalidated":
        verdict_class, verdict = "bad", "CERTIFIED, NOT VALIDATED"
        sub = "some simulated case has no certified envelope to check against"
    else:
        verdict_class, verdict = "bad", "CERTIFIED, BUT THE SIMULATION VIOLATES IT"
        sub = f"{validation['violations']} trajectory(ies) leave the certified envelope: the bound is unsound"
    return dict(
        data=data, cert=cert, sim=sim, spec=spec, checks=checks, failed=failed, warned=warned, plots=plots,
        bounds=bounds, n_y=n_y, validation=validation, versions=versions, sha=sha,
        sha_mismatch=bool(spec.get("sha256") and cert.get("spec_sha256") and spec["sha256"] != cert["spec_sha256"]),
        name=cert.get("name") or spec.get("name") or "spec", verdict=verdict, verdict_class=verdict_class,
        verdict_sub=sub, version=__version__,
        bound_summary=[(P.delta_label(b.get("delta")), fmt(b.get("ultimate_bound_xp"))) for b in cert.get("bounds", [])
                       if b.get("ultimate_bound_xp") is not None], timings=tim_rows, sim_options=sim_options,
        matrices=[(k, _matrix_text(v)) for k, v in (spec.get("matrices") or {}).items()],
        params=[(k, fmt(v, 10)) for k, v in (spec.get("parameters") or {}).items()],
        tolerances=[(k, fmt(v)) for k, v in (cert.get("tolerances") or {}).items()],
        solver=[(k, fmt(v)) for k, v in (cert.get("solver") or {}).items()],
        info={"route": None, **(cert.get("info") or {})}, fmt=fmt, counts=_counts(checks),
        design=(cert.get("info") or {}).get("controller_design") or {},
    )


def _counts(checks: list[dict]) -> dict:
    out = {"pass": 0, "fail": 0, "warn": 0, "skip": 0}
    for c in checks:
        out[c["status"]] = out.get(c["status"], 0) + 1
    return out


def _environment():
    from jinja2 import Environment, PackageLoader, StrictUndefined, select_autoescape

    env = Environment(loader=PackageLoader("spikecert.reports", "templates"),
                      autoescape=select_autoescape(["html", "j2"], default_for_string=True, default=True),
                      undefined=StrictUndefined, trim_blocks=True, lstrip_blocks=True)
    return env


def render_report(data: ReportData) -> str:
    """The report as one self-contained HTML string (inline CSS and SVG, no external URL)."""
    from markupsafe import Markup

    ctx = _context(data)
    for p in ctx["plots"]:
        if p["svg"] is not None:
            p["svg"] = Markup(p["svg"])  # generated by matplotlib (ids prefixed); text in it is escaped by it
    return _environment().get_template("report.html.j2").render(**ctx)
