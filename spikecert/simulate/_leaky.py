"""The compiled scan of the leaky integrate-and-fire encoder (THEORY 9.2 and 9.9;
:class:`~spikecert.model.encoders.LeakyIntegrateAndFire`).

Each potential follows xi' = -a xi + y^+ (resp. y^-) on the sign-constant pieces of y; the
kernel's :func:`~._kernels._advance_channel` advances it so (``EncoderModel.leak``), and
``fire`` is integrate-and-fire's (reset by Delta, floored at 0: to 0 at a crossing).  The
scan splits [ta, tb] into the channel's sign-constant pieces with integrate-and-fire's scan
(handed potentials of -inf, so it looks for no crossing), then finds the first t where a
potential reaches its threshold.  g = Delta - xi is no longer monotone on a piece (the
leak pulls the potential down while y^+ < a xi), so the first root is isolated by interval
bisection, leftmost first: while xi <= Delta, |g'| = |a xi - y^+-| <= a Delta + sup |y|, so an
interval [u, v] with g(u) + g(v) > (a Delta + sup |y|) (v - u) has no root, and an interval
that cannot be excluded is halved down to a width of a few ulps of t (where a root is the
end at which g <= 0, and a touch that stays above the threshold is no crossing).
"""

from __future__ import annotations

import numpy as np

from ._kernels import (
    DFS_CAP,
    EPS,
    ROOT_FLOOR,
    EncoderModel,
    EncoderPair,
    FloatArray,
    KernelWork,
    _fire,
    _jit,
    _leaky_potential,
    _scan_channel,
    _y,
    _y_variation,
)

__all__ = ["LEAKY_PAIR", "LEAK_ROOT_ULPS"]

#: Width (in ulps of t) below which the first-root isolation stops halving an interval.
LEAK_ROOT_ULPS = 8.0


@_jit
def _first_crossing(c: int, lo: int, ta: float, tb: float, t0: float, h: float, xi: FloatArray,
                    enc: EncoderModel, wk: KernelWork) -> float:
    """The first t in [ta, tb] where neuron (c, lo)'s leaky potential reaches its
    threshold (inf for none), tb within the stored pieces of the channel."""
    thr = enc.thr[c, lo]
    rate = enc.leak[c, lo]
    x_a = xi[c, lo]
    if x_a >= thr:
        return ta
    wk.dfs[0, 0] = ta
    wk.dfs[0, 1] = tb
    sp = 1
    while sp > 0:
        sp -= 1
        u = wk.dfs[sp, 0]
        v = wk.dfs[sp, 1]
        gu = thr - _leaky_potential(c, lo, x_a, ta, u, t0, h, enc, wk)
        gv = thr - _leaky_potential(c, lo, x_a, ta, v, t0, h, enc, wk)
        width = v - u
        if gu <= 0.0:  # the leftmost interval's start: reached there
            return u
        m = 0.5 * (u + v)
        slope = rate * thr + abs(_y(c, m, t0, h, enc, wk.cy)) + _y_variation(c, m, 0.5 * width, t0, h, enc, wk.cy)
        if gu + gv > slope * width:
            continue  # no root in [u, v]
        if width <= LEAK_ROOT_ULPS * EPS * max(abs(u), abs(v)) + ROOT_FLOOR or not (u < m < v) \
                or sp + 2 > DFS_CAP:
            if gv <= 0.0:
                return v
            continue  # within a few ulps of the threshold without reaching it: no crossing
        wk.dfs[sp, 0] = m  # the right half below, the left half on top: leftmost first
        wk.dfs[sp, 1] = v
        wk.dfs[sp + 1, 0] = u
        wk.dfs[sp + 1, 1] = m
        sp += 2
    return np.inf


@_jit
def _scan_leaky(c: int, ta: float, tb: float, t0: float, h: float, xi: FloatArray, enc: EncoderModel,
                wk: KernelWork) -> float:
    """Channel c's scan over [ta, tb] (the contract of :class:`~._kernels.EncoderPair`):
    its sign-constant pieces, then the first crossing of either leaky potential."""
    wk.xi_scan[c, 0] = -np.inf  # integrate-and-fire's scan looks for no crossing: pieces only
    wk.xi_scan[c, 1] = -np.inf
    end = _scan_channel(c, ta, tb, t0, h, wk.xi_scan, enc, wk)
    t0_cross = _first_crossing(c, 0, ta, end, t0, h, xi, enc, wk)
    t1_cross = _first_crossing(c, 1, ta, end, t0, h, xi, enc, wk)
    first = min(t0_cross, t1_cross)
    wk.t_cross[c] = first
    if first == np.inf:
        return end
    wk.l_cross[c] = 2 if t0_cross == t1_cross else (0 if t0_cross < t1_cross else 1)
    return first


#: The leaky pair (:data:`spikecert.simulate.simulator.KERNEL_ENCODERS` code 3): the scan
#: above, integrate-and-fire's fire.
LEAKY_PAIR = EncoderPair.of(_scan_leaky, _fire)
