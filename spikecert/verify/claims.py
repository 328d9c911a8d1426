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
from .lyapunov import decay_rate_holds, full_column_rank, lmi_holds, output_gain_holds
from .rigorous import U, power_of_two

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


def _proven_rate(A, m: float | None, floor: float) -> float | None:
    """The largest of m (1 - 1e-6), m / 2 and 2 ``floor`` above ``floor`` that
    :func:`.lyapunov.decay_rate_holds` proves for A (m: the printed margin), or None."""
    if m is None or not m > floor:
        return None
    for rate in (m * (1 - 1e-6), m / 2, 2 * floor):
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


#: The checkers, by the check id without a link prefix (``<link>.decoder_hurwitz`` is
#: ``decoder_hurwitz`` of the link named ``<link>``).
CHECKERS: dict[str, Callable[..., ClaimCheck]] = {
    "decoder_hurwitz": check_decoder_hurwitz,
    "amplitude_threshold": check_amplitude_threshold,
    "decoder_input_rank": check_decoder_input_rank,
    "iss_lmi": check_iss_lmi,
}
