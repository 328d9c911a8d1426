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

The same closed form gives the worst initial states of the linear part: the X0 on the
sphere |X0| = R that maximises |C exp(A t) X0| is R times the leading right singular
vector of C exp(A t) (:func:`peak_seeds`: seeds of the full-state search).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.linalg import expm

from ..cases import Envelope
from ..model import ClosedLoop
from .space import BANG_SHARPNESS, BoundedChannel, Candidate, SearchSpace

__all__ = ["kernel_sign_candidates", "peak_directions", "peak_seeds", "sign_pattern_text"]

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


def kernel_sign_candidates(loop: ClosedLoop, channels: tuple[BoundedChannel, ...], base: Candidate,
                           horizon: float) -> list[Candidate]:
    """For each x_p component and sign, ``base`` (its initial state) with the bounded
    channels following the time-reversed sign of their kernel to that component at
    t = ``horizon``."""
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
            out.append(replace(base, signals=tuple(texts), z=None))
    return out


def _propagators(A: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """exp(A t_0) and the step exp(A (t_1 - t_0)) of evenly spaced ``times``."""
    step = expm(A * (times[1] - times[0])) if len(times) > 1 else np.eye(len(A))
    return expm(A * times[0]), step


def _propagated(A: np.ndarray, C: np.ndarray, times: np.ndarray,
                propagators: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """C exp(A t_k) for evenly spaced ``times`` (k x rows x n); ``propagators``:
    :func:`_propagators` of (A, times), when the caller has them."""
    start, step = _propagators(A, times) if propagators is None else propagators
    out = np.empty((len(times),) + C.shape)
    out[0] = C @ start
    for k in range(1, len(times)):
        out[k] = out[k - 1] @ step
    return out


def peak_directions(A: np.ndarray, C: np.ndarray, times: np.ndarray, weight: np.ndarray | None = None,
                    count: int = 1, *, propagators: tuple[np.ndarray, np.ndarray] | None = None) -> list[np.ndarray]:
    """Unit initial states X0 of x' = A x that maximise |C x(t)| at the ``count`` times of
    ``times`` where sigma_max(C exp(A t)) * weight(t) is largest (largest first): the
    leading right singular vectors there, both signs.  For the envelope claim (C = C_xp,
    weight 1 / envelope(t, R)) and the dwell time (C a row of y: its peak over t) these are
    the linear part's worst initial states, the seeds of the search.  ``propagators``:
    exp(A t_0) and exp(A (t_1 - t_0)) (:func:`_propagators`), for a caller that asks
    for several C."""
    M = _propagated(A, C, times, propagators)
    svals = np.array([np.linalg.norm(m, 2) for m in M])
    score = svals * (1.0 if weight is None else weight)
    out: list[np.ndarray] = []
    used: list[int] = []
    for k in np.argsort(-score, kind="stable"):
        if len(used) == count:
            break
        if any(abs(int(k) - j) < max(1, len(times) // (4 * count)) for j in used):
            continue  # another time of the same peak
        used.append(int(k))
        v = np.linalg.svd(M[k])[2][0]
        out += [v, -v]
    return out


#: Times sampled on [t_after, horizon] (envelope) and [0, horizon] (dwell) for the seeds.
SEED_TIMES = 200
#: Envelope seeds: this many distinct times (each with both signs).
ENVELOPE_SEED_TIMES = 3
#: Floor of the envelope where its inverse weighs the peak search (an envelope is positive;
#: the floor only keeps a division finite).
ENVELOPE_FLOOR = 1e-300


def peak_seeds(space: SearchSpace, loop: ClosedLoop, claim: str, envelope: Envelope | None, t_after: float,
               horizon: float) -> list[np.ndarray]:
    """Optimiser points (:meth:`SearchSpace.encode`, on the sphere |X0| = R, the spec's
    potentials) of the linear part's worst initial states for ``claim``: for the envelope,
    the states maximising |x_p(t)| / envelope(t, R) at its largest peaks on [t_after,
    horizon]; for the dwell time, the states maximising each output's peak |y_i(t)| on
    [0, horizon].  Empty with ``--box`` (no full state is searched) and for the ultimate
    bound (a limsup does not depend on X0)."""
    if space.box is not None or space.radius <= 0 or claim == "ultimate_bound":
        return []
    low = loop.lower()
    blocks = low.linear_blocks()
    A, C_xp = blocks["A"], blocks["C_xp"]
    if claim == "envelope":
        if envelope is None:
            return []
        ts = np.linspace(t_after, horizon, SEED_TIMES)
        dirs = peak_directions(A, C_xp, ts, 1.0 / np.maximum(envelope.at(ts, space.radius), ENVELOPE_FLOOR),
                               ENVELOPE_SEED_TIMES)
    else:
        rows = np.vstack([lk.rows for lk in low.spiking])
        ts = np.linspace(0.0, horizon, SEED_TIMES)
        exps = _propagators(A, ts)  # once for every row
        dirs = [d for r in rows for d in peak_directions(A, r[None, :], ts, propagators=exps)]
    seeds = [space.encode(space.radius * d) for d in dirs]
    return [z for z in seeds if z is not None]
