"""The self-contained HTML report: data model, rendering and writing.

A report reads two typed documents: the :class:`~spikecert.certify.Certificate` and
the :class:`~spikecert.simulate.document.SimulationDocument`, each read back from its
JSON form by its ``from_dict``.  Live results are turned into that JSON form first
(``to_dict()``), so ``spikecert report --from-json`` produces the same page as a fresh
run without recomputing anything, and the two cannot drift.  :class:`ReportData`
holds the documents plus what the spec file says (parameters resolved, simulation
settings, source text); :func:`render_report` turns it into one HTML string with
inline CSS, inline SVG plots (:mod:`spikecert.reports.plots`) and no external
reference.  Every case is named by its label (:func:`spikecert.cases.case_label`).
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import math
import os
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import __version__
from ..cases import CaseKey
from ..certify import Certificate
from ..certify.registry import CHECKS, ENCODER_CHECKS, LINK_CHECKS
from ..errors import SpecError
from ..model.links import ROLES
from ..simulate.document import SimulationDocument
from ..simulate.study import LOOSE_CONSERVATISM
from . import plots as P

if TYPE_CHECKING:  # pragma: no cover
    import jinja2
    from markupsafe import Markup

    from ..model import Study
    from ..simulate import StudyRun
    from ..verify import Verification

__all__ = ["ReportData", "spec_summary", "render_report", "fmt", "PLAIN_REASONS", "STATUS_ORDER"]

#: Failed checks first, then warnings; the rest keep THEORY order.
STATUS_ORDER = {"fail": 0, "warn": 1}

#: What a failed check means, in plain words (shown above the technical detail): from
#: each check's declaration.
PLAIN_REASONS = {c.id: c.plain for c in CHECKS + LINK_CHECKS + ENCODER_CHECKS}
#: The declared role of the link into the plant: the bounds table's columns of its spike error.
_INTO_PLANT = next(r for r in ROLES.values() if r.destination == "u")

#: The run's horizon is the spec's when they agree to this relative accuracy (else the
#: page says the run was shortened).
SAME_HORIZON_REL = 1e-12

_SPEC_TEXT_LIMIT = 200_000


# --------------------------------------------------------------------------- data


@dataclass(frozen=True)
class ReportData:
    """Everything a report shows.

    Attributes
    ----------
    certificate
        The certificate, as read back from its JSON document.
    simulation
        The simulation study, as read back from its JSON document, or ``None`` when
        nothing was simulated.
    spec
        :func:`spec_summary` of the spec file (may be ``{}``).
    command
        The exact command line that produced the report.
    created
        ISO 8601 date-time of the report (UTC).
    timings
        Seconds per phase (``certify``, ``simulate``, ...), as measured by the caller.
    sources
        Where the data came from (``kind``: ``computed`` or ``json``, and the JSON file paths).
    simulation_error
        Why the simulation stopped, when it did (the page says so instead of plots).
    verification
        The checker's outcome for the certificate (:func:`spikecert.verify.verify`,
        ``report --verify``), or ``None``: the page then says nothing about a rigorous
        re-check.
    """

    certificate: Certificate
    simulation: SimulationDocument | None = None
    spec: dict = field(default_factory=dict)
    command: str = ""
    created: str = ""
    timings: dict = field(default_factory=dict)
    sources: dict = field(default_factory=dict)
    simulation_error: str | None = None
    verification: Verification | None = None

    @classmethod
    def from_results(cls, certificate: Certificate, study_run: StudyRun | None = None, *,
                     study: Study | None = None, command: str = "", timings: dict | None = None,
                     simulation_error: str | None = None, verification: Verification | None = None) -> ReportData:
        """Build from live results: a ``Certificate`` and optionally a ``StudyRun``, each
        turned into its JSON document (``to_dict()``) and read back (``from_dict()``),
        exactly as :meth:`from_json` reads saved files."""
        cert = Certificate.from_dict(certificate.to_dict())
        sim = None if study_run is None else SimulationDocument.from_dict(study_run.to_dict())
        return cls.from_documents(cert, sim, study=study, command=command, timings=timings,
                                  sources=dict(kind="computed"), simulation_error=simulation_error,
                                  verification=verification)

    @classmethod
    def from_json(cls, certificate: dict, simulation: dict | None = None, *, study: Study | None = None,
                  command: str = "", timings: dict | None = None, sources: dict | None = None) -> ReportData:
        """Build from saved ``certify --json`` / ``simulate --json`` documents (nothing
        recomputed); ``sources`` names their files.

        Raises
        ------
        ValueError
            When a document is not of its format and version, or a field is missing or
            malformed (:meth:`Certificate.from_dict`, :meth:`SimulationDocument.from_dict`).
        """
        sim = None if simulation is None else SimulationDocument.from_dict(simulation)
        return cls.from_documents(Certificate.from_dict(certificate), sim, study=study, command=command,
                                  timings=timings, sources=dict(kind="json", **(sources or {})))

    @classmethod
    def from_documents(cls, certificate: Certificate, simulation: SimulationDocument | None = None, *,
                       study: Study | None = None, command: str = "", timings: dict | None = None,
                       sources: dict | None = None, simulation_error: str | None = None,
                       verification: Verification | None = None) -> ReportData:
        """Build from documents already read (:meth:`Certificate.from_dict`,
        :meth:`SimulationDocument.from_dict`): the one constructor the others go through."""
        t = dict(timings or {})
        t.setdefault("certify_s", certificate.wall_time_s)
        if simulation is not None:
            t.setdefault("simulate_s", simulation.wall_time_s)
        created = _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat().replace("+00:00", "Z")
        return cls(certificate=certificate, simulation=simulation,
                   spec=spec_summary(study) if study is not None else {}, command=command, created=created,
                   timings=t, sources=dict(sources or {}), simulation_error=simulation_error,
                   verification=verification)

    # ------------------------------------------------------------------ verdict

    @property
    def certified(self) -> bool:
        return self.certificate.certified

    @property
    def bounds_certified(self) -> bool:
        """Every case has a finite ultimate bound and envelope (the certificate's field)."""
        return self.certificate.bounds_certified

    @property
    def unenveloped(self) -> list[str]:
        """Labels of the cases that have no certified envelope."""
        return [b.label for b in self.certificate.bounds if b.envelope is None]

    @property
    def validation_status(self) -> str | None:
        """'sound', 'unsound' or 'unvalidated' from the simulation; None when not simulated.
        'sound' needs an envelope for every simulated case: no envelope, no verdict."""
        return None if self.simulation is None else self.simulation.validation.status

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


def spec_summary(study: Study) -> dict[str, Any]:
    """What the report shows of a loaded spec: source text, resolved parameters,
    thresholds, simulation settings and the lowered matrices of the first loop."""
    out: dict[str, Any] = dict(name=study.name, path=study.source, sha256=study.sha256,
                               parameters=dict((study.resolved or {}).get("parameters", {})),
                               deltas=[_jsonable(d) for d in study.deltas])
    if study.source and study.source != "<stdin>" and Path(study.source).is_file():  # a spec piped in: not kept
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
        named: dict[str, Any] = {key: getattr(low, key) for key in ("A_p", "B_p", "F_p", "C_p", "y0")}
        for lk in low.state_order():  # each link's filter, gain absorbed, by its role's symbol: A_g, B_g, C_g, ...
            named.update(zip((f"{m}_{lk.role.symbol}" for m in "ABC"), lk.filter))
        named.update({key: getattr(low, key) for key in ("A_c", "B_c", "C_c", "D_c", "u0", "c0")})
        mats = {key: np.asarray(val, dtype=float).tolist() for key, val in named.items()
                if val is not None and np.size(val)}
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


def fmt(x: Any, digits: int = 4) -> Markup:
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
        text = f"{f:.{digits}g}"
        if 1e-3 <= abs(f) < 1e5 and "e" not in text:  # 70420 at 4 digits is 7.042e+04: written below
            return Markup(text.replace("-", "−"))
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
    """A finite float from a free-form value of the certificate (``seed``, ``tight``: kept
    as JSON, so "inf"/"nan" are strings there); None otherwise."""
    if x is None or isinstance(x, bool):
        return None
    try:
        f = float(x)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def _nested_min(value: Any) -> float | None:
    vals = [v for v in (_num(z) for z in _flatten(value)) if v is not None]
    return min(vals) if vals else None


def _nested_max(value: Any) -> float | None:
    vals = [v for v in (_num(z) for z in _flatten(value)) if v is not None]
    return max(vals) if vals else None


def _flatten(value: Any) -> Iterator[Any]:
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


def _checks(cert: Certificate) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    for k, c in enumerate(cert.checks):
        data_text = json.dumps(c.data, indent=1, default=str) if c.data else ""
        if len(data_text) > 6000:
            data_text = data_text[:6000] + "\n... (truncated)"
        rows.append(dict(
            id=c.id, title=c.title, status=c.status, margin=fmt(c.margin), detail=c.detail, condition=c.condition,
            plain=PLAIN_REASONS.get(c.id, "This condition of the certificate does not hold.")
            if c.status == "fail" else "",
            data=data_text, order=(STATUS_ORDER.get(c.status, 2), k)))
    rows.sort(key=lambda r: r["order"])
    return rows


def _links_of(cert: Certificate) -> tuple[tuple[str, int], ...]:
    """The spiking links of the certified loop, (name, channels) in stacking order; empty
    for a loop of the seed's structure (a spiking sensor link alone: nothing to name)."""
    return tuple((str(lk["name"]), int(lk["channels"])) for lk in cert.info.get("links") or ())


def _bounds(cert: Certificate, styles: Mapping[CaseKey, P.SeriesStyle]) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    for b in cert.bounds:
        env = b.envelope
        isi, rate = b.min_interspike_time, b.max_spike_rate
        seed_y = _num(b.seed.get("y_hat_e_bound"))
        xp_spike = None if b.tight.ebox is None else b.tight.ebox.x_p_spike_part.tolist()
        xp_spike = float(np.linalg.norm([_num(v) or 0.0 for v in _flatten(xp_spike)])) if xp_spike is not None else None
        tight_y = _num(b.tight.spike_norm("y_hat_e"))
        seed_u = _num(b.seed.get(_INTO_PLANT.prefix(_INTO_PLANT.name, "_") + "y_hat_e_bound"))
        tight_u = _num(b.tight.spike_norm(_INTO_PLANT.error))
        neurons = []
        names = b.threshold.channel_names(cert.info.get("names")) if b.threshold is not None else []
        if isinstance(isi, list):
            for i, row in enumerate(isi):
                for l, val in enumerate(row if isinstance(row, list) else [row]):
                    r = rate[i][l] if isinstance(rate, list) and i < len(rate) and l < len(rate[i]) else None
                    named = bool(cert.info.get("names"))
                    where = f" {names[i]}" if len(names) > i and (named or names[i].startswith("u")) else ""
                    neurons.append(dict(neuron=f"({i + 1},{l + 1}){where} {'+' if l == 0 else '−'}", isi=fmt(val),
                                        rate=fmt(r)))
        rows.append(dict(
            label=b.label, baseline=b.continuous,
            ultimate=fmt(b.ultimate_bound_xp), c=fmt(None if env is None else env.c),
            sigma=fmt(None if env is None else env.sigma), b=fmt(None if env is None else env.b),
            isi=fmt(_nested_min(isi)), rate=fmt(_nested_max(rate)),
            seed_y=fmt(seed_y), tight_y=fmt(tight_y), xp_spike=fmt(xp_spike), seed_u=fmt(seed_u),
            tight_u=fmt(tight_u),
            ratio=fmt(seed_y / tight_y) if seed_y and tight_y else "—",
            gamma_z=fmt(b.seed.get("gamma_z")), c_z=fmt(b.seed.get("c_z")), gamma_s=fmt(b.seed.get("gamma_s")),
            alpha_norm=fmt(b.seed.get("alpha_norm")), method=b.method,
            reason=b.details.reason or "", neurons=neurons,
            tight_parts=[(k, fmt(v)) for k, v in b.tight.to_dict().items()],
            style=styles.get(b.key)))
    return rows


def _two_sided(cert: Certificate) -> list[dict[str, Any]]:
    """Per case with an attached falsify result (``certify --attained``): each bound as
    the interval [attained, certified] (dwell time [certified, attained]) and the gap."""
    from markupsafe import Markup

    rows: list[dict[str, Any]] = []
    for b in cert.bounds:
        a = b.attained
        if a is None:
            continue
        ult = a.ultimate_reference(b.ultimate_bound_xp)
        gap_ult = ult / a.ultimate_bound if ult is not None and a.ultimate_bound else None
        gap_dwell = a.dwell_time / a.dwell_certified if a.dwell_time is not None and a.dwell_certified else None
        if ult is not None and a.ultimate_bound is not None and a.ultimate_bound > ult:  # brackets nothing
            ultimate = fmt(a.ultimate_bound) + Markup(" &gt; ") + fmt(ult)
        else:
            ultimate = Markup("[") + fmt(a.ultimate_bound) + Markup(", ") + fmt(ult) + Markup("]")
        window_env = a.ultimate_window_envelope
        # refuted only beyond the envelope over the window, a finite-time statement (THEORY 8)
        beaten = a.ultimate_beaten
        if beaten:
            ultimate += (Markup(" <small>beyond the envelope over the window ") + fmt(window_env)
                         + Markup(": a counterexample (a soundness bug)</small>"))
        elif not a.ultimate_settled:
            ultimate += Markup(" <small>not settled: window inside the transient, against the envelope over the "
                               "window (limsup bound ") + fmt(b.ultimate_bound_xp) + Markup(" not tested)</small>")
        elif a.ultimate_above_limsup(b.ultimate_bound_xp):
            ultimate += (Markup(" <small>above the limsup bound in a finite window, within the envelope over "
                                "the window ") + fmt(window_env)
                         + Markup(": a warning, not a counterexample (a longer falsify --horizon tells a late "
                                  "transient from a violation)</small>"))
        rows.append(dict(
            label=b.label, baseline=b.continuous, style=None,
            ultimate=ultimate,
            gap_ultimate=fmt(gap_ult, 3),
            beaten_ultimate=beaten,
            envelope=fmt(a.envelope_ratio, 3), gap_envelope=fmt(1 / a.envelope_ratio if a.envelope_ratio else None, 3),
            beaten_envelope=a.envelope_ratio is not None and a.envelope_ratio > 1,
            dwell="—" if a.dwell_time is None else Markup("[") + fmt(a.dwell_certified) + Markup(", ")
            + fmt(a.dwell_time) + Markup("]"),
            gap_dwell=fmt(gap_dwell, 3), beaten_dwell=gap_dwell is not None and gap_dwell < 1, source=a.source))
    return rows


def _falsification(two_sided: list[dict[str, Any]]) -> dict[str, Any] | None:
    """What the banner says of an attached falsification (None without one): its file,
    the cases it covers and those where a witness beat a certified bound."""
    if not two_sided:
        return None
    beaten = [r["label"] for r in two_sided if r["beaten_ultimate"] or r["beaten_envelope"] or r["beaten_dwell"]]
    return dict(sources=list(dict.fromkeys(r["source"] for r in two_sided)), cases=len(two_sided), beaten=beaten)


def _validation(sim: SimulationDocument | None, spec: dict) -> dict[str, Any] | None:
    if sim is None:
        return None
    violations: list[dict[str, Any]] = []
    rows: list[dict[str, Any]] = []
    for r in sim.runs:
        wm, pred, meas, cons = (P.finite(r.worst_margin), P.finite(r.predicted_ultimate_bound),
                                P.finite(r.mean_window_max_norm), P.finite(r.conservatism))
        worst = P.finite(r.worst_window_max_norm)
        violations += [dict(label=r.label, ic=v.initial_condition, x_p0=fmt(v.x_p0), t=fmt(v.t), excess=fmt(v.excess))
                       for v in r.violations]
        rows.append(dict(
            label=r.label, n=r.n_initial_conditions, rate=fmt(r.mean_spike_rate), mean=fmt(meas),
            worst=fmt(worst), pred=fmt(pred), cons=fmt(cons, 3), cons_low=cons is not None and cons < 1,
            cons_high=cons is not None and cons > LOOSE_CONSERVATISM,
            above=(pred is not None and worst is not None and worst > pred),
            viol=r.envelope_violations or 0, margin=fmt(wm), wall=fmt(r.wall_time_s, 3)))
    series = [(r.label, r.window_max_norms) for r in sim.runs if r.window_max_norms.size]
    per_ic = []
    if series:
        n_max = max(v.size for _, v in series)
        per_ic = [[k] + [fmt(v[k]) if k < v.size else "—" for _, v in series] for k in range(n_max)]
    val = sim.validation
    spec_sim = spec.get("simulation") or {}
    n_spec, n_run = spec_sim.get("n_initial_conditions"), max((r["n"] for r in rows), default=0)
    notes = []
    if n_spec and n_run and n_run < n_spec:
        notes.append(f"Only {n_run} of the {n_spec} initial conditions of the spec were simulated (--max-ics).")
    h_spec, h_run = _num(spec_sim.get("horizon")), sim.horizon
    if h_spec and abs(h_spec - h_run) > SAME_HORIZON_REL * h_spec:
        notes.append(f"Horizon {h_run:g} s instead of {h_spec:g} s as in the spec (--horizon).")
    return dict(rows=rows, total=sum(r["n"] for r in rows), violations=sum(r["viol"] for r in rows),
                loose=[r["label"] for r in rows if r["cons_high"]], loose_above=fmt(LOOSE_CONSERVATISM),
                worst_margin=fmt(P.finite(val.worst_margin)), sound=val.status == "sound", status=val.status,
                no_envelope=[r.label for r in sim.runs if r.envelope is None],
                per_ic_header=[label for label, _ in series], per_ic=per_ic, violation_rows=violations[:200],
                n_violation_rows=len(violations), wall=fmt(sim.wall_time_s, 3), horizon=sim.horizon,
                window=sim.window, notes=notes)


def _plots(data: ReportData) -> list[dict[str, Any]]:
    sim, cert = data.simulation, data.certificate
    raster = P.pick_raster_record(sim)
    specs = [
        ("norms", "|x_p(t)| against the certified envelope",
         "One run from the spec's figure initial condition per threshold, and the continuous baseline. "
         "Solid: measured |x_p(t)|; dashed: certified envelope min_k c_k·exp(−σ_k t)|X0| + b_k (the family's "
         "minimum); dotted: predicted ultimate "
         "bound. Log scale; the measured curve must stay below the dashed one."
         + (f" No envelope is drawn for {', '.join(data.unenveloped)}: none was certified." if data.unenveloped
            else ""),
         lambda: P.norm_plot(sim, cert)),
        ("raster", "Spike raster" + (f", {raster.label}, figure initial condition" if raster is not None else ""),
         f"Spike times of every neuron for {raster.label if raster is not None else '—'} "
         f"(the smallest threshold whose figure run has at most {P.RASTER_SPIKE_BUDGET} spikes). Positive "
         "neurons (i,1): solid blue ticks; negative neurons (i,2): dotted orange ticks.",
         lambda: P.raster_plot(raster, cert.info.get("names"))),
        ("tradeoff", "Trade-off: spiking rate against accuracy",
         "One point per threshold, log-log. Circles: measured max |x_p| over the metric window, averaged over "
         "the initial conditions (bar: range over them); squares: predicted ultimate bound.",
         lambda: P.tradeoff_plot(sim)),
        ("distribution", "Window norm over initial conditions",
         "Max |x_p| over the metric window for every initial condition (box: quartiles, whiskers: min/max of the "
         "positive values; a window max of 0, a trajectory that never left the target, is a hollow triangle on the "
         "axis). Dashed: what each of them is certified against, the envelope's largest value over the window "
         "for the largest initial deviation the certificate covers"
         + (f" (|X0| ≤ {x0_max:.4g})" if (x0_max := P.finite(_num(cert.info.get("initial_deviation_max"))))
            is not None else "")
         + "; dotted: the predicted ultimate bound, which bounds only limsup |x_p| (t → ∞), so a point above it "
           "is no violation while the window lies inside the envelope's transient.",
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


def _context(data: ReportData) -> dict[str, Any]:
    cert, sim = data.certificate, data.simulation
    styles = P.series_styles([b.threshold for b in cert.bounds])
    checks = _checks(cert)
    failed = [c for c in checks if c["status"] == "fail"]
    warned = [c for c in checks if c["status"] == "warn"]
    t0 = time.perf_counter()
    plots = _plots(data)
    t_plots = time.perf_counter() - t0
    validation = _validation(sim, data.spec)
    spec = {**dict(path=None, text=None, simulation=None, deltas=None, sha256=None), **data.spec}
    sha = cert.spec_sha256 or spec.get("sha256")
    timings = {k: v for k, v in data.timings.items() if v is not None}
    timings["plots_s"] = t_plots
    tim_rows = [(k.removesuffix("_s").replace("_", " "), fmt(v, 3) + " s") for k, v in timings.items()
                if isinstance(v, (int, float))]
    if not data.certified:
        verdict_class, verdict = "bad", cert.verdict_text
        sub = f"{len(failed)} check(s) failed (listed below and first in the certificate table)"
    elif not data.bounds_certified:
        verdict_class, verdict = "bad", cert.verdict_text
        no_ult = [b.label for b in cert.bounds if b.ultimate_bound_xp is None]
        parts = ([f"no envelope for {', '.join(data.unenveloped)}"] if data.unenveloped else []) + (
            [f"no ultimate bound for {', '.join(no_ult)}"] if no_ult else [])
        sub = ("every assumption holds, but " + ("; ".join(parts) or "some bound is missing")
               + " was certified: nothing to validate a simulation against. Why: " + (cert.no_bound_reason or ""))
    elif data.simulation_error:
        verdict_class, verdict = "bad", "CERTIFIED, BUT THE SIMULATION STOPPED"
        sub = data.simulation_error
    elif validation is None:
        verdict_class, verdict, sub = "ok", "CERTIFIED", "not validated by simulation (--no-simulate)"
    elif validation["status"] == "sound":
        verdict_class, verdict, sub = "ok", "CERTIFIED", "and the simulation agrees: no envelope violation"
    elif validation["status"] == "unvalidated":
        verdict_class, verdict = "bad", "CERTIFIED, NOT VALIDATED"
        sub = "some simulated case has no certified envelope to check against"
    else:
        verdict_class, verdict = "bad", "CERTIFIED, BUT THE SIMULATION VIOLATES IT"
        sub = f"{validation['violations']} trajectory(ies) leave the certified envelope: the bound is unsound"
    two_sided = _two_sided(cert)
    quality = next((c for c in cert.checks if c.id == "bound_quality"), None)
    if verdict_class == "ok" and quality is not None and quality.data.get("vacuous"):
        verdict_class, verdict = "bad", "CERTIFIED, BUT VACUOUS"
        sub = ("sound, but far beyond anything usable (bound_quality, below): "
               + "; ".join(quality.data.get("findings") or []) + "; " + sub)
    return dict(
        data=data, spec=spec, checks=checks, failed=failed, warned=warned, plots=plots,
        bounds=_bounds(cert, styles), two_sided=two_sided, falsification=_falsification(two_sided),
        validation=validation,
        family_terms=sum(1 for b in cert.bounds if b.envelope is not None and b.envelope.terms),
        plant_link=(_INTO_PLANT if any(b.tight.spike_error(_INTO_PLANT.error) is not None for b in cert.bounds)
                    else None),
        links=", ".join(f"{name} ({n} channel{'s' if n > 1 else ''}, {2 * n} neurons)"
                        for name, n in _links_of(cert)),
        versions=dict(cert.versions), sha=sha,
        sha_mismatch=bool(spec.get("sha256") and cert.spec_sha256 and spec["sha256"] != cert.spec_sha256),
        name=cert.name or spec.get("name") or "spec", verdict=verdict, verdict_class=verdict_class,
        verdict_sub=sub, version=__version__,
        rigor=None if data.verification is None else dict(passed=data.verification.passed,
                                                          text=data.verification.verdict_text()),
        bound_summary=[(b.label, fmt(b.ultimate_bound_xp)) for b in cert.bounds if b.ultimate_bound_xp is not None],
        timings=tim_rows, sim_options=None if sim is None else sim.options,
        matrices=[(k, _matrix_text(v)) for k, v in (spec.get("matrices") or {}).items()],
        params=[(k, fmt(v, 10)) for k, v in (spec.get("parameters") or {}).items()],
        tolerances=[(k, fmt(v)) for k, v in cert.tolerances.items()],
        solver=[(k, fmt(v)) for k, v in cert.solver.items()],
        info={"route": None, **cert.info}, fmt=fmt, counts=_counts(checks),
        design=cert.info.get("controller_design") or {},
    )


def _counts(checks: list[dict[str, Any]]) -> dict[str, int]:
    out = {"pass": 0, "fail": 0, "warn": 0, "skip": 0}
    for c in checks:
        out[c["status"]] = out.get(c["status"], 0) + 1
    return out


def _environment() -> jinja2.Environment:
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


def report(certificate: Certificate, simulation: StudyRun | None = None, path: str | os.PathLike | None = None, *,
           study: Study | None = None, command: str = "") -> Path | str:
    """Write the self-contained HTML report of a certificate and (optionally) its
    simulation: ``spikecert.report(cert, run, "report.html")``, the page of ``spikecert
    report``.

    Parameters
    ----------
    certificate
        From :func:`spikecert.certify`.
    simulation
        From :func:`spikecert.simulate` (None: a certificate-only page, as ``report
        --no-simulate``).  It carries its study (spec text, matrices) for the page.
    path
        The file to write (atomically: never half-written); None returns the HTML text.
    study
        The spec or loop when ``simulation`` is None (for the spec section of the page).
    command
        How the results were made, shown under "reproduce" (default: a Python call).

    Returns
    -------
    Path or str
        The path written, or the page when ``path`` is None.

    Raises
    ------
    SpecError
        When ``simulation`` belongs to another certificate, or ``path`` cannot be written.
    """
    if simulation is not None and simulation.certificate.spec_sha256 != certificate.spec_sha256:
        raise SpecError("was validated against another certificate (spec sha256 differs)", path="simulation",
                        expected="the StudyRun of spikecert.simulate(..., certificate) with this certificate")
    if study is None and simulation is not None:
        study = simulation.study
    data = ReportData.from_results(certificate, simulation, study=study,
                                   command=command or "spikecert.report(certificate, simulation, path) (Python API)")
    text = render_report(data)
    if path is None:
        return text
    from ..export import write_atomic

    write_atomic(Path(path), text)
    return Path(path)
