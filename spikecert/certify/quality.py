"""The quality of the certified bounds (THEORY 4.4): the ``bound_quality`` check.

Every bound of a certificate is sound, but a sound bound can be useless: an envelope
constant of 1e39, a dwell time of 1e-40 s.  :func:`check_bound_quality` marks the bounds
that are far beyond anything a user could act on as *vacuous* (criteria: the
``vacuous_*`` fields of :class:`~spikecert.tolerances.Tolerances`), names the cause from
the computed numbers (an output offset that makes a neuron fire fast whatever the bound;
the transient and, when it is large, the conditioning of the loop: the eigenvector
condition number of its closed-loop matrix and the ratio of the envelope constant to the
largest ||C_xp exp(At)|| measured on a grid; the thresholds' share; the noise) and what
to try.  It judges only bounds that were computed: a case without a bound is the
``bounds`` check's business, never called vacuous, and the verdict says which figures
were judged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from ..cases import Envelope
from ..model import LoweredLoop
from ..tolerances import DEFAULT_TOLERANCES, Tolerances
from .context import CheckContext, declared_result
from .result import BoundEntry, CheckResult

__all__ = ["Conditioning", "check_bound_quality", "conditioning", "case_figures", "envelope_gain", "noise_scale"]

TRY_CONDITIONING = ("balance the realization (states of comparable magnitude), move the observer poles closer to "
                    "the plant's or use smaller gains (a better-conditioned closed loop)")
TRY_TRANSIENT = "a design with a smaller transient (slower observer poles, smaller gains)"
TRY_THRESHOLDS = "smaller thresholds (the spike part of the bound scales with Delta)"
TRY_NOISE = "less noise or disturbance, or a decoder that filters more of it"
TRY_RATE = "larger thresholds on the fast neurons (the rate scales with 1 / Delta), or a smaller bound on y"
TRY_START = "initial conditions closer to the target, or a smaller transient"
TRY_OFFSET = ("larger thresholds on the neurons of that channel (their rate is about |y_0,i| / Delta whatever the "
              "bound), or coordinates in which the output offset is smaller")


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


def envelope_gain(env: Envelope | None, tol: Tolerances) -> float | None:
    """The envelope family's transient constant that the criterion judges: the smallest
    finite c_k among the terms whose offset b_k is at most tol.vacuous_loose_ratio times
    the family's offset b (the primary term always counts).  A term with a small c_k but
    an offset far above b does not make the transient bound usable (every LTI term
    shares b; the ISS LMI family's terms trade c for b)."""
    if env is None:
        return None
    finite = [c for c, _, b_k in env.family
              if math.isfinite(c) and (b_k <= tol.vacuous_loose_ratio * env.b or (c, b_k) == (env.c, env.b))]
    return min(finite) if finite else None


def noise_scale(bounds) -> float | None:
    """What the noise and the disturbance alone make the loop attain: the largest
    component of the limsup response of the loop's linear part to them (the E-box
    route's ``x_p_noise_limsup`` + ``x_p_disturbance_limsup``, the same for every case).
    For an LTI loop each component's figure is attained in the limit (exact for known
    sinusoids; the peak-to-peak gain against a sign signal for channels known by a bound),
    so it is a lower estimate of the worst limsup |x_p|; None when no case has it."""
    for b in bounds:
        ebox = b.tight.ebox
        if ebox is None:
            continue
        total = np.asarray(ebox.x_p_noise_limsup, float) + np.asarray(ebox.x_p_disturbance_limsup, float)
        return float(np.max(total)) if total.size else 0.0
    return None


def case_figures(b: BoundEntry, r0: float | None, scale: float | None = None,
                 tol: Tolerances = DEFAULT_TOLERANCES) -> dict[str, float | None]:
    """The figures of one case that the criteria judge (None where not computed): the
    family's transient constant (:func:`envelope_gain`), the ultimate bound, the scale it
    is compared with, max(|X0|max, ``scale``) (``scale``: :func:`noise_scale`), and their
    ratio, the largest spike rate and the smallest dwell time from t = 0.  Extreme values
    are kept, not dropped: a dwell time that underflowed to 0 (rate inf) is judged."""
    ult = _finite(b.ultimate_bound_xp)
    rates = np.asarray(b.max_spike_rate if b.max_spike_rate is not None else [], dtype=float)
    rates = rates[~np.isnan(rates)]
    dwell = np.asarray(b.dwell_time_from_t0 if b.dwell_time_from_t0 is not None else [], dtype=float)
    dwell = dwell[~np.isnan(dwell)]
    ref = max([v for v in (r0, scale) if v is not None and v > 0], default=None)
    with np.errstate(over="ignore"):
        ratio = None if ult is None or ref is None else ult / ref
    return dict(envelope_gain=envelope_gain(b.envelope, tol), ultimate=ult, ultimate_scale=ref,
                ultimate_ratio=ratio, max_spike_rate=float(rates.max()) if rates.size else None,
                dwell_time_from_t0=float(dwell.min()) if dwell.size else None)


def _criteria(tol: Tolerances) -> dict[str, float]:
    return dict(vacuous_envelope_gain=tol.vacuous_envelope_gain, vacuous_ultimate_ratio=tol.vacuous_ultimate_ratio,
                vacuous_spike_rate=tol.vacuous_spike_rate, vacuous_dwell_time=tol.vacuous_dwell_time)


def _margin(value: float, limit: float, upper: bool) -> float:
    """log10(limit / value) for an upper criterion (value / limit for a lower one), the
    margin in orders of magnitude; +-inf at 0 and inf (a rate of inf, a dwell time that
    underflowed to 0: beyond any criterion)."""
    ratio_ok = value == 0 if upper else math.isinf(value)
    ratio_bad = math.isinf(value) if upper else value == 0
    if ratio_ok:
        return math.inf
    if ratio_bad:
        return -math.inf
    return math.log10(limit) - math.log10(value) if upper else math.log10(value) - math.log10(limit)


#: The judged figures: (key, the word of the "judged" text, upper: the value must stay
#: below the limit, applies to the baseline).
_FIGURES = (("envelope_gain", "envelope constant", True, True), ("ultimate", "ultimate bound", True, True),
            ("max_spike_rate", "spike rate", True, False),
            ("dwell_time_from_t0", "dwell time from t = 0", False, False))


def _judge(fig: dict[str, float | None], tol: Tolerances) -> tuple[list[str], list[str], float]:
    """(the figure keys beyond their criterion, their words, the smallest margin in
    orders of magnitude: log10(limit / value), positive = within the criterion)."""
    ult, ref = fig["ultimate"], fig["ultimate_scale"]
    limits = dict(envelope_gain=tol.vacuous_envelope_gain, ultimate=tol.vacuous_ultimate_ratio,
                  max_spike_rate=tol.vacuous_spike_rate, dwell_time_from_t0=tol.vacuous_dwell_time)
    say = dict(
        envelope_gain=lambda v: f"envelope constant min_k c_k = {v:.3g} > {tol.vacuous_envelope_gain:g}",
        ultimate=lambda v: (f"ultimate bound {ult:.3g} > {tol.vacuous_ultimate_ratio:g} x {ref:.3g} (the larger of "
                            f"|X0|max and what the noise alone makes the loop attain)"),
        max_spike_rate=lambda v: f"max spike rate {v:.3g}/s > {tol.vacuous_spike_rate:g}/s",
        dwell_time_from_t0=lambda v: f"dwell time from t = 0 {v:.3g} s < {tol.vacuous_dwell_time:g} s")
    keys, words, margins = [], [], []
    for key, _, upper, _ in _FIGURES:
        value = fig["ultimate_ratio"] if key == "ultimate" else fig[key]
        if value is None or math.isnan(value):
            continue
        if key == "ultimate" and ult is not None and ref is not None:  # in logs: the ratio may overflow
            margin = (math.inf if ult == 0 else
                      math.log10(tol.vacuous_ultimate_ratio) - (math.log10(ult) - math.log10(ref)))
        else:
            margin = _margin(value, limits[key], upper)
        margins.append(margin)
        if margin < 0:
            keys.append(key)
            words.append(say[key](value))
    return keys, words, min(margins) if margins else math.inf


@dataclass(frozen=True)
class _Drive:
    """What the bound on one neuron's input y_i (against which its threshold charges) is
    made of: ``total`` = ``offset`` (the output offset's push on that neuron) + ``noise``
    (sup |w_i|) + ``deviation`` (the bound on |y_i - y_0,i - w_i| from the loop's state),
    read from a certified figure (total = Delta_il / dwell time, or rate x Delta_il)."""

    channel: int
    neuron: int
    total: float
    offset: float
    noise: float

    @property
    def deviation(self) -> float:
        return max(self.total - self.offset - self.noise, 0.0)

    def main(self) -> str:
        parts = dict(offset=self.offset, noise=self.noise, deviation=self.deviation)
        return max(parts, key=lambda k: parts[k])


def _drive(ctx: CheckContext, b: BoundEntry, key: str) -> _Drive | None:
    """The :class:`_Drive` of the neuron that sets ``key`` (the smallest dwell time from
    t = 0, or the largest steady-state spike rate) of case ``b``; None when it cannot be
    read (no such figure, or a case the study does not have)."""
    case = next((c for c in ctx.study.cases if c.key == b.key and not c.continuous), None)
    values = b.dwell_time_from_t0 if key == "dwell_time_from_t0" else b.max_spike_rate
    if case is None or values is None:
        return None
    v = np.asarray(values, dtype=float)
    th = np.asarray(case.loop.spike_encoder.thresholds, dtype=float)
    if v.shape != th.shape or not v.size:
        return None
    with np.errstate(invalid="ignore"):
        k = int(np.nanargmin(v) if key == "dwell_time_from_t0" else np.nanargmax(v))
    i, l = divmod(k, 2)
    enc = case.loop.spike_encoder
    with np.errstate(divide="ignore", over="ignore"):
        if enc.error_functional().ideal:
            total = float(th[i, l] / v[i, l] if key == "dwell_time_from_t0" else v[i, l] * th[i, l])
        else:  # the Y behind the encoder's own dwell-time formula (a leak's is not Delta / Y)
            dwell = v if key == "dwell_time_from_t0" else 1.0 / v
            total = float(enc.input_bound(dwell)[i, l])
    low = ctx.low
    w_sup = np.array([c.sup for c in ctx.noise])
    offsets = np.concatenate([lk.offset for lk in low.spiking])
    direct = np.concatenate([np.abs(lk.noise) @ w_sup for lk in low.spiking])
    push = float(offsets[i]) if l == 0 else -float(offsets[i])
    return _Drive(channel=i, neuron=l, total=total, offset=max(push, 0.0), noise=float(direct[i]))


def _causes(ctx: CheckContext, flagged: dict[str, list[BoundEntry]], gain: float | None, cond: Conditioning,
            baseline_ult: float | None, worst_ult: float | None, r0: float | None,
            tol: Tolerances) -> tuple[list[str], list[str]]:
    """The causes in words (each from a computed number) and what to try."""
    causes, tries = [], []

    def conditioning_words(constant: float) -> tuple[str, str]:
        ill = cond.eigvec_cond > tol.quality_conditioning
        loose = cond.peak is not None and constant > tol.vacuous_loose_ratio * cond.peak
        words = ("the conditioning of the loop (eigenvector condition number " f"{cond.eigvec_cond:.3g})" if ill
                 else "the loop's transient")
        if cond.peak is not None:
            words += (f": |C_xp exp(At)| itself reaches {cond.peak:.3g} (measured on a grid), and the envelope "
                      f"constant is {constant / cond.peak:.3g} x that")
            if loose:
                words += " (the bound's own loss" + (" on an ill-conditioned loop)" if ill else ")")
        return words, (TRY_CONDITIONING if ill and (cond.peak is None or loose) else TRY_TRANSIENT)

    if "envelope_gain" in flagged and gain is not None:
        words, what = conditioning_words(gain)
        causes.append(words)
        tries.append(what)

    def spike_or_noise(what: str) -> None:
        if baseline_ult is not None and worst_ult is not None and baseline_ult < worst_ult / 2:
            causes.append(f"{what}the spike error: the continuous baseline's ultimate bound is {baseline_ult:.3g}, the "
                          f"spikes make it {worst_ult:.3g}")
            tries.append(TRY_THRESHOLDS)
        elif baseline_ult is not None:
            causes.append(f"{what}noise and disturbance: the continuous baseline's ultimate bound is already "
                          f"{baseline_ult:.3g}")
            tries.append(TRY_NOISE)
        else:
            causes.append(f"{what}the thresholds and the noise (no continuous baseline was computed to tell them "
                          "apart)")
            tries.extend([TRY_THRESHOLDS, TRY_NOISE])

    if "ultimate" in flagged:
        spike_or_noise("")
    for key, name in (("max_spike_rate", "max spike rate"), ("dwell_time_from_t0", "dwell time from t = 0")):
        for b in flagged.get(key, [])[:1]:  # the first flagged case: every case shares plant and offsets
            d = _drive(ctx, b, key)
            if d is None:
                continue
            where = (f"{b.label}: the {name} of neuron ({d.channel + 1}, {d.neuron + 1}) is set by the bound "
                     f"{d.total:.3g} on its input y_{d.channel + 1}")
            main = d.main()
            if main == "offset":
                causes.append(f"{where}, of which the output offset y_0 pushes {d.offset:.3g}: that neuron fires "
                              f"that fast whatever the bound (the figure is the loop's own, not a loss of the bound)")
                tries.append(TRY_OFFSET)
            elif main == "noise":
                causes.append(f"{where}, of which the noise sup |w_{d.channel + 1}| is {d.noise:.3g}")
                tries.append(TRY_NOISE)
            elif key == "dwell_time_from_t0" and b.envelope is not None and r0:
                e0 = float(b.envelope.at(0.0, float(r0)))
                constant = envelope_gain(b.envelope, tol) or b.envelope.c
                if e0 - b.envelope.b >= b.envelope.b:  # the transient the envelope allows at t = 0 dominates
                    lead = (f"{where}, of which the envelope's transient at t = 0 is {e0 - b.envelope.b:.3g} x "
                            f"||C_p,i|| for |X0|max = {r0:.3g}")
                    if constant <= tol.vacuous_loose_ratio and cond.eigvec_cond <= tol.quality_conditioning:
                        causes.append(f"{lead}: the initial deviation itself (the envelope constant is only "
                                      f"{constant:.3g})")
                        tries.append(TRY_START)
                    else:
                        words, what = conditioning_words(constant)
                        causes.append(f"{lead}: {words}")
                        tries.extend([what, TRY_START])
                else:
                    spike_or_noise(f"{where}, mostly the envelope's offset b = {b.envelope.b:.3g}: ")
            elif "ultimate" in flagged:  # its cause is named above
                causes.append(f"{where}, mostly the bound on the loop's deviation (the ultimate bound above)")
            else:
                spike_or_noise(f"{where}, mostly the bound on the loop's deviation: ")
            if key == "max_spike_rate" and main != "offset":
                tries.append(TRY_RATE)
    return causes, list(dict.fromkeys(tries))


def _judged_text(judged: dict[str, list[str]], unjudged: dict[str, list[str]], tol: Tolerances,
                 scale: float | None, r0: float | None) -> str:
    """What was judged against which criterion, and what was not (with why)."""
    ref = max((v for v in (r0, scale) if v is not None), default=None)
    limits = dict(envelope_gain=f"<= {tol.vacuous_envelope_gain:g}",
                  ultimate=(f"<= {tol.vacuous_ultimate_ratio:g} x max(|X0|max, noise scale)"
                            + ("" if ref is None else f" = {tol.vacuous_ultimate_ratio:g} x {ref:.3g}")),
                  max_spike_rate=f"<= {tol.vacuous_spike_rate:g}/s",
                  dwell_time_from_t0=f">= {tol.vacuous_dwell_time:g} s")
    parts = []
    for key, word, _, for_baseline in _FIGURES:
        if judged.get(key):
            where = _cases(judged[key]) if unjudged.get(key) else ("every case" if for_baseline else "every threshold")
            parts.append(f"{word} {limits[key]} ({where})")
    missing = [f"{word} of {_cases(unjudged[key])}" for key, word, _, _ in _FIGURES if unjudged.get(key)]
    return "; ".join(parts) + ("" if not missing else "; not judged (not computed): " + ", ".join(missing))


def _cases(labels: list[str]) -> str:
    return ", ".join(labels)


def _all_judged(unjudged: dict[str, list[str]]) -> bool:
    return not any(unjudged.values())


def check_bound_quality(ctx: CheckContext) -> CheckResult:
    """THEORY 4.4: mark the computed bounds that are vacuous (``warn``), else pass;
    ``skip`` when no bound was computed."""
    tol = ctx.tol
    bounds = ctx.bounds or ()
    r0 = ctx.study.initial_deviation_max()
    scale = noise_scale(bounds)
    figs = [(b, case_figures(b, r0, scale, tol)) for b in bounds]
    keys = ("envelope_gain", "ultimate_ratio", "max_spike_rate", "dwell_time_from_t0")
    judged = [(b, f) for b, f in figs if any(f[k] is not None for k in keys)]
    criteria = _criteria(tol)
    if not judged:
        return declared_result("bound_quality", status="skip",
                               detail="not judged: no bound was computed (see the bounds check)",
                               data=dict(vacuous=False, criteria=criteria))
    cases, parts, worst = [], [], math.inf
    flagged: dict[str, list[BoundEntry]] = {}
    judged_by: dict[str, list[str]] = {}
    unjudged_by: dict[str, list[str]] = {}
    unscaled: list[str] = []  # ultimate bounds computed, with nothing to judge them against
    worst_gain = worst_ult = None
    for b, fig in figs:
        for key, _, _, for_baseline in _FIGURES:
            if b.continuous and not for_baseline:
                continue
            value = fig["ultimate_ratio"] if key == "ultimate" else fig[key]
            if value is None and key == "ultimate" and fig["ultimate"] is not None:
                unscaled.append(b.label)
                continue
            (judged_by if value is not None else unjudged_by).setdefault(key, []).append(b.label)
    for b, fig in judged:
        found, words, case_margin = _judge(fig, tol)
        worst = min(worst, case_margin)
        cases.append(dict(case=b.label, figures=fig, vacuous=found))
        if found:
            for key in found:
                flagged.setdefault(key, []).append(b)
            parts.append(f"{b.label}: " + ", ".join(words))
            if fig["envelope_gain"] is not None:
                worst_gain = max(worst_gain or 0.0, fig["envelope_gain"])
            if fig["ultimate"] is not None:
                worst_ult = max(worst_ult or 0.0, fig["ultimate"])
    cond = conditioning(ctx.low, tol)
    baseline = next((b for b in bounds if b.continuous), None)
    baseline_ult = None if baseline is None else _finite(baseline.ultimate_bound_xp)
    data = dict(vacuous=bool(flagged), criteria=criteria, initial_deviation_max=r0, noise_scale=scale, cases=cases,
                conditioning=cond.to_dict(), judged={k: v for k, v in judged_by.items()},
                not_judged={k: v for k, v in unjudged_by.items()})
    margin = worst if math.isfinite(worst) else None
    what = _judged_text(judged_by, unjudged_by, tol, scale, r0)
    if unscaled:
        data["not_judged_no_scale"] = {"ultimate": unscaled}
        what += (f"; ultimate bound of {_cases(unscaled)} not judged (computed, but no initial conditions and no "
                 "noise or disturbance give it a scale)")
    if not flagged:
        among = "" if _all_judged(unjudged_by) and not unscaled else " among those judged"
        return declared_result("bound_quality", status="pass", margin=margin, data=data,
                               detail=f"no vacuous bound{among}: {what}; margin in orders of magnitude")
    causes, tries = _causes(ctx, flagged, worst_gain, cond, baseline_ult, worst_ult, r0, tol)
    data.update(findings=parts, causes=causes, what_to_try=tries)
    return declared_result(
        "bound_quality", status="warn", margin=margin, data=data,
        detail=("VACUOUS (sound, but far beyond anything usable): " + "; ".join(parts)
                + (". Cause: " + "; ".join(causes) if causes else "")
                + (". Try: " + "; ".join(tries) if tries else "") + f". Judged: {what}."))
