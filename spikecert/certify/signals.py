"""Known and bounded exogenous signals (noise, disturbance) and their responses.

A channel's signal is either a known expression of t (a recognised sum of
sinusoids gets exact frequency-response treatment), a declared sup-norm bound, or
both.  Sup bounds of expressions come from interval arithmetic over t in
[0, inf): sound, never sampled.  A declared bound is only used where interval
arithmetic proves it; otherwise the proven bound is used and the check warns.
A declared "bound" that is not a number >= 0 (negative, NaN: :class:`~spikecert.model.Signal`
refuses them, but a signal can be altered after construction) is never used: the
channel gets no finite bound, which fails ``signal_bounds``.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from ..errors import SpecError
from ..expr import interval_sup_abs
from ..model import Signal
from ..tolerances import DEFAULT_TOLERANCES, Tolerances
from .kernels import exp_bound, peak_bound

__all__ = ["ChannelSignal", "analyse_signal", "response_bounds"]


@dataclass(frozen=True)
class ChannelSignal:
    """What is known of one channel: ``sinusoids`` (a, omega, phase) meaning
    sum a cos(omega t + phase) exactly, or None; ``sup`` a sound bound on
    sup_t>=0 |s(t)|; ``note`` a warning when a declared bound could not be used."""

    sinusoids: tuple[tuple[float, float, float], ...] | None
    sup: float
    source: str
    note: str = ""


def analyse_signal(signal: Signal, name: str, *, tol: Tolerances = DEFAULT_TOLERANCES) -> list[ChannelSignal]:
    """Classify each channel of ``signal`` and bound it soundly.

    A declared bound that interval arithmetic cannot prove is sampled at
    tol.signal_refute_samples points of [0, tol.signal_refute_horizon]; a sample above
    it turns the warning into a refutation (the proven bound is used either way)."""
    if len(signal.bounds) != len(signal.expressions):  # Signal refuses it; never truncate to the shorter
        raise SpecError(f"has {len(signal.bounds)} bounds for {len(signal.expressions)} channels",
                        path=f"{name}.bounds", expected="one bound (or None) per channel")
    out = []
    for i, (expr, declared) in enumerate(zip(signal.expressions, signal.bounds)):
        if declared is not None and not _is_bound(declared):
            out.append(ChannelSignal(sinusoids=None, sup=math.inf, source="invalid declared bound",
                                     note=f"{name}[{i}]: declared bound {declared!r} is not a bound on sup|s(t)| "
                                          "(a number >= 0); it is not used and the channel has no bound"))
            continue
        if expr is None:
            sup = 0.0 if declared is None else float(declared)
            out.append(ChannelSignal(sinusoids=None if sup else (), sup=sup,
                                     source="zero" if sup == 0 else "declared"))
            continue
        sins = expr.sinusoids("t")
        proven = interval_sup_abs(expr, {"t": (0.0, math.inf)})
        if sins is not None:
            proven = min(proven, float(sum(abs(a) for a, _, _ in sins)))
        note = ""
        sup = proven
        if declared is not None:
            if proven <= declared:
                sup = proven  # the proven one is at least as tight
            else:
                note = (f"{name}[{i}]: declared bound {declared:g} not proven (interval arithmetic gives "
                        f"{proven:g}); the proven bound is used")
                ts = np.linspace(0.0, tol.signal_refute_horizon, tol.signal_refute_samples)
                vals = np.array([abs(expr.evaluate({"t": float(t)})) for t in ts])
                if vals.max() > declared:
                    note = (f"{name}[{i}]: declared bound {declared:g} is refuted: |s({ts[vals.argmax()]:g})| = "
                            f"{vals.max():g}; the proven bound {proven:g} is used")
        out.append(ChannelSignal(sinusoids=tuple(sins) if sins is not None else None, sup=sup,
                                 source="sinusoids" if sins is not None else "interval", note=note))
    return out


def _is_bound(value: object) -> bool:
    """A usable declared bound: a real number >= 0 (False for NaN, negatives, non-numbers)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and float(value) >= 0


def response_bounds(A: np.ndarray, B: np.ndarray, C: np.ndarray, channels: list[ChannelSignal], *,
                    tol: Tolerances = DEFAULT_TOLERANCES) -> tuple[np.ndarray, np.ndarray]:
    """Bounds on each component of C x for x' = A x + B s(t), x(0) = 0.

    Returns ``(limsup, alltime)``: ``limsup[i]`` bounds limsup_t |(C x)_i(t)|
    (exact steady-state amplitudes for sinusoids, peak-to-peak gains otherwise);
    ``alltime[i]`` bounds sup_t>=0 |(C x)_i(t)|: for sinusoids the smaller of the
    peak-to-peak bound and the steady state plus its decaying transient
    |C_i exp(At) x_ss(0)| <= |C_i| kappa |x_ss(0)|.  Steady-state amplitudes and the
    transient are inflated by tol.inflate_closed_form for rounding.
    """
    n_out = C.shape[0]
    limsup = np.zeros(n_out)
    alltime = np.zeros(n_out)
    if not channels or all(ch.sup == 0 for ch in channels):
        return limsup, alltime
    peak = peak_bound(A, B, C, tol=tol)
    eb = exp_bound(A, tol=tol)
    n = A.shape[0]
    for j, ch in enumerate(channels):
        if ch.sup == 0:
            continue
        p2p = peak[:, j] * ch.sup
        if ch.sinusoids is None:
            limsup += p2p
            alltime += p2p
            continue
        amp = np.zeros(n_out)
        x0 = np.zeros(n)
        for a, w, ph in ch.sinusoids:
            # x_ss(t) = Re[(jw I - A)^-1 B_j a e^{j ph} e^{jwt}]
            phasor = np.linalg.solve(1j * w * np.eye(n) - A, B[:, j]) * a * np.exp(1j * ph)
            amp += np.abs(C @ phasor)
            x0 += phasor.real
        amp *= 1 + tol.inflate_closed_form
        trans = np.linalg.norm(C, axis=1) * eb.kappa * np.linalg.norm(x0) * (1 + tol.inflate_closed_form)
        limsup += np.minimum(amp, p2p)
        alltime += np.minimum(amp + trans, p2p)
    return limsup, alltime
