"""Closed-form worst-case signals of the LTI part, as witnesses (issue 10).

For x' = A x + B s with |s_j| <= W_j, the input that maximises the component
z_k(T) = C_k x(T) from x(0) = 0 is s_j(t) = W_j sign(h_kj(T - t)) on [0, T], where
h_kj(t) = C_k exp(A t) B_j is the kernel: z_k(T) then equals sum_j W_j
integral_0^T |h_kj| (the peak-to-peak gain on [0, T]).  The falsifier drives the loop's
bounded channels (:class:`~spikecert.falsify.space.BoundedChannel`) with it, for every
component of x_p and both signs, through the linear part of Sigma_cont
(:meth:`~spikecert.model.LoweredLoop.linear_blocks`); the spiking error and any
nonlinearity act on top, which is why these are candidates to simulate, not values.

A sign pattern with switching times t_1 < ... < t_m is written as the expression
s0 W prod_k tanh(K (t - t_k)) (|s| < W; within 1 % of +-W outside 2.6 / K of each switch,
K = :data:`~spikecert.falsify.space.BANG_SHARPNESS`).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from ..model import ClosedLoop
from .space import BANG_SHARPNESS, BoundedChannel, Candidate

__all__ = ["kernel_sign_candidates", "sign_pattern_text"]

#: Samples of each kernel on [0, T] to locate its sign changes.
KERNEL_SAMPLES = 4000
#: At most this many switches per signal (the ones nearest to T matter most: the kernel
#: decays); a longer pattern would make the expression slow to evaluate.
MAX_SWITCHES = 48


def sign_pattern_text(bound: float, sign0: float, switches: np.ndarray) -> str:
    """sign0 * W * prod tanh(K (t - t_k)): bang-bang with sign ``sign0`` before the first switch."""
    factors = "".join(f"*tanh({BANG_SHARPNESS!r}*(t - {float(t)!r}))" for t in switches)
    sign = float(sign0) * (-1.0) ** len(switches)  # each factor is negative before its switch
    return f"{sign * bound!r}{factors}"


def _switches(values: np.ndarray, ts: np.ndarray) -> tuple[float, np.ndarray]:
    """Sign before the first change, and the change times (linear interpolation)."""
    s = np.sign(values)
    nz = np.flatnonzero(s)
    if nz.size == 0:
        return 1.0, np.zeros(0)
    s = s[nz]
    t, v = ts[nz], values[nz]
    k = np.flatnonzero(s[1:] != s[:-1])
    cross = t[k] - v[k] * (t[k + 1] - t[k]) / (v[k + 1] - v[k])
    return float(s[0]), cross


def kernel_sign_candidates(loop: ClosedLoop, channels: tuple[BoundedChannel, ...], x_p0: np.ndarray,
                           horizon: float) -> list[Candidate]:
    """For each x_p component and sign, the candidate whose bounded channels follow the
    time-reversed sign of their kernel to that component at t = ``horizon``."""
    if not channels:
        return []
    blocks = loop.lower().linear_blocks()
    A, C = blocks["A"], blocks["C_xp"]
    cols = [blocks["B_w"][:, ch.index] if ch.signal == "noise" else blocks["B_d"][:, ch.index] for ch in channels]
    B = np.column_stack(cols)
    ts = np.linspace(0.0, horizon, KERNEL_SAMPLES)
    step = expm(A * (ts[1] - ts[0]))
    X = np.empty((KERNEL_SAMPLES,) + B.shape)
    X[0] = B
    for k in range(1, KERNEL_SAMPLES):
        X[k] = step @ X[k - 1]
    h = np.einsum("pn,knj->kpj", C, X)  # h[k, p, j] = C_p exp(A t_k) B_j
    out = []
    for p in range(C.shape[0]):
        for sign in (1.0, -1.0):
            texts = []
            for j, ch in enumerate(channels):
                # s_j(t) = W sign(h(T - t)): sample h at T - t, i.e. reversed.
                s0, cross = _switches(sign * h[::-1, p, j], ts)
                cross = cross[-MAX_SWITCHES:]
                if cross.size and cross.size == MAX_SWITCHES:
                    s0 = float(np.sign(sign * h[::-1, p, j][np.searchsorted(ts, cross[0]) - 1]) or 1.0)
                texts.append(sign_pattern_text(ch.bound, s0, cross))
            out.append(Candidate(x_p0=np.array(x_p0, float), signals=tuple(texts)))
    return out
