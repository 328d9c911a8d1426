"""The bounds of one case, behind one seam (THEORY sections 2 and 4).

:func:`analyse` computes, once per study, everything that does not depend on the
thresholds (an immutable :class:`Analysis`).  Each *route* is a function
``(Analysis, loop) -> RouteBound``:

- :func:`ebox_route`: the peak-to-peak (integrated-error, E-box) route, exact for LTI
  loops (with the Lyapunov envelope of :func:`lti_envelope`); with a nonlinearity its
  sector terms are bounded inputs closed by a small-gain fixed point (ultimate bound
  only);
- :func:`lmi_route`: the ISS LMI of the prefiltered realization (nonlinear loops), with
  the exponential envelope and, for a Lipschitz constant proven on a region only, the
  proof that trajectories stay in it.

:data:`ROUTES` is their table (each declares what it needs and why it refuses a loop);
:func:`bound_case` runs the routes that apply and takes the best sound one: the smallest
ultimate bound, the envelope of the route that has one, and the dwell time from both.
A route that finds the region assumption unproven voids every route of the case.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..cases import Case, Envelope
from ..errors import NumericalError
from ..linalg import spectral_abscissa, vector_norm
from ..model import ClosedLoop, LoweredLoop
from ..model.encoders import ClampedIntegrateAndFire
from ..model.links import BEYOND_SEED
from ..model.lowering import LoweredLink
from ..tolerances import Tolerances
from .bounds import box_response, error_response, seed_constants, spike_error_bound, spike_error_bounds
from .checks import equilibrium_offset
from .conditions import channels
from .context import CheckContext
from .kernels import exp_bound, l1_parts, peak_bound, semigroup_bounds, shifted_lyapunov
from .limsup import LimsupKernels, Refined, limsup_kernels, refine
from .linkterms import ClampTerms, clamp_kernels, clamp_terms
from .lmi import LMIProblem, LMISearch, LMISolution, search_decay_rate
from .records import (
    BoundDetails,
    EboxDetails,
    EboxTight,
    FamilySummary,
    LimsupRefinement,
    LmiDetails,
    LmiTight,
    LostCharge,
    RegionInvariance,
    RouteSummary,
    SpikeError,
    Tight,
)
from .result import BoundEntry
from .signals import ChannelSignal, response_bounds

__all__ = ["Analysis", "PeakKernels", "RouteBound", "Route", "ROUTES", "analyse", "ebox_route", "lmi_route",
           "bound_case", "bound_cases", "lti_envelope", "lti_envelope_family", "transient_solutions"]


@dataclass(frozen=True)
class PeakKernels:
    """The threshold-independent part of the E-box route: the closed loop (A, C = rows
    of x_p), the positive and negative parts of the spike-error kernels, the noise and
    disturbance responses (limsup, sup) and the peak-to-peak gains from the sector
    terms (``Pq``, scaled by their Lipschitz constants)."""

    A: np.ndarray
    C: np.ndarray
    n_p: int
    pos: np.ndarray
    neg: np.ndarray
    n_lim: np.ndarray
    n_all: np.ndarray
    d_lim: np.ndarray
    d_all: np.ndarray
    Pq: np.ndarray
    B_e: np.ndarray | None = None
    R: np.ndarray | None = None
    tol: Tolerances | None = None

    def spike(self, encoder) -> tuple[np.ndarray, np.ndarray]:
        """The link's part of the rows R = (x_p; z) against the encoder's functional:
        (limsup, all-time) (:func:`.bounds.error_response`; one number for the ideal E-box)."""
        return _response(encoder, self.pos, self.neg, self.A, self.B_e, self.R, self.tol)


def _response(encoder, pos, neg, A, B_e, R, tol) -> tuple[np.ndarray, np.ndarray]:
    """:func:`.bounds.error_response` of ``encoder``'s functional on rows R (the kernels'
    matrices are needed only by a functional that is not the ideal E-box)."""
    fn = encoder.error_functional()
    if fn.ideal:
        r = box_response(pos, neg, fn.lo, fn.hi)
        return r, r
    assert A is not None and B_e is not None and R is not None and tol is not None
    return error_response(fn, pos, neg, A=A, B=B_e, R=R, tol=tol)


@dataclass(frozen=True)
class OutputEnvelope:
    """LTI loops: what a bound on sup_t |C_p,i x_p(t)| valid from t = 0 needs, per
    channel i (THEORY 4.1, dwell time): ``peak`` >= sup_t ||C_p,i C_xp exp(At)|| and the
    y rows' E-box parts (``pos``, ``neg``) and sup-over-t responses to the noise
    (``noise``) and the disturbance (``dist``)."""

    peak: np.ndarray
    pos: np.ndarray
    neg: np.ndarray
    noise: np.ndarray
    dist: np.ndarray
    offset: np.ndarray | float = 0.0
    kernel: tuple[np.ndarray, np.ndarray, np.ndarray, Tolerances] | None = None  # (A, B_e, rows, tol)

    def reach(self, r0: float, encoder) -> np.ndarray:
        """sup_t |C_p,i x_p(t)| for |X0| <= r0: x_p(t) = C_xp exp(At) X0 + the zero-state
        response to e, w, d (and the target's constant offset, THEORY 3.0), whose y rows
        are bounded for all t by the E-box (the encoder's functional, all-time: THEORY 9.2)
        and the sup-over-t responses."""
        if encoder is None:
            spike = box_response(self.pos, self.neg, *(np.zeros(self.pos.shape[1]),) * 2)
        else:
            spike = _response(encoder, self.pos, self.neg, *(self.kernel or (None,) * 4))[1]
        return self.peak * r0 + spike + self.noise + self.dist + self.offset


def offset_response(A: np.ndarray, offset: np.ndarray | None, R: np.ndarray, tol: Tolerances) -> np.ndarray:
    """sup_t of each row of R X(t) for X' = A X + r, X(0) = 0, r a constant with
    |r_i| <= offset_i (the target's equilibrium offset, THEORY 3.0): at most
    sum_i int_0^inf |(R exp(As))_ki| ds offset_i, the peak-to-peak gains of the columns
    of the identity; zeros without an offset."""
    if offset is None:
        return np.zeros(R.shape[0])
    return peak_bound(A, np.eye(A.shape[0]), R, tol=tol) @ offset


def output_envelope(low: LoweredLoop, noise, dist, tol: Tolerances,
                    offset: np.ndarray | None = None) -> OutputEnvelope | None:
    """:class:`OutputEnvelope` of an LTI loop (None when a semigroup bound of a row
    cannot be found; the dwell time then uses the envelope on |x_p|)."""
    blk = low.linear_blocks()
    A, B_w, B_d, B_e = blk["A"], blk["B_w"], blk["B_d"], blk["B_e"]
    Cy = np.vstack([lk.rows for lk in low.spiking])
    alpha = -spectral_abscissa(A)
    peaks = []
    for row in Cy:
        cands = semigroup_bounds(A, row[None, :], alpha=alpha, tol=tol)  # each c exp(-sigma t) <= c
        if not cands:
            return None
        peaks.append(min(c for c, _ in cands))
    pos, neg = l1_parts(A, B_e, Cy @ A, tol=tol)
    D = Cy @ B_e  # a row that reads a filter state sees the spike error directly (atom at s = 0)
    pos, neg = pos + np.maximum(D, 0), neg + np.maximum(-D, 0)
    n_all = response_bounds(A, B_w, Cy, list(noise), tol=tol)[1]
    d_all = response_bounds(A, B_d, Cy, list(dist), tol=tol)[1] if B_d.size and np.any(B_d) else np.zeros(len(Cy))
    return OutputEnvelope(peak=np.array(peaks), pos=pos, neg=neg, noise=n_all, dist=d_all,
                          offset=offset_response(A, offset, Cy, tol), kernel=(A, B_e, Cy, tol))


@dataclass(frozen=True)
class EncodedKernels:
    """LTI loops outside the seed's structure (a spiking link into the plant, or no sensor
    filter): the E-box bounds of
    every encoded signal s = S X + N w about its value at the target (the rows of all
    spiking links, stacked), for the dwell time once the transient has decayed:
    limsup |s_i - s_i*| <= box(pos, neg) + noise + dist + direct, ``direct`` = |N| sup|w|
    (the noise that reaches s without dynamics)."""

    pos: np.ndarray
    neg: np.ndarray
    noise: np.ndarray
    dist: np.ndarray
    direct: np.ndarray
    offset: np.ndarray
    forced: np.ndarray | float = 0.0  # the response to the target's constant offset (THEORY 3.0)
    kernel: tuple[np.ndarray, np.ndarray, np.ndarray, Tolerances] | None = None  # (A, B_e, rows, tol)

    def reach(self, encoder) -> np.ndarray:
        """limsup |s_i - s_i*| (the encoder's functional in the limsup: THEORY 9.2)."""
        spike = _response(encoder, self.pos, self.neg, *(self.kernel or (None,) * 4))[0]
        return spike + self.noise + self.dist + self.direct + self.forced


def encoded_kernels(low: LoweredLoop, noise, dist, tol: Tolerances,
                    offset: np.ndarray | None = None) -> EncodedKernels:
    """:class:`EncodedKernels` of an LTI loop."""
    blk = low.linear_blocks()
    A, B_w, B_d, B_e = blk["A"], blk["B_w"], blk["B_d"], blk["B_e"]
    S = np.vstack([lk.rows for lk in low.spiking])
    pos, neg = l1_parts(A, B_e, S @ A, tol=tol)
    D = S @ B_e
    pos, neg = pos + np.maximum(D, 0), neg + np.maximum(-D, 0)
    n_lim = response_bounds(A, B_w, S, list(noise), tol=tol)[0]
    d_lim = response_bounds(A, B_d, S, list(dist), tol=tol)[0] if B_d.size and np.any(B_d) else np.zeros(len(S))
    w_sup = np.array([c.sup for c in noise])
    N = np.vstack([lk.noise for lk in low.spiking])
    return EncodedKernels(pos=pos, neg=neg, noise=n_lim, dist=d_lim, direct=np.abs(N) @ w_sup,
                          offset=np.concatenate([lk.offset for lk in low.spiking]),
                          forced=offset_response(A, offset, S, tol), kernel=(A, B_e, S, tol))


@dataclass(frozen=True)
class Analysis:
    """What the per-case bounds need from the threshold-independent part; built once by
    :func:`analyse`, never modified.

    Attributes
    ----------
    low, noise, dist, tol
        The lowered loop, its analysed signals, the tolerances.
    t_ref
        Where the envelope should be tight (start of the metric window).
    r0, x0s
        Largest initial deviation |X0| of the spec's initial conditions, and all of them
        (rows); None without a [simulation] table.
    local_regions
        phi_j whose Lipschitz constant is proven on a region only: j -> (lo, hi).
    peak
        The E-box route's kernels.
    lmi_problem, filtered_noise, v_search
        Nonlinear loops: the bound LMI of the prefiltered realization, the filtered
        noise (limsup, sup) at the controller's input, and the decay-rate search when
        v is its only input group (the minimiser then does not depend on the case).
    lti_family
        LTI loops: the envelope family's bounds on ||C_xp exp(A t)|| (primary pair,
        further pairs) of :func:`lti_envelope_family`, shared by every case.
    v_transient
        With ``v_search``: the verified solutions of :func:`transient_solutions` (further
        envelope terms with small transient constants), shared by every case.
    limsup, limsup_note
        The integrals of the periodic-offset and rate-limited refinements of the ultimate
        bound (:mod:`.limsup`, THEORY 4.2), or None and why they do not apply.
    offset, offset_rows, offset_y
        The target's constant offset, a disturbance every bound carries
        (:func:`.checks.equilibrium_offset`, THEORY 3.0: |r| plus its rounding limit,
        also where the computed residual is 0), and the sup over t of its response on the
        E-box route's rows (x_p; z) and on the rows of y (C_p x_p, for the limsup
        refinements).  None only for a context without an equilibrium result whose
        residual is above the offset limit (no bound is computed then).
    outputs
        LTI loops: the per-output envelope of the dwell time from t = 0
        (:class:`OutputEnvelope`), when the spec has initial conditions.
    """

    low: LoweredLoop
    noise: tuple[ChannelSignal, ...]
    dist: tuple[ChannelSignal, ...]
    tol: Tolerances
    t_ref: float
    r0: float | None
    x0s: np.ndarray | None
    local_regions: dict[int, tuple[float, float]]
    peak: PeakKernels
    lmi_problem: LMIProblem | None = None
    filtered_noise: tuple[np.ndarray, np.ndarray] | None = None
    v_search: LMISearch | None = None
    lti_family: tuple[tuple[float, float], tuple[tuple[float, float], ...]] | None = None
    v_transient: tuple[LMISolution, ...] = ()
    limsup: LimsupKernels | None = None
    limsup_note: str = ""
    outputs: OutputEnvelope | None = None
    encoded: EncodedKernels | None = None
    offset: np.ndarray | None = None
    offset_rows: np.ndarray | None = None
    offset_y: np.ndarray | None = None

    @property
    def lti(self) -> bool:
        return self.low.nonlinearity is None


@dataclass(frozen=True)
class RouteBound:
    """What one route found for one case.

    ``ultimate`` (limsup |x_p|) and ``envelope`` are None where the route gives none
    (``failure`` says why); ``voids_case``: the route proved that no route's bound holds
    (e.g. trajectories may leave the region where the Lipschitz constant is proven).
    ``tight`` and ``details``: the route's records (:class:`~spikecert.certify.records.EboxTight`
    and :class:`~spikecert.certify.records.EboxDetails` for the E-box route,
    :class:`~spikecert.certify.records.LmiTight` and :class:`~spikecert.certify.records.LmiDetails`
    for the LMI route).
    """

    route: str
    ultimate: float | None
    per_component: np.ndarray | None
    envelope: dict | None
    tight: EboxTight | LmiTight
    details: EboxDetails | LmiDetails
    failure: str | None = None
    voids_case: bool = False


def _bound_groups(low: LoweredLoop) -> list[tuple[str, np.ndarray]]:
    """Input groups of the prefiltered realization, named by the signal they perturb:
    ``v`` = C_f x_fw - y_hat_e at the controller input (the filtered noise minus the spike
    error of the link into it, if it spikes; the noise itself when the controller reads
    y), ``v<signal>`` the spike error of each other spiking link at its destination
    (``vu`` = -u_hat_e at the plant input) and ``d``.

    One group for v is as tight as separate groups for its two parts: inputs that
    enter through the same matrix combine as 1/mu = 1/mu_1 + 1/mu_2, and
    min mu_1 S_1^2 + mu_2 S_2^2 over that constraint is mu (S_1 + S_2)^2.
    """
    blk = low.linear_blocks()
    out = [("v", blk["B_v"])]
    out += [(f"v{lk.role.destination}", low.perturbation(lk.role.destination)) for lk in low.spiking
            if lk.role.destination != "yhat"]
    if blk["B_d"].size and np.any(blk["B_d"]):
        out.append(("d", blk["B_d"]))
    return out


def _bound_inputs(low: LoweredLoop) -> list[np.ndarray]:
    """The matrices of :func:`_bound_groups`, in order."""
    return [B for _, B in _bound_groups(low)]


def _sector_rows(low: LoweredLoop) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The E-box route's rows R = (x_p; z = H X), the sector terms' input columns G
    and their Lipschitz constants L."""
    blk = low.linear_blocks()
    chans = low.nonlinear_channels()
    A, C = blk["A"], blk["C_xp"]
    Hq = np.array([c["H"] for c in chans]).reshape(len(chans), A.shape[0])
    Gq = np.array([c["G"] for c in chans]).reshape(len(chans), A.shape[0]).T
    Lq = np.array([c["L"] for c in chans])
    return np.vstack([C, Hq]), Gq, Lq


def _peak_kernels(low: LoweredLoop, noise, dist, tol: Tolerances) -> PeakKernels:
    blk = low.linear_blocks()
    A, C = blk["A"], blk["C_xp"]
    R, Gq, Lq = _sector_rows(low)
    chans = low.nonlinear_channels()
    pos, neg = l1_parts(A, blk["B_e"], R @ A, tol=tol)
    n_lim, n_all = response_bounds(A, blk["B_w"], R, list(noise), tol=tol)
    if blk["B_d"].size and np.any(blk["B_d"]):
        d_lim, d_all = response_bounds(A, blk["B_d"], R, list(dist), tol=tol)
    else:
        d_lim = d_all = np.zeros(R.shape[0])
    Pq = peak_bound(A, Gq, R, tol=tol) * Lq[None, :] if chans else np.zeros((R.shape[0], 0))
    return PeakKernels(A=A, C=C, n_p=C.shape[0], pos=pos, neg=neg, n_lim=n_lim, n_all=n_all, d_lim=d_lim,
                       d_all=d_all, Pq=Pq, B_e=blk["B_e"], R=R, tol=tol)


def analyse(ctx: CheckContext) -> Analysis:
    """The threshold-independent part of every case's bounds (raises
    :class:`NumericalError` when a kernel cannot be bounded soundly)."""
    low, tol = ctx.low, ctx.tol
    x0s = ctx.initial_deviations
    # One norm per vector, exactly as the simulator computes |X0| (a row-wise norm can differ by an ulp).
    r0 = float(max(np.linalg.norm(x) for x in x0s)) if x0s is not None else None
    peak = _peak_kernels(low, ctx.noise, ctx.dist, tol)
    eq = ctx.results.get("equilibrium")  # its check computed the carried offset once
    offset = equilibrium_offset(low, tol) if eq is None else eq.data.get("disturbance")
    offset_rows = None if offset is None else offset_response(peak.A, offset, _sector_rows(low)[0], tol)
    seed = low.seed_structure  # the refinements of THEORY 4.2 are stated for it
    offset_y = None if offset is None or not seed else offset_response(peak.A, offset, low.C_p @ peak.C, tol)
    if seed:
        limsup, limsup_note = limsup_kernels(low, *_sector_rows(low), ctx.noise, ctx.dist, tol)
    else:
        limsup, limsup_note = None, ("the periodic-offset and rate-limited refinements are implemented for a spiking "
                                     f"sensor link alone (this loop has {BEYOND_SEED}): the E-box bound is used as it "
                                     "is")
    an = Analysis(low=low, noise=ctx.noise, dist=ctx.dist, tol=tol, t_ref=ctx.t_ref, r0=r0, x0s=x0s,
                  local_regions=ctx.local_regions, peak=peak, limsup=limsup, limsup_note=limsup_note,
                  offset=offset, offset_rows=offset_rows, offset_y=offset_y)
    if an.lti:
        outputs = output_envelope(low, ctx.noise, ctx.dist, tol, offset) if r0 is not None else None
        # THEORY 7: the dwell time of a loop not of the seed's structure also bounds each
        # encoded row by its own E-box bound (the seed's rests on the bound on x_p)
        encoded = None if seed else encoded_kernels(low, ctx.noise, ctx.dist, tol, offset)
        return replace(an, lti_family=lti_envelope_family(peak.A, peak.C, an.t_ref, tol), outputs=outputs,
                       encoded=encoded)
    blk = low.linear_blocks()
    problem = LMIProblem(blk["A"], channels(low), _bound_inputs(low), blk["C_xp"], tol=tol)
    into = low.link_into("yhat")
    if into.n_x:
        filtered = response_bounds(*into.filter, list(ctx.noise), tol=tol)
    else:  # the controller reads y: the noise itself is at its input
        w_sup = np.array([c.sup for c in ctx.noise])
        filtered = (w_sup, w_sup)
    v_search = None
    v_transient: tuple[LMISolution, ...] = ()
    if len(problem.Bs) == 1:
        # One input group: the minimiser does not depend on its size; solve once.  The
        # transient solutions neither: each case only scales its b (mu S^2 / lambda).
        v_search = search_decay_rate(problem, 2 * -spectral_abscissa(problem.A), weights=np.ones(1))
        v_transient = transient_solutions(problem, v_search, np.ones(1))
    return replace(an, lmi_problem=problem, filtered_noise=filtered, v_search=v_search, v_transient=v_transient)


#: Further LMI envelope terms (:func:`transient_solutions`): the dissipation LMI solved
#: for a small transient constant at the TRANSIENT_RATES largest verified decay rates of
#: the search, with the weights kappa = 10^j T0 / M0, j in TRANSIENT_LOG_WEIGHTS (T0, M0:
#: lambda_max(P) and sum w mu of the search's best solution, which balance at j = 0).
#: Fixed numbers of the selection: each solution is re-verified, whatever they are.
TRANSIENT_RATES = 2
TRANSIENT_LOG_WEIGHTS = (-5, -4, -3, -2, -1, 0)


def transient_solutions(problem: LMIProblem, search: LMISearch, weights: np.ndarray) -> tuple[LMISolution, ...]:
    """Verified solutions of the bound LMI with small transient constants
    (:meth:`LMIProblem.transient`), each a certified envelope term with its own b
    (THEORY 4.1): the decay-rate search minimises the ultimate bound, and its solutions'
    c = sqrt(||C P^-1 C'|| lambda_max P) can be far above the best transient constant
    the same LMI admits (on the reference example 71 against 8-20).  Only the first
    solver attempt is used; a point that does not re-verify is dropped, never used."""
    best = search.best
    if best is None or best.p_max is None or best.mu is None:
        return ()
    lams = sorted({float(s.lam) for s in search.tried if s.verified})[-TRANSIENT_RATES:]
    w = np.asarray(weights, float)
    w = w / w.max() if w.size and w.max() > 0 else w
    fit = float(np.dot(w, best.mu)) if best.mu.size else 0.0
    kappas = [10.0 ** j * best.p_max / fit for j in TRANSIENT_LOG_WEIGHTS] if fit > 0 else [0.0]
    out = [problem.transient(lam, kappa, weights) for lam in lams for kappa in kappas]
    return tuple(s for s in out if s.verified)


def ebox_route(an: Analysis, loop: ClosedLoop | None) -> RouteBound:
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
    E-box bound itself, it holds for all t (``all``), and the envelope family's decay
    comes from :func:`lti_envelope_family` (every term shares that b).

    The ultimate bound then gets the refinements of THEORY 4.2 (:func:`.limsup.refine`):
    channels that keep one sign once the transient has decayed (an output offset) fire
    periodically, and every channel's spikes are rate-limited by its charge.  The
    envelope keeps the E-box bound, which holds for all t.
    """
    pk = an.peak
    n_p = pk.n_p
    if loop is None:
        spike = spike_all = np.zeros(pk.pos.shape[0])
    else:  # the encoder's functional: the E-box, or a leaky encoder's (THEORY 9.2; + sup|K| |Xi(0)| from t = 0)
        spike, spike_all = pk.spike(loop.spike_encoder)
    forced = np.zeros(pk.pos.shape[0]) if an.offset_rows is None else an.offset_rows  # THEORY 3.0
    other_lim = pk.n_lim + pk.d_lim + forced
    r_lim = spike + other_lim
    r_all = spike_all + pk.n_all + pk.d_all + forced
    tight = EboxTight(x_p_spike_part=spike[:n_p], x_p_noise_limsup=pk.n_lim[:n_p], x_p_noise_sup=pk.n_all[:n_p],
                      x_p_disturbance_limsup=pk.d_lim[:n_p], x_p_disturbance_sup=pk.d_all[:n_p],
                      x_p_equilibrium_offset_sup=None if an.offset_rows is None else forced[:n_p])
    lti = pk.Pq.shape[1] == 0
    if loop is not None and isinstance(loop.spike_encoder, ClampedIntegrateAndFire):
        return _clamp_ebox(an, loop, tight, spike, r_lim, r_all)
    closure = _no_closure(n_p) if lti else _closure(pk)
    if not lti and closure(r_lim) is None:
        why = _closure_failure(pk)
        return RouteBound("ebox", None, None, None, tight, details=EboxDetails(peak_route=why), failure=why)
    leaky = loop is not None and not loop.spike_encoder.error_functional().ideal
    refined = None if leaky else _refined(an, loop, closure, other_lim)
    refinement = None
    if leaky:
        refinement = LimsupRefinement(applied=False, reason=LEAK_REFINEMENT_REFUSED)
    elif refined is not None:
        ebox_lim = closure(r_lim)
        assert ebox_lim is not None  # checked above
        refinement = _refinement_summary(refined, float(np.linalg.norm(ebox_lim[0][:n_p])))
        r_lim = refined.spike_rows + other_lim
        tight = replace(tight, x_p_spike_part_refined=refined.spike_rows[:n_p], y_deviation_limsup=refined.y_deviation)
    elif an.limsup_note and loop is not None:
        refinement = LimsupRefinement(applied=False, reason=an.limsup_note)
    closed = closure(r_lim)
    assert closed is not None  # the refined rows are below the E-box rows, which close
    x_lim, zeta = closed
    tight = replace(tight, x_p_componentwise_limsup=x_lim)
    ultimate = vector_norm(x_lim)  # scaled: a finite componentwise bound of 1e307 has a finite norm
    if lti:
        fam = an.lti_family if an.lti_family is not None else lti_envelope_family(pk.A, pk.C, an.t_ref, an.tol)
        (c, sigma), further = fam
        b = vector_norm(r_all)
        route = "exact LTI E-box bound" + ("" if refined is None else _refined_words(refined))
        if an.outputs is not None and an.r0 is not None and loop is not None:
            tight = replace(tight, y_reach_all=an.outputs.reach(an.r0, loop.spike_encoder))
        return RouteBound("ebox", ultimate=ultimate, per_component=x_lim,
                          envelope=dict(c=c, sigma=sigma, b=b, terms=[(ck, sk, b) for ck, sk in further]),
                          tight=tight, details=EboxDetails(peak_route=route, limsup_refinement=refinement))
    tight = replace(tight, sector_terms_limsup=zeta)
    M = pk.Pq[n_p:]
    rho = float(np.max(np.abs(np.linalg.eigvals(M))))
    summary = f"E-box route with small-gain closure over {M.shape[0]} sector term(s), spectral radius {rho:.4g}"
    if refined is not None:
        summary += _refined_words(refined)
    return RouteBound("ebox", ultimate=ultimate, per_component=x_lim, envelope=None,
                      tight=tight, details=EboxDetails(peak_route=summary, limsup_refinement=refinement))


#: Why the limsup refinements of THEORY 4.2 are not applied to a leaky encoder (9.2, 9.8).
LEAK_REFINEMENT_REFUSED = ("leaky encoder: the sawtooth refinement assumes linear charging and a kernel integrating "
                           "to zero (THEORY 9.2); the one-sided box and the rate-limited refinement with the leak's "
                           "dwell time are not implemented yet: the bound of H + a K against the potentials' box is "
                           "used as it is")


#: Why the limsup refinements of THEORY 4.2 are refused for a clamped encoder (THEORY 9.8).
CLAMP_NO_REFINEMENT = ("the clamp holds the potential at 0 for tau_r, so the period does not charge linearly, and "
                       "the lost charge is a first-order bias: the limsup refinements (THEORY 4.2) are not applied")


def _clamp_ebox(an: Analysis, loop: ClosedLoop, tight: EboxTight, spike: np.ndarray, r_lim: np.ndarray,
                r_all: np.ndarray) -> RouteBound:
    """The E-box route of an LTI loop whose encoder clamps (THEORY 9.1.4): the ideal box
    plus the lost charge, whose all-time bound on the encoded rows is the fixed point of
    Lemma 9.0.2 from the initial set (:func:`.linkterms.clamp_terms`); no fixed point
    closed is no bound.  The envelope's decay is the ideal one, its offset b the ideal
    all-time bound plus the lost charge's at the closed fixed point; the limsup bound adds
    the lost charge at the limsup iterate; the refinements of THEORY 4.2 are refused."""
    pk, n_p = an.peak, an.peak.n_p
    enc = loop.spike_encoder
    assert isinstance(enc, ClampedIntegrateAndFire)

    def refused(why: str, lost: LostCharge) -> RouteBound:
        return RouteBound("ebox", None, None, None, tight, details=EboxDetails(peak_route=why, lost_charge=lost),
                          failure=why)

    if pk.Pq.shape[1] != 0:
        why = ("the clamp's lost charge is certified for LTI loops only (THEORY 9.1.4; with sector terms its closure "
               "is not implemented)")
        return refused(why, LostCharge(status="not computed: the loop is not LTI"))
    if an.outputs is None or an.r0 is None:
        why = ("the clamp's lost charge is bounded by a fixed point from the initial set (THEORY 9.1.4), which needs "
               "the spec's initial conditions ([simulation] initial_conditions)")
        return refused(why, LostCharge(status="not computed: no initial conditions"))
    terms = _clamp_terms(an, loop)
    lost = _lost_charge(terms)
    if not terms.closure.closed:
        why = (f"the clamp's lost-charge fixed point does not close from |X0| <= {an.r0:.4g} ({terms.closure.status} "
               f"after {terms.closure.rounds} rounds, THEORY 9.1.4): no bound")
        return refused(why, lost)
    assert terms.y_all is not None and terms.x_p_all is not None and terms.x_p_limsup is not None
    x_lim = r_lim[:n_p] + terms.x_p_limsup
    x_all = r_all[:n_p] + terms.x_p_all
    (c, sigma), further = an.lti_family if an.lti_family is not None else \
        lti_envelope_family(pk.A, pk.C, an.t_ref, an.tol)
    b = vector_norm(x_all)
    tight = replace(tight, x_p_componentwise_limsup=x_lim, y_reach_all=terms.y_all)
    route = (f"exact LTI E-box bound with the clamp's lost charge (THEORY 9.1.4: fixed point closed in "
             f"{terms.closure.rounds} rounds from |X0| <= {an.r0:.4g}, certified initial radius "
             f"{_radius_words(terms.radius)})")
    return RouteBound("ebox", ultimate=vector_norm(x_lim), per_component=x_lim,
                      envelope=dict(c=c, sigma=sigma, b=b, terms=[(ck, sk, b) for ck, sk in further]),
                      tight=tight, details=EboxDetails(peak_route=route, lost_charge=lost,
                                                       limsup_refinement=LimsupRefinement(
                                                           applied=False, reason=CLAMP_NO_REFINEMENT)))


def _radius_words(radius: float | None) -> str:
    return "not computed" if radius is None else f"{radius:.4g}"


def _clamp_terms(an: Analysis, loop: ClosedLoop) -> ClampTerms:
    """The clamp's lost charge of a case (:func:`.linkterms.clamp_terms`) on the encoded
    rows S and the rows of x_p, from the ideal all-time reach of the encoded rows
    (:class:`OutputEnvelope`) and their ideal limsup forcing (:class:`EncodedKernels`)."""
    low, tol = an.low, an.tol
    enc = loop.spike_encoder
    assert isinstance(enc, ClampedIntegrateAndFire) and an.outputs is not None and an.r0 is not None
    blk = low.linear_blocks()
    S = np.vstack([lk.rows for lk in low.spiking])
    ck = clamp_kernels(blk["A"], blk["B_e"], S, an.peak.C, enc.refractory, tol)
    encoded = an.encoded if an.encoded is not None else encoded_kernels(low, an.noise, an.dist, tol, an.offset)
    w_sup = np.array([c.sup for c in an.noise])
    direct = np.concatenate([np.abs(lk.noise) @ w_sup for lk in low.spiking])
    rest_all = an.outputs.reach(0.0, enc)
    rest_lim = encoded.reach(enc) - encoded.direct
    offset = np.concatenate([lk.offset for lk in low.spiking])
    return clamp_terms(ck, refractory=enc.refractory, thresholds=enc.thresholds, offset=offset, direct=direct,
                       peak=an.outputs.peak, rest_all=rest_all, rest_lim=rest_lim, r0=an.r0, tol=tol)


def _lost_charge(terms: ClampTerms) -> LostCharge:
    fp = terms.closure
    return LostCharge(status=fp.status, rounds=fp.rounds, margin=fp.margin if math.isfinite(fp.margin) else None,
                      initial_radius=terms.r0, certified_radius=terms.radius, y_all=terms.y_all,
                      y_limsup=terms.y_limsup, x_p_all=terms.x_p_all, x_p_limsup=terms.x_p_limsup)


def _no_closure(n_p: int):
    """LTI rows: the x_p rows are their own limsup bound (no sector terms)."""
    def close(r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return r[:n_p], np.zeros(0)
    return close


def _closure(pk: PeakKernels):
    """The small-gain closure of the sector terms: zeta = (I - M)^-1 r_z (limsup |z|)
    and x_lim = r_x + P_xq zeta, or None when it does not close (spectral radius of
    M >= 1, or a fixed point that rounding made negative or not finite)."""
    n_p = pk.n_p
    M = pk.Pq[n_p:]
    rho = float(np.max(np.abs(np.linalg.eigvals(M))))

    def close(r: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        if rho >= 1:
            return None
        zeta = np.linalg.solve(np.eye(M.shape[0]) - M, r[n_p:])
        if np.any(zeta < 0) or not np.all(np.isfinite(zeta)):  # (I - M)^-1 >= 0 in exact arithmetic
            return None
        return r[:n_p] + pk.Pq[:n_p] @ zeta, zeta
    return close


def _closure_failure(pk: PeakKernels) -> str:
    M = pk.Pq[pk.n_p:]
    rho = float(np.max(np.abs(np.linalg.eigvals(M))))
    if rho >= 1:
        return f"small-gain closure fails: spectral radius {rho:.4g} >= 1 (LMI bound used)"
    return ("small-gain closure not computed: its fixed point came out negative or not finite "
            "(ill-conditioned I - M; LMI bound used)")


def _refined(an: Analysis, loop: ClosedLoop | None, closure, other_lim: np.ndarray) -> Refined | None:
    """The limsup refinements of the case (THEORY 4.2), or None where they do not apply
    or improve nothing."""
    if loop is None or an.limsup is None:
        return None
    pk = an.peak
    return refine(an.limsup, y0=an.low.y0, encoder=loop.spike_encoder, pos=pk.pos, neg=pk.neg, noise=an.noise,
                  limsup=closure, other_rows=other_lim, tol=an.tol,
                  y_other=0.0 if an.offset_y is None else an.offset_y)


def _refinement_method(route: RouteBound) -> str:
    """The method's note on the limsup refinements the winning route used (THEORY 4.2)."""
    ref = route.details.limsup_refinement if isinstance(route.details, EboxDetails) else None
    if ref is None or not ref.applied:
        return ""
    parts = []
    if ref.offset_channels:
        parts.append("periodic offset " + ", ".join(f"y_{i}" for i in ref.offset_channels))
    if ref.rate_channels:
        parts.append("rate-limited " + ", ".join(f"y_{i}" for i in ref.rate_channels))
    return "; ultimate bound refined (" + "; ".join(parts) + ")"


def _refinement_summary(ref: Refined, ebox_ultimate: float) -> LimsupRefinement:
    off, rate = list(ref.offset_channels), list(ref.rate_channels)
    return LimsupRefinement(applied=True, offset_channels=tuple(i + 1 for i in off),
                            lower_bound_abs_y=tuple(float(ref.m[i]) for i in off),
                            period_bound=tuple(float(ref.period[i]) for i in off),
                            derivative_bound=tuple(float(ref.derivative[i]) for i in off),
                            rate_channels=tuple(i + 1 for i in rate),
                            limsup_abs_y_bound=tuple(float(ref.y_sup[i]) for i in rate), rounds=ref.rounds,
                            ebox_ultimate_bound=ebox_ultimate)


def _refined_words(ref: Refined) -> str:
    parts = []
    if ref.offset_channels:
        parts.append("periodic-offset refinement on " + ", ".join(f"y_{i + 1}" for i in ref.offset_channels))
    if ref.rate_channels:
        parts.append("rate-limited refinement on " + ", ".join(f"y_{i + 1}" for i in ref.rate_channels))
    return "; " + "; ".join(parts) + f" ({ref.rounds} fixed-point rounds)"


#: Smallest objective weight of an LMI input group relative to the largest, for loops
#: whose link into the plant spikes (:func:`lmi_route`): a group weighted near zero lets its
#: mu grow without bound, and Clarabel then ends "optimal_inaccurate" at every decay rate
#: (on the manipulator with that link spiking, at weights (0.03, 1); 0.1 solves).
LMI_WEIGHT_FLOOR = 0.1


def lmi_route(an: Analysis, loop: ClosedLoop | None) -> RouteBound:
    """ISS-LMI bounds of the prefiltered realization (v = C_f x_fw - y_hat_e, d):
    ultimate bound and envelope from the verified solutions of the decay-rate search."""
    low, tol, problem = an.low, an.tol, an.lmi_problem
    assert problem is not None and an.filtered_noise is not None  # nonlinear loops only (analyse)
    # each link's decoded spike error, bounded at its destination (zero for the baseline)
    spikes = {lk.role.destination: np.zeros(lk.filter[2].shape[0]) for lk in low.links}
    spikes_lim = dict(spikes)  # limsup: a leaky encoder's sup|K| |Xi(0)| term vanishes (THEORY 9.2)
    for lk in low.spiking:
        enc = None if loop is None else loop.link(lk.name).encoder
        if enc is not None:
            spikes_lim[lk.role.destination], spikes[lk.role.destination] = spike_error_bounds(low, enc, tol=tol,
                                                                                              link=lk.name)
    spike, spike_lim = spikes["yhat"], spikes_lim["yhat"]
    d_sup = np.array([c.sup for c in an.dist])
    nf_lim, nf_all = an.filtered_noise
    S_all, S_lim = [], []
    for name, _ in _bound_groups(low):
        if name == "v":  # the controller input: the filtered noise and its link's spike error
            S_all.append(np.linalg.norm(spike + nf_all))
            S_lim.append(np.linalg.norm(spike_lim + nf_lim))
        elif name == "d":
            S_all.append(np.linalg.norm(d_sup))
            S_lim.append(np.linalg.norm(d_sup))
        else:  # another link's destination: its spike error alone
            S_all.append(np.linalg.norm(spikes[name[1:]]))
            S_lim.append(np.linalg.norm(spikes_lim[name[1:]]))
    w_all = np.array(S_all) ** 2
    # The search's objective weights: S_g^2, each at least LMI_WEIGHT_FLOOR of the largest
    # for a loop not of the seed's structure (any weights give a sound bound, evaluated
    # with the true S_g; they steer which solution is found).
    seed = low.seed_structure
    w_obj = w_all if seed or not w_all.size else np.maximum(w_all, LMI_WEIGHT_FLOOR * w_all.max())
    w_groups = w_all  # the groups of the LMI, without the offset

    r_sq = 0.0 if an.offset is None else float(np.linalg.norm(an.offset)) ** 2

    def with_offset(sol: LMISolution) -> LMISolution:
        return _offset_solution(sol, r_sq, w_groups, tol)

    if an.offset is not None:  # the target's constant offset: one more term of every bound (THEORY 3.0)
        S_all.append(np.linalg.norm(an.offset))
        S_lim.append(np.linalg.norm(an.offset))
        w_all = np.array(S_all) ** 2
    error = low.link_into("yhat").role.error
    tight = LmiTight(controller_input=SpikeError(error, spike, vector_norm(spike)), filtered_noise_limsup=nf_lim,
                     filtered_noise_sup=nf_all,
                     others=tuple(SpikeError(lk.role.error, spikes[lk.role.destination],
                                             vector_norm(spikes[lk.role.destination]))
                                  for lk in low.spiking if lk.role.destination != "yhat"))
    search = an.v_search if an.v_search is not None else search_decay_rate(
        problem, 2 * -spectral_abscissa(problem.A), weights=w_obj)
    transient = an.v_transient if an.v_search is not None else None
    solved = search  # as solved, for the further solutions it seeds (transient_solutions)
    if an.offset is not None:
        search = replace(search, best=None if search.best is None else with_offset(search.best),
                         tried=tuple(with_offset(t) for t in search.tried))
        transient = None if transient is None else tuple(with_offset(t) for t in transient)
    if not search.verified:
        why = search.failure_message()
        if an.local_regions:
            detail = ("the Lipschitz bound holds on a region only, and without a verified "
                      f"bound LMI ({why}) nothing proves that trajectories stay in it")
            return RouteBound("lmi", None, None, None, tight, details=LmiDetails(region_invariance=RegionInvariance(
                proven=False, detail=detail)), failure=detail, voids_case=True)
        return RouteBound("lmi", None, None, None, tight, details=LmiDetails(),
                          failure=f"ISS-LMI route: the bound LMI has no verified solution ({why})")
    s = search.best
    assert s is not None  # a verified search has a best solution
    invariance = None
    if an.local_regions:
        invariance = _region_invariance(an, search, w_all, None if an.offset is None else with_offset)
        if not invariance.proven:
            return RouteBound("lmi", None, None, None, tight, details=LmiDetails(region_invariance=invariance),
                              failure=invariance.detail, voids_case=True)
    ult = float(np.sqrt(s.bound_sq(np.array(S_lim) ** 2)))
    if transient is None:
        transient = transient_solutions(problem, solved, w_obj)
        if an.offset is not None:
            transient = tuple(with_offset(t) for t in transient)
    direct = None
    rows = np.vstack([lk.rows for lk in low.spiking])  # the encoded rows of every spiking link
    if not seed:  # THEORY 7: each encoded row bounded by the LMI; a row that reads y_hat sees v directly
        direct = np.concatenate([_direct_v(low, lk, spike + nf_all) for lk in low.spiking])
        settle_lim = s.bound_sq(np.array(S_lim) ** 2) / s.output_gain if s.output_gain else math.inf
        tight = replace(tight, s_reach_lim=np.sqrt(problem.row_gains(s, rows) * settle_lim) + np.concatenate(
            [_direct_v(low, lk, spike_lim + nf_lim) for lk in low.spiking]))
    if an.r0 is not None:
        reach = _lmi_output_reach(problem, (*search.tried, *transient), w_all, an, rows=rows)
        tight = replace(tight, y_reach_all=reach if direct is None else reach + direct)
    return RouteBound("lmi", ultimate=ult, per_component=None,
                      envelope=_tightest_envelope(search, w_all, an, transient), tight=tight,
                      details=LmiDetails(decay_rate=s.lam, mu=s.mu, output_gain=s.output_gain, p_max=s.p_max,
                                         lmi=s.message, solves=len(search.tried), region_invariance=invariance,
                                         lmi_ultimate_bound=ult, transient_solutions=len(transient)))


def _direct_v(low: LoweredLoop, lk: LoweredLink, v: np.ndarray) -> np.ndarray:
    """What a bound ``v`` on the perturbation at the controller input adds to a link's
    source s without dynamics: |D_c| v for the controller output u_c = C_c x_c + D_c y_hat,
    nothing for the plant output."""
    return np.abs(low.D_c) @ v if lk.role.source == "uc" else np.zeros(lk.n)


def _offset_solution(sol: LMISolution, r_sq: float, w_groups: np.ndarray, tol: Tolerances) -> LMISolution:
    """A verified solution of the bound LMI, for the loop with the target's constant offset
    r, |r|^2 <= ``r_sq`` (THEORY 3.0), without a new solve.

    Along the loop, V' <= -lambda V + sum_g mu_g |v_g|^2 + 2 X'P r, and by Young's
    inequality 2 X'P r <= eta lambda V + r'P r / (eta lambda) with
    r'P r <= lambda_max(P) |r|^2 for any eta in (0, 1), so
    V' <= -(1 - eta) lambda V + sum_g mu_g |v_g|^2 + mu_r |r|^2,
    mu_r = lambda_max(P) / (eta lambda): the same P at the rate (1 - eta) lambda, with one
    more input group.  Its settled level (Sigma + a / eta) / ((1 - eta) lambda), with
    Sigma = sum_g mu_g S_g^2 (``w_groups`` = S_g^2) and a = lambda_max(P) |r|^2 / lambda,
    is smallest at eta* = a / (a + sqrt(a^2 + a Sigma)) (about sqrt(a / Sigma) when
    a << Sigma); eta is eta* but at most tol.equilibrium_offset_rate, so the offset never
    costs more than that share of the decay rate (where Sigma is 0 or tiny, eta* tends to
    1/2, which would halve the envelope's decay to shave a bound of rounding size).
    Unverified solutions are returned as they are."""
    if not sol.verified or sol.mu is None or sol.p_max is None:
        return sol
    if not r_sq > 0:
        return replace(sol, mu=np.append(sol.mu, 0.0))
    a = sol.p_max * r_sq / sol.lam
    sigma = float(np.dot(sol.mu, w_groups)) if sol.mu.size else 0.0
    eta = min(a / (a + math.sqrt(a * a + a * sigma)), tol.equilibrium_offset_rate)
    return replace(sol, lam=(1 - eta) * sol.lam, mu=np.append(sol.mu, sol.p_max / (eta * sol.lam)))


_METHOD = {
    ("ebox", "ebox"): "LTI integrated-error (E-box) bound",
    ("lmi", "lmi"): "ISS LMI (S-procedure), prefiltered noise",
    ("ebox", "lmi"): "ultimate bound: peak-to-peak E-box route with small-gain closure; envelope: ISS LMI",
    ("ebox", None): "ultimate bound: peak-to-peak E-box route with small-gain closure; no envelope",
    ("lmi", None): "ultimate bound: ISS LMI (S-procedure); no envelope",
}


def _no_bound(case: Case, reason: str, *, seed: dict, tight: Tight | None = None,
              details: BoundDetails | None = None) -> BoundEntry:
    return BoundEntry(threshold=case.threshold, ultimate_bound_xp=None, envelope=None, method="none", seed=seed,
                      tight=Tight() if tight is None else tight,
                      details=replace(details or BoundDetails(), reason=reason))


@dataclass(frozen=True)
class Route:
    """One bound route of :data:`ROUTES` (like scipy's ``METHODS``): ``run`` gives its
    :class:`RouteBound` for a case's loop (None: the continuous baseline); ``needs`` says
    in words what it needs of the loop, and ``refuses`` why it does not apply to an
    analysed loop (None when it applies)."""

    name: str
    needs: str
    refuses: Callable[[Analysis], str | None]
    run: Callable[[Analysis, ClosedLoop | None], RouteBound]


#: The bound routes, in the order :func:`bound_case` runs them (the E-box route's tight
#: constants win where both have one; the LMI wins ties of the ultimate bound).
ROUTES: dict[str, Route] = {
    "ebox": Route("ebox", "any loop: the exact E-box bound of an LTI loop; with sector terms, a small-gain "
                  "closure over them (THEORY 4)", lambda an: None, ebox_route),
    "lmi": Route("lmi", "a nonlinear loop (sector or incremental terms, THEORY 4); an LTI loop has the exact "
                 "E-box route; not a clamped refractory encoder (its lost charge is not in the LMI's inputs)",
                 lambda an: "the loop is LTI: the exact E-box route applies" if an.lti else _clamp_refusal(an),
                 lmi_route),
}


def _clamp_refusal(an: Analysis) -> str | None:
    """Why the LMI route refuses a loop with a clamped refractory encoder (THEORY 9.8: its
    lost charge would enter S_v with its window sums, which is not implemented), else None."""
    if any(isinstance(lk.encoder, ClampedIntegrateAndFire) for lk in an.low.spiking):
        return ("a clamped refractory encoder loses charge in its windows (THEORY 9.1.4), which the LMI's input "
                "bound does not contain (not implemented): refused rather than give the ideal bound")
    return None


def bound_case(an: Analysis, case: Case) -> BoundEntry:
    """The bounds of one case: every route that applies, the best sound one taken.

    Two sound routes for nonlinear loops (E-box with small-gain closure, ISS LMI): the
    smaller ultimate bound is reported, the envelope comes from the LMI; LTI loops use
    the exact E-box route.  ``details.routes`` lists what each route found.
    """
    loop = None if case.continuous else case.loop
    low, tol = an.low, an.tol
    # THEORY section 2's seed constants are the ideal encoder's: not a clamp's, whose error has its lost charge too
    seed = {} if loop is None or isinstance(loop.spike_encoder, ClampedIntegrateAndFire) else _seeds(low, loop, tol)
    routes = [r.run(an, loop) for r in ROUTES.values() if r.refuses(an) is None]
    ebox_tight = next((r.tight for r in routes if isinstance(r.tight, EboxTight)), None)
    lmi_tight = next((r.tight for r in routes if isinstance(r.tight, LmiTight)), None)
    tight = Tight(ebox=ebox_tight, lmi=lmi_tight)
    details = BoundDetails(ebox=next((r.details for r in routes if isinstance(r.details, EboxDetails)), None),
                           lmi=next((r.details for r in routes if isinstance(r.details, LmiDetails)), None),
                           routes=tuple(RouteSummary(route=r.route, ultimate_bound_xp=r.ultimate,
                                                     has_envelope=r.envelope is not None, failure=r.failure)
                                        for r in routes))
    void = next((r for r in routes if r.voids_case), None)
    if void is not None:
        return _no_bound(case, void.failure or "the region assumption is not proven", seed=seed, tight=tight,
                         details=details)
    with_ult = [r for r in routes if r.ultimate is not None]
    if not with_ult:
        reason = "; ".join(f"{r.route}: {r.failure}" for r in routes if r.failure)
        return _no_bound(case, reason or "no route gives a bound", seed=seed, tight=tight, details=details)
    best = min(with_ult, key=lambda r: (r.ultimate, r.route != "lmi"))  # the LMI wins ties
    enveloped = next((r for r in routes if r.envelope is not None), None)
    entry: dict[str, Any] = dict(ult=best.ultimate, per_component=best.per_component,
                                 envelope=None if enveloped is None else enveloped.envelope,
                                 y_deviation=best.tight.y_deviation_limsup if isinstance(best.tight, EboxTight)
                                 else None,
                                 s_reach_lim=None if lmi_tight is None else lmi_tight.s_reach_lim,
                                 y_reach_all=None if enveloped is None else enveloped.tight.y_reach_all)
    lost = best.details.lost_charge if isinstance(best.details, EboxDetails) else None
    if lost is not None and lost.y_limsup is not None:  # a clamp: its own bound on each encoded row
        entry.update(s_reach_lim=lost.y_limsup, lost_charge=True)
    failures = [r.failure for r in routes if r.failure and r.envelope is None and not r.voids_case]
    if enveloped is None and failures:
        details = replace(details, reason="; ".join(failures))
    spike_errors = []
    # every spiking link's decoded spike error (the ideal box's: not a clamp's, whose error has its lost charge too)
    for lk in () if loop is None or lost is not None else loop.spiking:
        assert lk.encoder is not None  # a spiking link
        error = lk.the_role.error  # bounded once: the LMI route, where it ran, did it from the same encoder
        known = None if lmi_tight is None else next((e for e in lmi_tight.spike_errors if e.error == error), None)
        if known is None:
            spike = spike_error_bound(low, lk.encoder, tol=tol, link=lk.name)
            known = SpikeError(error, spike, vector_norm(spike))
        spike_errors.append(known)
    tight = replace(tight, spike_errors=tuple(spike_errors))
    isi, rate, isi_all = _dwell(an, loop, entry)
    details = _drop_non_finite(entry, details, _threshold_overflow(an, loop))
    env = entry["envelope"]
    envelope = None if env is None else Envelope(env["c"], env["sigma"], env["b"], terms=tuple(env.get("terms", ())))
    if envelope is not None:
        details = replace(details, envelope_family=_family_summary(envelope, an))
    return BoundEntry(threshold=case.threshold, ultimate_bound_xp=entry["ult"], envelope=envelope,
                      min_interspike_time=isi, max_spike_rate=rate, dwell_time_from_t0=isi_all, seed=seed,
                      tight=tight, method=_METHOD[(best.route, None if enveloped is None else enveloped.route)]
                      + _refinement_method(best),
                      details=details)


#: Times (s) at which details.envelope_family gives the family's and the primary
#: term's value (besides t_ref).
FAMILY_REPORT_TIMES = (0.0, 1.0, 3.0, 9.0)


def _family_summary(env: Envelope, an: Analysis) -> FamilySummary:
    """The family's value and the primary term's at a few times for the largest initial
    deviation |X0|max (1 without initial conditions), and the number of terms."""
    r0 = an.r0 if an.r0 is not None else 1.0
    times = tuple(sorted(set(FAMILY_REPORT_TIMES) | {an.t_ref}))
    return FamilySummary(terms=len(env.family), x0_norm=r0, times=times,
                         family=tuple(float(env.at(t, r0)) for t in times),
                         primary=tuple(float(Envelope(*env.as_tuple()).at(t, r0)) for t in times))


def bound_cases(ctx: CheckContext, cases: tuple[Case, ...]) -> tuple[BoundEntry, ...]:
    """Every case's bounds; a case gets no bound (with the reason) when an assumption
    failed or a number could not be computed soundly."""
    if not ctx.can_bound:
        # Bounds mean something only when every assumption holds (e.g. a target that is
        # not an equilibrium makes any bound about it meaningless).
        reason = "not computed: failed check(s) " + ", ".join(ctx.failed)
        return tuple(_no_bound(c, reason, seed={}) for c in cases)
    try:
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # non-finite results are caught
            an = analyse(ctx)
    except NumericalError as exc:
        return tuple(_no_bound(c, f"the bound could not be computed soundly: {exc}", seed={}) for c in cases)
    out = []
    for case in cases:
        try:
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                out.append(bound_case(an, case))
        except NumericalError as exc:  # no sound number: no bound, with the reason and what to try
            out.append(_no_bound(case, f"the bound could not be computed soundly: {exc}", seed={}))
    return tuple(out)


def _threshold_overflow(an: Analysis, loop: ClosedLoop | None) -> str | None:
    """Why a case's bounds overflow when its thresholds do it, else None.

    The spike-error part of the E-box bound on x_p is linear in the thresholds: at
    thresholds s T (s the largest threshold) it is s times its value at T, computed
    without overflow.  When that product is beyond the floating-point range, no route's
    bound can be finite: a threshold so large that the neuron fires only after its
    potential reaches it."""
    if loop is None:
        return None
    th = loop.spike_encoder.thresholds
    scale = float(np.max(th))
    pk = an.peak
    if loop.spike_encoder.error_functional().ideal:
        lo, hi = loop.spike_encoder.error_box()
        rows = box_response(pk.pos, pk.neg, lo / scale, hi / scale)[:pk.n_p]
    else:  # the encoder's own functional at the thresholds over s (linear in them: THEORY 9.2's box and Xi(0))
        rows = pk.spike(loop.spike_encoder.with_thresholds(th / scale))[0][:pk.n_p]
    unit = vector_norm(rows)
    if not (math.isfinite(scale) and math.isfinite(unit)) or math.isfinite(unit * scale):
        return None
    largest = float(np.max(rows)) * scale
    per_component = (f" (each component is finite, up to {largest:.4g}: only their norm overflows)"
                     if math.isfinite(largest) else "")
    return (f"the thresholds overflow floating point: the spike-error part of the bound on |x_p| is {unit:.4g} x "
            f"Delta, beyond the largest float ({np.finfo(float).max:.4g}) at Delta = {scale:.4g}{per_component} (a "
            f"neuron fires only once its potential has charged Delta); smaller thresholds give finite bounds")


def _drop_non_finite(entry: dict, details: BoundDetails, cause: str | None = None) -> BoundDetails:
    """A bound that overflowed is no bound: the ultimate bound or envelope becomes None,
    with the reason (the ``bounds`` check then fails and names it; nothing downstream is
    handed an infinite envelope): ``details`` with that reason.  ``cause``: why, when it
    is known (thresholds that overflow, :func:`_threshold_overflow`)."""
    why = []
    ult = entry.get("ult")
    if ult is not None and not math.isfinite(ult):
        why.append(f"the ultimate bound is not finite ({ult})")
        entry["ult"] = None
    env = entry.get("envelope")
    if env is not None and not all(math.isfinite(float(env[k])) for k in ("c", "sigma", "b")):
        why.append("the envelope is not finite (c = {c:.4g}, sigma = {sigma:.4g}, b = {b:.4g})".format(**env))
        entry["envelope"] = None
    elif env is not None:  # a further term that overflowed is dropped (the family holds without it)
        env["terms"] = [t for t in env.get("terms", ()) if all(math.isfinite(float(v)) for v in t)]
    if not why:
        return details
    old = details.reason
    reason = "; ".join(why + ([old] if old else [])) + (
        f": {cause}" if cause else ": the thresholds or signals are too large for a finite bound in floating point")
    return replace(details, reason=reason, overflow=cause or details.overflow)


def _tightest_envelope(search: LMISearch, w_all: np.ndarray, ana: Analysis,
                       transient: tuple[LMISolution, ...] = ()) -> dict:
    """The envelope family of the verified solutions of the decay-rate search and of
    ``transient`` (:func:`transient_solutions`): one term c exp(-sigma t)|X0| + b per
    solution (c = sqrt(||C P^-1 C'|| lambda_max P), sigma = lambda / 2,
    b = sqrt(bound_sq)), each a certified envelope by itself.  The primary term is the
    search's solution smallest at t = t_ref for the largest initial deviation (as when
    only one was kept); the further terms are the others that are not dominated (a term
    no smaller in c and b and no faster in sigma than another can never be the
    minimum) and whose b_k is at least the primary's b (so that b remains the family's
    offset, as in an LTI family, whose terms share it)."""
    r0 = ana.r0 if ana.r0 is not None else 1.0

    def env(sol) -> tuple[float, float, float]:
        return (float(np.sqrt(sol.output_gain * sol.p_max)), sol.lam / 2, float(np.sqrt(sol.bound_sq(w_all))))

    def value(e: tuple[float, float, float]) -> float:
        return e[0] * np.exp(-e[1] * ana.t_ref) * r0 + e[2]

    primary = min((env(sol) for sol in search.tried if sol.verified), key=value)
    terms = [env(sol) for sol in (*search.tried, *transient) if sol.verified]
    kept: list[tuple[float, float, float]] = []
    c, sigma, b = primary
    for e in sorted(set(terms) - {primary}):
        # b_k >= b: the primary's b stays the family's offset (its limit as t -> inf, so
        # Envelope.at - b is the transient the family allows, as readers of .b take it)
        if all(math.isfinite(v) for v in e) and e[2] >= b and not any(
                o[0] <= e[0] and o[1] >= e[1] and o[2] <= e[2] for o in [primary, *terms] if o != e):
            kept.append(e)
    if len(kept) > FAMILY_MAX_TERMS:  # keep those that make the family tight, as for LTI loops
        span = FAMILY_SPAN / max(e[1] for e in [primary, *kept])
        ts = np.union1d(np.linspace(0.0, span, FAMILY_GRID_POINTS), [ana.t_ref])
        grid = [(t, x0) for x0 in (r0, r0 * FAMILY_SMALL_X0) for t in ts]

        def logs(e: tuple[float, float, float]) -> np.ndarray:
            with np.errstate(divide="ignore"):
                return np.log([e[0] * math.exp(-e[1] * t) * x0 + e[2] for t, x0 in grid])

        chosen = _greedy_terms(logs(primary), np.array([logs(e) for e in kept]))
        kept = sorted(kept[k] for k in chosen)
    return dict(c=c, sigma=sigma, b=b, terms=kept)


def _lyapunov_envelopes(A: np.ndarray, C: np.ndarray, alpha: float, tol: Tolerances) -> list[tuple[float, float]]:
    """The verified shifted-Lyapunov pairs (c, sigma) of :func:`lti_envelope`, one per
    fraction of tol.envelope_fractions that verifies, in that order."""
    out = []
    for frac in tol.envelope_fractions:
        sigma = frac * alpha
        P = shifted_lyapunov(A, sigma)
        if P is None:
            continue
        gain = np.linalg.eigvalsh(C @ np.linalg.solve(P, C.T))[-1]
        out.append((float(np.sqrt(gain * np.linalg.eigvalsh(P)[-1]) * (1 + tol.inflate_eig)), float(sigma)))
    return out


def lti_envelope(A: np.ndarray, C: np.ndarray, t_ref: float, tol: Tolerances) -> tuple[float, float]:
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
    cands = _lyapunov_envelopes(A, C, alpha, tol)
    if not cands:
        cands = semigroup_bounds(A, C, alpha=alpha, tol=tol)
    if cands:
        return min(cands, key=lambda cs: cs[0] * np.exp(-cs[1] * t_ref))
    eb = exp_bound(A, tol=tol)  # raises NumericalError when nothing verifies
    return (float(np.linalg.norm(C, 2) * eb.kappa * (1 + tol.inflate_closed_form)), eb.sigma)


#: The LTI envelope family (:func:`lti_envelope_family`): semigroup candidates at the
#: decay rates sigma = f alpha for these fractions f (fixed numbers of the selection;
#: every candidate is rigorous whatever they are).
FAMILY_RATE_FRACTIONS = tuple(float(f) for f in np.linspace(0.02, 0.98, 49))
#: ... selected on a grid of FAMILY_GRID_POINTS times over [0, FAMILY_SPAN / alpha]
#: (twenty time constants) plus t_ref,
FAMILY_SPAN = 20.0
FAMILY_GRID_POINTS = 81
#: ... at most FAMILY_MAX_TERMS terms besides the primary one, added while some grid
#: time's family value is above FAMILY_SLACK times the best candidate there.
FAMILY_MAX_TERMS = 8
FAMILY_SLACK = 1.02
#: The LMI family's selection (when more than FAMILY_MAX_TERMS terms are not dominated)
#: weighs the largest initial deviation |X0|max and FAMILY_SMALL_X0 times it.
FAMILY_SMALL_X0 = 0.1


def lti_envelope_family(A: np.ndarray, C: np.ndarray, t_ref: float,
                        tol: Tolerances) -> tuple[tuple[float, float], tuple[tuple[float, float], ...]]:
    """A family of bounds ||C exp(At)|| <= c_k exp(-sigma_k t), t >= 0 (THEORY 4.1):
    ``(primary, further)``.

    The primary pair is :func:`lti_envelope`'s (the tightest at t_ref).  The candidates
    are every verified shifted-Lyapunov pair and every pair of
    :func:`kernels.semigroup_bounds`, with the decay rates FAMILY_RATE_FRACTIONS x alpha
    (each one rigorous by that function's argument).  On a time grid of
    [0, FAMILY_SPAN / alpha] (and t_ref), greedily: add the candidate that most
    lowers the sum over the grid of log(family / best candidate) until the family is
    within FAMILY_SLACK of the best candidate at every grid time, no candidate helps, or
    FAMILY_MAX_TERMS further terms are taken.  The selection only chooses among bounds
    that each hold for all t; it cannot make the family unsound.
    """
    primary = lti_envelope(A, C, t_ref, tol)
    alpha = -spectral_abscissa(A)
    rates = [f * alpha for f in FAMILY_RATE_FRACTIONS]
    cands = _lyapunov_envelopes(A, C, alpha, tol) + semigroup_bounds(A, C, alpha=alpha, tol=tol, rates=rates)
    cands = [cs for cs in cands if cs[0] > 0 and cs[1] > 0 and math.isfinite(cs[0])]
    if not cands:
        return primary, ()
    ts = np.union1d(np.linspace(0.0, FAMILY_SPAN / alpha, FAMILY_GRID_POINTS), [t_ref])
    logs = np.array([math.log(c) - sigma * ts for c, sigma in cands])  # log of each candidate at each time
    family = math.log(primary[0]) - primary[1] * ts if primary[0] > 0 else np.full(ts.shape, -np.inf)
    return primary, tuple(cands[k] for k in _greedy_terms(family, logs))


def _greedy_terms(family: np.ndarray, logs: np.ndarray) -> list[int]:
    """The candidates (rows of ``logs``: log of each candidate's value at each grid point)
    added to a family whose log values are ``family``: repeatedly the one that most lowers
    the sum over the grid of log(family / best candidate there), until the family is within
    FAMILY_SLACK of the best everywhere, no candidate lowers it, or FAMILY_MAX_TERMS are
    taken.  Only a choice among valid bounds (each holds for all t)."""
    best = np.minimum(logs.min(axis=0), family)
    chosen: list[int] = []
    while len(chosen) < FAMILY_MAX_TERMS and np.any(family - best > math.log(FAMILY_SLACK)):
        lowered = np.minimum(family[None, :], logs)
        gain = np.sum(family - best) - np.sum(lowered - best[None, :], axis=1)
        k = int(np.argmax(gain))
        if not gain[k] > 0:
            break
        chosen.append(k)
        family = lowered[k]
    return chosen


def _lmi_output_reach(problem: LMIProblem, solutions, w_all: np.ndarray, an: Analysis,
                      rows: np.ndarray | None = None) -> np.ndarray:
    """sup_t |C_p,i x_p(t)| for |X0| <= r0 from the verified solutions (THEORY 4.1):
    V(t) <= exp(-lambda t) V(0) + (1 - exp(-lambda t)) M <= max(V(0), M),
    M = sum_g mu_g S_g^2 / lambda, V(0) <= lambda_max(P) r0^2, and |r x|^2 <= r P^-1 r' V;
    the smallest over the solutions, per channel."""
    if rows is None:
        rows = an.low.C_p @ problem.C  # the LMI's C selects x_p
    best = np.full(rows.shape[0], math.inf)
    r0 = float(an.r0 or 0.0)
    for sol in solutions:
        if not sol.verified or sol.P is None or sol.p_max is None or sol.mu is None or not sol.output_gain:
            continue
        settle = sol.bound_sq(w_all) / sol.output_gain
        best = np.minimum(best, np.sqrt(problem.row_gains(sol, rows) * max(sol.p_max * r0 * r0, settle)))
    return best


def _dwell(ana: Analysis, loop: ClosedLoop | None, entry: dict):
    """Check 9 figures: min inter-spike time Delta_il / sup y_i^{+-} per neuron.

    Returns ``(isi, rate, isi_all_t)``: from the ultimate bound (once the transient
    has decayed), its reciprocal, and, when the spec has initial conditions, a
    bound valid from t = 0 using sup over t of the envelope family at |X0|max
    (:func:`_family_sup`) or of each output's own envelope where smaller (LTI:
    :class:`OutputEnvelope`; LMI: :func:`_lmi_output_reach`); None for the baseline.
    """
    if loop is None:
        return None, None, None
    low, r0 = ana.low, ana.r0
    w_sup = np.array([c.sup for c in ana.noise])
    rows = np.linalg.norm(low.C_p, axis=1)
    encoder = loop.spike_encoder
    offset = np.concatenate([lk.offset for lk in low.spiking])

    def isi_for(reach: np.ndarray) -> np.ndarray | None:
        """Delta_il / sup y_i^+- per neuron; None when a bound on y is not finite (it
        overflowed: no dwell time was computed; inf stays for a neuron that never fires)."""
        if not np.all(np.isfinite(reach)):
            return None
        return encoder.dwell_time(np.maximum(0.0, offset + reach), np.maximum(0.0, -offset + reach))

    def sensor_reach() -> np.ndarray:
        reach = rows * entry["ult"] + w_sup
        if entry.get("per_component") is not None:
            reach = np.minimum(reach, np.abs(low.C_p) @ entry["per_component"] + w_sup)
        if entry.get("y_deviation") is not None:  # the limsup refinements' own bound on |C_p x_p|
            reach = np.minimum(reach, np.asarray(entry["y_deviation"]) + w_sup)
        return reach

    direct = np.concatenate([np.abs(lk.noise) @ w_sup for lk in low.spiking])  # the noise without dynamics
    # Each link's signal: one of the plant outputs from the bound on x_p; and, for a loop of
    # section 7 (not of the seed's structure), every encoded row's own bound (LTI: E-box,
    # else the LMI's): a controller output has no bound without the latter.
    reach = np.concatenate([sensor_reach() if lk.role.source == "y" else np.full(lk.n, math.inf)
                            for lk in low.spiking])
    if ana.encoded is not None and not entry.get("lost_charge"):  # the ideal box's: not a clamp's
        reach = np.minimum(reach, ana.encoded.reach(loop.spike_encoder))
    if entry.get("s_reach_lim") is not None:  # the LMI's bound on each encoded row
        reach = np.minimum(reach, np.asarray(entry["s_reach_lim"], float) + direct)
    isi = isi_for(reach)
    isi_all: list | None = None
    env = entry.get("envelope")
    if env is not None and r0 is not None:
        reach_all = np.concatenate([rows * _family_sup(env, r0) if lk.role.source == "y" else
                                    np.full(lk.n, math.inf) for lk in low.spiking])
        if entry.get("y_reach_all") is not None:  # each output's own envelope, where smaller
            reach_all = np.minimum(reach_all, np.asarray(entry["y_reach_all"], float))
        all_t = isi_for(reach_all + direct)
        isi_all = None if all_t is None else all_t.tolist()
    if isi is None:
        return None, None, isi_all
    return isi.tolist(), (1.0 / isi).tolist(), isi_all


def _seeds(low: LoweredLoop, loop: ClosedLoop, tol: Tolerances) -> dict:
    """THEORY section 2's seed constants of each spiking link: an unprefixed role's (the
    sensor's) under their own names (as in version 1), another link's with the prefix
    ``<name>_`` (its ``<name>_y_hat_e_bound`` bounds its decoded spike error, from its filter)."""
    out: dict = {}
    for lk in loop.spiking:
        assert lk.encoder is not None  # a spiking link
        prefix = lk.the_role.prefix(lk.name, "_")
        out.update({prefix + k: v for k, v in seed_constants(low, lk.encoder, tol=tol, link=lk.name).items()})
    return out


def _family_terms(env: dict) -> list[tuple[float, float, float]]:
    """Every term (c, sigma, b) of an envelope dict, the primary first."""
    return [(env["c"], env["sigma"], env["b"]), *(tuple(t) for t in env.get("terms", ()))]


def _family_sup(env: dict, r0: float) -> float:
    """sup over t >= 0 of the family's bound min_k c_k exp(-sigma_k t) r0 + b_k.

    The minimum is below each term at every t, so its sup is at most min_k of the
    terms' sups.  A term with sigma_k >= 0 (every term certify builds: Lyapunov and
    semigroup rates are positive fractions of the decay margin, LMI rates lambda / 2 > 0)
    is nonincreasing in t, so its sup is its value at t = 0, c_k r0 + b_k; a term with
    sigma_k < 0 grows without bound (it counts only when c_k r0 = 0).  So the sup is the
    family's value at t = 0 when every sigma_k >= 0.
    """
    sups = [c * r0 + b for c, sigma, b in _family_terms(env) if sigma >= 0 or c * r0 == 0]
    finite = [v for v in sups if math.isfinite(v)]  # an overflowed term bounds nothing
    return min(finite) if finite else math.inf


def _region_functionals(ana: Analysis) -> list[tuple[str, np.ndarray, float, tuple[float, float]]]:
    """The arguments of phi_j that must stay in phi_j's region: (name, row l, offset o,
    (lo, hi)) with argument o + l X in the deviation coordinates X of Sigma_cont.

    The sector term needs phi_j Lipschitz on the segment [0, H_j x_p]; with a copy in
    the controller, the increment needs it between H_j x_p and H_c,j x_c as well.  An
    interval region holds both segments when it holds their ends and 0."""
    low, nl = ana.low, ana.low.nonlinearity
    assert nl is not None  # local regions exist only for a nonlinearity
    sl = low.slices()
    out = []
    for j, (lo, hi) in sorted(ana.local_regions.items()):
        row = np.zeros(low.n)
        row[sl["p"]] = nl.H[j]
        out.append((f"z_{j} = (H x_p)_{j}", row, 0.0, (lo, hi)))
        if low.H_c is not None:
            row_c = np.zeros(low.n)
            row_c[sl["c"]] = low.H_c[j]
            out.append((f"(H_c x_c)_{j} (controller copy)", row_c, float(low.H_c[j] @ low.x_c_eq), (lo, hi)))
    return out


def _region_invariance(ana: Analysis, search: LMISearch, s_sq: np.ndarray, with_offset=None) -> RegionInvariance:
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
    six decay rates the search verified.  With the target's constant offset (THEORY 3.0)
    the search's solutions carry it as one more input group (``with_offset``, the
    transformation of :func:`_offset_solution`): the room is solved for with the LMI's
    own groups, and each solution found gets the same transformation before it is
    judged with every group, the offset included.
    """
    funcs = _region_functionals(ana)
    rel = ana.tol.invariance_rel  # strict containment (covers rounding in the quadratic forms)
    candidates = [t for t in search.tried if t.verified]
    best = _best_invariance(candidates, funcs, s_sq, ana.x0s, rel)
    if best is not None and best[0] >= 1:
        # The solutions chosen for tight bounds do not show it: solve the same dissipation
        # LMI for the largest room instead, at the decay rates the search verified.
        rooms = [min(off - lo, hi - off) * (1 - rel) for _, _, off, (lo, hi) in funcs]
        if min(rooms) > 0:
            problem = ana.lmi_problem
            assert problem is not None  # local regions exist only for a nonlinear loop
            lams = sorted({float(t.lam) for t in candidates})
            n_picks = min(ana.tol.invariance_solves, len(lams))
            picks = [lams[int(k)] for k in np.unique(np.linspace(0, len(lams) - 1, n_picks).round())]
            groups = s_sq[:len(problem.Bs)]  # without the offset's group, which the LMI does not have
            extra = [problem.invariance(lam, groups, ana.x0s, [f[1] for f in funcs], rooms) for lam in picks]
            if with_offset is not None:
                extra = [with_offset(e) for e in extra]
            found = _best_invariance([e for e in extra if e.verified], funcs, s_sq, ana.x0s, rel)
            if found is not None and found[0] < best[0]:
                best = found
    if best is None:
        return RegionInvariance(proven=False, detail="no verified bound LMI solution to prove region invariance with")
    ratio, sol, c_max, b_v, v0, limiting, P = best
    radius = float(np.sqrt(c_max / np.linalg.eigvalsh(P)[-1])) if c_max > 0 else 0.0
    regions = ", ".join(f"{name} in [{lo:g}, {hi:g}]" for name, _, _, (lo, hi) in funcs)
    info = dict(level=c_max, ultimate_level=b_v, initial_level_max=v0, limiting=limiting,
                initial_ball_radius=radius, decay_rate=sol.lam, P=P, regions=regions)
    if c_max <= 0:
        return RegionInvariance(
            **info, proven=False,
            detail=f"the region of {limiting} does not contain the target value: the sector bound "
                   "cannot hold near the target")
    if b_v >= c_max:
        return RegionInvariance(
            **info, proven=False,
            detail=(f"the ultimate set of the Lyapunov function (V <= {b_v:.4g}) leaves the region "
                    f"where the Lipschitz bound is proven ({limiting}: largest level inside {c_max:.4g}): "
                    "the bounds would rely on a constant that does not hold there"),
            advice="declare a larger region (with its constant) or reduce the thresholds and noise")
    if v0 >= c_max and ana.x0s is not None:  # v0 = 0 without initial conditions
        x0s = ana.x0s
        k = int(np.argmax(np.einsum("ki,ij,kj->k", x0s, P, x0s)))
        return RegionInvariance(
            **info, proven=False,
            detail=(f"initial condition #{k} (deviation |X0| = {np.linalg.norm(x0s[k]):.4g}) lies "
                    f"outside the certified initial set X0'P X0 < {c_max:.4g} (its V(0) = {v0:.4g}): from "
                    f"there the trajectory may leave the region ({limiting}) where the Lipschitz bound "
                    "holds"),
            advice="shrink the initial-condition grid, or declare a larger region")
    return RegionInvariance(
        **info, proven=True,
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
