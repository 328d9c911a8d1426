"""The conditions of THEORY section 3 beyond the structural rank and spectrum tests of
:mod:`.checks`: the nonlinearity and signal bounds, ISS, the small-gain test, and the
checks that judge the per-case bounds (region invariance, dwell time, bounds).

Each ``check_*`` function takes a :class:`~.context.CheckContext` and returns the result
of its declaration in :mod:`.registry` (which names and states it)."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from ..cases import by_case, cases_text
from ..errors import NumericalError
from ..linalg import spectral_abscissa
from ..model import LoweredLoop
from ..model.links import BEYOND_SEED
from ..tolerances import Tolerances
from . import checks as structural
from .context import CheckContext, declared_result
from .kernels import l1_spectral, peak_bound
from .lmi import LMIProblem, search_decay_rate
from .nonlinear import verify_lipschitz
from .records import RegionInvariance
from .result import CheckResult, Status

if TYPE_CHECKING:  # pragma: no cover
    from .registry import CheckDef

__all__ = ["check_plant_stabilizable", "check_plant_detectable",
           "check_augmented_stabilizable", "check_augmented_detectable", "check_lipschitz", "check_signals",
           "check_iss", "check_small_gain", "check_region_invariance", "check_zeno", "check_bounds",
           "check_refractory_never_binds", "check_refractory_clamp_closes", "channels",
           "check_leak_silence"]


_result = declared_result


def definition(check_id: str) -> CheckDef:
    from .registry import definition as _definition  # the registry imports this module

    return _definition(check_id)


def _pbh(ctx: CheckContext, check_id: str, A: np.ndarray, M: np.ndarray, dual: bool) -> CheckResult:
    return structural.check_pbh(check_id, A, M, dual=dual, tol=ctx.tol)


def check_plant_stabilizable(ctx: CheckContext) -> CheckResult:
    return _pbh(ctx, "plant_stabilizable", ctx.low.A_p, ctx.low.B_p, dual=False)


def check_plant_detectable(ctx: CheckContext) -> CheckResult:
    return _pbh(ctx, "plant_detectable", ctx.low.A_p, ctx.low.C_p, dual=True)


def _series_words(low: LoweredLoop) -> str:
    """What the augmented pair is, for a loop not of the seed's structure (THEORY 7): the
    series connection of the filters with the plant, in state order."""
    parts = []
    for lk in low.state_order():
        if lk.role.destination == "yhat":
            parts.append("plant")
        if lk.n_x:
            parts.append(f"{lk.name} filter")
    return "series pair " + " -> ".join(parts) + " (THEORY 7): "


def _augmented(ctx: CheckContext, res: CheckResult) -> CheckResult:
    """The seed's augmented pair is plant + decoder (THEORY 3.6); any other is named."""
    return res if ctx.low.seed_structure else replace(res, detail=_series_words(ctx.low) + res.detail)


def check_augmented_stabilizable(ctx: CheckContext) -> CheckResult:
    A, B, _ = ctx.low.augmented_pair()
    return _augmented(ctx, _pbh(ctx, "augmented_stabilizable", A, B, dual=False))


def check_augmented_detectable(ctx: CheckContext) -> CheckResult:
    A, _, C = ctx.low.augmented_pair()
    return _augmented(ctx, _pbh(ctx, "augmented_detectable", A, C, dual=True))


def check_small_gain(ctx: CheckContext) -> CheckResult:
    """Check 8; inconclusive (warn after a passing iss_lmi, else fail) when a gain
    cannot be computed soundly."""
    iss_ok = ctx.status("iss_lmi") == "pass"
    try:
        return _small_gain(ctx.low, ctx.tol, iss_ok=iss_ok)
    except NumericalError as exc:
        return _result("small_gain", status="warn" if iss_ok else "fail",
                       detail=f"inconclusive: a gain could not be computed soundly ({exc})")


def worst(results: list[CheckResult]) -> CheckResult:
    """The worst of several results of one check (fail, then warn, pass, skip; smallest margin)."""
    order = {"fail": 0, "warn": 1, "pass": 2, "skip": 3}
    return min(results, key=lambda c: (order[c.status], c.margin if c.margin is not None else np.inf))


def check_lipschitz(ctx: CheckContext) -> CheckResult:
    low, tol = ctx.low, ctx.tol
    nl = low.nonlinearity
    if nl is None:
        return _result("nonlinearity_lipschitz", status="skip",
                           margin=None, detail="the plant has no nonlinearity psi (LTI case)")
    verdicts = verify_lipschitz(nl, tol=tol)
    parts: list[str] = []
    status: Status = "pass"
    for v in verdicts:
        if v.status == "refuted":
            status = "fail"
            parts.append(f"phi[{v.component}]: declared L = {v.declared:g} is refuted: |phi'({v.counterexample:.6g})| "
                         f"exceeds it (phi' = {v.derivative})")
        elif v.status == "unproven":
            status = "fail"
            parts.append(f"phi[{v.component}]: L = {v.declared:g} could not be proven (interval bound "
                         f"{v.proven_bound:.4g}); declare a region = [[lo, hi]] or a larger constant")
        elif v.status == "proven_on_region":
            status = "warn" if status == "pass" else status
            parts.append(f"phi[{v.component}]: L = {v.declared:g} proven on z in [{v.region[0]:g}, "
                         f"{v.region[1]:g}] only "
                         f"(bound {v.proven_bound:.6g}): the certificate is local to that region")
        else:
            parts.append(f"phi[{v.component}]: L = {v.declared:g} proven on the whole line "
                         f"(sup |phi'| <= {v.proven_bound:.6g}, phi' = {v.derivative})")
    # Accepted when proven <= L (1 + lipschitz_rel): the outward rounding of interval
    # arithmetic would otherwise fail an exact constant such as sup|a cos| = a.
    margin = float(min(v.declared * (1 + tol.lipschitz_rel) - v.proven_bound for v in verdicts))
    return _result("nonlinearity_lipschitz", status=status, margin=margin, detail="; ".join(parts),
                   data=dict(verdicts=[v.__dict__ for v in verdicts]))


def check_signals(ctx: CheckContext) -> CheckResult:
    noise, dist = list(ctx.noise), list(ctx.dist)
    notes = [c.note for c in noise + dist if c.note]
    desc = []
    for name, chans in (("w", noise), ("d", dist)):
        for i, c in enumerate(chans):
            if c.sup:
                kind = f"{len(c.sinusoids)} sinusoid(s)" if c.sinusoids else c.source
                desc.append(f"sup|{name}_{i}| <= {c.sup:.4g} ({kind})")
    bad = [f"{name}_{i}" for name, chans in (("w", noise), ("d", dist)) for i, c in enumerate(chans)
           if not math.isfinite(c.sup)]
    if bad:
        return _result(
            "signal_bounds", status="fail",
            detail=(f"no finite bound on sup|s(t)| over t >= 0 for {', '.join(bad)}: the signal is unbounded, "
                    "undefined (NaN) somewhere, or its bound could not be proven; the method needs bounded noise "
                    "and disturbance. Declare a proven bounded signal (e.g. a sum of sinusoids) or a finite "
                    "sup-norm bound. " + "; ".join(notes + desc)),
            data=dict(noise_sup=[c.sup for c in noise], disturbance_sup=[c.sup for c in dist]))
    return _result(
        "signal_bounds", status="warn" if notes else "pass",
        detail="; ".join(notes + desc) or "no noise, no disturbance",
        data=dict(noise_sup=[c.sup for c in noise], disturbance_sup=[c.sup for c in dist]))


def channels(low: LoweredLoop) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """The sector/incremental terms (G_j, H_j, L_j) of the LMI problems."""
    return [(c["G"], c["H"], c["L"]) for c in low.nonlinear_channels()]


def iss_groups(low: LoweredLoop) -> list[tuple[str, np.ndarray]]:
    """The input groups of check 7 (d, w, each spiking link's decoded spike error at its
    destination), those that enter the loop, with their names: the gains' keys."""
    blk = low.linear_blocks()
    spikes = [(lk.role.error, -low.perturbation(lk.role.destination)) for lk in low.spiking]
    return [(name, B) for name, B in (("d", blk["B_d"]), ("w", blk["B_w"]), *spikes) if B.size and np.any(B)]


def check_iss(ctx: CheckContext) -> CheckResult:
    """Check 7: Sigma_cont ISS w.r.t. (d, w, y_hat_e), with explicit linear gains.  A
    verified LMI solution is the result's witness (P, tau, mu, the decay rate and the
    solve's exact diagonal scaling: ``spikecert verify``)."""
    low, tol = ctx.low, ctx.tol
    blk = low.linear_blocks()
    A = blk["A"]
    alpha = -spectral_abscissa(A)
    groups = iss_groups(low)
    if low.nonlinearity is None:
        if alpha <= tol.eig_real:
            return _result("iss_lmi", status="fail", margin=float(alpha),
                           detail=f"LTI: the closed-loop matrix is not Hurwitz (max Re eig = {-alpha:.4g})")
        # LTI: Hurwitz is the condition; the gains are the exact peak-to-peak (L1) gains
        # |x_p| <= ||P_g||_2 sup|v_g| from each input group.
        try:
            gains = {name: float(np.linalg.norm(peak_bound(A, B, blk["C_xp"], tol=tol), 2)) for name, B in groups}
        except NumericalError as exc:  # Hurwitz is the condition; only the gains are lost
            return _result("iss_lmi", status="pass", margin=float(alpha),
                detail=(f"LTI: closed loop Hurwitz, max Re eig = {-alpha:.4g}; the peak-to-peak ISS gains could "
                        f"not be computed soundly ({exc})"),
                data=dict(hurwitz_margin=alpha, gains=None, eigenvalues=np.linalg.eigvals(A)))
        return _result("iss_lmi", status="pass", margin=float(alpha),
            detail=(f"LTI: closed loop Hurwitz, max Re eig = {-alpha:.4g}; peak-to-peak ISS gains on |x_p|: "
                    + ", ".join(f"gamma_{k} = {v:.4g}" for k, v in gains.items())),
            data=dict(hurwitz_margin=alpha, gains=gains,
                      eigenvalues=np.linalg.eigvals(A)))
    if alpha <= tol.eig_real:
        return _result("iss_lmi", status="fail", margin=float(alpha),
                           detail=f"the linear part of the closed loop is not Hurwitz (max Re eig = {-alpha:.4g}); "
                                  "no quadratic ISS Lyapunov function exists")
    problem = LMIProblem(A, channels(low), [B for _, B in groups], blk["C_xp"], tol=tol)
    search = search_decay_rate(problem, 2 * alpha)
    if not search.verified:
        return _result("iss_lmi", status="fail", margin=None,
                           detail=("no verified ISS Lyapunov certificate over lambda in (0, "
                                   f"{2 * alpha:.4g}): {search.failure_message()}. Try a less aggressive design, "
                                   "smaller Lipschitz constants or a nonlinearity copy in the controller"),
                           data=dict(tried=len(search.tried)))
    best = search.best
    assert best is not None and best.mu is not None and best.tau is not None  # a verified solution has them
    mu, tau = best.mu, best.tau
    gains = {name: float(np.sqrt(best.output_gain * mu[k] / best.lam)) for k, (name, _) in enumerate(groups)}
    kind = f"{len(problem.Gs)} sector/incremental term(s)"
    detail = (f"{kind}; max Re eig of the linear part = {-alpha:.4g}; verified at lambda = {best.lam:.4g} "
              f"({best.message}); linear ISS gains on |x_p|: "
              + ", ".join(f"gamma_{k} = {v:.4g}" for k, v in gains.items())
              + f"; tau = {np.array2string(tau, precision=4)}; solves tried: {len(search.tried)}")
    res = _result("iss_lmi", status="pass", margin=float(best.lam), detail=detail,
                  data=dict(decay_rate=best.lam, gains=gains, tau=tau, max_eig=best.max_eig,
                            slack=best.slack, hurwitz_margin=alpha, solves=len(search.tried)))
    return replace(res, witness=dict(kind="iss_lmi", decay_rate=best.lam, P=best.P, tau=tau, mu=mu,
                                     scale=problem.scale, groups=[name for name, _ in groups]))


def _small_gain(low: LoweredLoop, tol: Tolerances, *, iss_ok: bool) -> CheckResult:
    """Check 8 (seed Prop. 3 / Lemma 2): 2 theta_x gamma_w < 1."""
    if not low.seed_structure:
        return _result("small_gain", status="skip", margin=None,
                       detail="does not apply (seed Prop. 3 is stated for a spiking sensor link alone, and this loop "
                              f"has {BEYOND_SEED}); ISS rests on iss_lmi")
    A_f, B_f, C_f = low.link_into("yhat").filter
    n_p, n_f = low.A_p.shape[0], A_f.shape[0]
    reasons = []
    if np.any(low.y0 != 0):
        reasons.append("y has an offset y_0 != 0")
    if n_f != low.C_p.shape[0]:
        reasons.append(f"n_f = {n_f} != n_y = {low.C_p.shape[0]}")
    elif C_f.shape != (n_f, n_f) or not np.allclose(C_f, np.eye(n_f), rtol=0, atol=tol.structure_atol):
        reasons.append("C_f != I")
    elif not np.allclose(B_f, -A_f, rtol=tol.structure_rtol, atol=tol.structure_atol):
        reasons.append("B_f != -A_f")
    if np.any(low.D_c != 0):
        reasons.append("the controller has a direct term D_c")
    if spectral_abscissa(A_f) >= -tol.eig_real:
        reasons.append("A_f is not Hurwitz (decoder_hurwitz fails)")
    if reasons:
        return _result("small_gain", status="skip", margin=None,
                           detail="does not apply (" + "; ".join(reasons) + "); ISS rests on iss_lmi")
    # Plant + controller fed y_hat = C_p x_p + v (filter removed).
    keep = np.r_[0:n_p, n_p + n_f:n_p + n_f + low.A_c.shape[0]]
    A = np.block([[low.A_p, low.B_p @ low.C_c], [low.B_c @ low.C_p, low.A_c]])
    B_v = np.vstack([low.B_p @ low.D_c, low.B_c])
    chans = [(g[keep], h[keep], L) for g, h, L in channels(low)]
    alpha = -spectral_abscissa(A)
    gamma = np.inf
    if alpha > tol.eig_real and not chans:
        # LTI: the exact peak-to-peak gain from v to |(x_p, x_c)| is an ISS gain.
        try:
            gamma = float(np.linalg.norm(peak_bound(A, B_v, np.eye(A.shape[0]), tol=tol), 2))
        except NumericalError:
            gamma = np.inf  # the test is then inconclusive, never a pass
    elif alpha > tol.eig_real:
        search = search_decay_rate(LMIProblem(A, chans, [B_v], np.eye(A.shape[0]), tol=tol), 2 * alpha)
        if search.verified and search.best is not None:
            gamma = float(np.sqrt(search.best.bound_sq(np.ones(1))))
    nl = low.nonlinearity
    lip = 0.0 if nl is None else float(np.linalg.norm(low.C_p @ nl.G, 2)
                                       * np.linalg.norm(nl.lipschitz[:, None] * nl.H, 2))
    drive = float(np.linalg.norm(low.C_p @ np.hstack([low.A_p, low.B_p @ low.C_c]), 2)) + lip
    theta = l1_spectral(A_f, np.eye(n_f), np.eye(n_f), tol=tol) * drive
    product = 2 * theta * gamma
    data = dict(gamma_w=gamma, theta_x=theta, product=product)
    if product < 1:
        return _result("small_gain", status="pass", margin=float(1 - product), data=data,
                           detail=f"gamma_w = {gamma:.4g} (measurement -> (x_p, x_c), filter removed), "
                                  f"theta_x = {theta:.4g}: 2 theta_x gamma_w = {product:.4g} < 1")
    status: Status = "warn" if iss_ok else "fail"
    tail = "ISS is established by iss_lmi instead" if iss_ok else "and iss_lmi failed too"
    gtxt = (f"{gamma:.4g}" if np.isfinite(gamma) else
            "inf (plant + controller without the filter is not Hurwitz)" if alpha <= tol.eig_real else
            "inf (no verified ISS certificate for plant + controller without the filter)")
    return _result("small_gain", status=status,
                       margin=float(1 - product) if np.isfinite(product) else None, data=data,
                       detail=f"inconclusive: gamma_w = {gtxt} (measurement -> (x_p, x_c), filter removed), "
                              f"theta_x = {theta:.4g}, 2 theta_x gamma_w = "
                              f"{product:.4g} >= 1; {tail}")


def check_region_invariance(ctx: CheckContext) -> CheckResult:
    """A Lipschitz constant proven on a region only: every bound must come with a proof
    that the trajectories it covers stay in the region (see _region_invariance)."""
    bounds = ctx.bounds or ()
    if not ctx.local_regions:
        return _result("region_invariance", status="skip", margin=None,
                           detail="no Lipschitz constant is local to a region (it holds on the whole line, or "
                                  "there is no nonlinearity)")
    if not ctx.can_bound:
        return _result("region_invariance", status="skip", margin=None,
                           detail="not computed: the loop is not certified (an assumption fails), so no bound "
                                  "relies on the region")
    parts, advice, ok, room = [], [], True, np.inf
    for b in bounds:
        inv = b.details.region_invariance or RegionInvariance(proven=False, detail=b.details.reason or "not proven")
        ok = ok and inv.proven
        if inv.level:
            assert inv.ultimate_level is not None and inv.initial_level_max is not None  # found with the level
            room = min(room, 1 - max(inv.ultimate_level, inv.initial_level_max) / inv.level)
        parts.append((b.label, inv.detail))
        if inv.advice:
            advice.append((b.label, inv.advice))
    return _result("region_invariance", status="pass" if ok else "fail",
                       margin=float(room) if np.isfinite(room) else None,
                       detail=cases_text(parts) + "".join(f". What to try for {', '.join(labels)}: {text}"
                                                         for labels, text in by_case(advice)),
                       data=dict(cases=[{} if b.details.region_invariance is None else
                                        {k: v for k, v in b.details.region_invariance.to_dict().items() if k != "P"}
                                        for b in bounds]))


def check_zeno(ctx: CheckContext) -> CheckResult:
    """Check 9: Zeno-freeness and dwell time."""
    bounds = ctx.bounds or ()
    if ctx.status("amplitude_threshold") == "fail" or ctx.status("decoder_hurwitz") == "fail":
        return _result("zeno_dwell_time", status="fail",
                       detail="alpha = Delta (or A_f Hurwitz) fails: Zeno-freeness is not implied")
    for lk in ctx.low.spiking:
        if lk.role.unprefixed:  # the sensor's: its checks are the two above
            continue
        r, s = lk.role.superscript, lk.role.symbol
        if ctx.status(f"{lk.name}.amplitude_threshold") == "fail" or ctx.status(f"{lk.name}.decoder_hurwitz") == "fail":
            return _result("zeno_dwell_time", status="fail",
                           detail=f"alpha{r} = Delta{r} (or A_{s} Hurwitz) fails on the {lk.name} link: Zeno-freeness "
                                  "is not implied")
    unproven = _zeno_unproven(ctx)
    if unproven is not None:  # a warning: the check it rests on has failed already, and says why
        return _result("zeno_dwell_time", status="warn",
                       detail=f"alpha = Delta holds, but Zeno-freeness is not established: {unproven}")
    binds = [r.id for r in ctx.results.values() if r.id.endswith(NEVER_BINDS) and r.status == "fail"]
    if binds:  # the dwell times are the ideal trajectory's (THEORY 9.1.2), which a binding window leaves
        return _result("zeno_dwell_time", status="warn",
                       detail=f"alpha = Delta holds (and a refractory neuron fires at most once per refractory "
                              f"period), but {binds[0]} fails: a window may bind, so the trajectory is not the ideal "
                              "one and its dwell times Delta / Y are not proven")
    spiking = [b for b in bounds if not b.continuous]
    rows = [b for b in spiking if b.min_interspike_time is not None]
    # alpha = Delta with A_f Hurwitz and Sigma_cont ISS (trajectories in the region of a
    # local Lipschitz constant) excludes Zeno behaviour whatever the numbers (THEORY 2, the
    # seed's theorem): a case without a dwell time is a missing figure (the bounds check
    # fails on it), never a Zeno verdict.
    missing = [f"{b.label}: dwell time not computed ({_why_no_dwell(b)})" for b in spiking
               if b.min_interspike_time is None]
    if not rows:
        return _result("zeno_dwell_time", status="warn",
                       detail="alpha = Delta holds: no Zeno behaviour; " + ("; ".join(missing) if missing else
                                                                          "no bound on y: dwell time not computed"))
    parts, worst = [], np.inf
    for b in rows:
        isi = np.array(b.min_interspike_time, dtype=float)
        if np.any(np.isnan(isi)) or np.any(isi <= 0):  # not computed soundly (routes gives None instead)
            missing.append(f"{b.label}: dwell time not computed (no positive minimum inter-spike time)")
            continue
        m = float(np.min(isi))
        worst = min(worst, m)
        t0 = b.dwell_time_from_t0
        t0_txt = f", from t = 0: {float(np.min(t0)):.3g} s" if t0 else ""
        if t0 and not math.isfinite(float(np.min(t0))):
            t0_txt = ", from t = 0: no neuron fires"
        if math.isfinite(m):
            parts.append(f"{b.label}: min inter-spike time once the transient has decayed {m:.4g} s "
                         f"(max rate {1 / m:.4g}/s per neuron){t0_txt}")
        else:  # every certified input at or below what its neuron transmits (0, or a leak's a Delta)
            parts.append(f"{b.label}: no neuron fires once the transient has decayed (each one's certified input "
                         f"stays at or below its silence threshold: 0, or a leaky neuron's a Delta){t0_txt}")
    return _result("zeno_dwell_time", status="warn" if missing else "pass",
                   margin=worst if math.isfinite(worst) else None,
                   detail="alpha = Delta: no Zeno behaviour; " + "; ".join(parts + missing))


def _zeno_unproven(ctx: CheckContext) -> str | None:
    """What the theorem behind "no Zeno behaviour" (THEORY 2 and 3.9) still lacks once
    alpha = Delta and the decoders are Hurwitz, in words; None when it is established.
    It needs Sigma_cont ISS (``iss_lmi``) and, for a Lipschitz constant proven on a
    region only, trajectories that stay in the region (``region_invariance``): without
    them a solution may escape in finite time (psi = z^2), and its spikes then
    accumulate (int |y| / Delta diverges)."""
    iss = ctx.status("iss_lmi")
    if iss != "pass":
        return (f"iss_lmi {'fails' if iss == 'fail' else 'did not pass'} (the theorem needs Sigma_cont ISS): a "
                "solution may escape in finite time, and its spikes then accumulate")
    if ctx.local_regions and ctx.status("region_invariance") != "pass":
        return ("the Lipschitz bound is proven on a region only and region_invariance does not pass: a solution "
                "that leaves the region may escape in finite time, and its spikes then accumulate")
    return None


def _why_no_dwell(b) -> str:
    """Why a case has no dwell time, in words: the overflow or the bound's reason."""
    if b.details.overflow:
        return "the bound on y overflows floating point at these thresholds: see the bounds check"
    return "no bound on y: see the bounds check"


def check_bounds(ctx: CheckContext) -> CheckResult:
    """Every requested case has finite sound bounds: ultimate bound, envelope and, for a
    threshold, a dwell time.  Its failure leaves the loop certified stable without a
    quantitative bound (verdict ``stable_no_bounds``) when the assumptions hold."""
    bounds = ctx.bounds or ()
    failed = [c for c in ctx.failed if not definition(c).quantitative]
    if failed:
        return _result("bounds", status="skip", margin=None,
                           detail="not computed: the loop is not certified (failed: " + ", ".join(failed) + ")")
    problems, worst = [], np.inf
    for b in bounds:
        name = "continuous baseline" if b.continuous else b.label
        missing = []
        if b.ultimate_bound_xp is None:
            missing.append("no ultimate bound")
        elif not math.isfinite(b.ultimate_bound_xp):
            missing.append(f"the ultimate bound is not finite ({b.ultimate_bound_xp})")
        if b.envelope is None:
            missing.append("no envelope")
        elif b.envelope.sigma <= 0:
            missing.append(f"the envelope does not decay: sigma = {b.envelope.sigma}")
        if not b.continuous:
            isi = np.asarray(b.min_interspike_time if b.min_interspike_time is not None else [], dtype=float)
            if isi.size == 0:
                missing.append("no dwell time")
            elif not np.all(isi > 0) or np.any(np.isnan(isi)):
                missing.append("no positive dwell time (a bound on y is not finite)")
            else:
                worst = min(worst, float(np.min(isi)))
        if missing:
            reason = b.details.reason
            problems.append((name, ", ".join(missing) + (f" ({reason})" if reason else "")))
    if problems:
        return _result("bounds", status="fail", margin=None,
            detail=("stable, but without a quantitative bound: " + cases_text(problems)
                    + ". What to try: smaller thresholds or noise (overflowing bounds), a Lipschitz region "
                      "that covers the motion, a less aggressive design (better conditioned LMI), rescaling the "
                      "states of the spec to comparable magnitudes"),
            data=dict(problems=[f"{name}: {text}" for name, text in problems],
                      by_case=[dict(cases=list(labels), problem=text) for labels, text in by_case(problems)]))
    return _result("bounds", status="pass", margin=None,
                       detail=f"finite ultimate bound, envelope and dwell time for every case ({len(bounds)})")


#: The id (after its link's prefix) of the check of THEORY 9.1.2.
NEVER_BINDS = "refractory_never_binds"


def check_refractory_never_binds(ctx: CheckContext, link: str, check_id: str) -> CheckResult:
    """THEORY 9.1.2: a postpone refractory window never binds when tau_r Y_il <= Delta_il for
    every neuron of ``link``, Y_il the certificate's all-time bound of the neuron's input
    (the same Y as the dwell time from t = 0: Delta_il / Y_il is ``dwell_time_from_t0``),
    for every threshold case; the trajectory is then the ideal one and every bound holds.

    The margin is min over neurons and cases of Delta_il / (tau_r Y_il) - 1 (>= 0 passes).
    A case without an all-time bound (no initial conditions, or no bounds at all) fails:
    nothing says the window does not bind.  Skip for tau_r = 0 (the ideal neuron)."""
    lk = next(lk for lk in ctx.low.spiking if lk.name == link)
    tau = np.asarray(getattr(lk.encoder, "refractory", np.zeros((lk.n, 2))), dtype=float)
    if not np.any(tau > 0):
        return _result(check_id, status="skip", detail=f"the {link} link has no refractory period (tau_r = 0)")
    tau_txt = f"tau_r = {float(tau.max()):.4g} s"
    spiking = [b for b in (ctx.bounds or ()) if not b.continuous]
    missing = [b.label for b in spiking if b.dwell_time_from_t0 is None]
    if not spiking or missing:
        why = ("no bounds were computed (a check they rest on failed)" if not spiking else
               f"no all-time bound of the encoder input for {', '.join(missing)} (it needs the spec's initial "
               "conditions, [simulation] initial_conditions, and an envelope)")
        return _result(check_id, status="fail", detail=f"{tau_txt}: the window may bind: {why}; the route for a "
                       "binding postpone window (THEORY 9.1.3) is not implemented yet")
    names = ("^+", "^-")
    worst_ratio, worst_at, largest = math.inf, "", math.inf
    cases = []
    ok = True
    for b in spiking:
        dwell = np.asarray(b.dwell_time_from_t0, dtype=float)[lk.channels]  # Delta_il / Y_il per neuron
        active = tau > 0
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(active, dwell / np.where(active, tau, 1.0), np.inf)
        i, l = np.unravel_index(int(np.argmin(ratio)), ratio.shape)
        ok = ok and bool(np.all(dwell[active] >= tau[active]))  # compared, not divided: no rounding to 1
        largest = min(largest, float(np.min(dwell[active])))
        cases.append(dict(case=b.label, ratio=[[_finite(v) for v in row] for row in ratio.tolist()],
                          largest_tau_r=_finite(float(np.min(dwell[active])))))
        if ratio[i, l] < worst_ratio:
            worst_ratio, worst_at = float(ratio[i, l]), f"{b.label}, neuron ({i + 1},{l + 1}) (s_{i + 1}{names[l]})"
    detail = (f"{tau_txt}: worst Delta / (tau_r Y) = {worst_ratio:.4g} at {worst_at}; the largest tau_r that passes "
              f"is {largest:.4g} s")
    detail += ("; the window never binds: the trajectory is the ideal one (every bound holds unchanged)" if ok else
               "; the window may bind, and the route for a binding postpone window (THEORY 9.1.3) is not implemented "
               "yet")
    return _result(check_id, status="pass" if ok else "fail", margin=worst_ratio - 1.0 if math.isfinite(worst_ratio)
                   else None, detail=detail, data=dict(tau_r=tau.tolist(), largest_tau_r=_finite(largest), cases=cases))


def check_leak_silence(ctx: CheckContext, link: str, check_id: str) -> CheckResult:
    """THEORY 9.2, silence zone: a leaky neuron (i,l) never fires while its input stays at or
    below a_il Delta_il, so the certificate prints those thresholds, and a channel whose two
    neurons' certified steady input bounds Y_il (the Y behind ``min_interspike_time``: the
    leak's dwell time (1/a) ln(Y / (Y - a Delta)) is inf exactly when Y <= a Delta) are both
    at or below them is proven silent once the transient has decayed: it sends no spike,
    its decoder reads nothing, and the feedback through it is cut (the bounds hold, the
    link carries nothing): fail.  Pass otherwise (no channel is proven silent; a neuron may
    still be silent on a trajectory).  The margin is min over channels and cases of
    max_l Y_il / (a_il Delta_il) - 1.  Skip without a leak, or without steady bounds."""
    lk = next(lk for lk in ctx.low.spiking if lk.name == link)
    a = np.asarray(getattr(lk.encoder, "leak", np.zeros((lk.n, 2))), dtype=float)
    if not np.any(a > 0):
        return _result(check_id, status="skip", detail=f"the {link} link has no leak (a = 0)")

    def words(silence: np.ndarray) -> str:
        return "; ".join(f"s_{i + 1}^{'+-'[l]} {silence[i, l]:.4g}" for i in range(lk.n) for l in range(2))

    spiking = [b for b in (ctx.bounds or ()) if not b.continuous and b.min_interspike_time is not None]
    encoders = {c.key: enc for c in ctx.study.cases if not c.continuous
                for enc in (c.loop.link(link).encoder,) if enc is not None}
    spiking = [b for b in spiking if b.key in encoders]
    if not spiking:
        assert lk.encoder is not None  # a spiking link
        with np.errstate(over="ignore"):
            first = words(a * lk.encoder.thresholds)
        return _result(check_id, status="skip", detail=f"silence thresholds a Delta: {first}; no steady bound of "
                       "the encoder input was computed to judge them with")
    worst, worst_at, cases, silent_at, texts = math.inf, "", [], "", []
    for b in spiking:
        enc = encoders[b.key]  # this case's thresholds
        with np.errstate(over="ignore"):
            silence = a * np.asarray(enc.thresholds, dtype=float)
        isi = np.asarray(b.min_interspike_time, dtype=float)[lk.channels]
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            Y = np.where(a > 0, enc.input_bound(isi), np.inf)  # inverts the leak's dwell time
            ratio = np.where(np.isinf(isi), 0.0, np.where(a > 0, Y / np.where(a > 0, silence, 1.0), np.inf))
        best = ratio.max(axis=1)  # a channel transmits if one of its neurons may fire
        i = int(np.argmin(best))
        texts.append(f"{b.label}: {words(silence)}")
        cases.append(dict(case=b.label, silence=silence.tolist(), input_bound=[[_finite(v) for v in row]
                                                                               for row in Y.tolist()],
                          silent=np.isinf(isi).tolist()))
        if best[i] < worst:
            worst, worst_at = float(best[i]), f"{b.label}, channel {i + 1}"
        dead = np.nonzero(np.all(np.isinf(isi), axis=1))[0]  # the verdict: inf dwell times, not a rounded ratio
        if dead.size and not silent_at:
            silent_at = f"{b.label}, channel {int(dead[0]) + 1}"
    ok = not silent_at
    if not ok:
        worst_at = silent_at
    detail = (f"inputs at or below a Delta are never transmitted ({'; '.join(texts)}); worst max_l Y / (a Delta) = "
              f"{worst:.4g} at {worst_at}")
    detail += ("" if ok else ": both neurons' certified steady inputs are at or below their silence thresholds, so "
               "the channel sends no spike once the transient has decayed (the feedback through it is cut)")
    return _result(check_id, status="pass" if ok else "fail", margin=worst - 1.0 if math.isfinite(worst) else None,
                   detail=detail, data=dict(leak=a.tolist(), cases=cases))


#: The id (after its link's prefix) of the check of THEORY 9.1.4.
CLAMP_CLOSES = "refractory_clamp_closes"


def check_refractory_clamp_closes(ctx: CheckContext, link: str, check_id: str) -> CheckResult:
    """THEORY 9.1.4: the clamp's lost charge is bounded when the all-time fixed point of
    Lemma 9.0.2 closes strictly from the spec's initial set, for every threshold case
    (the E-box route's :class:`~spikecert.certify.records.LostCharge`); the bounds hold
    only then.  The margin is, at the worst case, the certified initial radius (the
    largest |X0| whose fixed point closes, bisected) over the spec's, minus 1 (the fixed
    point's own min (Y - Phi(Y)) / Y > 0 without a radius); the detail gives per case
    the rounds, the all-time and limsup bounds of the encoded rows and the certified
    initial radius against the spec's, and the lost
    fraction |s_0| tau_r / (Delta + |s_0| tau_r) of each channel with an offset.  A case
    without a fixed point (no bounds, no initial conditions, a loop that is not LTI)
    fails with the reason."""
    lk = next(lk for lk in ctx.low.spiking if lk.name == link)
    tau = np.asarray(getattr(lk.encoder, "refractory", np.zeros((lk.n, 2))), dtype=float)
    tau_txt = f"tau_r = {float(tau.max(initial=0.0)):.4g} s"
    spiking = [b for b in (ctx.bounds or ()) if not b.continuous]
    if not spiking:
        return _result(check_id, status="fail", detail=f"{tau_txt}: the lost charge was not bounded: no bounds were "
                       "computed (a check they rest on failed)")
    cases: list[dict[str, Any]] = []
    margins: list[float] = []
    failed: list[str] = []
    for b in spiking:
        ebox = b.details.ebox
        lost = None if ebox is None else ebox.lost_charge
        if lost is None or not lost.closed:
            why = "the E-box route did not run" if lost is None else lost.status
            failed.append(f"{b.label}: {why}" + ("" if lost is None or not lost.rounds else
                                                 f" after {lost.rounds} rounds"))
            cases.append(dict(case=b.label, status="not run" if lost is None else lost.status))
            continue
        assert lost.margin is not None and lost.y_all is not None and lost.y_limsup is not None
        r0, radius = lost.initial_radius, lost.certified_radius
        margins.append(radius / r0 - 1.0 if radius is not None and r0 else lost.margin)
        cases.append(dict(case=b.label, status=lost.status, rounds=lost.rounds, margin=lost.margin,
                          y_all=lost.y_all.tolist(), y_limsup=lost.y_limsup.tolist(),
                          initial_radius=lost.initial_radius, certified_radius=lost.certified_radius))
    offsets = np.asarray(lk.offset, dtype=float)
    fractions = []
    for i, s0 in enumerate(offsets):  # THEORY 9.1.4: the gain lost on a channel that fires steadily at its offset
        if s0 != 0.0:
            l = 0 if s0 > 0 else 1
            d, t = float(lk.encoder.thresholds[i, l]), float(tau[i, l])  # type: ignore[union-attr]
            fractions.append((i + 1, abs(s0) * t / (d + abs(s0) * t)))
    frac_txt = "" if not fractions else "; lost fraction at the offset " + ", ".join(
        f"s_{i}: {f:.3g}" for i, f in fractions)
    data = dict(tau_r=tau.tolist(), cases=cases, lost_fraction={str(i): f for i, f in fractions})
    if failed:
        return _result(check_id, status="fail", detail=f"{tau_txt}: the lost charge has no bound (THEORY 9.1.4: its "
                       f"fixed point must close, and no bound holds without it): {'; '.join(failed)}{frac_txt}",
                       data=data)
    worst = cases[int(np.argmin(margins))]
    certified = "not computed" if worst["certified_radius"] is None else f"{worst['certified_radius']:.4g}"
    detail = (f"{tau_txt}: the lost-charge fixed point closes for every case ({len(cases)}; at worst "
              f"{worst['case']}: {worst['rounds']} rounds, all-time |s| <= {max(worst['y_all']):.4g}, limsup "
              f"{max(worst['y_limsup']):.4g}, certified initial radius {certified} against the spec's "
              f"{worst['initial_radius']:.4g}){frac_txt}")
    return _result(check_id, status="pass", margin=min(margins), detail=detail, data=data)


def _finite(value: float) -> float | None:
    """A number for the JSON, None for inf (a neuron whose input bound is 0 never fires)."""
    return value if math.isfinite(value) else None
