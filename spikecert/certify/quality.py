"""The quality of the certified bounds (THEORY 4.4): the ``bound_quality`` check.

Every bound of a certificate is sound, but a sound bound can be useless: an envelope
constant of 1e39, a dwell time of 1e-40 s.  :func:`check_bound_quality` marks the bounds
that are far beyond anything a user could act on as *vacuous* (criteria: the
``vacuous_*`` fields of :class:`~spikecert.tolerances.Tolerances`), names the cause (the
conditioning of the loop: the eigenvector condition number of its closed-loop matrix,
and the ratio of the envelope constant to the largest ||C_xp exp(At)|| measured on a
grid; the thresholds; the noise) and what to try.  It judges only bounds that were
computed: a case without a bound is the ``bounds`` check's business, never called
vacuous.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from ..cases import Envelope
from ..model import LoweredLoop
from ..tolerances import Tolerances
from .context import CheckContext, declared_result
from .result import BoundEntry, CheckResult

__all__ = ["Conditioning", "check_bound_quality", "conditioning", "case_figures"]

TRY_CONDITIONING = ("balance the realization (states of comparable magnitude), move the observer poles closer to "
                    "the plant's or use smaller gains (a better-conditioned closed loop)")
TRY_TRANSIENT = "a design with a smaller transient (slower observer poles, smaller gains)"
TRY_THRESHOLDS = "smaller thresholds (the spike part of the bound scales with Delta)"
TRY_NOISE = "less noise or disturbance, or a decoder that filters more of it"
TRY_RATE = "larger thresholds on the fast neurons (the rate scales with 1 / Delta), or a smaller bound on y"
TRY_START = "initial conditions closer to the target, or a smaller transient"


@dataclass(frozen=True)
class Conditioning:
    """What says whether the loop or the bound is to blame for a large envelope constant.

    ``eigvec_cond``: the condition number of the eigenvector basis of the closed-loop
    matrix A (its linear part for a nonlinear loop); ``peak``: the largest
    ||C_xp exp(At)|| measured on a grid (a measurement, not a bound: the true sup is at
    least this), None when A is not Hurwitz or the measurement overflowed."""

    eigvec_cond: float
    peak: float | None

    def to_dict(self) -> dict:
        return dict(eigenvector_condition=self.eigvec_cond, measured_peak=self.peak)


def conditioning(low: LoweredLoop, tol: Tolerances) -> Conditioning:
    """:class:`Conditioning` of the closed loop: sup ||C_xp exp(At)|| measured at
    tol.quality_peak_points times over [0, tol.quality_peak_span / alpha], by powers of
    one exp(A dt)."""
    blk = low.linear_blocks()
    A, C = blk["A"], blk["C_xp"]
    w, V = np.linalg.eig(A)
    with np.errstate(all="ignore"):
        cond = float(np.linalg.cond(V))
    alpha = -float(np.max(w.real)) if w.size else math.inf
    if not (alpha > 0 and math.isfinite(alpha)):
        return Conditioning(eigvec_cond=cond, peak=None)
    dt = tol.quality_peak_span / alpha / tol.quality_peak_points
    E = expm(A * dt)
    X = np.eye(A.shape[0])
    peak = float(np.linalg.norm(C, 2))
    with np.errstate(all="ignore"):
        for _ in range(tol.quality_peak_points):
            X = X @ E
            peak = max(peak, float(np.linalg.norm(C @ X, 2)))
    return Conditioning(eigvec_cond=cond, peak=peak if math.isfinite(peak) else None)


def _finite(x) -> float | None:
    return float(x) if x is not None and math.isfinite(float(x)) else None


def case_figures(b: BoundEntry, r0: float | None) -> dict[str, float | None]:
    """The figures of one case that the criteria judge (None where not computed):
    the family's smallest constant, the ultimate bound and its ratio to |X0|max, the
    largest spike rate and the smallest dwell time from t = 0."""
    env: Envelope | None = b.envelope
    gain = None
    if env is not None:
        finite = [c for c, _, _ in env.family if math.isfinite(c)]
        gain = min(finite) if finite else None
    ult = _finite(b.ultimate_bound_xp)
    rates = np.asarray(b.max_spike_rate if b.max_spike_rate is not None else [], dtype=float)
    rates = rates[np.isfinite(rates)]
    dwell = np.asarray(b.dwell_time_from_t0 if b.dwell_time_from_t0 is not None else [], dtype=float)
    dwell = dwell[np.isfinite(dwell)]
    return dict(envelope_gain=gain, ultimate=ult,
                ultimate_ratio=None if ult is None or not r0 else ult / r0,
                max_spike_rate=float(rates.max()) if rates.size else None,
                dwell_time_from_t0=float(dwell.min()) if dwell.size else None)


def _criteria(tol: Tolerances) -> dict[str, float]:
    return dict(vacuous_envelope_gain=tol.vacuous_envelope_gain, vacuous_ultimate_ratio=tol.vacuous_ultimate_ratio,
                vacuous_spike_rate=tol.vacuous_spike_rate, vacuous_dwell_time=tol.vacuous_dwell_time)


def _judge(fig: dict[str, float | None], r0: float | None, tol: Tolerances) -> tuple[list[str], list[str], float]:
    """(the figure keys beyond their criterion, their words, the smallest margin in
    orders of magnitude: log10(limit / value), positive = within the criterion)."""
    ult = fig["ultimate"]
    # (flag, value, limit, upper: the value must stay below the limit (else above), words)
    criteria = (
        ("envelope_gain", fig["envelope_gain"], tol.vacuous_envelope_gain, True,
         lambda v: f"envelope constant min_k c_k = {v:.3g} > {tol.vacuous_envelope_gain:g}"),
        ("ultimate", fig["ultimate_ratio"], tol.vacuous_ultimate_ratio, True,
         lambda v: f"ultimate bound {ult:.3g} = {v:.3g} x |X0|max {r0:.3g} > {tol.vacuous_ultimate_ratio:g} x"),
        ("max_spike_rate", fig["max_spike_rate"], tol.vacuous_spike_rate, True,
         lambda v: f"max spike rate {v:.3g}/s > {tol.vacuous_spike_rate:g}/s"),
        ("dwell_time_from_t0", fig["dwell_time_from_t0"], tol.vacuous_dwell_time, False,
         lambda v: f"dwell time from t = 0 {v:.3g} s < {tol.vacuous_dwell_time:g} s"),
    )
    keys, words, margins = [], [], []
    for key, value, limit, upper, say in criteria:
        if value is None or not value > 0:
            continue
        margin = math.log10(limit / value) if upper else math.log10(value / limit)
        margins.append(margin)
        if margin < 0:
            keys.append(key)
            words.append(say(value))
    return keys, words, min(margins) if margins else math.inf


def _causes(flagged: set[str], gain: float | None, cond: Conditioning, baseline_ult: float | None,
            worst_ult: float | None, tol: Tolerances) -> tuple[list[str], list[str]]:
    """The causes in words (each from a computed number) and what to try."""
    causes, tries = [], []
    if flagged & {"envelope_gain", "dwell_time_from_t0"} and gain is not None:
        words = f"the conditioning of the loop (eigenvector condition number {cond.eigvec_cond:.3g})"
        if cond.peak is not None:
            words += (f": |C_xp exp(At)| itself reaches {cond.peak:.3g} (measured on a grid), and the envelope "
                      f"constant is {gain / cond.peak:.3g} x that")
            if gain > tol.vacuous_loose_ratio * cond.peak:
                words += " (the bound's own loss on an ill-conditioned loop)"
        causes.append(words)
        tries.append(TRY_CONDITIONING if cond.peak is None or gain > tol.vacuous_loose_ratio * cond.peak
                     else TRY_TRANSIENT)
    if "ultimate" in flagged and worst_ult is not None:
        if baseline_ult is not None and baseline_ult < worst_ult / 2:
            causes.append(f"the spike error: the continuous baseline's ultimate bound is {baseline_ult:.3g}, the "
                          f"spikes make it {worst_ult:.3g}")
            tries.append(TRY_THRESHOLDS)
        else:
            causes.append(f"noise and disturbance: the continuous baseline's ultimate bound is already "
                          f"{baseline_ult if baseline_ult is not None else math.nan:.3g}")
            tries.append(TRY_NOISE)
    if "max_spike_rate" in flagged:
        causes.append("the spike rate bound sup |y_i| / Delta_il: a large bound on y against small thresholds")
        tries.append(TRY_RATE)
    if "dwell_time_from_t0" in flagged:
        tries.append(TRY_START)
    return causes, list(dict.fromkeys(tries))


def check_bound_quality(ctx: CheckContext) -> CheckResult:
    """THEORY 4.4: mark the computed bounds that are vacuous (``warn``), else pass;
    ``skip`` when no bound was computed."""
    tol = ctx.tol
    bounds = ctx.bounds or ()
    r0 = ctx.study.initial_deviation_max()
    figs = [(b, case_figures(b, r0)) for b in bounds]
    judged = [(b, f) for b, f in figs
              if any(f[k] is not None for k in ("envelope_gain", "ultimate_ratio", "max_spike_rate",
                                                "dwell_time_from_t0"))]
    criteria = _criteria(tol)
    if not judged:
        return declared_result("bound_quality", status="skip",
                               detail="not judged: no bound was computed (see the bounds check)",
                               data=dict(vacuous=False, criteria=criteria))
    cases, parts, flagged, worst = [], [], set(), math.inf
    worst_gain = worst_ult = None
    for b, fig in judged:
        keys, words, case_margin = _judge(fig, r0, tol)
        worst = min(worst, case_margin)
        cases.append(dict(case=b.label, figures=fig, vacuous=keys))
        if keys:
            flagged |= set(keys)
            parts.append(f"{b.label}: " + ", ".join(words))
            if fig["envelope_gain"] is not None:
                worst_gain = max(worst_gain or 0.0, fig["envelope_gain"])
            if fig["ultimate"] is not None:
                worst_ult = max(worst_ult or 0.0, fig["ultimate"])
    cond = conditioning(ctx.low, tol)
    baseline = next((b for b in bounds if b.continuous), None)
    baseline_ult = None if baseline is None else _finite(baseline.ultimate_bound_xp)
    data = dict(vacuous=bool(flagged), criteria=criteria, initial_deviation_max=r0, cases=cases,
                conditioning=cond.to_dict())
    margin = worst if math.isfinite(worst) else None
    scale = "" if r0 else " (no initial conditions: the ultimate bound is not judged)"
    unjudged = [b.label for b, _ in figs if all(b is not j for j, _ in judged)]
    if unjudged:  # never called vacuous, nor usable: no bound was computed for them
        scale += "; not judged (no bound computed): " + ", ".join(unjudged)
    if not flagged:
        return declared_result(
            "bound_quality", status="pass", margin=margin, data=data,
            detail=(f"no vacuous bound: every envelope constant <= {tol.vacuous_envelope_gain:g}, ultimate bound <= "
                    f"{tol.vacuous_ultimate_ratio:g} x |X0|max, spike rate <= {tol.vacuous_spike_rate:g}/s, dwell time "
                    f"from t = 0 >= {tol.vacuous_dwell_time:g} s{scale}; margin in orders of magnitude"))
    causes, tries = _causes(flagged, worst_gain, cond, baseline_ult, worst_ult, tol)
    data.update(findings=parts, causes=causes, what_to_try=tries)
    return declared_result(
        "bound_quality", status="warn", margin=margin, data=data,
        detail=("VACUOUS (sound, but far beyond anything usable): " + "; ".join(parts)
                + (". Cause: " + "; ".join(causes) if causes else "")
                + (". Try: " + "; ".join(tries) if tries else "") + "." + scale))
