"""The error terms of link models beyond the ideal link, and their closure (THEORY 9.0, 9.10).

A model's received error is the ideal box plus further terms bounded in terms of the
all-time bound Y~ of the encoded signals themselves (a clamp's lost charge, a delay
window, spike spacings), so Y~ is a fixed point: :func:`close_fixed_point` is Lemma
9.0.2's recipe, for every model that needs it.  :func:`clamp_terms` is the clamped
refractory encoder's lost charge (THEORY 9.1.4): window sums of each row's kernel, the
all-time fixed point from the initial set, the limsup iterated down from it (Lemma 9.0.3).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..tolerances import Tolerances
from .limsup import SpacedKernel, spaced_kernel, window_integrals, window_sums

__all__ = ["FixedPoint", "close_fixed_point", "ClampKernels", "clamp_kernels", "ClampTerms", "clamp_terms",
           "FIXED_POINT_EPS_REL", "FIXED_POINT_MAX_ROUNDS", "FIXED_POINT_GROWTH", "CLAMP_CELLS_PER_WINDOW",
           "CLAMP_MAX_CELLS", "LIMSUP_ROUNDS", "RADIUS_STEPS", "RADIUS_MAX_ROUNDS"]

#: Lemma 9.0.2's eps, relative to the largest starting value (and at least EPS_FLOOR).
FIXED_POINT_EPS_REL = 1e-7
#: The least eps of Lemma 9.0.2 (a zero starting value still gets a positive eps).
EPS_FLOOR = 1e-300
#: The limsup iteration stops when no component fell by more than this relative amount.
LIMSUP_STALL_REL = 1e-12
#: The certified initial radius's first upper trial when r0 is 0 (then doubled).
RADIUS_FIRST_TRIAL = 1e-6
#: Rounds of Y <- Phi(Y) + eps at most; a fixed point not reached by then is no closure.
FIXED_POINT_MAX_ROUNDS = 5000
#: An iterate beyond this multiple of the starting value is divergence: no closure.
FIXED_POINT_GROWTH = 1e6
#: The clamp's window sums use cells of at most tau_r / CLAMP_CELLS_PER_WINDOW, and at
#: most CLAMP_MAX_CELLS of them (with the fine grid's SPACED_MAX_STEPS, what bounds them
#: below for a short tau_r on a slow loop: then a window is a few cells wide).
CLAMP_CELLS_PER_WINDOW = 32
CLAMP_MAX_CELLS = 1 << 17
#: Rounds of the limsup iteration down from the all-time bound (each iterate is sound).
LIMSUP_ROUNDS = 400
#: Bisection steps of the certified initial radius (the largest r0 whose fixed point closes),
#: and the rounds each of its fixed points may take (one that takes more counts as not
#: closing: the radius stays a radius that closes, only perhaps a smaller one).
RADIUS_STEPS = 14
RADIUS_MAX_ROUNDS = 500


@dataclass(frozen=True)
class FixedPoint:
    """The outcome of :func:`close_fixed_point`.

    ``status``: "closed" (Phi(Y) < Y - eps / 2 componentwise: ``bound`` = Phi(Y) is an
    all-time bound), "diverged" (an iterate beyond FIXED_POINT_GROWTH times the start,
    or not finite), "not converged" (FIXED_POINT_MAX_ROUNDS rounds) or "not strict" (the
    verification failed); ``rounds`` made; ``Y`` the last iterate; ``margin`` min_i
    (Y_i - Phi(Y)_i) / Y_i (> 0 when closed; -inf without a verification).
    """

    status: str
    rounds: int
    Y: np.ndarray
    bound: np.ndarray | None
    margin: float

    @property
    def closed(self) -> bool:
        return self.status == "closed"


def close_fixed_point(Phi: Callable[[np.ndarray], np.ndarray], Y0: np.ndarray, eps: float,
                      max_rounds: int = FIXED_POINT_MAX_ROUNDS) -> FixedPoint:
    """Lemma 9.0.2's recipe: iterate Y <- Phi(Y) + eps from ``Y0`` (the model-free reach,
    below Phi(Y0)) until no component moves by more than eps / 1000, then verify
    Phi(Y) < Y - eps / 2 componentwise.  ``Phi`` must be monotone (componentwise
    nondecreasing) and causal in the sense of the lemma: then a verified Y makes Phi(Y)
    an all-time bound (``max_rounds``: the rounds before "not converged").  No closure is
    a status, never a bound."""
    Y = np.asarray(Y0, dtype=float).copy()
    limit = FIXED_POINT_GROWTH * max(float(np.max(Y, initial=0.0)), eps)
    rounds = 0
    while True:
        rounds += 1
        nxt = Phi(Y) + eps
        if not np.all(np.isfinite(nxt)) or np.any(nxt > limit):
            return FixedPoint("diverged", rounds, nxt, None, -math.inf)
        moved = float(np.max(np.abs(nxt - Y), initial=0.0))
        Y = nxt
        if moved <= eps / 1000:
            break
        if rounds >= max_rounds:
            return FixedPoint("not converged", rounds, Y, None, -math.inf)
    P = Phi(Y)
    margin = float(np.min((Y - P) / Y, initial=math.inf))
    if np.all(np.isfinite(P)) and np.all(P < Y - eps / 2):
        return FixedPoint("closed", rounds, Y, P, margin)
    return FixedPoint("not strict", rounds, Y, None, margin)


@dataclass(frozen=True)
class ClampKernels:
    """The threshold-independent part of the clamp's lost charge for one loop: the
    kernels K(u) = R exp(A u) B_e of the rows R = (S; C_xp) (the encoded rows first,
    ``n_s`` of them), their cells (``limsup.spaced_kernel``, cells of at most
    tau_r / CLAMP_CELLS_PER_WINDOW) and the window integrals per distinct tau_r."""

    n_s: int
    sk: SpacedKernel
    windows: dict[float, np.ndarray]


def clamp_kernels(A: np.ndarray, B_e: np.ndarray, S: np.ndarray, C_xp: np.ndarray, refractory: np.ndarray,
                  tol: Tolerances) -> ClampKernels:
    """:class:`ClampKernels` of a loop whose neurons have the refractory periods
    ``refractory`` (n_s x 2, s)."""
    taus = sorted({float(t) for t in np.asarray(refractory, float).ravel() if t > 0})
    step = None if not taus else taus[0] / CLAMP_CELLS_PER_WINDOW
    sk = spaced_kernel(A, B_e, np.vstack([S, C_xp]), tol, step=step, max_cells=CLAMP_MAX_CELLS)
    return ClampKernels(n_s=S.shape[0], sk=sk, windows={t: window_integrals(sk, t) for t in taus})


@dataclass(frozen=True)
class ClampTerms:
    """The clamp's lost charge in one case (THEORY 9.1.4).

    ``closure``: the all-time fixed point on the encoded rows (:class:`FixedPoint`; its
    ``bound`` is Y_all, a bound on |S X(t)| for all t from |X0| <= r0); where it closed,
    ``y_all`` and ``y_limsup`` (the limsup iterated down from it, Lemma 9.0.3) per
    encoded row, ``x_p_all`` and ``x_p_limsup`` the lost charge's part of the bounds on
    each component of x_p at them, and ``radius`` the certified initial radius (the largest r0, to
    RADIUS_STEPS bisection steps, whose fixed point closes; None when not computed)."""

    closure: FixedPoint
    r0: float
    y_all: np.ndarray | None = None
    y_limsup: np.ndarray | None = None
    x_p_all: np.ndarray | None = None
    x_p_limsup: np.ndarray | None = None
    radius: float | None = None


def _lost(ck: ClampKernels, refractory: np.ndarray, thresholds: np.ndarray, offset: np.ndarray,
          direct: np.ndarray, inflate: float) -> Callable[[np.ndarray], np.ndarray]:
    """Y -> the lost charge's bound on every row of ck (encoded rows, then x_p), for the
    all-time bound Y on |S X| (the heights Y^+- = (+-s_0 + Y + direct)^+ and the window
    spacings tau_r + Delta / Y^+-, min with max(Y^+, Y^-) |K|_1 per channel)."""
    sk = ck.sk

    def lost(Y: np.ndarray) -> np.ndarray:
        heights = np.stack([np.maximum(0.0, offset + Y + direct), np.maximum(0.0, -offset + Y + direct)], axis=1)
        out = np.zeros(sk.cells.shape[1])
        for j in range(heights.shape[0]):
            windows = np.zeros(sk.cells.shape[1])
            for l in range(2):
                tau, y = float(refractory[j, l]), float(heights[j, l])
                if tau <= 0 or y <= 0:
                    continue  # no window, or a neuron that never fires
                sums = window_sums(sk, ck.windows[tau], tau, tau + thresholds[j, l] / y, j)
                windows = windows + y * sums
            out = out + np.minimum(windows, heights[j].max() * sk.k1[:, j])
        return out * inflate
    return lost


def clamp_terms(ck: ClampKernels, *, refractory: np.ndarray, thresholds: np.ndarray, offset: np.ndarray,
                direct: np.ndarray, peak: np.ndarray, rest_all: np.ndarray, rest_lim: np.ndarray, r0: float,
                tol: Tolerances, radius: bool = True) -> ClampTerms:
    """The clamp's lost charge of one case (THEORY 9.1.4).

    ``peak * r0 + rest_all`` is the ideal all-time reach of the encoded rows |S X| (the
    initial set's peak term, the ideal box, noise, disturbance, the target's offset),
    ``rest_lim`` their ideal limsup forcing; ``offset`` the encoded signals' values at the
    target, ``direct`` the noise reaching them without dynamics.  Phi(Y) = reach +
    (the lost charge's bound on the encoded rows at Y) is closed from the reach
    (:func:`close_fixed_point`); the limsup bound iterates Phi_lim = rest_lim + lost
    down from the closed all-time bound (every iterate a limsup bound)."""
    n_s = ck.n_s
    lost = _lost(ck, np.asarray(refractory, float), np.asarray(thresholds, float), np.asarray(offset, float),
                 np.asarray(direct, float), 1 + tol.inflate_accumulated)

    def closure_at(r: float, max_rounds: int = FIXED_POINT_MAX_ROUNDS) -> FixedPoint:
        base = peak * r + rest_all
        eps = FIXED_POINT_EPS_REL * max(float(np.max(base, initial=0.0)), EPS_FLOOR)
        return close_fixed_point(lambda Y: base + lost(Y)[:n_s], base, eps, max_rounds)

    fp = closure_at(r0)
    if not fp.closed:
        return ClampTerms(closure=fp, r0=r0)
    assert fp.bound is not None
    y_all = fp.bound
    extra_all = lost(y_all)
    y_lim = np.minimum(y_all, rest_lim + extra_all[:n_s])
    for _ in range(LIMSUP_ROUNDS):
        nxt = np.minimum(y_lim, rest_lim + lost(y_lim)[:n_s])
        done = bool(np.all(nxt >= y_lim * (1 - LIMSUP_STALL_REL)))
        y_lim = nxt
        if done:
            break
    return ClampTerms(closure=fp, r0=r0, y_all=y_all, y_limsup=y_lim, x_p_all=extra_all[n_s:],
                      x_p_limsup=lost(y_lim)[n_s:], radius=_radius(closure_at, r0) if radius else None)


def _radius(closure_at: Callable[[float, int], FixedPoint], r0: float) -> float:
    """The largest r0 (to RADIUS_STEPS bisection steps) whose fixed point closes, given
    that ``r0`` closes: doubled until it fails (at most 30 times), then bisected."""
    lo = r0
    hi = max(2.0 * r0, RADIUS_FIRST_TRIAL)
    for _ in range(30):
        if not closure_at(hi, RADIUS_MAX_ROUNDS).closed:
            break
        lo, hi = hi, 2.0 * hi
    else:
        return lo
    for _ in range(RADIUS_STEPS):
        mid = 0.5 * (lo + hi)
        if closure_at(mid, RADIUS_MAX_ROUNDS).closed:
            lo = mid
        else:
            hi = mid
    return lo
