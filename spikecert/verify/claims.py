"""The checkers of a certificate's claims, one per check id (:data:`CHECKERS`), each from
the loop rebuilt from the spec and the certificate's witness (THEORY, "The checker").

A checker returns a :class:`ClaimCheck`: ``verified`` only when what the certificate
claims was proven by :mod:`.lyapunov` / :mod:`.rigorous`; ``failed`` when the proof did
not go through (naming what); ``unchecked`` where no checker exists yet.  A missing or
malformed witness is bad input (:class:`~spikecert.errors.SpecError`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from ..errors import SpecError
from .lyapunov import decay_rate_holds, full_column_rank, lmi_holds, output_gain_holds, stabilizable
from .rigorous import Enclosure, U, exact, power_of_two, up

__all__ = ["ClaimStatus", "ClaimCheck", "CHECKERS", "unchecked"]

ClaimStatus = Literal["verified", "failed", "unchecked"]


@dataclass(frozen=True)
class ClaimCheck:
    """The outcome of re-checking one claim.

    ``rule`` says how ``certified`` and ``verified`` compare: ``"bound"`` (the
    certificate's number must be at least the verified one), ``"margin"`` (at most), or
    ``"condition"`` (the check's pass condition was proven; ``certified`` is the number
    the certificate printed, ``verified`` the proven one, shown side by side).
    """

    claim: str
    status: ClaimStatus
    detail: str
    certified: float | None = None
    verified: float | None = None
    rule: str = "condition"

    def to_dict(self) -> dict[str, Any]:
        return dict(claim=self.claim, status=self.status, detail=self.detail, certified=self.certified,
                    verified=self.verified, rule=self.rule)


def unchecked(claim: str) -> ClaimCheck:
    """A claim no checker covers yet: never called verified."""
    return ClaimCheck(claim, "unchecked", f"not verified: no checker for {claim} yet")


def _not_passed(claim: str, status: str) -> ClaimCheck:
    return ClaimCheck(claim, "unchecked",
                      f"not verified: the check's status is {status!r}, which claims no property to re-check")


def _array(witness: dict, key: str, claim: str, ndim: int) -> np.ndarray:
    """A witness entry as a finite float array of ``ndim`` dimensions (SpecError naming it)."""
    where = f"witnesses.{claim}.{key}"
    if key not in witness:
        raise SpecError("is missing", path=where, expected="the witness certify wrote (certify again)")
    try:
        a = np.array(witness[key], dtype=float)
    except (TypeError, ValueError):
        raise SpecError("is not an array of numbers", path=where, found=witness[key]) from None
    if a.ndim != ndim or not np.all(np.isfinite(a)):
        raise SpecError(f"is not a finite {ndim}-d array of numbers", path=where,
                        expected=f"{ndim}-d numbers as certify wrote them")
    return a


def _round_down(x: float) -> float:
    """A lower bound of a value computed from exact floats by at most 3 roundings."""
    return float(np.nextafter(x * (1.0 - 4 * U), 0.0)) if x > 0 else 0.0


#: How far below a printed decay margin m the checker first tries to prove a rate: m (1 - RATE_BACKOFF)
#: (the margin itself is a rounded eigenvalue: a rate just under it is what can be proven).
RATE_BACKOFF = 1e-6


def _proven_rate(A, m: float | None, floor: float) -> float | None:
    """The largest of m (1 - RATE_BACKOFF), m / 2 and 2 ``floor`` above ``floor`` that
    :func:`.lyapunov.decay_rate_holds` proves for A (m: the printed margin), or None."""
    if m is None or not m > floor:
        return None
    for rate in (m * (1 - RATE_BACKOFF), m / 2, 2 * floor):
        if rate > floor and decay_rate_holds(A, rate):
            return rate
    return None


def check_decoder_hurwitz(low, res, tol: dict, link: str) -> ClaimCheck:
    """Check 1: the filter's A is Hurwitz, proven by a Lyapunov witness computed here
    (:func:`.lyapunov.decay_rate_holds`) at the largest of a few rates below the printed margin."""
    claim = res.id
    if res.status != "pass":
        return _not_passed(claim, res.status)
    A = low.link(link).filter[0]
    m = res.margin
    floor = float(tol.get("eig_real", 0.0))
    if m is None or not m > floor:
        return ClaimCheck(claim, "failed", f"the certificate's margin {m!r} does not pass the condition (> {floor})",
                          certified=m)
    rate = _proven_rate(A, m, floor)
    if rate is not None:
        return ClaimCheck(claim, "verified",
                          f"A Hurwitz: every eigenvalue has Re < -{rate:.6g} (proven, Lyapunov witness); "
                          f"the certificate's margin {m:.6g} is the float spectral abscissa",
                          certified=m, verified=rate)
    return ClaimCheck(claim, "failed", f"no decay rate above {floor} could be proven for A (margin printed {m:.6g})",
                      certified=m)


def check_amplitude_threshold(low, res, tol: dict, link: str) -> ClaimCheck:
    """Check 2: alpha = Delta, compared exactly on the encoder rebuilt from the spec (the
    loop certify checks; every case keeps its ratios)."""
    claim = res.id
    if res.status != "pass":
        return _not_passed(claim, res.status)
    enc = low.link(link).encoder
    if enc is None:
        return ClaimCheck(claim, "failed", "the link has no encoder in the loop rebuilt from the spec")
    alpha, delta = np.asarray(enc.amplitudes, float), np.asarray(enc.thresholds, float)
    if np.array_equal(alpha, delta):
        return ClaimCheck(claim, "verified", f"alpha = Delta exactly for each of the {alpha.size} neurons")
    return ClaimCheck(claim, "unchecked", "not verified: alpha = Delta within the ratio tolerance but not exactly; "
                                          "no checker for inexact amplitude ratios yet")


def check_decoder_input_rank(low, res, tol: dict, link: str) -> ClaimCheck:
    """Check 3: B full column rank, proven by B'B positive definite."""
    claim = res.id
    if res.status != "pass":
        return _not_passed(claim, res.status)
    B = low.link(link).filter[1]
    if full_column_rank(B):
        return ClaimCheck(claim, "verified", f"B ({B.shape[0]}x{B.shape[1]}) has full column rank: B'B proven "
                                             "positive definite", certified=res.margin)
    return ClaimCheck(claim, "failed", "B'B could not be proven positive definite", certified=res.margin)


def check_iss_lmi(low, res, tol: dict, link: str) -> ClaimCheck:
    """Check 7, nonlinear loops: the witness (P, tau, mu, lambda) satisfies the
    dissipation LMI of THEORY 4 for the loop rebuilt from the spec (proven), and the
    printed gains gamma_g = sqrt(||C P^-1 C'|| mu_g / lambda) are upper bounds (proven:
    g P - C'C > 0 with g the smallest ||C P^-1 C'|| the printed gains allow)."""
    from ..certify.conditions import channels, iss_groups

    claim = res.id
    if res.status != "pass":
        return _not_passed(claim, res.status)
    if low.nonlinearity is None:  # LTI: Hurwitz is provable here; the peak-to-peak gains are not yet
        A, m = low.linear_blocks()["A"], res.margin
        rate = _proven_rate(A, m, float(tol.get("eig_real", 0.0)))
        if rate is None:
            return ClaimCheck(claim, "failed", f"the closed loop could not be proven Hurwitz (margin printed {m!r})",
                              certified=m)
        return ClaimCheck(claim, "unchecked", f"closed loop Hurwitz proven (every Re eig < -{rate:.6g}); not "
                                              "verified: no checker for the LTI loop's peak-to-peak gains yet",
                          certified=m, verified=rate)
    w = res.witness
    if not w:
        raise SpecError("is missing", path=f"witnesses.{claim}",
                        expected="the LMI solution iss_lmi passed with (a version 3 certificate: certify again)")
    P = _array(w, "P", claim, 2)
    tau, mu, d = _array(w, "tau", claim, 1), _array(w, "mu", claim, 1), _array(w, "scale", claim, 1)
    lam = w.get("decay_rate")
    groups = iss_groups(low)
    chans = [c for c in channels(low) if float(c[2]) > 0]
    blk = low.linear_blocks()
    A, C = blk["A"], blk["C_xp"]
    n = A.shape[0]
    if (P.shape != (n, n) or d.shape != (n,) or tau.shape != (len(chans),) or mu.shape != (len(groups),)
            or not isinstance(lam, float)):
        raise SpecError("does not fit the loop", path=f"witnesses.{claim}",
                        expected=f"P {n}x{n}, scale {n}, tau {len(chans)}, mu {len(groups)} and a float decay_rate")
    names = [name for name, _ in groups]
    if list(w.get("groups", [])) != names:
        return ClaimCheck(claim, "failed", f"the witness's input groups {w.get('groups')} are not the loop's {names}")
    printed = res.data.get("decay_rate")
    if printed != lam or res.margin != lam:
        return ClaimCheck(claim, "failed", f"the certificate's decay rate {printed!r} (margin {res.margin!r}) is not "
                                           f"the witness's {lam!r}", certified=printed, verified=lam, rule="margin")
    if not power_of_two(d):
        return ClaimCheck(claim, "failed", "the witness's scaling is not a power of two per state (not exact)")
    with np.errstate(all="ignore"):  # an overflow or underflow is caught below
        dinv = 1.0 / d
        As = dinv[:, None] * A * d[None, :]  # exact: powers of two
        Ps = d[:, None] * P * d[None, :]
        Gs = [dinv * np.asarray(g, float) for g, _, _ in chans]
        Hs = [np.asarray(h, float) * d for _, h, _ in chans]
        Bs = [dinv[:, None] * B for _, B in groups]
        Cs = C * d[None, :]
        back = [(d[:, None] * As * dinv[None, :], A), (dinv[:, None] * Ps * dinv[None, :], P),
                (Cs * dinv[None, :], C)]
        back += [(d * g, np.asarray(g0, float)) for g, (g0, _, _) in zip(Gs, chans)]
        back += [(h * dinv, np.asarray(h0, float)) for h, (_, h0, _) in zip(Hs, chans)]
        back += [(d[:, None] * b, b0) for b, (_, b0) in zip(Bs, groups)]
    Ls = [float(L) for _, _, L in chans]
    if not all(np.array_equal(x, y) for x, y in back):  # an underflow or overflow lost bits: not exact
        return ClaimCheck(claim, "failed", "the witness's scaling does not map the loop's matrices exactly")
    if not lmi_holds(As, Gs, Hs, Ls, Bs, Ps, tau, mu, lam):
        return ClaimCheck(claim, "failed", f"the dissipation LMI at the witness (lambda = {lam:.6g}) could not be "
                                           "proven: P > 0 and the S-procedure matrix < 0 (Rump's test on its "
                                           "enclosure)", certified=lam, rule="margin")
    gains = res.data.get("gains") or {}
    allowed = []
    for k, name in enumerate(names):
        gain = gains.get(name)
        if not isinstance(gain, float) or not math.isfinite(gain) or gain < 0:
            return ClaimCheck(claim, "failed", f"the certificate has no finite gain gamma_{name}")
        if mu[k] > 0:
            allowed.append(_round_down(gain * gain * lam / mu[k]))
    if allowed and not output_gain_holds(Ps, Cs, min(allowed)):
        return ClaimCheck(claim, "failed", "the printed gains are below what the witness proves: ||C P^-1 C'|| <= "
                                           f"{min(allowed):.6g} could not be proven", certified=lam, rule="bound")
    said = ", ".join(f"gamma_{name} <= {gains[name]:.6g}" for name in names)
    return ClaimCheck(claim, "verified",
                      f"dissipation LMI ({n + len(chans) + sum(B.shape[1] for B in Bs)}x"
                      f"{n + len(chans) + sum(B.shape[1] for B in Bs)}) proven negative definite at the witness, "
                      f"P > 0: V' <= -{lam:.6g} V + sum mu_g |v_g|^2 (and A Hurwitz, Re eig < -{lam / 2:.6g}); "
                      f"{said} proven", certified=lam, verified=lam, rule="margin")


def _column(v) -> Enclosure:
    """A float vector taken as exact, as a column."""
    return exact(np.asarray(v, float).reshape(-1, 1))


def residual_enclosures(low) -> dict[str, Enclosure] | None:
    """Enclosures (columns) of the exact residuals of the loop's equations at its float
    target X_eq = (0, x_g_eq, x_f_eq, x_c_eq), by the blocks of ``low.residuals``: the
    loop's matrices and the target taken as exact, every signal between them (y_hat,
    u_c, u at the target) enclosed rather than rounded.  None where it contains a term
    this checker has no enclosure for (a controller copy of the nonlinearity evaluated
    away from 0)."""
    sensor, to_u = low.link_into("yhat"), low.link_into("u")
    A_f, B_f, C_f = sensor.filter
    y0 = _column(low.y0)
    yhat = exact(C_f) @ _column(sensor.x_eq)
    if low.loop.link_into("yhat").decoder is None:  # as the lowering: the offset D_f y0 only without a decoder
        yhat = yhat + exact(sensor.direct) @ y0
    uc = exact(low.C_c) @ _column(low.x_c_eq) + exact(low.D_c) @ yhat + _column(low.u0)
    A_g, B_g, C_g = to_u.filter
    u = exact(C_g) @ _column(to_u.x_eq) + exact(to_u.direct) @ uc if A_g.shape[0] else uc
    ctrl = exact(low.A_c) @ _column(low.x_c_eq) + exact(low.B_c) @ yhat + _column(low.c0)
    if low.G_c is not None and low.H_c is not None:
        # G_c (phi(H_c x_c_eq) - phi(0)) is exactly 0 when every product in H_c x_c_eq has a zero factor
        if np.any((low.H_c != 0).astype(int) @ (np.asarray(low.x_c_eq) != 0).astype(int)):
            return None
    out = {"plant": exact(low.B_p) @ u + _column(low.loop.plant.psi0()), "controller": ctrl}
    source = {"y": y0, "uc": uc}
    for lk in low.links:
        if lk.role.residual in low.residuals:
            A, B, _ = lk.filter
            out[lk.role.residual] = exact(A) @ _column(lk.x_eq) + exact(B) @ source[lk.role.source]
    return {k: out[k] for k in low.residuals}


def check_equilibrium(low, res, tol: dict, link: str) -> ClaimCheck:
    """Check 0: the constant disturbance every bound carries (``data["disturbance"]``,
    THEORY 3.0) is at least the exact residual of the loop's equations at its target,
    componentwise: proven from enclosures of the residuals (:func:`residual_enclosures`)
    at the target the certificate names (its u*, x_c*, which must be the rebuilt loop's)."""
    from ..certify.checks import _residual_names

    claim = res.id
    if res.status != "pass":
        return _not_passed(claim, res.status)
    data = res.data
    for key, mine in (("u_eq", low.u_eq), ("x_c_eq", low.x_c_eq)):
        theirs = data.get(key)
        if theirs is None or not np.array_equal(np.asarray(theirs, float).ravel(), np.asarray(mine, float).ravel()):
            return ClaimCheck(claim, "failed", f"the certificate's {key} is not the target of the loop rebuilt from "
                                               "the spec")
    enc = residual_enclosures(low)
    if enc is None:
        return ClaimCheck(claim, "unchecked", "not verified: no checker yet for the residual of a controller copy "
                                              "of the nonlinearity away from 0")
    limits = equilibrium_rounding_limits(low, tol)
    for k, e in enc.items():  # the rebuilt loop's float residual is the same sum (a guard on the formulas above)
        r = np.asarray(low.residuals[k], float).reshape(-1, 1)
        if r.shape != e.shape or not np.all(np.abs(r - e.mid) <= e.rad + limits[k].reshape(-1, 1)):
            return ClaimCheck(claim, "unchecked", f"not verified: the {k} residual recomputed here is not the "
                                                  "lowered loop's (no checker for this loop's equations yet)")
    order = [k for k in _residual_names(low) if k in enc]
    bound = np.concatenate([up(np.abs(enc[k].mid) + enc[k].rad).ravel() for k in order]) if order else np.zeros(0)
    d = data.get("disturbance")
    try:
        d = np.asarray(d, float).ravel()
    except (TypeError, ValueError):
        d = None
    if d is None or d.shape != bound.shape or not np.all(np.isfinite(d)):
        return ClaimCheck(claim, "failed", f"the certificate's disturbance {data.get('disturbance')!r} is not a "
                                           f"vector of {bound.size} numbers")
    worst = float(np.max(bound)) if bound.size else 0.0
    if not np.all(bound <= d):
        i = int(np.argmax(bound - d))
        return ClaimCheck(claim, "failed", f"the carried disturbance {d[i]:.6g} (entry {i}) is below the exact "
                                           f"residual's enclosure {bound[i]:.6g}", certified=float(d[i]),
                          verified=float(bound[i]), rule="bound")
    largest = float(np.max(d, initial=0.0))
    return ClaimCheck(claim, "verified", f"every exact residual at the target is within the carried disturbance: "
                                         f"|r_i| <= {worst:.3g} (enclosed) <= d_i (largest {largest:.3g})",
                      certified=largest, verified=worst, rule="bound")


def equilibrium_rounding_limits(low, tol: dict) -> dict[str, np.ndarray]:
    """The rounding-level limits of check 0 per residual row (for the guard above)."""
    from ..certify.checks import equilibrium_limits
    from ..tolerances import Tolerances

    known = {k: v for k, v in tol.items() if k in Tolerances.__dataclass_fields__}
    try:
        tolerances = Tolerances(**known)
    except (TypeError, ValueError):  # a guard only: the defaults will do
        tolerances = Tolerances()
    return equilibrium_limits(low, tolerances)[1]


def _pbh_checker(which: str, dual: bool) -> Callable[..., ClaimCheck]:
    """Checks 5 and 6: the PBH rank test's property (stabilizable, or detectable: the dual)
    of the plant's or the augmented pair, proven by a stabilizing gain (or output
    injection) whose closed loop has a Lyapunov witness (:func:`.lyapunov.stabilizable`)."""

    def check(low, res, tol: dict, link: str) -> ClaimCheck:
        claim = res.id
        if res.status != "pass":
            return _not_passed(claim, res.status)
        if which == "plant":
            A, M, name = low.A_p, (low.C_p if dual else low.B_p), "(A_p, C_p)" if dual else "(A_p, B_p)"
        else:
            A, B, C = low.augmented_pair()
            M, name = (C, "the augmented (A, C)") if dual else (B, "the augmented (A, B)")
        A, M = np.asarray(A, float), np.atleast_2d(np.asarray(M, float))
        what = "detectable" if dual else "stabilizable"
        ok = stabilizable(A.T, M.T) if dual else stabilizable(A, M)
        if ok:
            how = "A + LC" if dual else "A + BK"
            return ClaimCheck(claim, "verified", f"{name} {what}: {how} proven Hurwitz for a gain computed here "
                                                 f"(Lyapunov witness); the certificate's margin {res.margin:.6g} is "
                                                 "the float PBH margin", certified=res.margin)
        return ClaimCheck(claim, "failed", f"{name} could not be proven {what} (no gain with a proven Lyapunov "
                                           "witness)", certified=res.margin)

    check.__name__ = f"check_{which}_{'detectable' if dual else 'stabilizable'}"
    return check


#: The checkers, by the check id without a link prefix (``<link>.decoder_hurwitz`` is
#: ``decoder_hurwitz`` of the link named ``<link>``).
CHECKERS: dict[str, Callable[..., ClaimCheck]] = {
    "equilibrium": check_equilibrium,
    "decoder_hurwitz": check_decoder_hurwitz,
    "amplitude_threshold": check_amplitude_threshold,
    "decoder_input_rank": check_decoder_input_rank,
    "iss_lmi": check_iss_lmi,
    "plant_stabilizable": _pbh_checker("plant", dual=False),
    "plant_detectable": _pbh_checker("plant", dual=True),
    "augmented_stabilizable": _pbh_checker("augmented", dual=False),
    "augmented_detectable": _pbh_checker("augmented", dual=True),
}
