"""Structural checks of THEORY section 3 (conditions 0-6): one function per check,
each returning a :class:`CheckResult`."""

from __future__ import annotations

import numpy as np

from ..linalg import invariant_zeros, pbh_modes, spectral_abscissa
from ..linalg import pencil_normal_rank_deficient as _pencil_normal_rank_deficient
from ..model import LoweredLoop
from ..tolerances import Tolerances
from .context import declared_result as _result
from .result import CheckResult

__all__ = [
    "check_equilibrium",
    "equilibrium_limits",
    "equilibrium_offset",
    "check_decoder_hurwitz",
    "check_amplitude_threshold",
    "check_decoder_input_rank",
    "check_decoder_zeros",
    "check_pbh",
    "invariant_zeros",
]


def _fmt(z: complex, tol: Tolerances) -> str:
    """Eigenvalue/zero for display: parts below tol.display_zero_rel max(1, |z|) (rounding)
    shown as 0."""
    z = complex(z)
    tiny = tol.display_zero_rel * max(1.0, abs(z))
    re = 0.0 if abs(z.real) < tiny else z.real
    return f"{re:.4g}" if abs(z.imag) < tiny else f"{re:.4g}{z.imag:+.4g}j"


def equilibrium_rounding_scale(low: LoweredLoop) -> dict[str, np.ndarray]:
    """Per row of each residual, the sum of the magnitudes of the terms whose
    floating-point sum produced it (a rounding-error analysis of check 0): the
    residual of an exact equilibrium computed in float64 is at most a small multiple
    of eps times this."""
    a = np.abs
    sensor, to_u = low.link_into("yhat"), low.link_into("u")

    def through(lk, source_mag: np.ndarray) -> np.ndarray:  # |C| |x_eq| + |D| |source| of a link's output
        return a(lk.filter[2]) @ a(lk.x_eq) + a(lk.direct) @ source_mag

    yhat_mag = through(sensor, a(low.y0))
    uc_mag = a(low.C_c) @ a(low.x_c_eq) + a(low.D_c) @ yhat_mag + a(low.u0)
    ctrl = a(low.A_c) @ a(low.x_c_eq) + a(low.B_c) @ yhat_mag + a(low.c0)
    nl = low.nonlinearity
    if low.G_c is not None and nl is not None:  # a controller copy of the nonlinearity
        ctrl = ctrl + a(low.G_c) @ (a(nl.phi_values(low.H_c @ low.x_c_eq)) + a(nl.phi0()))
    source_mag = {"y": a(low.y0), "uc": uc_mag}
    out = {"plant": a(low.B_p) @ through(to_u, uc_mag) + a(low.loop.plant.psi0()), "controller": ctrl}
    for lk in low.links:
        if lk.role.residual in low.residuals:
            A, B, _ = lk.filter
            out[lk.role.residual] = a(A) @ a(lk.x_eq) + a(B) @ source_mag[lk.role.source]
    return {k: out[k] for k in low.residuals}


def _residual_names(low: LoweredLoop) -> dict[str, str]:
    """The residuals' names in X order: x_p', each link's filter x_f', ..., x_c'."""
    return {"plant": "x_p'", **{lk.role.residual: f"x_{lk.role.symbol}'" for lk in low.state_order()},
            "controller": "x_c'"}


def equilibrium_limits(low: LoweredLoop, tol: Tolerances) -> tuple[dict[str, np.ndarray], ...]:
    """Per block of X (plant, each link's filter, controller), per row: the magnitudes m_i
    of the terms summed in row i (:func:`equilibrium_rounding_scale`), the rounding-level
    limit tol.equilibrium_rounding * n * eps * (1 + m_i) and the offset limit
    tol.equilibrium_offset_rel * (1 + m_i), n the size of the loop:
    ``(scale, rounding, offset)``."""
    scale = equilibrium_rounding_scale(low)
    n = sum(v.size for v in low.residuals.values())
    eps = np.finfo(float).eps
    rounding = {k: tol.equilibrium_rounding * n * eps * (1.0 + scale[k]) for k in low.residuals}
    offset = {k: tol.equilibrium_offset_rel * (1.0 + scale[k]) for k in low.residuals}
    return scale, rounding, offset


def equilibrium_offset(low: LoweredLoop, tol: Tolerances,
                       limits: tuple[dict[str, np.ndarray], ...] | None = None) -> np.ndarray | None:
    """The constant force at the target that every bound carries as a disturbance
    (THEORY 3.0), in the coordinates X = (x_p, x_g, x_f, x_c): componentwise
    |r_i| + its rounding-level limit.  The exact residual of the spec's numbers lies
    within that of the computed one, so it is carried even when the computed residual
    is 0 (x' = -0.2 x + u, u = -0.1 y_hat + 100 and y0 = 1000 compute 0, whose exact
    residual is -5.55e-15).  None when a residual is above the offset limit (the
    equilibrium check fails: no bound is computed).  ``limits``: those of
    :func:`equilibrium_limits`, when already computed."""
    _, rounding, offset = equilibrium_limits(low, tol) if limits is None else limits
    if not all(np.all(np.abs(r) <= offset[k]) for k, r in low.residuals.items()):
        return None
    order = _residual_names(low)  # the blocks of X
    return np.concatenate([np.abs(low.residuals[k]) + rounding[k] for k in order if k in low.residuals])


def check_equilibrium(low: LoweredLoop, tol: Tolerances) -> CheckResult:
    """Check 0: x_p = 0 with filter and controller at rest is an equilibrium.

    A residual r_i is compared with the magnitudes m_i of the terms summed in row i
    (:func:`equilibrium_rounding_scale`).  At rounding level of the computation that
    produced it, |r_i| <= equilibrium_rounding * n * eps * (1 + m_i) (n the size of the
    loop), the exact residual can still be non-zero (up to that limit); up to
    equilibrium_offset_rel * (1 + m_i) it is the rounding of set points computed in
    double precision (a u0 from a solver, typically 1e-12).  Either way every bound
    carries a constant disturbance of size |r_i| plus its rounding limit
    (:func:`equilibrium_offset`, THEORY 3.0): sound whatever its size.  A larger
    residual is a genuine constant force (most likely a wrong offset in the spec) and
    fails: with u_0 = 1e8 and psi(0) = -1e8 + 0.05 the offset limit is about 0.01, below
    the residual 0.05.  ``data["disturbance"]`` is the carried offset (None when the
    check fails), which :func:`.routes.analyse` reads.
    """
    res = {k: float(np.max(np.abs(v))) if v.size else 0.0 for k, v in low.residuals.items()}
    limits_all = equilibrium_limits(low, tol)
    scale, rounding, offset = limits_all
    ratio, ratio_rounding, limits, offset_limits = {}, {}, {}, {}
    for k, r in low.residuals.items():
        limits[k] = float(np.max(rounding[k])) if r.size else 0.0
        offset_limits[k] = float(np.max(offset[k])) if r.size else 0.0
        ratio[k] = float(np.max(np.abs(r) / offset[k])) if r.size else 0.0
        ratio_rounding[k] = float(np.max(np.abs(r) / rounding[k])) if r.size else 0.0
    bad = max(ratio, key=lambda k: ratio[k])
    ok = ratio[bad] <= 1.0
    forced = equilibrium_offset(low, tol, limits_all) if ok else None
    # margin: below rounding level, how far (1 - worst |r| / its rounding limit); else how
    # far below the offset limit (negative: a genuine force)
    worst = max(ratio_rounding.values(), default=0.0)
    margin = 1.0 - worst if worst <= 1.0 else 1.0 - ratio[bad]
    names = _residual_names(low)
    keys = [k for k in names if k in res]
    found = ", ".join(f"|{names[k]}| = {res[k]:.2e}" for k in keys) + " at x_p = 0"
    rounding_txt = "rounding-level limits " + ", ".join(f"{limits[k]:.1e}" for k in keys)
    u_txt = "; u* = " + ", ".join(f"{u:.6g}" for u in low.u_eq)
    data = dict(residuals=res, limits=limits, offset_limits=offset_limits, u_eq=low.u_eq,
                **{f"x_{lk.role.symbol}_eq": lk.x_eq for lk in low.links if lk.role.listed_empty},
                x_c_eq=low.x_c_eq, disturbance=forced)
    if not ok:
        detail = (f"the target is not an equilibrium: the {bad} derivative is {res[bad]:.3g} there, above the offset "
                  f"limit {offset_limits[bad]:.1e} of computed set points (terms of size up to "
                  f"{float(np.max(scale[bad])):.3g}): a constant force acts at the target; check the offsets "
                  f"y0/u0/psi(0). Residuals {found} ({rounding_txt}){u_txt}")
    else:
        assert forced is not None  # every residual is within its offset limit
        carried = (f"every bound carries |r| + its rounding limit as a constant disturbance (|r| <= "
                   f"{float(np.linalg.norm(forced)):.2e}, THEORY 3.0)")
        if worst <= 1.0:
            detail = f"residuals {found}, at rounding level ({rounding_txt}): {carried}{u_txt}"
        else:
            detail = (f"residuals {found}: above rounding level ({rounding_txt}) but within the offset limits "
                      + ", ".join(f"{offset_limits[k]:.1e}" for k in keys)
                      + f" of set points computed in double precision: {carried}{u_txt}")
    return _result("equilibrium", status="pass" if ok else "fail", margin=float(margin), detail=detail, data=data)


def _link(low: LoweredLoop, link: str) -> tuple[str, str, np.ndarray, np.ndarray, np.ndarray]:
    """(id prefix, matrix suffix, A, B, C) of a link's decoder filter: ids as in version 1
    for a link of an unprefixed role (the sensor's), ``<name>.*`` for the others (THEORY
    section 7); the matrices named by the link's role (A_f, B_f, C_f for the sensor's)."""
    lk = low.link(link)
    return lk.role.prefix(link), lk.role.symbol, *lk.filter


def _continuous(low: LoweredLoop, link: str, check_id: str) -> CheckResult | None:
    """A link's check when the link does not spike: skipped (the sensor link's checks are
    in every certificate; the other links' only when they spike), naming the spiking
    links' lines."""
    if low.link(link).spiking:
        return None
    others = ", ".join(f"the {lk.name} link's checks are the {lk.name}.* lines" for lk in low.spiking)
    return _result(check_id, status="skip", margin=None,
                   detail=f"the {link} link is continuous: no spike decoder on it ({others})")


def check_decoder_hurwitz(low: LoweredLoop, tol: Tolerances, link: str = "sensor") -> CheckResult:
    """Check 1: A_f Hurwitz (the filter of the link named ``link``)."""
    prefix, x, A, _, _ = _link(low, link)
    skipped = _continuous(low, link, prefix + "decoder_hurwitz")
    if skipped is not None:
        return skipped
    eig = np.linalg.eigvals(A)
    margin = -spectral_abscissa(A)
    ok = margin > tol.eig_real
    return _result(prefix + "decoder_hurwitz", status="pass" if ok else "fail",
        margin=float(margin),
        detail=f"eig(A_{x}) = {{{', '.join(_fmt(z, tol) for z in eig)}}}; margin -max Re = {margin:.4g}",
        data=dict(eigenvalues=eig))


def check_amplitude_threshold(low: LoweredLoop, tol: Tolerances, link: str = "sensor") -> CheckResult:
    """Check 2: alpha = Delta, or an equal ratio per channel (a gain kappa)."""
    prefix, x, _, _, _ = _link(low, link)
    skipped = _continuous(low, link, prefix + "amplitude_threshold")
    if skipped is not None:
        return skipped
    enc = low.link(link).encoder
    assert enc is not None  # a spiking link
    ratios = enc.ratios
    spread = np.abs(ratios[:, 0] - ratios[:, 1]) / np.max(ratios, axis=1)
    worst = float(np.max(spread))
    if worst > tol.ratio_rel:
        i = int(np.argmax(spread))
        return _result(prefix + "amplitude_threshold", status="fail",
            margin=-worst,
            detail=(f"channel {i}: alpha/Delta = {ratios[i, 0]:.6g} (positive neuron) and {ratios[i, 1]:.6g} "
                    "(negative neuron) differ: the encoder is not a gain on that channel (design error)"),
            data=dict(ratios=ratios))
    kappa = ratios[:, 0]
    unit = bool(np.all(np.abs(kappa - 1) <= tol.ratio_rel))
    return _result(prefix + "amplitude_threshold", status="pass" if unit else "warn",
        margin=float(tol.ratio_rel - worst),
        detail=("alpha = Delta for every neuron" if unit else
                "alpha/Delta equal per channel: encoder gain kappa = "
                + ", ".join(f"{k:.6g}" for k in kappa) + f" absorbed into B_{x}"),
        data=dict(kappa=kappa))


def check_decoder_input_rank(low: LoweredLoop, tol: Tolerances, link: str = "sensor") -> CheckResult:
    """Check 3: B_f full column rank (the filter of the link named ``link``)."""
    prefix, x, _, B, _ = _link(low, link)
    skipped = _continuous(low, link, prefix + "decoder_input_rank")
    if skipped is not None:
        return skipped
    s = np.linalg.svd(B, compute_uv=False)
    smin = float(s[-1]) if B.shape[0] >= B.shape[1] else 0.0
    thr = tol.rank_rel * max(1.0, float(s[0]))
    ok = smin > thr
    return _result(prefix + "decoder_input_rank", status="pass" if ok else "fail",
        margin=float(smin - thr),
        detail=(f"smallest singular value of B_{x} ({B.shape[0]}x{B.shape[1]}) = {smin:.4g} "
                f"(rank threshold {thr:.1e})"), data=dict(singular_values=s))


def check_decoder_zeros(low: LoweredLoop, tol: Tolerances, link: str = "sensor") -> CheckResult:
    """Check 4: no invariant zero of (A_f, B_f, C_f) with Re >= 0 (the filter of the link
    named ``link``)."""
    prefix, x, A, B, C = _link(low, link)
    skipped = _continuous(low, link, prefix + "decoder_zeros")
    if skipped is not None:
        return skipped
    n, m = B.shape
    if C.shape[0] < m:
        return _result(prefix + "decoder_zeros", status="fail",
                           margin=None,
                           detail=(f"the pencil is {n + C.shape[0]}x{n + m}: fewer rows than columns, so it never "
                                   f"has full column rank (C_{x} needs at least as many rows as B_{x} has columns)"))
    deficient_at = _pencil_normal_rank_deficient(A, B, C, tol=tol)
    if deficient_at is not None:
        return _result(prefix + "decoder_zeros", status="fail",
                           margin=None,
                           detail=(f"the pencil [[A_{x} - lambda I, B_{x}], [C_{x}, 0]] loses column rank at every "
                                   f"lambda (sigma_min = {deficient_at:.3g} at generic points): every lambda, "
                                   f"including Re(lambda) >= 0, is an invariant zero (e.g. B_{x} is not of full "
                                   "column rank)"))
    zeros = invariant_zeros(A, B, C, tol=tol)
    bad = [z for z in zeros if z.real >= -tol.eig_real]
    margin = float(-max(z.real for z in zeros)) if zeros.size else None
    listing = "{" + ", ".join(_fmt(z, tol) for z in zeros) + "}" if zeros.size else "none"
    if bad:
        return _result(prefix + "decoder_zeros", status="fail",
                           margin=margin, data=dict(zeros=zeros),
                           detail="invariant zero(s) in the closed right half-plane: "
                                  f"{{{', '.join(_fmt(z, tol) for z in bad)}}}; "
                                  f"all zeros: {listing}")
    return _result(prefix + "decoder_zeros", status="pass",
                       margin=margin, data=dict(zeros=zeros),
                       detail=f"invariant zeros of (A_{x}, B_{x}, C_{x}): {listing}")


def check_pbh(check_id: str, A: np.ndarray, M: np.ndarray, *, dual: bool,
              tol: Tolerances) -> CheckResult:
    """Checks 5 and 6: PBH stabilizability (dual=False) or detectability (dual=True)."""
    modes = pbh_modes(A, M, dual=dual, only_unstable=True, tol=tol)
    what = "detectable" if dual else "stabilizable"
    if not modes:
        return _result(check_id, status="pass", margin=float(-spectral_abscissa(A)),
                           detail=f"no eigenvalue with Re >= 0 (A is Hurwitz, margin {-spectral_abscissa(A):.4g}): "
                                  f"trivially {what}")
    bad = [m for m in modes if m.deficient]
    listing = "; ".join(f"lambda = {_fmt(m.eigenvalue, tol)}: sigma_min = {m.sigma_min:.3g}" for m in modes)
    margin = float(min(m.sigma_min - m.threshold for m in modes))
    data = dict(modes=[dict(eigenvalue=m.eigenvalue, sigma_min=m.sigma_min, threshold=m.threshold) for m in modes])
    if bad:
        return _result(check_id, status="fail", margin=margin, data=data,
                           detail=(f"not {what}: mode(s) " + ", ".join(_fmt(m.eigenvalue, tol) for m in bad)
                                   + f" fail the PBH rank test (threshold {bad[0].threshold:.1e}). {listing}"))
    return _result(check_id, status="pass", margin=margin, data=data,
                       detail=f"PBH rank full at every eigenvalue with Re >= 0 (threshold {modes[0].threshold:.1e}): "
                              f"{listing}")
