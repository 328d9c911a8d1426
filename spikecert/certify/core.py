"""``certify``: every condition of THEORY section 3 and the bounds per threshold."""

from __future__ import annotations

import importlib.metadata
import math
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_continuous_lyapunov

from .. import __version__
from ..errors import NumericalError
from ..linalg import spectral_abscissa
from ..model import ClosedLoop, LoweredLoop, Study
from ..tolerances import DEFAULT_TOLERANCES, Tolerances
from .bounds import box_response, seed_constants, spike_error_bound
from .checks import (
    check_amplitude_threshold,
    check_decoder_hurwitz,
    check_decoder_input_rank,
    check_decoder_zeros,
    check_equilibrium,
    check_pbh,
)
from .kernels import exp_bound, l1_parts, l1_spectral, peak_bound, semigroup_bounds
from .lmi import SOLVER_DESCRIPTION, LMIProblem, LMISearch, search_decay_rate
from .nonlinear import verify_lipschitz
from .result import BoundEntry, Certificate, CheckResult
from .signals import ChannelSignal, analyse_signal, response_bounds

__all__ = ["certify", "CHECK_IDS", "QUANTITATIVE_CHECKS"]

CHECK_IDS = (
    "equilibrium", "decoder_hurwitz", "amplitude_threshold", "decoder_input_rank", "decoder_zeros",
    "plant_stabilizable", "plant_detectable", "augmented_stabilizable", "augmented_detectable",
    "nonlinearity_lipschitz", "signal_bounds", "iss_lmi", "small_gain", "region_invariance", "zeno_dwell_time",
    "bounds",
)
# Checks about the quantitative bounds: a failure there leaves the loop certified
# (stable, practically ISS) but without a quantitative bound (verdict
# ``stable_no_bounds``); every other failing check means not certified.
QUANTITATIVE_CHECKS = frozenset({"bounds"})
INVARIANCE_REL = 1e-9  # relative margin by which level sets must lie strictly inside a region


@dataclass
class _Analysis:
    """What the per-threshold bounds need from the Delta-independent part."""

    low: LoweredLoop
    noise: list[ChannelSignal]
    dist: list[ChannelSignal]
    lmi_problem: LMIProblem | None = None  # nonlinear route
    v_search: LMISearch | None = None  # its decay-rate search when v is the only input
    peak: dict | None = None  # Delta-independent kernels of the peak-to-peak route
    filtered_noise: tuple | None = None  # (limsup, sup) of C_f x_fw per component
    t_ref: float = 0.0  # where the envelope should be tight (start of the metric window)
    r0: float | None = None  # largest initial deviation |X0| of the spec's initial conditions
    x0s: np.ndarray | None = None  # the spec's initial deviations X0 (rows), figure run included
    lti: bool = False
    # phi_j whose Lipschitz constant is proven on a region only: j -> (lo, hi).  Every
    # bound then holds only for trajectories that stay in it (THEORY 4; region_invariance).
    local_regions: dict | None = None


def certify(
    study: Study | ClosedLoop,
    *,
    deltas: list[float] | None = None,
    tol: Tolerances = DEFAULT_TOLERANCES,
    progress: Callable[[str], None] | None = None,
) -> Certificate:
    """Certify a closed loop for each threshold of ``study``.

    Parameters
    ----------
    study
        A loaded spec, or a single :class:`ClosedLoop` (its encoder's thresholds).
    deltas
        Restrict/override the thresholds (all neurons equal) to analyse.
    tol
        Named tolerances (printed in the certificate).
    progress
        Called with a short description before each long step.

    Returns
    -------
    Certificate
        ``certified`` is true only when no check fails.

    Notes
    -----
    Checks follow THEORY section 3 (ids in :data:`CHECK_IDS`); bounds follow
    sections 2 and 4.  Loops without a plant nonlinearity are bounded exactly by the
    integrated-error (E-box) route of section 4; others by the ISS Lyapunov LMI.
    """
    t0 = time.perf_counter()
    say = progress or (lambda _msg: None)
    if isinstance(study, ClosedLoop):
        loop = study
        th = loop.encoder.thresholds
        label = float(th.flat[0]) if np.all(th == th.flat[0]) else tuple(map(tuple, th.tolist()))
        study = Study(name=loop.name, deltas=(label,),
                      loops=(loop,), simulation=None)
    loops = list(study.loops)
    labels = list(study.deltas)
    if deltas is not None:
        loops = [loops[0].with_threshold(d) for d in deltas]
        labels = [float(d) for d in deltas]
    low = loops[0].lower()
    say("structural checks")
    checks: list[CheckResult] = [
        check_equilibrium(low, tol),
        check_decoder_hurwitz(low, tol),
        _worst([check_amplitude_threshold(lp.lower(), tol) for lp in loops]),
        check_decoder_input_rank(low, tol),
        check_decoder_zeros(low, tol),
    ]
    A_cont, B_cont, C_cont = low.augmented_pair()
    checks += [
        check_pbh("plant_stabilizable", "(A_p, B_p) stabilizable", low.A_p, low.B_p, dual=False, tol=tol,
                  condition="THEORY 3.5: rank [A_p - lambda I, B_p] = n_p for every eigenvalue with Re >= 0"),
        check_pbh("plant_detectable", "(A_p, C_p) detectable", low.A_p, low.C_p, dual=True, tol=tol,
                  condition="THEORY 3.5: rank [A_p - lambda I; C_p] = n_p for every eigenvalue with Re >= 0"),
        check_pbh("augmented_stabilizable", "(A_cont, B_cont) stabilizable", A_cont, B_cont, dual=False, tol=tol,
                  condition="THEORY 3.6: the augmented pair (A_cont, B_cont) is stabilizable (PBH)"),
        check_pbh("augmented_detectable", "(A_cont, C_cont) detectable", A_cont, C_cont, dual=True, tol=tol,
                  condition="THEORY 3.6: the augmented pair (A_cont, C_cont) is detectable (PBH)"),
    ]
    say("nonlinearity and signals")
    lipschitz = _check_lipschitz(low, tol)
    checks.append(lipschitz)
    noise = analyse_signal(low.loop.noise, "noise")
    dist = analyse_signal(low.loop.disturbance, "disturbance")
    checks.append(_check_signals(noise, dist))
    say("ISS Lyapunov LMI")
    sim = study.simulation
    x0s = _initial_deviations(low, sim) if sim is not None else None
    # One norm per vector, exactly as the simulator computes |X0| (a row-wise norm can differ by an ulp).
    r0 = float(max(np.linalg.norm(x) for x in x0s)) if x0s is not None else None
    local = {v["component"]: v["region"] for v in lipschitz.data.get("verdicts", [])
             if v["status"] == "proven_on_region"}
    ana = _Analysis(low=low, noise=noise, dist=dist, lti=low.nonlinearity is None,
                    t_ref=sim.window[0] if sim is not None else 0.0, r0=r0, x0s=x0s,
                    local_regions=local or None)
    iss = _check_iss(ana, tol)
    checks.append(iss)
    say("small-gain test")
    try:
        checks.append(_check_small_gain(low, tol, iss_ok=iss.status == "pass"))
    except NumericalError as exc:
        checks.append(CheckResult(id="small_gain", title="Small-gain test",
                                  status="warn" if iss.status == "pass" else "fail", margin=None,
                                  condition="THEORY 3.8: small-gain 2 theta_x gamma_w < 1",
                                  detail=f"inconclusive: a gain could not be computed soundly ({exc})"))
    bounds: list[BoundEntry] = []
    # Bounds mean something only when every assumption holds (e.g. a target that is
    # not an equilibrium makes any bound about it meaningless).
    can_bound = all(c.status != "fail" for c in checks if c.id != "small_gain") and iss.status == "pass"
    for k, (lp, label) in enumerate([(None, None)] + list(zip(loops, labels))):
        say(f"bounds for Delta = {label if label is not None else 'continuous'}")
        if can_bound:
            try:
                with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # non-finite results are caught
                    bounds.append(_bounds(ana, lp, label, r0, tol))
            except NumericalError as exc:  # no sound number: no bound, with the reason and what to try
                bounds.append(BoundEntry(delta=label, ultimate_bound_xp=None, envelope=None,
                                         min_interspike_time=None, max_spike_rate=None, method="none",
                                         details=dict(reason=f"the bound could not be computed soundly: {exc}")))
        else:
            bounds.append(BoundEntry(delta=label, ultimate_bound_xp=None, envelope=None, min_interspike_time=None,
                                     max_spike_rate=None, method="none",
                                     details=dict(reason="not computed: failed check(s) "
                                                  + ", ".join(c.id for c in checks if c.status == "fail"))))
    checks.append(_check_region_invariance(ana, bounds, can_bound))
    checks.append(_check_zeno(checks, bounds))
    checks.append(_check_bounds(bounds, checks))
    certified = all(c.status != "fail" for c in checks if c.id not in QUANTITATIVE_CHECKS)
    bounds_certified = certified and all(c.status != "fail" for c in checks if c.id in QUANTITATIVE_CHECKS)
    return Certificate(
        name=study.name, certified=certified, bounds_certified=bounds_certified, checks=tuple(checks),
        bounds=tuple(bounds), tolerances=tol.as_dict(),
        solver=dict(sdp=SOLVER_DESCRIPTION, lmi_margin=tol.lmi_margin,
                    decay_rate_search="log grid (8) + golden section (5)"),
        versions=_versions(), spec_sha256=study.sha256, spec_path=study.source,
        wall_time_s=time.perf_counter() - t0,
        info=dict(dims=low.dims, route="LTI (E-box)" if ana.lti else "ISS LMI (S-procedure)",
                  initial_deviation_max=r0, x_f_eq=low.x_f_eq, x_c_eq=low.x_c_eq, u_eq=low.u_eq,
                  controller_design=getattr(low.loop.controller, "design", {})),
    )


# --------------------------------------------------------------------------- helpers


def _versions() -> dict:
    out = {"spikecert": __version__, "python": platform.python_version()}
    for pkg in ("numpy", "scipy", "cvxpy", "clarabel", "control"):
        try:
            out[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            out[pkg] = None
    return out


def _worst(results: list[CheckResult]) -> CheckResult:
    order = {"fail": 0, "warn": 1, "pass": 2, "skip": 3}
    return min(results, key=lambda c: (order[c.status], c.margin if c.margin is not None else np.inf))


def _initial_deviations(low: LoweredLoop, sim) -> np.ndarray:
    """The deviation X0 from the target of every initial condition of the spec (rows)."""
    x0s = list(sim.initial_conditions)
    if sim.figure_initial_condition is not None:
        x0s.append(sim.figure_initial_condition)
    return np.array([low.deviation(x0, sim.x_f0, sim.x_c0) for x0 in x0s])


def _check_lipschitz(low: LoweredLoop, tol: Tolerances) -> CheckResult:
    cond = ("THEORY 4: the declared Lipschitz constant L_j of phi_j holds (sup |phi_j'| <= L_j proven by "
            "interval arithmetic on the symbolic derivative; samples can only refute)")
    nl = low.nonlinearity
    if nl is None:
        return CheckResult(id="nonlinearity_lipschitz", title="Declared nonlinearity bound holds", status="skip",
                           margin=None, detail="the plant has no nonlinearity psi (LTI case)", condition=cond)
    verdicts = verify_lipschitz(nl, tol=tol)
    parts, status = [], "pass"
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
    return CheckResult(id="nonlinearity_lipschitz", title="Declared nonlinearity bound holds", status=status,
                       margin=margin, detail="; ".join(parts), condition=cond,
                       data=dict(verdicts=[v.__dict__ for v in verdicts]))


def _check_signals(noise: list[ChannelSignal], dist: list[ChannelSignal]) -> CheckResult:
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
        return CheckResult(
            id="signal_bounds", title="Noise and disturbance bounds", status="fail", margin=None,
            detail=(f"no finite bound on sup|s(t)| over t >= 0 for {', '.join(bad)}: the signal is unbounded, "
                    "undefined (NaN) somewhere, or its bound could not be proven; the method needs bounded noise "
                    "and disturbance. Declare a proven bounded signal (e.g. a sum of sinusoids) or a finite "
                    "sup-norm bound. " + "; ".join(notes + desc)),
            condition="THEORY 4: sup-norm bounds of known signals are proven by interval arithmetic; declared "
                      "bounds are used only where proven",
            data=dict(noise_sup=[c.sup for c in noise], disturbance_sup=[c.sup for c in dist]))
    return CheckResult(
        id="signal_bounds", title="Noise and disturbance bounds", status="warn" if notes else "pass",
        margin=None, detail="; ".join(notes + desc) or "no noise, no disturbance",
        condition="THEORY 4: sup-norm bounds of known signals are proven by interval arithmetic; declared "
                  "bounds are used only where proven",
        data=dict(noise_sup=[c.sup for c in noise], disturbance_sup=[c.sup for c in dist]))


def _channels(low: LoweredLoop):
    return [(c["G"], c["H"], c["L"]) for c in low.nonlinear_channels()]


def _check_iss(ana: _Analysis, tol: Tolerances) -> CheckResult:
    """Check 7: Sigma_cont ISS w.r.t. (d, w, y_hat_e), with explicit linear gains."""
    low = ana.low
    blk = low.linear_blocks()
    A = blk["A"]
    alpha = -spectral_abscissa(A)
    cond = ("THEORY 3.7 / 4: Sigma_cont = (x_p, x_fn, x_c) is ISS w.r.t. (d, w, y_hat_e): V = x'Px with "
            "V' <= -lambda V + sum mu_g |v_g|^2 (S-procedure LMI, cvxpy + Clarabel, re-verified); "
            "LTI case: the closed-loop matrix is Hurwitz, gains computed")
    groups = [(name, B) for name, B in (("d", blk["B_d"]), ("w", blk["B_w"]), ("y_hat_e", -blk["B_v"]))
              if B.size and np.any(B)]
    if ana.lti:
        if alpha <= tol.eig_real:
            return CheckResult(id="iss_lmi", title="Sigma_cont is ISS", status="fail", margin=float(alpha),
                               condition=cond, detail=f"LTI: the closed-loop matrix is not Hurwitz "
                                                      f"(max Re eig = {-alpha:.4g})")
        # LTI: Hurwitz is the condition; the gains are the exact peak-to-peak (L1) gains
        # |x_p| <= ||P_g||_2 sup|v_g| from each input group.
        try:
            gains = {name: float(np.linalg.norm(peak_bound(A, B, blk["C_xp"], tol=tol), 2)) for name, B in groups}
        except NumericalError as exc:  # Hurwitz is the condition; only the gains are lost
            return CheckResult(
                id="iss_lmi", title="Sigma_cont is ISS", status="pass", margin=float(alpha), condition=cond,
                detail=(f"LTI: closed loop Hurwitz, max Re eig = {-alpha:.4g}; the peak-to-peak ISS gains could "
                        f"not be computed soundly ({exc})"),
                data=dict(hurwitz_margin=alpha, gains=None, eigenvalues=np.linalg.eigvals(A)))
        return CheckResult(
            id="iss_lmi", title="Sigma_cont is ISS", status="pass", margin=float(alpha), condition=cond,
            detail=(f"LTI: closed loop Hurwitz, max Re eig = {-alpha:.4g}; peak-to-peak ISS gains on |x_p|: "
                    + ", ".join(f"gamma_{k} = {v:.4g}" for k, v in gains.items())),
            data=dict(hurwitz_margin=alpha, gains=gains,
                      eigenvalues=np.linalg.eigvals(A)))
    if alpha <= tol.eig_real:
        return CheckResult(id="iss_lmi", title="Sigma_cont is ISS", status="fail", margin=float(alpha), condition=cond,
                           detail=f"the linear part of the closed loop is not Hurwitz (max Re eig = {-alpha:.4g}); "
                                  "no quadratic ISS Lyapunov function exists")
    problem = LMIProblem(A, _channels(low), [B for _, B in groups], blk["C_xp"], tol=tol)
    search = search_decay_rate(problem, 2 * alpha)
    if not search.verified:
        return CheckResult(id="iss_lmi", title="Sigma_cont is ISS", status="fail", margin=None, condition=cond,
                           detail=("no verified ISS Lyapunov certificate over lambda in (0, "
                                   f"{2 * alpha:.4g}): {search.failure_message()}. Try a less aggressive design, "
                                   "smaller Lipschitz constants or a nonlinearity copy in the controller"),
                           data=dict(tried=len(search.tried)))
    best = search.best
    gains = {name: float(np.sqrt(best.output_gain * best.mu[k] / best.lam)) for k, (name, _) in enumerate(groups)}
    ana.lmi_problem = LMIProblem(A, _channels(low), _bound_inputs(low), blk["C_xp"], tol=tol)
    kind = f"{len(problem.Gs)} sector/incremental term(s)"
    detail = (f"{kind}; max Re eig of the linear part = {-alpha:.4g}; verified at lambda = {best.lam:.4g} "
              f"({best.message}); linear ISS gains on |x_p|: "
              + ", ".join(f"gamma_{k} = {v:.4g}" for k, v in gains.items())
              + f"; tau = {np.array2string(best.tau, precision=4)}; solves tried: {len(search.tried)}")
    return CheckResult(id="iss_lmi", title="Sigma_cont is ISS", status="pass", margin=float(best.lam), detail=detail,
                       condition=cond,
                       data=dict(decay_rate=best.lam, gains=gains, tau=best.tau, max_eig=best.max_eig,
                                 slack=best.slack, hurwitz_margin=alpha, solves=len(search.tried)))


def _bound_inputs(low: LoweredLoop) -> list[np.ndarray]:
    """Input groups of the prefiltered realization: v = C_f x_fw - y_hat_e (filtered
    noise minus spike error, both at the controller's y_hat input) and d.

    One group for v is as tight as separate groups for its two parts: inputs that
    enter through the same matrix combine as 1/mu = 1/mu_1 + 1/mu_2, and
    min mu_1 S_1^2 + mu_2 S_2^2 over that constraint is mu (S_1 + S_2)^2.
    """
    blk = low.linear_blocks()
    out = [blk["B_v"]]
    if blk["B_d"].size and np.any(blk["B_d"]):
        out.append(blk["B_d"])
    return out


def _bounds(ana: _Analysis, loop: ClosedLoop | None, label, r0: float | None, tol: Tolerances) -> BoundEntry:
    """Bounds for one threshold (``loop`` None: the continuous baseline).

    Two sound routes; the smaller ultimate bound is reported, both are kept:
    the peak-to-peak (E-box) route of THEORY section 4 (exact for LTI loops; with a
    nonlinearity, its sector terms are bounded inputs closed by a small-gain
    fixed point), and, for nonlinear loops, the ISS LMI, which also gives the
    exponential envelope.
    """
    low = ana.low
    seed = {} if loop is None else seed_constants(low, loop.encoder, tol=tol)
    peak = _peak_bounds(ana, loop, tol)
    if ana.lti:
        c, sigma = _lti_envelope(peak["A"], peak["C"], ana.t_ref)
        entry = dict(ult=peak["ult"], envelope=dict(c=c, sigma=sigma, b=peak["all"]),
                     per_component=peak["ult_vec"], tight=peak["tight"],
                     details=dict(peak_route=peak["summary"]), method="LTI integrated-error (E-box) bound")
    else:
        entry = _lmi_bounds(ana, loop, tol)
        if entry is not None and "region_failure" in entry:
            inv = entry["region_failure"]
            return BoundEntry(delta=label, ultimate_bound_xp=None, envelope=None, min_interspike_time=None,
                              max_spike_rate=None, method="none", seed=seed, tight=peak["tight"],
                              details=dict(reason=inv["detail"], region_invariance=inv))
        if entry is None and ana.local_regions:
            why = ana.v_search.failure_message() if ana.v_search else "the bound LMI could not be solved"
            inv = dict(proven=False, detail="the Lipschitz bound holds on a region only, and without a verified "
                                            f"bound LMI ({why}) nothing proves that trajectories stay in it")
            return BoundEntry(delta=label, ultimate_bound_xp=None, envelope=None, min_interspike_time=None,
                              max_spike_rate=None, method="none", seed=seed, tight=peak["tight"],
                              details=dict(reason=inv["detail"], region_invariance=inv))
        if entry is None:
            why = ana.v_search.failure_message() if ana.v_search else "the bound LMI could not be solved"
            reason = (f"no envelope: the ISS bound LMI has no verified solution ({why})")
            if peak["ult"] is None:
                return BoundEntry(delta=label, ultimate_bound_xp=None, envelope=None, min_interspike_time=None,
                                  max_spike_rate=None, method="none", seed=seed, tight=peak["tight"],
                                  details=dict(reason=reason + f"; no ultimate bound: {peak['summary']}",
                                               peak_route=peak["summary"]))
            # Keep the sound E-box ultimate bound (it needs ISS, which iss_lmi proved).
            entry = dict(ult=peak["ult"], envelope=None, per_component=peak["ult_vec"], tight=peak["tight"],
                         details=dict(peak_route=peak["summary"], reason=reason),
                         method="ultimate bound: peak-to-peak E-box route with small-gain closure; no envelope")
        else:
            entry["tight"].update(peak["tight"])
            entry["details"]["peak_route"] = peak["summary"]
            entry["details"]["lmi_ultimate_bound"] = entry["ult"]
            if peak["ult"] is not None and peak["ult"] < entry["ult"]:
                entry["ult"] = peak["ult"]
                entry["per_component"] = peak["ult_vec"]
                entry["method"] = ("ultimate bound: peak-to-peak E-box route with small-gain closure; "
                                   "envelope: ISS LMI")
    if loop is not None and "y_hat_e_bound" not in entry["tight"]:
        spike = spike_error_bound(low, loop.encoder, tol=tol)
        entry["tight"].update(y_hat_e_bound=spike, y_hat_e_norm=float(np.linalg.norm(spike)))
    isi, rate, isi_all = _dwell(low, loop, ana, entry, r0)
    entry["details"]["min_interspike_time_from_t0"] = isi_all
    _drop_non_finite(entry)
    return BoundEntry(delta=label, ultimate_bound_xp=entry["ult"], envelope=entry["envelope"],
                      min_interspike_time=isi, max_spike_rate=rate, seed=seed,
                      tight=entry["tight"], method=entry["method"], details=entry["details"])


def _drop_non_finite(entry: dict) -> None:
    """A bound that overflowed is no bound: the ultimate bound or envelope becomes None,
    with the reason (the ``bounds`` check then fails and names it; nothing downstream is
    handed an infinite envelope)."""
    why = []
    ult = entry.get("ult")
    if ult is not None and not math.isfinite(ult):
        why.append(f"the ultimate bound is not finite ({ult})")
        entry["ult"] = None
    env = entry.get("envelope")
    if env is not None and not all(math.isfinite(float(env[k])) for k in ("c", "sigma", "b")):
        why.append("the envelope is not finite (c = {c:.4g}, sigma = {sigma:.4g}, b = {b:.4g})".format(**env))
        entry["envelope"] = None
    if why:
        old = entry["details"].get("reason")
        entry["details"]["reason"] = "; ".join(why + ([old] if old else [])) + (
            ": the thresholds or signals are too large for a finite bound in floating point")


def _lmi_bounds(ana: _Analysis, loop: ClosedLoop | None, tol: Tolerances) -> dict | None:
    """ISS-LMI bounds of the prefiltered realization (v = C_f x_fw - y_hat_e, d)."""
    low = ana.low
    n_yhat = low.C_f.shape[0]
    spike = np.zeros(n_yhat) if loop is None else spike_error_bound(low, loop.encoder, tol=tol)
    d_sup = np.array([c.sup for c in ana.dist])
    if ana.filtered_noise is None:
        ana.filtered_noise = response_bounds(low.A_f, low.B_f, low.C_f, ana.noise, tol=tol)
    nf_lim, nf_all = ana.filtered_noise
    S_all = [np.linalg.norm(spike + nf_all)]
    S_lim = [np.linalg.norm(spike + nf_lim)]
    if len(ana.lmi_problem.Bs) == 2:
        S_all.append(np.linalg.norm(d_sup))
        S_lim.append(np.linalg.norm(d_sup))
    w_all = np.array(S_all) ** 2
    alpha = -spectral_abscissa(ana.lmi_problem.A)
    if len(S_all) == 1:
        # One input group: the minimiser does not depend on its size; solve once.
        if ana.v_search is None:
            ana.v_search = search_decay_rate(ana.lmi_problem, 2 * alpha, weights=np.ones(1))
        search = ana.v_search
    else:
        search = ana.v_search = search_decay_rate(ana.lmi_problem, 2 * alpha, weights=w_all)
    if not search.verified:
        return None
    s = search.best
    invariance = None
    if ana.local_regions:
        invariance = _region_invariance(ana, search, np.array(S_all) ** 2)
        if not invariance["proven"]:
            return dict(region_failure=invariance)
    env = _tightest_envelope(search, w_all, ana)
    return dict(ult=float(np.sqrt(s.bound_sq(np.array(S_lim) ** 2))),
                envelope=env,
                per_component=None,
                tight=dict(y_hat_e_bound=spike, y_hat_e_norm=float(np.linalg.norm(spike)),
                           filtered_noise_limsup=nf_lim, filtered_noise_sup=nf_all),
                details=dict(decay_rate=s.lam, mu=s.mu, output_gain=s.output_gain, p_max=s.p_max,
                             lmi=s.message, solves=len(search.tried), region_invariance=invariance),
                method="ISS LMI (S-procedure), prefiltered noise")


def _tightest_envelope(search: LMISearch, w_all: np.ndarray, ana: _Analysis) -> dict:
    """Among the verified solutions of the decay-rate search, the envelope
    c exp(-sigma t)|X0| + b (c = sqrt(||C P^-1 C'|| lambda_max P), sigma = lambda / 2,
    b = sqrt(bound_sq)) smallest at t = t_ref for the largest initial deviation."""
    r0 = ana.r0 if ana.r0 is not None else 1.0

    def env(sol) -> dict:
        return dict(c=float(np.sqrt(sol.output_gain * sol.p_max)), sigma=sol.lam / 2,
                    b=float(np.sqrt(sol.bound_sq(w_all))))

    def value(e: dict) -> float:
        return e["c"] * np.exp(-e["sigma"] * ana.t_ref) * r0 + e["b"]

    return min((env(sol) for sol in search.tried if sol.verified), key=value)


def _peak_bounds(ana: _Analysis, loop: ClosedLoop | None, tol: Tolerances) -> dict:
    """THEORY section 4, LTI case, extended to sector terms.

    With X = (x_p, x_f, x_c) about the target, X' = A X + B_w (w - e) + B_d d + G q,
    |q_j| <= L_j |z_j|, z = H X.  The spike error e = y - y_s enters where the noise
    does, so each output's response to it is int K(s) E(t - s) ds with
    K(s) = C A exp(A s) B_w (integration by parts; C B_w = 0 for x_p and z), bounded
    against the box E lives in.  For outputs r = (x_p, z):
        limsup |r_i| <= spike_i + noise_i + dist_i + sum_k P_ik L_k limsup |z_k|,
    with P the peak-to-peak gains from q.  The z rows give zeta <= M zeta + r_z,
    M = P_zq diag(L) >= 0; when rho(M) < 1, zeta <= (I - M)^-1 r_z (the limsup is
    finite: Sigma_cont is ISS by iss_lmi).  LTI loops have no q: the bound is the
    E-box bound itself, and it holds for all t (``all``), not only in the limit.
    """
    if ana.peak is None:
        low = ana.low
        blk = low.linear_blocks()
        chans = low.nonlinear_channels()
        A, C = blk["A"], blk["C_xp"]
        n_p = C.shape[0]
        Hq = np.array([c["H"] for c in chans]).reshape(len(chans), A.shape[0])
        Gq = np.array([c["G"] for c in chans]).reshape(len(chans), A.shape[0]).T
        Lq = np.array([c["L"] for c in chans])
        R = np.vstack([C, Hq])
        pos, neg = l1_parts(A, blk["B_w"], R @ A, tol=tol)
        n_lim, n_all = response_bounds(A, blk["B_w"], R, ana.noise, tol=tol)
        if blk["B_d"].size and np.any(blk["B_d"]):
            d_lim, d_all = response_bounds(A, blk["B_d"], R, ana.dist, tol=tol)
        else:
            d_lim = d_all = np.zeros(R.shape[0])
        Pq = peak_bound(A, Gq, R, tol=tol) * Lq[None, :] if chans else np.zeros((R.shape[0], 0))
        ana.peak = dict(A=A, C=C, n_p=n_p, pos=pos, neg=neg, n_lim=n_lim, n_all=n_all, d_lim=d_lim, d_all=d_all,
                        Pq=Pq)
    pk = ana.peak
    n_p = pk["n_p"]
    if loop is None:
        spike = np.zeros(pk["pos"].shape[0])
    else:
        lo, hi = loop.encoder.error_box()
        spike = box_response(pk["pos"], pk["neg"], lo, hi)
    r_lim = spike + pk["n_lim"] + pk["d_lim"]
    r_all = spike + pk["n_all"] + pk["d_all"]
    tight = dict(x_p_spike_part=spike[:n_p], x_p_noise_limsup=pk["n_lim"][:n_p],
                 x_p_noise_sup=pk["n_all"][:n_p], x_p_disturbance_sup=pk["d_all"][:n_p])
    Pq = pk["Pq"]
    if Pq.shape[1] == 0:
        tight["x_p_componentwise_limsup"] = r_lim
        return dict(A=pk["A"], C=pk["C"], ult=float(np.linalg.norm(r_lim)), ult_vec=r_lim,
                    all=float(np.linalg.norm(r_all)), tight=tight, summary="exact LTI E-box bound")
    M = Pq[n_p:]
    rho = float(np.max(np.abs(np.linalg.eigvals(M))))
    if rho >= 1:
        return dict(A=pk["A"], C=pk["C"], ult=None, ult_vec=None, all=None, tight=tight,
                    summary=f"small-gain closure fails: spectral radius {rho:.4g} >= 1 (LMI bound used)")
    zeta = np.linalg.solve(np.eye(M.shape[0]) - M, r_lim[n_p:])
    if np.any(zeta < 0) or not np.all(np.isfinite(zeta)):  # (I - M)^-1 >= 0 in exact arithmetic: rounding
        return dict(A=pk["A"], C=pk["C"], ult=None, ult_vec=None, all=None, tight=tight,
                    summary="small-gain closure not computed: its fixed point came out negative or not finite "
                            "(ill-conditioned I - M; LMI bound used)")
    x_lim = r_lim[:n_p] + Pq[:n_p] @ zeta
    tight["x_p_componentwise_limsup"] = x_lim
    tight["sector_terms_limsup"] = zeta
    return dict(A=pk["A"], C=pk["C"], ult=float(np.linalg.norm(x_lim)), ult_vec=x_lim, all=None, tight=tight,
                summary=f"E-box route with small-gain closure over {M.shape[0]} sector term(s), "
                        f"spectral radius {rho:.4g}")


def _lti_envelope(A: np.ndarray, C: np.ndarray, t_ref: float) -> tuple[float, float]:
    """|C exp(At) x0| <= c exp(-sigma t)|x0| via shifted Lyapunov equations.

    For sigma = f alpha (f in a few fractions of the decay margin alpha), solve
    (A + sigma I)'P + P(A + sigma I) = -I, verify it, and take
    c = sqrt(||C P^-1 C'|| lambda_max(P)); keep the pair with the smallest
    c exp(-sigma t_ref) (the envelope is tightest where simulations are compared).

    When no shifted equation verifies (strongly non-normal A: cond P ~ 1e16, the
    residual's rounding exceeds the margin), the pointwise semigroup bounds
    ||C exp(At)|| <= c exp(-sigma t) of :func:`kernels.semigroup_bounds` are used, and
    failing those c = ||C|| kappa from :func:`kernels.exp_bound`; each is a rigorous
    bound for all t >= 0.  Raises :class:`NumericalError` when nothing can be verified.
    """
    alpha = -spectral_abscissa(A)
    n = A.shape[0]
    best = None
    for frac in (0.2, 0.35, 0.5, 0.65, 0.8, 0.9):
        sigma = frac * alpha
        As = A + sigma * np.eye(n)
        P = solve_continuous_lyapunov(As.T, -np.eye(n))
        P = (P + P.T) / 2
        if (not np.all(np.isfinite(P)) or np.linalg.eigvalsh(As.T @ P + P @ As)[-1] >= 0
                or np.linalg.eigvalsh(P)[0] <= 0):
            continue
        gain = np.linalg.eigvalsh(C @ np.linalg.solve(P, C.T))[-1]
        c = float(np.sqrt(gain * np.linalg.eigvalsh(P)[-1]) * (1 + 1e-10))
        if best is None or c * np.exp(-sigma * t_ref) < best[0] * np.exp(-best[1] * t_ref):
            best = (c, float(sigma))
    if best is None:
        cands = semigroup_bounds(A, C, alpha=alpha)
        if cands:
            best = min(cands, key=lambda cs: cs[0] * np.exp(-cs[1] * t_ref))
        else:
            eb = exp_bound(A)  # raises NumericalError when nothing verifies
            best = (float(np.linalg.norm(C, 2) * eb.kappa * (1 + 1e-12)), eb.sigma)
    return best


def _dwell(low: LoweredLoop, loop: ClosedLoop | None, ana: _Analysis, entry: dict, r0: float | None):
    """Check 9 figures: min inter-spike time Delta_il / sup y_i^{+-} per neuron.

    Returns ``(isi, rate, isi_all_t)``: from the ultimate bound (once the transient
    has decayed), its reciprocal, and, when the spec has initial conditions, a
    bound valid from t = 0 using the envelope at t = 0 (c |X0|max + b); None for the
    baseline.
    """
    if loop is None:
        return None, None, None
    w_sup = np.array([c.sup for c in ana.noise])
    rows = np.linalg.norm(low.C_p, axis=1)
    th = loop.encoder.thresholds

    def isi_for(reach: np.ndarray) -> np.ndarray:
        pos = np.maximum(0.0, low.y0 + reach)
        neg = np.maximum(0.0, -low.y0 + reach)
        with np.errstate(divide="ignore"):
            return np.stack([th[:, 0] / pos, th[:, 1] / neg], axis=1)

    reach = rows * entry["ult"] + w_sup
    if entry.get("per_component") is not None:
        reach = np.minimum(reach, np.abs(low.C_p) @ entry["per_component"] + w_sup)
    isi = isi_for(reach)
    isi_all = None
    env = entry.get("envelope")
    if env is not None and r0 is not None:
        isi_all = isi_for(rows * (env["c"] * r0 + env["b"]) + w_sup).tolist()
    return isi.tolist(), (1.0 / isi).tolist(), isi_all


def _check_small_gain(low: LoweredLoop, tol: Tolerances, *, iss_ok: bool) -> CheckResult:
    """Check 8 (seed Prop. 3 / Lemma 2): 2 theta_x gamma_w < 1."""
    cond = ("THEORY 3.8: for y = C_p x_p + w, n_f = n_y, C_f = I, B_f = -A_f: plant+controller ISS w.r.t. "
            "the measurement with gain gamma_w, filter mismatch y~ = C_p x_p - y_hat_n with gain theta_x from "
            "(x_p, x_c); small-gain 2 theta_x gamma_w < 1")
    n_p, n_f = low.A_p.shape[0], low.A_f.shape[0]
    reasons = []
    if np.any(low.y0 != 0):
        reasons.append("y has an offset y_0 != 0")
    if n_f != low.C_p.shape[0]:
        reasons.append(f"n_f = {n_f} != n_y = {low.C_p.shape[0]}")
    elif not np.allclose(low.C_f, np.eye(n_f), rtol=0, atol=1e-14):
        reasons.append("C_f != I")
    elif not np.allclose(low.B_f, -low.A_f, rtol=1e-12, atol=1e-14):
        reasons.append("B_f != -A_f")
    if np.any(low.D_c != 0):
        reasons.append("the controller has a direct term D_c")
    if spectral_abscissa(low.A_f) >= -tol.eig_real:
        reasons.append("A_f is not Hurwitz (decoder_hurwitz fails)")
    if reasons:
        return CheckResult(id="small_gain", title="Small-gain test", status="skip", margin=None, condition=cond,
                           detail="does not apply (" + "; ".join(reasons) + "); ISS rests on iss_lmi")
    # Plant + controller fed y_hat = C_p x_p + v (filter removed).
    keep = np.r_[0:n_p, n_p + n_f:n_p + n_f + low.A_c.shape[0]]
    A = np.block([[low.A_p, low.B_p @ low.C_c], [low.B_c @ low.C_p, low.A_c]])
    B_v = np.vstack([low.B_p @ low.D_c, low.B_c])
    chans = [(g[keep], h[keep], L) for g, h, L in _channels(low)]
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
        if search.verified:
            gamma = float(np.sqrt(search.best.bound_sq(np.ones(1))))
    nl = low.nonlinearity
    lip = 0.0 if nl is None else float(np.linalg.norm(low.C_p @ nl.G, 2)
                                       * np.linalg.norm(nl.lipschitz[:, None] * nl.H, 2))
    drive = float(np.linalg.norm(low.C_p @ np.hstack([low.A_p, low.B_p @ low.C_c]), 2)) + lip
    theta = l1_spectral(low.A_f, np.eye(n_f), np.eye(n_f)) * drive
    product = 2 * theta * gamma
    data = dict(gamma_w=gamma, theta_x=theta, product=product)
    if product < 1:
        return CheckResult(id="small_gain", title="Small-gain test", status="pass", margin=float(1 - product),
                           condition=cond, data=data,
                           detail=f"gamma_w = {gamma:.4g} (measurement -> (x_p, x_c), filter removed), "
                                  f"theta_x = {theta:.4g}: 2 theta_x gamma_w = {product:.4g} < 1")
    status = "warn" if iss_ok else "fail"
    tail = "ISS is established by iss_lmi instead" if iss_ok else "and iss_lmi failed too"
    gtxt = (f"{gamma:.4g}" if np.isfinite(gamma) else
            "inf (plant + controller without the filter is not Hurwitz)" if alpha <= tol.eig_real else
            "inf (no verified ISS certificate for plant + controller without the filter)")
    return CheckResult(id="small_gain", title="Small-gain test", status=status,
                       margin=float(1 - product) if np.isfinite(product) else None, condition=cond, data=data,
                       detail=f"inconclusive: gamma_w = {gtxt} (measurement -> (x_p, x_c), filter removed), "
                              f"theta_x = {theta:.4g}, 2 theta_x gamma_w = "
                              f"{product:.4g} >= 1; {tail}")


def _check_zeno(checks: list[CheckResult], bounds: list[BoundEntry]) -> CheckResult:
    """Check 9: Zeno-freeness and dwell time."""
    cond = ("THEORY 3.9: with alpha = Delta no Zeno behaviour; the inter-spike time of neuron (i,l) is at "
            "least Delta_il / sup|y_i| (sup from the predicted ultimate bound)")
    by_id = {c.id: c for c in checks}
    if by_id["amplitude_threshold"].status == "fail" or by_id["decoder_hurwitz"].status == "fail":
        return CheckResult(id="zeno_dwell_time", title="Zeno-free with a dwell time", status="fail", margin=None,
                           condition=cond, detail="alpha = Delta (or A_f Hurwitz) fails: Zeno-freeness is not implied")
    rows = [b for b in bounds if b.delta is not None and b.min_interspike_time is not None]
    if not rows:
        return CheckResult(id="zeno_dwell_time", title="Zeno-free with a dwell time", status="warn", margin=None,
                           condition=cond, detail="alpha = Delta holds, but no bound on y: dwell time not computed")
    parts, worst = [], np.inf
    for b in rows:
        isi = np.array(b.min_interspike_time, dtype=float)
        if np.any(np.isnan(isi)) or np.any(isi <= 0):
            return CheckResult(id="zeno_dwell_time", title="Zeno-free with a dwell time", status="fail", margin=None,
                               condition=cond,
                               detail=f"Delta = {_label(b.delta)}: no positive minimum inter-spike time (the bound "
                                      "on y is not finite): Zeno behaviour is not excluded")
        m = float(np.min(isi))
        worst = min(worst, m)
        t0 = b.details.get("min_interspike_time_from_t0")
        t0_txt = f", from t = 0: {float(np.min(t0)):.3g} s" if t0 else ""
        parts.append(f"Delta = {_label(b.delta)}: min inter-spike time once the transient has decayed {m:.4g} s "
                     f"(max rate {1 / m:.4g}/s per neuron){t0_txt}")
    return CheckResult(id="zeno_dwell_time", title="Zeno-free with a dwell time", status="pass", margin=worst,
                       condition=cond, detail="alpha = Delta: no Zeno behaviour; " + "; ".join(parts))


def _check_bounds(bounds: list[BoundEntry], checks: list[CheckResult]) -> CheckResult:
    """Every requested case has finite sound bounds: ultimate bound, envelope and, for a
    threshold, a dwell time.  Its failure leaves the loop certified stable without a
    quantitative bound (verdict ``stable_no_bounds``) when the assumptions hold."""
    cond = ("THEORY 4: for every threshold and the continuous baseline, a finite predicted ultimate bound on "
            "|x_p|, a finite envelope c exp(-sigma t)|X0| + b valid for all t and, per neuron, a positive "
            "minimum inter-spike time")
    failed = [c.id for c in checks if c.status == "fail" and c.id not in QUANTITATIVE_CHECKS]
    if failed:
        return CheckResult(id="bounds", title="Quantitative bounds", status="skip", margin=None, condition=cond,
                           detail="not computed: the loop is not certified (failed: " + ", ".join(failed) + ")")
    problems, worst = [], np.inf
    for b in bounds:
        name = "continuous baseline" if b.delta is None else f"Delta = {_label(b.delta)}"
        missing = []
        if b.ultimate_bound_xp is None:
            missing.append("no ultimate bound")
        elif not math.isfinite(b.ultimate_bound_xp):
            missing.append(f"the ultimate bound is not finite ({b.ultimate_bound_xp})")
        if b.envelope is None:
            missing.append("no envelope")
        elif not all(math.isfinite(float(b.envelope[k])) for k in ("c", "sigma", "b")) or b.envelope["sigma"] <= 0:
            missing.append("the envelope is not finite: c = {c}, sigma = {sigma}, b = {b}".format(**b.envelope))
        if b.delta is not None:
            isi = np.asarray(b.min_interspike_time if b.min_interspike_time is not None else [], dtype=float)
            if isi.size == 0:
                missing.append("no dwell time")
            elif not np.all(isi > 0) or np.any(np.isnan(isi)):
                missing.append("no positive dwell time (a bound on y is not finite)")
            else:
                worst = min(worst, float(np.min(isi)))
        if missing:
            reason = b.details.get("reason")
            problems.append(f"{name}: " + ", ".join(missing) + (f" ({reason})" if reason else ""))
    if problems:
        return CheckResult(
            id="bounds", title="Quantitative bounds", status="fail", margin=None, condition=cond,
            detail=("stable, but without a quantitative bound: " + "; ".join(problems)
                    + ". What to try: smaller thresholds or noise (overflowing bounds), a Lipschitz region "
                      "that covers the motion, a less aggressive design (better conditioned LMI), rescaling the "
                      "states of the spec to comparable magnitudes"),
            data=dict(problems=problems))
    return CheckResult(id="bounds", title="Quantitative bounds", status="pass", margin=None, condition=cond,
                       detail=f"finite ultimate bound, envelope and dwell time for every case ({len(bounds)})")


def _label(delta) -> str:
    if isinstance(delta, (int, float)):
        return f"{delta:g}"
    return str(delta)


def _region_functionals(ana: _Analysis) -> list[tuple[str, np.ndarray, float, tuple[float, float]]]:
    """The arguments of phi_j that must stay in phi_j's region: (name, row l, offset o,
    (lo, hi)) with argument o + l X in the deviation coordinates X of Sigma_cont.

    The sector term needs phi_j Lipschitz on the segment [0, H_j x_p]; with a copy in
    the controller, the increment needs it between H_j x_p and H_c,j x_c as well.  An
    interval region holds both segments when it holds their ends and 0."""
    low = ana.low
    n_p, n_f, n_c = low.A_p.shape[0], low.A_f.shape[0], low.A_c.shape[0]
    out = []
    for j, reg in sorted(ana.local_regions.items()):
        row = np.concatenate([low.nonlinearity.H[j], np.zeros(n_f + n_c)])
        out.append((f"z_{j} = (H x_p)_{j}", row, 0.0, tuple(reg)))
        if low.H_c is not None:
            row_c = np.concatenate([np.zeros(n_p + n_f), low.H_c[j]])
            out.append((f"(H_c x_c)_{j} (controller copy)", row_c, float(low.H_c[j] @ low.x_c_eq), tuple(reg)))
    return out


def _region_invariance(ana: _Analysis, search: LMISearch, s_sq: np.ndarray) -> dict:
    """Prove that trajectories from the certified initial set never leave the regions.

    For a verified solution (P, lambda, mu) of the bound LMI, along any solution that
    stays where the sector bounds hold, V = X'PX obeys
    V(t) <= exp(-lambda t) V(0) + (1 - exp(-lambda t)) b_V <= max(V(0), b_V) with
    b_V = sum_g mu_g S_g^2 / lambda.  On the ellipsoid {V <= c} an argument o + l X
    ranges over o +- sqrt(c l P^-1 l').  Let c_max be the largest level whose
    ellipsoid lies strictly inside every region (a level set inside the region set).
    If b_V < c_max, a solution starting with V(0) < c_max cannot reach the boundary
    of the region set (it would have to cross {V = c_max} first, where V can only
    decrease), so the sector bounds, hence every bound of the certificate, hold for
    all t.  The certified initial set is {X0 : X0'P X0 < c_max}; the spec's initial
    conditions are checked against it.  Among the verified solutions of the search,
    the one with the most room is used; when none has room enough, the same
    dissipation LMI is solved for room instead (:meth:`LMIProblem.invariance`) at up to
    six decay rates the search verified.
    """
    funcs = _region_functionals(ana)
    rel = INVARIANCE_REL  # strict containment (covers rounding in the quadratic forms)
    candidates = [t for t in search.tried if t.verified]
    best = _best_invariance(candidates, funcs, s_sq, ana.x0s, rel)
    if best is not None and best[0] >= 1:
        # The solutions chosen for tight bounds do not show it: solve the same dissipation
        # LMI for the largest room instead, at the decay rates the search verified.
        rooms = [min(off - lo, hi - off) * (1 - rel) for _, _, off, (lo, hi) in funcs]
        if min(rooms) > 0:
            problem = ana.lmi_problem
            lams = sorted({float(t.lam) for t in candidates})
            picks = [lams[int(k)] for k in np.unique(np.linspace(0, len(lams) - 1, min(6, len(lams))).round())]
            extra = [problem.invariance(lam, s_sq, ana.x0s, [f[1] for f in funcs], rooms) for lam in picks]
            found = _best_invariance([e for e in extra if e.verified], funcs, s_sq, ana.x0s, rel)
            if found is not None and found[0] < best[0]:
                best = found
    if best is None:
        return dict(proven=False, detail="no verified bound LMI solution to prove region invariance with")
    ratio, sol, c_max, b_v, v0, limiting, P = best
    radius = float(np.sqrt(c_max / np.linalg.eigvalsh(P)[-1])) if c_max > 0 else 0.0
    regions = ", ".join(f"{name} in [{lo:g}, {hi:g}]" for name, _, _, (lo, hi) in funcs)
    info = dict(level=c_max, ultimate_level=b_v, initial_level_max=v0, limiting=limiting,
                initial_ball_radius=radius, decay_rate=sol.lam, P=P, regions=regions)
    if c_max <= 0:
        return dict(info, proven=False,
                    detail=f"the region of {limiting} does not contain the target value: the sector bound "
                           "cannot hold near the target")
    if b_v >= c_max:
        return dict(info, proven=False,
                    detail=(f"the ultimate set of the Lyapunov function (V <= {b_v:.4g}) leaves the region "
                            f"where the Lipschitz bound is proven ({limiting}: largest level inside {c_max:.4g}): "
                            "the bounds would rely on a constant that does not hold there. Declare a larger region "
                            "(with its constant) or reduce the thresholds and noise"))
    if v0 >= c_max:
        k = int(np.argmax(np.einsum("ki,ij,kj->k", ana.x0s, P, ana.x0s)))
        return dict(info, proven=False,
                    detail=(f"initial condition #{k} (deviation |X0| = {np.linalg.norm(ana.x0s[k]):.4g}) lies "
                            f"outside the certified initial set X0'P X0 < {c_max:.4g} (its V(0) = {v0:.4g}): from "
                            f"there the trajectory may leave the region ({limiting}) where the Lipschitz bound "
                            "holds. Shrink the initial-condition grid, or declare a larger region"))
    return dict(info, proven=True,
                detail=(f"V = X'PX (lambda = {sol.lam:.4g}) keeps every trajectory from the certified initial set "
                        f"X0'P X0 < {c_max:.4g} (it contains the ball |X0| < {radius:.4g}"
                        + ("" if ana.x0s is None else f" and all {len(ana.x0s)} initial conditions of the spec, "
                           f"max V(0) = {v0:.4g}")
                        + f") inside {regions}; the ultimate set V <= {b_v:.4g} is inside too"))


def _best_invariance(solutions, funcs, s_sq: np.ndarray, x0s: np.ndarray | None, rel: float):
    """Among verified solutions, the one whose largest level set inside the regions
    has the most room for the ultimate set and the initial states (see
    _region_invariance); ``(need / c_max, sol, c_max, b_V, max V(0), limiting, P)``."""
    best = None
    for sol in solutions:
        P = (sol.P + sol.P.T) / 2
        Pinv = np.linalg.inv(P)
        levels = []
        for name, row, off, (lo, hi) in funcs:
            room = min(off - lo, hi - off)
            levels.append((0.0 if room <= 0 else room ** 2 / float(row @ Pinv @ row) * (1 - rel), name))
        c_max, limiting = min(levels, key=lambda x: x[0])
        b_v = float(np.dot(sol.mu, s_sq) / sol.lam) * (1 + rel)
        v0 = 0.0 if x0s is None else float(np.max(np.einsum("ki,ij,kj->k", x0s, P, x0s))) * (1 + rel)
        ratio = max(b_v, v0) / c_max if c_max > 0 else np.inf
        if best is None or ratio < best[0]:
            best = (ratio, sol, c_max, b_v, v0, limiting, P)
    return best


def _check_region_invariance(ana: _Analysis, bounds: list[BoundEntry], can_bound: bool) -> CheckResult:
    """A Lipschitz constant proven on a region only: every bound must come with a proof
    that the trajectories it covers stay in the region (see _region_invariance)."""
    cond = ("THEORY 4: a Lipschitz constant proven on a region only is used only for trajectories proven to stay "
            "in it: a sublevel set of the ISS Lyapunov function inside the region contains the ultimate set and "
            "the initial conditions")
    title = "Trajectories stay where the nonlinearity bound holds"
    if not ana.local_regions:
        return CheckResult(id="region_invariance", title=title, status="skip", margin=None, condition=cond,
                           detail="no Lipschitz constant is local to a region (it holds on the whole line, or "
                                  "there is no nonlinearity)")
    if not can_bound:
        return CheckResult(id="region_invariance", title=title, status="skip", margin=None, condition=cond,
                           detail="not computed: the loop is not certified (an assumption fails), so no bound "
                                  "relies on the region")
    parts, ok, room = [], True, np.inf
    for b in bounds:
        inv = b.details.get("region_invariance") or dict(proven=False, detail=b.details.get("reason", "not proven"))
        name = "continuous" if b.delta is None else f"Delta = {_label(b.delta)}"
        ok = ok and bool(inv["proven"])
        if inv.get("level"):
            room = min(room, 1 - max(inv["ultimate_level"], inv["initial_level_max"]) / inv["level"])
        parts.append(f"{name}: {inv['detail']}")
    return CheckResult(id="region_invariance", title=title, status="pass" if ok else "fail",
                       margin=float(room) if np.isfinite(room) else None, condition=cond,
                       detail="; ".join(parts),
                       data=dict(cases=[{k: v for k, v in (b.details.get("region_invariance") or {}).items()
                                         if k != "P"} for b in bounds]))
