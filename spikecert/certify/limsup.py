"""Tighter ultimate bounds from the structure of the spike error (THEORY section 4.2).

Two refinements of the E-box route, per channel, each a bound on that channel's
contribution to limsup |r X| for every row r of the route:

* **Offset channels fire periodically.**  A channel whose output keeps one sign once
  the transient has decayed (|y_i| >= m_i > 0, typically a sensor offset y_0,i) fires one
  neuron only, every Delta / m_i at most; its integrated error is a sawtooth, which a
  smooth kernel averages out: order Delta^2 / m_i instead of the E-box's
  Delta x (L1 norm) (:func:`sawtooth_bound`).
* **Sporadic channels are rate-limited.**  Between two spikes a neuron charges exactly
  Delta at a rate at most sup|y_i| = Y_i, so its spikes are at least Delta / Y_i apart;
  the response is at most Y_i int |K| (the charge) plus Delta times the largest sum of
  |K| over points that far apart (the jumps, :func:`spaced_sum`).  It beats the box
  only for kernels that change sign often (lightly damped loops) and rare spikes.

m_i and Y_i come from the ultimate bound on y_i itself, so both refinements run as a
fixed point: each round uses bounds proven by the round before (every round is sound,
the first is the plain E-box) and it stops when nothing improves.

:func:`limsup_kernels` computes the threshold-independent integrals once per study;
:func:`refine` runs the fixed point for one case.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from ..errors import NumericalError
from ..linalg import spectral_abscissa
from ..model import AbstractEncoder, LoweredLoop
from ..tolerances import Tolerances
from .bounds import box_response
from .kernels import _lognorm, exp_bound, l1_parts, peak_bound
from .signals import ChannelSignal, response_bounds

__all__ = ["Firing", "LazySpaced", "LimsupKernels", "Refined", "SpacedKernel", "limsup_kernels", "refine",
           "sawtooth_bound", "moment_bound", "oscillation_bound", "period_mean_bound", "spaced_kernel", "spaced_sum",
           "spaced_sum_blocks", "window_integrals", "window_sums", "MAX_ITERATIONS", "CONVERGED_REL"]

#: The fixed point stops after MAX_ITERATIONS rounds or when no bound moved by more than
#: CONVERGED_REL (relative).  Both only decide when to stop: every iterate is sound.
MAX_ITERATIONS = 60
CONVERGED_REL = 1e-9

#: The rate-limited refinement samples the kernels K = R exp(A u) B_w on [0, T),
#: T = SPACED_HORIZON / alpha (alpha: the decay margin), with a fine step
#: SPACED_STEP / ||A|| (at most SPACED_MAX_STEPS steps), and takes the largest spaced
#: sums over SPACED_CELLS cells at most.  A kernel is sampled at all only when a
#: coarse look (PRECHECK_POINTS samples) shows it changes sign: int |K'| above
#: 2 PRECHECK_MARGIN max|K| (else the rate bound, at least (Delta_1 + Delta_2) sup |K|,
#: cannot beat the box).  All of these only decide where and how finely to look.
SPACED_HORIZON = 20.0
SPACED_STEP = 0.05
SPACED_MAX_STEPS = 400_000
SPACED_CELLS = 20_000
PRECHECK_POINTS = 4000
PRECHECK_MARGIN = 1.05
_BLOCK = 512


@dataclass(frozen=True)
class LimsupKernels:
    """The threshold-independent integrals of the refinement.

    Rows ``R`` = the E-box route's rows (x_p, then the sector-term arguments z) followed
    by the n_y rows of C_p x_p (the deviation of y from y_0 + w).  With
    H(s) = R A exp(A s) B_w (the kernel from the integrated spike error E):

    ``n0, n1, n2``: upper bounds on int |H|, int |H'|, int |H''| (per row and channel);
    ``h0, h1``: |H(0)|, |H'(0)|; ``pos, neg``: the E-box parts of the y rows (the x_p and z rows'
    are the route's own); ``y_noise, y_dist, y_q``: the y rows' limsup responses to the
    noise, the disturbance and the sector terms (per unit of limsup |z_k|).
    ``d_*``: the same for the rows C_p x_p' (the derivative of y - w), whose E-box parts
    include the direct term C_p C_xp A B_w, and whose sector and disturbance parts include
    the direct terms C_p C_xp G and C_p C_xp B_d.
    """

    n_y: int
    n0: np.ndarray
    n1: np.ndarray
    n2: np.ndarray
    h0: np.ndarray
    h1: np.ndarray
    y_pos: np.ndarray
    y_neg: np.ndarray
    y_noise: np.ndarray
    y_dist: np.ndarray
    y_q: np.ndarray
    d_pos: np.ndarray
    d_neg: np.ndarray
    d_noise: np.ndarray
    d_dist: np.ndarray
    d_q: np.ndarray
    lazy: LazySpaced | None = None


class LazySpaced:
    """The rate-limited refinement's kernel samples: a coarse look (``coarse``: |K| at
    ``step`` apart, lower bounds that only decide whether to look closer) and the
    rigorous :class:`SpacedKernel`, built on first use and kept."""

    def __init__(self, A: np.ndarray, B: np.ndarray, rows: np.ndarray, tol: Tolerances,
                 coarse: np.ndarray, step: float) -> None:
        self._args = (A, B, rows, tol)
        self.coarse, self.step = coarse, step
        self._kernel: SpacedKernel | None = None

    def kernel(self) -> SpacedKernel:
        if self._kernel is None:
            self._kernel = spaced_kernel(*self._args)
        return self._kernel

    def may_beat(self, th: np.ndarray, y_sup: np.ndarray, box: np.ndarray) -> bool:
        """Whether the rate bound can be below ``box`` anywhere: its jump part on the
        coarse samples is a lower bound of the rigorous one (any spaced set of sample
        points is admissible)."""
        n_rows = box.shape[0]
        low = np.zeros_like(box)
        for i in range(th.shape[0]):
            for l in (0, 1):
                tau = th[i, l] / y_sup[i] if y_sup[i] > 0 else math.inf
                gap = self.coarse.shape[0] + 1 if not math.isfinite(tau) else \
                    min(int(math.ceil(tau / self.step)), self.coarse.shape[0] + 1)
                low[:, i] += th[i, l] * spaced_sum_blocks(self.coarse[:, :n_rows, i], gap)
        return bool(np.any(low < box))


@dataclass(frozen=True)
class SpacedKernel:
    """What the rate-limited refinement needs of the kernels K = rows exp(A u) B_w.

    ``cells[j]``: upper bounds on max |K| over [j w, (j + 1) w) (cell width ``width``),
    per row and channel; ``tail``: |K(u)| <= tail exp(-rate (u - T)) for u >= T =
    len(cells) w; ``k1``: upper bounds on int_0^inf |K|.
    """

    width: float
    cells: np.ndarray
    tail: np.ndarray
    rate: float
    k1: np.ndarray

    def sums(self, spacing: np.ndarray) -> np.ndarray:
        """Upper bounds on sum_k |K(u_k)| over points u_0 < u_1 < ... at least
        ``spacing[i]`` apart (per channel i; inf: one point), per row and channel;
        inf where the spacing is below one cell (more than one point per cell)."""
        n_cells, n_rows, n_y = self.cells.shape
        out = np.full((n_rows, n_y), math.inf)
        for i in range(n_y):
            tau = float(spacing[i])
            if not tau >= self.width:
                continue
            gap = n_cells + 1 if not math.isfinite(tau) else min(int(tau // self.width), n_cells + 1)
            # floor((a + tau) / w) >= floor(a / w) + floor(tau / w): the cells of points
            # tau apart are at least `gap` apart.
            head = spaced_sum(self.cells[:, :, i], gap)
            geometric = 1.0 if not math.isfinite(tau) else 1.0 / -math.expm1(-self.rate * tau)
            out[:, i] = head + self.tail[:, i] * geometric
        return out


def _spaced_sum(f: np.ndarray, gap: int) -> np.ndarray:
    n, P = f.shape
    V = np.zeros((n + 1, P))
    for j in range(n):
        for p in range(P):
            prev = V[j + 1 - gap, p] if j + 1 - gap >= 0 else 0.0
            V[j + 1, p] = max(V[j, p], f[j, p] + prev)
    return V[n].copy()


@functools.cache
def _compiled_spaced_sum():
    from .._jit import njit  # only loops that try the rate-limited bound pay for numba

    return njit(cache=True, nogil=True)(_spaced_sum)


def spaced_sum(f: np.ndarray, gap: int) -> np.ndarray:
    """max over index sets j_0 < j_1 < ... with j_{k+1} - j_k >= gap of sum_k f[j_k]
    (f >= 0, n x P: one maximum per column), by dynamic programming:
    V[j] = max(V[j - 1], f[j] + V[j - gap]) (compiled with numba)."""
    return _compiled_spaced_sum()(np.ascontiguousarray(f, dtype=float), max(int(gap), 1))


def window_integrals(sk: SpacedKernel, width: float) -> np.ndarray:
    """Upper bounds on int_{[a, a + width) cap [0, T)} |K| for a window starting in cell j
    (a in [j w, (j + 1) w), j = -m .. n_cells - 1, m = ceil(width / w); row j + m of the
    result), per row and channel, from the cell maxima M (cells before 0 and from T on
    are empty; THEORY 9.1.4): w (M_(j+1) + ... + M_(j+m-1) + max(M_j, M_(j+m))).

    The window meets cells j .. j + m; those between are covered at most fully, and its
    overlaps x with cell j and the rest with cell j + m add up to at most w (with
    width = (m - 1) w + q, 0 < q <= w: x + (q - x)^+ <= w)."""
    n_cells, n_rows, n_y = sk.cells.shape
    m = max(int(math.ceil(width / sk.width)), 1)
    padded = np.concatenate([np.zeros((m, n_rows, n_y)), sk.cells, np.zeros((m, n_rows, n_y))])
    first, last = padded[: n_cells + m], padded[m: n_cells + 2 * m]
    total = np.maximum(first, last)
    if m > 1:
        inner = np.lib.stride_tricks.sliding_window_view(padded[1: n_cells + 2 * m - 1], m - 1, axis=0)
        total = total + inner[: n_cells + m].sum(axis=-1)
    return sk.width * total * (1 + 4 * (m + 1) * np.finfo(float).eps)  # the sums' rounding


def window_sums(sk: SpacedKernel, f: np.ndarray, width: float, spacing: float, channel: int) -> np.ndarray:
    """Sigma(K; width, spacing) of THEORY 9.1.4 per row, for the kernels of ``channel``:
    an upper bound on the sum over windows [a_k, a_k + width) (a_1 >= -width,
    a_(k+1) - a_k >= spacing) of int_{window cap [0, inf)} |K|, from
    ``f = window_integrals(sk, width)``.

    Window starts ``spacing`` apart lie in cells at least floor(spacing / w) apart
    (:func:`spaced_sum` over f); the windows are disjoint (spacing >= width), so their
    parts beyond T = n_cells w add up to at most int_T^inf |K| <= tail / rate.  inf where
    the spacing is below one cell or below the width (the caller's other bound then
    holds: disjoint windows never sum above int |K|)."""
    if not (spacing >= sk.width and spacing >= width):
        return np.full(f.shape[1], math.inf)
    gap = f.shape[0] + 1 if not math.isfinite(spacing) else min(int(spacing // sk.width), f.shape[0] + 1)
    return spaced_sum(f[:, :, channel], gap) + sk.tail[:, channel] / sk.rate


def spaced_sum_blocks(f: np.ndarray, gap: int) -> np.ndarray:
    """:func:`spaced_sum` in numpy, ``gap`` indices at a time, with the same numbers.

    Within a run of ``gap`` indices j = s .. s + gap - 1 every V[j + 1 - gap] is already
    known (it lies at or before V[s]), so V[j + 1] = max(V[j], f[j] + V[j + 1 - gap]) is
    a running maximum: the same additions and the same (exact) maxima as the loop, in
    about n / gap vectorised steps (gap 1: V = the running sum, f >= 0).  The coarse look
    of :class:`LazySpaced` uses it: on its few thousand samples it is faster than loading
    the compiled loop, which only the rigorous :class:`SpacedKernel` then needs."""
    f = np.ascontiguousarray(f, dtype=float)
    n, P = f.shape
    gap = max(int(gap), 1)
    if gap == 1:
        return np.add.accumulate(np.vstack([np.zeros((1, P)), f]), axis=0)[n].copy()
    V = np.zeros((n + 1, P))
    for s in range(0, n, gap):
        e = min(s + gap, n)
        prev = V[max(s + 1 - gap, 0):max(e + 1 - gap, 0)]  # V[j + 1 - gap] for the last len(prev) j
        c = f[s:e].copy()
        c[c.shape[0] - prev.shape[0]:] += prev  # the others have no earlier point: + 0
        V[s + 1:e + 1] = np.maximum.accumulate(np.vstack([V[s:s + 1], c]), axis=0)[1:]
    return V[n].copy()


def _coarse_look(A: np.ndarray, B: np.ndarray, rows: np.ndarray, alpha: float) -> tuple[np.ndarray, float]:
    """|K| at PRECHECK_POINTS points of [0, SPACED_HORIZON / alpha] and their spacing
    (actual values: lower bounds on sup |K|, which only decide whether to look closer)."""
    h = SPACED_HORIZON / alpha / PRECHECK_POINTS
    E = expm(A * h)
    X = np.array(B, dtype=float)
    out = np.empty((PRECHECK_POINTS, rows.shape[0], B.shape[1]))
    for k in range(PRECHECK_POINTS):
        out[k] = np.abs(rows @ X)
        X = E @ X
    return out, h


def _quadratic_max(k0: np.ndarray, k1: np.ndarray, k2: np.ndarray, h: float) -> np.ndarray:
    """max over s in [0, h] of |k0 + s k1 + s^2 k2 / 2| (elementwise): at an end or at
    the vertex s = -k1 / k2 when it lies inside."""
    end = np.abs(k0 + h * k1 + h * h * k2 / 2)
    out = np.maximum(np.abs(k0), end)
    with np.errstate(divide="ignore", invalid="ignore"):
        v = np.where(k2 != 0, -k1 / k2, -1.0)
    inside = (v > 0) & (v < h)
    vertex = np.abs(k0 + v * k1 + v * v * k2 / 2)
    return np.where(inside, np.maximum(out, vertex), out)


def spaced_kernel(A: np.ndarray, B: np.ndarray, rows: np.ndarray, tol: Tolerances,
                  step: float | None = None, max_cells: int = SPACED_CELLS) -> SpacedKernel:
    """Rigorous cell maxima of K(u) = rows exp(A u) B on [0, T) and a tail bound.

    ``step``: the fine grid step at most, and ``max_cells`` the cells at most (the clamp's
    window sums ask for cells a fraction of the refractory period wide); the defaults
    follow ||A|` and SPACED_CELLS.

    On the fine grid s_k = k h, Phi_k = exp(A h)^k, K^(j)(s_k) = R Phi_k A^j B exactly
    (A commutes with exp(A u)), and for s in [0, h] Taylor's theorem gives
    |K_ri(s_k + s)| <= |K + s K' + s^2 K'' / 2| + (h^3 / 6) ||R_r Phi_k|| ||A^3 b_i|| exp(mu h)
    (mu = max(0, mu_2(A)), ||exp(A v)|| <= exp(mu_2(A) v)); the quadratic's max over
    [0, h] is exact (:func:`_quadratic_max`), and every bound is inflated by
    tol.inflate_accumulated for the rounding of the products.  A cell is a run of
    fine steps; its bound is the largest of theirs.  Beyond T, ||exp(A (u - T))|| <=
    kappa exp(-sigma (u - T)) (:func:`exp_bound`) gives
    |K_ri(u)| <= ||R_r Phi_N|| kappa |b_i| exp(-sigma (u - T)).
    """
    alpha = -spectral_abscissa(A)
    T = SPACED_HORIZON / alpha
    h = SPACED_STEP / max(float(np.linalg.norm(A, 2)), tol.norm_floor)
    h = max(h if step is None else min(h, step), T / SPACED_MAX_STEPS)
    n_fine = int(math.ceil(T / h))
    per_cell = 1 << max(0, math.ceil(math.log2(max(n_fine / max_cells, 1.0))))  # a power of two
    unit = max(per_cell, _BLOCK)  # whole cells and whole blocks: X ends at Phi_{n_fine}
    n_fine = int(math.ceil(n_fine / unit)) * unit
    n = A.shape[0]
    mu = _lognorm(A)
    inflate = 1 + tol.inflate_accumulated
    E = expm(A * h)
    powers = np.empty((_BLOCK, n, n))
    powers[0] = np.eye(n)
    for j in range(1, _BLOCK):
        powers[j] = powers[j - 1] @ E
    step = powers[-1] @ E
    B1, B2 = A @ B, A @ A @ B
    rest = np.linalg.norm(A @ B2, axis=0) * math.exp(mu * h) * h ** 3 / 6
    cells = []
    running = None
    X = np.eye(n)
    for k0 in range(0, n_fine, _BLOCK):
        Y = rows @ (powers @ X)  # (block, rows, n): R Phi_k
        rn = np.linalg.norm(Y, axis=2)
        bound = (_quadratic_max(Y @ B, Y @ B1, Y @ B2, h) + rn[:, :, None] * rest[None, None, :]) * inflate
        if per_cell <= _BLOCK:
            cells.append(bound.reshape(-1, per_cell, *bound.shape[1:]).max(axis=1))
        else:
            top = bound.max(axis=0)
            running = top if running is None else np.maximum(running, top)
            if (k0 + _BLOCK) % per_cell == 0:
                cells.append(running[None])
                running = None
        X = step @ X
    eb = exp_bound(A, tol=tol)
    cells_all = np.concatenate(cells)
    tail = (np.linalg.norm(rows @ X, axis=1)[:, None] * np.linalg.norm(B, axis=0)[None, :] * eb.kappa
            * inflate ** 2)
    k1 = _abs_sum(*l1_parts(A, B, rows, tol=tol))
    return SpacedKernel(width=h * per_cell, cells=cells_all, tail=tail, rate=eb.sigma, k1=k1)


def _abs_sum(pos: np.ndarray, neg: np.ndarray) -> np.ndarray:
    return pos + neg


def limsup_kernels(low: LoweredLoop, R: np.ndarray, Gq: np.ndarray, Lq: np.ndarray,
                   noise: tuple[ChannelSignal, ...], dist: tuple[ChannelSignal, ...],
                   tol: Tolerances) -> tuple[LimsupKernels | None, str]:
    """The integrals of :class:`LimsupKernels`, or (None, why not).

    The periodic-offset refinement applies when some channel has an offset
    y_0,i != 0; the rate-limited one when a coarse look (:func:`_coarse_look`) finds a
    kernel that changes sign often enough to leave it room.  Both need
    int_0^inf H = -R B_w = 0 exactly (a constant shift of E has no limsup effect): true
    by structure for the rows of x_p, of z and of C_p x_p (B_w enters the filter only);
    checked, never assumed.
    """
    blk = low.linear_blocks()
    A, B_w, B_d, C_xp = blk["A"], blk["B_w"], blk["B_d"], blk["C_xp"]
    Cy = low.C_p @ C_xp
    rows = np.vstack([R, Cy])
    if np.any(rows @ B_w):
        return None, "a row of the bound sees the spike error directly (R B_w != 0)"
    offsets = bool(np.any(low.y0))
    Cd = Cy @ A
    n_y = Cy.shape[0]
    try:
        A2 = A @ A
        n0 = _abs_sum(*l1_parts(A, B_w, rows @ A, tol=tol))
        coarse, step = _coarse_look(A, B_w, rows, -spectral_abscissa(A))
        resonant = bool(np.any(n0[:R.shape[0]] > 2 * PRECHECK_MARGIN * coarse[:, :R.shape[0]].max(axis=0)))
        if not offsets and not resonant:
            return None, ("no channel has an output offset y_0, and no kernel changes sign often enough "
                          "for the rate-limited bound to beat the E-box")
        if offsets:
            n1 = _abs_sum(*l1_parts(A, B_w, rows @ A2, tol=tol))
            n2 = _abs_sum(*l1_parts(A, B_w, rows @ A2 @ A, tol=tol))
        else:  # the sawtooth bound is never tried
            n1 = n2 = np.full_like(n0, math.inf)
        lazy = LazySpaced(A, B_w, rows, tol, coarse, step) if resonant else None
        y_pos, y_neg = l1_parts(A, B_w, Cy @ A, tol=tol)
        d_pos, d_neg = l1_parts(A, B_w, Cd @ A, tol=tol)
        y_noise = response_bounds(A, B_w, Cy, list(noise), tol=tol)[0]
        d_noise = response_bounds(A, B_w, Cd, list(noise), tol=tol)[0]
        has_d = B_d.size and np.any(B_d)
        y_dist = response_bounds(A, B_d, Cy, list(dist), tol=tol)[0] if has_d else np.zeros(n_y)
        d_dist = response_bounds(A, B_d, Cd, list(dist), tol=tol)[0] if has_d else np.zeros(n_y)
        y_q = peak_bound(A, Gq, Cy, tol=tol) * Lq[None, :] if Lq.size else np.zeros((n_y, 0))
        d_q = peak_bound(A, Gq, Cd, tol=tol) * Lq[None, :] if Lq.size else np.zeros((n_y, 0))
    except NumericalError as exc:
        return None, f"the refinement's kernels cannot be bounded ({exc})"
    if has_d:  # d enters x_p' directly
        d_sup = np.array([c.sup for c in dist])
        d_dist = d_dist + np.abs(Cy @ B_d) @ d_sup
    if Lq.size:  # and so do the sector terms
        d_q = d_q + np.abs(Cy @ Gq) * Lq[None, :]
    atom = Cd @ B_w  # x_p' jumps where x_f does when the controller feeds y_hat through
    d_pos = d_pos + np.maximum(atom, 0)
    d_neg = d_neg + np.maximum(-atom, 0)
    h0 = np.abs(rows @ A @ B_w)
    h1 = np.abs(rows @ A2 @ B_w)
    return LimsupKernels(n_y=n_y, n0=n0, n1=n1, n2=n2, h0=h0, h1=h1, y_pos=y_pos, y_neg=y_neg, y_noise=y_noise,
                         y_dist=y_dist, y_q=y_q, d_pos=d_pos, d_neg=d_neg, d_noise=d_noise, d_dist=d_dist,
                         d_q=d_q, lazy=lazy), ""


def oscillation_bound(ch: ChannelSignal, period: float) -> float:
    """A bound on the mean over one firing period (length <= ``period``) of
    |int_0^s (w - mean w)|, s in the period (THEORY 4.2, the noise part of g_bar).

    It is at most 2 s (P - s) W / P for sup|w| <= W (mean P W / 3), and at most
    sup_{a<b} |int_a^b w| for every s; a sinusoid a cos(omega t + phi) has
    sup |int_a^b| <= 2 |a| / omega.  A sum of sinusoids: the sum of the terms' bounds.
    """
    if ch.sup == 0:
        return 0.0
    if ch.sinusoids is None:
        return ch.sup * period / 3
    total = 0.0
    for a, omega, _ in ch.sinusoids:
        mean_bound = abs(a) * period / 3
        total += min(mean_bound, 2 * abs(a) / abs(omega)) if omega != 0 else mean_bound
    return min(total, ch.sup * period / 3)


def period_mean_bound(derivative: float, period: float, noise: ChannelSignal) -> float:
    """THEORY 4.2: |mean of xi - Delta / 2 over a firing period| <= D P^2 / 12 + the noise
    part (:func:`oscillation_bound`), for periods at most P long and |v'| <= D (v = y - w).
    The D part is attained by a y that is linear over a period."""
    return derivative * period ** 2 / 12 + oscillation_bound(noise, period)


def sawtooth_bound(delta: float, period: float, g_bar: float, n0: np.ndarray, n1: np.ndarray, n2: np.ndarray,
                   h0: np.ndarray) -> np.ndarray:
    """THEORY 4.2: limsup |int H(t - s) E_i(s) ds| for a channel firing one neuron with
    threshold ``delta``, every firing period at most ``period`` long, and the mean of
    xi - delta / 2 over each period at most ``g_bar``:

        (delta P / 8)(|H'|_1 + P |H''|_1) + g_bar (|H|_1 + P |H'|_1) + (delta / 2) P (|H(0)| + |H'|_1).
    """
    P = period
    return (delta * P / 8) * (n1 + P * n2) + g_bar * (n0 + P * n1) + (delta / 2) * P * (h0 + n1)


@dataclass(frozen=True)
class Firing:
    """What is known of an offset channel's firing once the transient has decayed:
    every period at most ``P`` = Delta / m long, sup y at most ``Y``, |v'| at most ``D``
    (v = y - w), and its noise."""

    delta: float
    P: float
    m: float
    Y: float
    D: float
    noise: ChannelSignal


def _noise_constants(ch: ChannelSignal) -> tuple[float, float]:
    """(W, Omega): sup |w| and a bound on every |int_a^b w| (inf unless w is a sum of
    sinusoids with nonzero frequencies, 2 |a| / omega each)."""
    if ch.sup == 0:
        return 0.0, 0.0
    if ch.sinusoids is None or any(omega == 0 for _, omega, _ in ch.sinusoids):
        return ch.sup, math.inf
    return ch.sup, float(sum(2 * abs(a) / abs(omega) for a, omega, _ in ch.sinusoids))


def moment_bound(f: Firing, n0: np.ndarray, n1: np.ndarray, n2: np.ndarray, h0: np.ndarray,
                 h1: np.ndarray) -> np.ndarray:
    """THEORY 4.2, second order: the sawtooth's first moment over each period is
    -Delta L_k^2 / 12 up to the charge's variation, and summed against H' it telescopes
    (sum_k L_k (H(b_k) - H(a_k))), leaving only the changes of the period length:

        G (|H|_1 + P |H'|_1) + (D P^3 / 24 + N1 / P)(|H'|_1 + P |H''|_1)
        + (Delta / 12)(P |H(a_1)| + P^2 |H''|_1 + (dy Y / m^2)(|H|_1 + P |H'|_1))
        + (Delta P^2 / 4) |H''|_1 + (Delta / 2)(P |H(0)| + (P^2 / 2)(|H'(0)| + |H''|_1)),

    with G = :func:`period_mean_bound`, |H(a_1)| <= |H(0)| + P (|H'(0)| + |H''|_1),
    N1 the noise's part of the first moment (min(Omega P^2 / 2, W P^3 / 6)) and
    dy = D P + 2 min(W, Omega Y / Delta) the change of the mean of y between adjacent
    periods."""
    P, delta = f.P, f.delta
    W, omega = _noise_constants(f.noise)
    G = period_mean_bound(f.D, P, f.noise)
    N1 = min(omega * P * P / 2, W * P ** 3 / 6)
    dy = f.D * P + 2 * min(W, omega * f.Y / delta)
    h_a1 = h0 + P * (h1 + n2)
    return (G * (n0 + P * n1) + (f.D * P ** 3 / 24 + N1 / P) * (n1 + P * n2)
            + (delta / 12) * (P * h_a1 + P * P * n2 + (dy * f.Y / f.m ** 2) * (n0 + P * n1))
            + (delta * P * P / 4) * n2 + (delta / 2) * (P * h0 + (P * P / 2) * (h1 + n2)))


@dataclass(frozen=True)
class Refined:
    """The fixed point's result for one case: the sound spike contributions of the rows
    (x_p, z) and of the y rows; the channels whose bound the periodic-offset
    refinement (``offset_channels``, with their lower bound m_i on |y_i| and firing
    period bound) and the rate-limited one (``rate_channels``) lowered, with the
    bounds Y_i on limsup |y_i| and D_i on limsup |y_i' - w_i'|; the limsup bound on
    |C_p x_p| (per channel), and the rounds run."""

    spike_rows: np.ndarray
    spike_y: np.ndarray
    offset_channels: tuple[int, ...]
    rate_channels: tuple[int, ...]
    m: np.ndarray
    period: np.ndarray
    y_sup: np.ndarray
    derivative: np.ndarray
    y_deviation: np.ndarray
    rounds: int


def refine(ok: LimsupKernels, *, y0: np.ndarray, encoder: AbstractEncoder, pos: np.ndarray, neg: np.ndarray,
           noise: tuple[ChannelSignal, ...], limsup: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray] | None],
           other_rows: np.ndarray, tol: Tolerances, y_other: np.ndarray | float = 0.0) -> Refined | None:
    """The fixed point of THEORY 4.2 for one case.

    ``pos, neg``: the route's E-box parts for its rows; ``other_rows``: their noise and
    disturbance limsup parts; ``limsup(r)`` closes the route's rows r (spike + other
    parts) into (limsup bound of the x_p rows, limsup |z|) or None (no closure).
    ``y_other``: a further limsup part of the y rows (the response to the target's
    constant offset, THEORY 3.0; it adds nothing to limsup |C_p x_p'|, which it leaves
    as t -> inf).  Returns None when neither refinement lowers any bound.
    """
    lo, hi = encoder.error_box()
    th = encoder.thresholds
    n_y = ok.n_y
    n_r = pos.shape[0]
    sign = np.sign(y0)
    active = np.where(sign > 0, th[:, 0], th[:, 1])  # the neuron that fires in the tail
    w_sup = np.array([c.sup for c in noise])
    up_r, dn_r = pos * hi[None, :] + neg * (-lo)[None, :], pos * (-lo)[None, :] + neg * hi[None, :]
    up_y, dn_y = ok.y_pos * hi[None, :] + ok.y_neg * (-lo)[None, :], ok.y_pos * (-lo)[None, :] + ok.y_neg * hi[None, :]
    box = np.vstack([np.maximum(up_r, dn_r), np.maximum(up_y, dn_y)])
    deriv_spike = box_response(ok.d_pos, ok.d_neg, lo, hi)
    sym = np.full((n_r + n_y, n_y), math.inf)  # symmetric per-channel bounds once refined
    infl = 1 + tol.inflate_closed_form

    def spikes() -> tuple[np.ndarray, np.ndarray]:
        out = []
        for up, dn, part in ((up_r, dn_r, slice(0, n_r)), (up_y, dn_y, slice(n_r, n_r + n_y))):
            s, use = sym[part], sym[part] < box[part]
            out.append(np.maximum(np.where(use, 0, up).sum(1), np.where(use, 0, dn).sum(1))
                       + np.where(use, s, 0).sum(1))
        return out[0], out[1]

    offset_ch: set[int] = set()
    rate_ch: set[int] = set()
    m = np.zeros(n_y)
    period = np.full(n_y, math.inf)
    deriv = np.full(n_y, math.inf)
    y_sup = np.full(n_y, math.inf)
    last = None
    rounds = 0
    for rounds in range(1, MAX_ITERATIONS + 1):
        s_r, s_y = spikes()
        closed = limsup(s_r + other_rows)
        if closed is None:
            return None
        rows_lim, zeta = closed
        rho = s_y + ok.y_noise + ok.y_dist + y_other + (ok.y_q @ zeta if ok.y_q.size else 0.0)
        deriv = deriv_spike + ok.d_noise + ok.d_dist + (ok.d_q @ zeta if ok.d_q.size else 0.0)
        now = np.concatenate([rows_lim, rho])
        if last is not None and np.all(np.abs(last - now) <= CONVERGED_REL * np.abs(last)):
            break
        last = now
        # Deflated / inflated for rounding: m is a difference of nearly equal numbers when small.
        slack = tol.inflate_closed_form * (np.abs(y0) + rho + w_sup)
        m = np.abs(y0) - rho - w_sup - slack
        y_sup = np.abs(y0) + rho + w_sup + slack
        for i in range(n_y):
            if sign[i] != 0 and m[i] > 0 and math.isfinite(deriv[i]):
                offset_ch.add(i)
                period[i] = active[i] / m[i]
                g_bar = period_mean_bound(float(deriv[i]), float(period[i]), noise[i])
                col = (ok.n0[:, i], ok.n1[:, i], ok.n2[:, i], ok.h0[:, i])
                saw = sawtooth_bound(float(active[i]), float(period[i]), g_bar, *col)
                firing = Firing(delta=float(active[i]), P=float(period[i]), m=float(m[i]), Y=float(y_sup[i]),
                                D=float(deriv[i]), noise=noise[i])
                second = moment_bound(firing, *col, ok.h1[:, i])
                best = np.minimum(np.minimum(saw, second), active[i] / 2 * ok.n0[:, i])
                sym[:, i] = np.minimum(sym[:, i], best * infl)
        if ok.lazy is not None and ok.lazy.may_beat(th, y_sup, box[:n_r]):
            rate = _rate_bound(ok.lazy.kernel(), th, y_sup) * infl
            rate_ch.update(int(i) for i in np.nonzero(np.any(rate[:n_r] < box[:n_r], axis=0))[0])
            sym = np.minimum(sym, rate)
    if not offset_ch and not rate_ch:
        return None
    s_r, s_y = spikes()
    closed = limsup(s_r + other_rows)
    if closed is None:  # pragma: no cover - the refined rows are below rows that closed
        return None
    rho = s_y + ok.y_noise + ok.y_dist + y_other + (ok.y_q @ closed[1] if ok.y_q.size else 0.0)
    return Refined(spike_rows=s_r, spike_y=s_y, offset_channels=tuple(sorted(offset_ch)),
                   rate_channels=tuple(sorted(rate_ch)), m=m, period=period, y_sup=y_sup, derivative=deriv,
                   y_deviation=rho, rounds=rounds)


def _rate_bound(sk: SpacedKernel, th: np.ndarray, y_sup: np.ndarray) -> np.ndarray:
    """THEORY 4.2, rate-limited channels: per row and channel,
    Y_i int |K| + sum_l Delta_il S(Delta_il / Y_i), S the largest sum of |K| over points
    Delta_il / Y_i apart (:meth:`SpacedKernel.sums`)."""
    with np.errstate(divide="ignore"):
        spacing = [np.where(y_sup > 0, th[:, l] / y_sup, math.inf) for l in (0, 1)]
    charge = sk.k1 * y_sup[None, :]
    jumps = sum(th[None, :, l] * sk.sums(spacing[l]) for l in (0, 1))
    return charge + jumps
