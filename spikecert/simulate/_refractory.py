"""The compiled scan/fire pairs of the refractory integrate-and-fire encoder, in the
postpone semantics (THEORY 9.1.1 and 9.9; :class:`~spikecert.model.encoders.RefractoryIntegrateAndFire`)
and in the clamp semantics (:class:`~spikecert.model.encoders.ClampedIntegrateAndFire`).

**Postpone.**
After neuron (c, l) fires at t it is refractory on [t, t + tau_r): ``fire`` is
integrate-and-fire's, and then sets the end of each fired neuron's window
(``wk.held[c, l] = t + tau_r``).  ``scan`` is integrate-and-fire's on the part of the step
up to the earliest window end inside it, with the potential of a neuron still in its
window handed over as -inf (its threshold is not tested; ``_advance_channel`` integrates
its real potential all the same).  The window's end is an event: the scan stops there,
the kernel cuts the step there as at a full piece buffer, and the next scan, starting at
the window's end, fires at once (a crossing at its start) a neuron whose potential has
reached its threshold meanwhile: reset by subtraction, and a new window.  Otherwise the
neuron fires when its potential next reaches its threshold.

**Clamp.**  After neuron (c, l) fires at t its potential is held at 0 on [t, t + tau_r):
``fire`` is integrate-and-fire's, then sets the window's end and the neuron's
``wk.clamped`` flag (:func:`~._kernels._advance_channel` leaves a clamped potential as it
is: the charge arriving in the window is lost) and its potential to 0.  ``scan`` is
integrate-and-fire's up to the earliest window end in the step, with a clamped neuron's
potential handed over as -inf (no crossing is searched); the window's end is an event
(the step is cut there), where the next scan releases the neuron, whose potential
integrates from 0 again.
"""

from __future__ import annotations

import numpy as np

from ._kernels import (
    J_NEV,
    EncoderModel,
    EncoderPair,
    FloatArray,
    KernelOutput,
    KernelSettings,
    KernelState,
    KernelWork,
    _fire,
    _jit,
    _scan_channel,
)

__all__ = ["POSTPONE_PAIR", "CLAMP_PAIR"]


@_jit
def _scan_postpone(c: int, ta: float, tb: float, t0: float, h: float, xi: FloatArray, enc: EncoderModel,
                   wk: KernelWork) -> float:
    """Channel c's scan over [ta, tb] (the contract of :class:`~._kernels.EncoderPair`),
    stopping at the earliest window end inside it; a neuron out of its window whose
    potential has reached its threshold crosses at ta (it fires at the window's end)."""
    due0 = wk.held[c, 0] <= ta and xi[c, 0] >= enc.thr[c, 0]
    due1 = wk.held[c, 1] <= ta and xi[c, 1] >= enc.thr[c, 1]
    if due0 or due1:
        wk.npc[c] = 0
        wk.t_cross[c] = ta
        wk.l_cross[c] = 2 if (due0 and due1) else (0 if due0 else 1)
        return ta
    end = tb
    for lo in range(2):
        if ta < wk.held[c, lo] < end:
            end = wk.held[c, lo]
        wk.xi_scan[c, lo] = xi[c, lo] if wk.held[c, lo] <= ta else -np.inf
    return _scan_channel(c, ta, end, t0, h, wk.xi_scan, enc, wk)


@_jit
def _fire_postpone(t: float, t_best: float, merge_tol: float, cf: KernelSettings, enc: EncoderModel,
                   sv: KernelState, wk: KernelWork, out: KernelOutput) -> int:
    """Integrate-and-fire's firing, then a new window for each neuron that fired."""
    for c in range(enc.C_y.shape[0]):
        if wk.t_cross[c] > t_best + merge_tol:
            continue
        for lo in range(2):
            if wk.l_cross[c] == lo or wk.l_cross[c] == 2:
                wk.held[c, lo] = t + enc.refractory[c, lo]
    return _fire(t, t_best, merge_tol, cf, enc, sv, wk, out)


#: The postpone pair (:data:`spikecert.simulate.simulator.KERNEL_ENCODERS` code 1).
POSTPONE_PAIR = EncoderPair.of(_scan_postpone, _fire_postpone)


@_jit
def _scan_clamp(c: int, ta: float, tb: float, t0: float, h: float, xi: FloatArray, enc: EncoderModel,
                wk: KernelWork) -> float:
    """Channel c's scan over [ta, tb] (the contract of :class:`~._kernels.EncoderPair`),
    stopping at the earliest window end inside it; a neuron whose window has ended by ta
    is released (its potential, held at 0, integrates again)."""
    end = tb
    for lo in range(2):
        if wk.held[c, lo] <= ta:
            wk.clamped[c, lo] = 0.0
        elif wk.held[c, lo] < end:
            end = wk.held[c, lo]
        wk.xi_scan[c, lo] = xi[c, lo] if wk.clamped[c, lo] == 0.0 else -np.inf
    return _scan_channel(c, ta, end, t0, h, wk.xi_scan, enc, wk)


@_jit
def _fire_clamp(t: float, t_best: float, merge_tol: float, cf: KernelSettings, enc: EncoderModel,
                sv: KernelState, wk: KernelWork, out: KernelOutput) -> int:
    """Integrate-and-fire's firing, then each neuron that fired held at 0 for its tau_r
    (the event record shows the held potential, 0)."""
    status = _fire(t, t_best, merge_tol, cf, enc, sv, wk, out)
    e = sv.ist[J_NEV] - 1
    for c in range(enc.C_y.shape[0]):
        if wk.t_cross[c] > t_best + merge_tol:
            continue
        for lo in range(2):
            if (wk.l_cross[c] == lo or wk.l_cross[c] == 2) and enc.refractory[c, lo] > 0.0:
                wk.held[c, lo] = t + enc.refractory[c, lo]
                wk.clamped[c, lo] = 1.0
                sv.xi[c, lo] = 0.0
                if cf.events:
                    out.ev_xi[e, c, lo] = 0.0
    return status


#: The clamp pair (:data:`spikecert.simulate.simulator.KERNEL_ENCODERS` code 2).
CLAMP_PAIR = EncoderPair.of(_scan_clamp, _fire_clamp)
