"""Explicit bounds of THEORY sections 2 and 4.

* :func:`seed_constants`: gamma_z, c_z, gamma_s and the seed bound on |x_fe|.
* :func:`spike_error_bound`: the tight componentwise bound on y_hat_e = C_f x_fe
  from the box E(t) lives in.
* :func:`box_response`: the bound of a kernel response int H(s) E(t - s) ds against
  that box (used for y_hat_e and, in the LTI case, directly for x_p).
* :func:`error_response`: the link's part of rows against the functional its encoder
  names (:class:`~spikecert.model.encoders.ErrorFunctional`): the E-box bound, or the
  leaky encoder's H + a K against the potentials' box (THEORY 9.2).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..model import AbstractEncoder, LoweredLoop
from ..model.encoders import ErrorFunctional
from ..tolerances import DEFAULT_TOLERANCES, Tolerances
from .kernels import exp_bound, l1_parts, l1_spectral

__all__ = ["seed_constants", "box_response", "spike_error_bound", "spike_error_bounds", "error_response"]


def box_response(pos: np.ndarray, neg: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """sup |int_0^t H_i(s) E(t - s) ds| with int H^+ = pos, int H^- = neg, E in [lo, hi]."""
    up = pos @ hi + neg @ (-lo)
    down = pos @ (-lo) + neg @ hi
    return np.maximum(up, down)


def error_response(fn: ErrorFunctional, pos: np.ndarray, neg: np.ndarray, *, A: np.ndarray, B: np.ndarray,
                   R: np.ndarray, tol: Tolerances) -> tuple[np.ndarray, np.ndarray]:
    """The link's part of rows ``R`` of X' = A X - B e (kernel K(u) = R exp(A u) B, atom
    K(0) = R B, H = K'): ``(limsup, all-time)`` bounds per row (THEORY 9.0-9.2).

    An ideal functional (``fn.ideal``): :func:`box_response` of the caller's parts
    ``pos, neg`` of H (with the atom where the caller's rows have one) against the E-box,
    both bounds the same number (the ideal certificate, unchanged).  A leaky one
    (Theorem 9.2): pos_l, neg_l the parts of H + a_l K (atom K(0)) = R exp(A u) (A B + B
    diag(a_l)) for neuron l, the bound max(up, down) with up = Delta_1 pos_1 + Delta_2
    neg_2, down = Delta_1 neg_1 + Delta_2 pos_2 (Delta_1 = ``fn.hi``, Delta_2 = -``fn.lo``),
    and the all-time bound that plus sup_t |K| |Xi(0)| (``fn.initial`` = |Xi(0)|), with
    sup K <= min(K(0) + pos(H), neg(H)) and sup -K <= min(neg(H) - K(0), pos(H)) since
    K(t) = K(0) + int_0^t H = -int_t^inf H.
    """
    if fn.ideal:
        r = box_response(pos, neg, fn.lo, fn.hi)
        return r, r
    assert fn.leak is not None and fn.initial is not None
    D = R @ B
    atom_pos, atom_neg = np.maximum(D, 0), np.maximum(-D, 0)
    parts = []
    for l in (0, 1):
        p, n = l1_parts(A, A @ B + B * fn.leak[:, l][None, :], R, tol=tol)
        parts.append((p + atom_pos, n + atom_neg))
    (p1, n1), (p2, n2) = parts
    d1, d2 = fn.hi, -fn.lo
    lim = np.maximum(p1 @ d1 + n2 @ d2, n1 @ d1 + p2 @ d2)
    h_pos, h_neg = l1_parts(A, B, R @ A, tol=tol)
    # K(t) = K(0) + int_0^t H = -int_t^inf H (A Hurwitz): K <= min(K(0) + pos, neg), -K <= min(neg - K(0), pos)
    sup_k = np.maximum(np.minimum(D + h_pos, h_neg), np.minimum(h_neg - D, h_pos))
    return lim, lim + sup_k @ fn.initial


@lru_cache(maxsize=32)
def _decoder_kernels(A: bytes, B: bytes, C: bytes, n_f: int, n_y: int, n_yhat: int, tol: Tolerances):
    """Delta-independent integrals of the decoder kernels (cached per decoder and tolerances)."""
    A_f = np.frombuffer(A).reshape(n_f, n_f)
    B_f = np.frombuffer(B).reshape(n_f, n_y)
    C_f = np.frombuffer(C).reshape(n_yhat, n_f)
    spectral = l1_spectral(A_f, B_f, A_f, tol=tol)  # int ||A_f exp(A_f s) B_f|| ds
    pos, neg = l1_parts(A_f, B_f, C_f @ A_f, tol=tol)
    return spectral, pos, neg


def _kernels(low: LoweredLoop, tol: Tolerances, link: str):
    A, B, C = (np.ascontiguousarray(M, dtype=float) for M in low.link(link).filter)
    return _decoder_kernels(A.tobytes(), B.tobytes(), C.tobytes(), A.shape[0], B.shape[1], C.shape[0], tol)


def seed_constants(low: LoweredLoop, encoder: AbstractEncoder, *, tol: Tolerances = DEFAULT_TOLERANCES,
                   link: str = "sensor") -> dict:
    """THEORY section 2, seed constants.

    gamma_z = ||B_f|| + int_0^inf ||A_f exp(A_f s) B_f|| ds;
    c_z >= sup_t ||exp(A_f t) B_f + B_f|| via ||exp(A_f t)|| <= kappa;
    |x_fe(t)| <= (2 gamma_z sqrt(n_y) + c_z)|alpha|, gamma_s = 2 (c_z + 2 gamma_z sqrt(n_y)).
    The filter is that of the link named ``link`` (another link's, e.g. the plant input's
    A_g, B_g, C_g: THEORY section 7); default the sensor decoder.  For an encoder whose
    error is not in the E-box (a leaky one, THEORY 9.2) the two bounds on |x_fe| and
    |y_hat_e| are left out: they would not hold.
    """
    A, B, C = low.link(link).filter
    n_y = B.shape[1]
    integral = _kernels(low, tol, link)[0]
    bn = float(np.linalg.norm(B, 2))
    gamma_z = bn + integral
    kappa = exp_bound(A, tol=tol).kappa
    c_z = bn * (1 + kappa)
    alpha = float(np.linalg.norm(encoder.thresholds))  # |alpha| with the gain kappa in B_f
    xfe = (2 * gamma_z * np.sqrt(n_y) + c_z) * alpha
    if not encoder.error_functional().ideal:  # the seed bound rests on the E-box, which a leak leaves (THEORY 9.2)
        return dict(gamma_z=gamma_z, c_z=c_z, gamma_s=2 * (c_z + 2 * gamma_z * np.sqrt(n_y)), alpha_norm=alpha)
    return dict(gamma_z=gamma_z, c_z=c_z, gamma_s=2 * (c_z + 2 * gamma_z * np.sqrt(n_y)),
                x_fe_bound=xfe, y_hat_e_bound=float(np.linalg.norm(C, 2)) * xfe, alpha_norm=alpha)


def spike_error_bound(low: LoweredLoop, encoder: AbstractEncoder, *, tol: Tolerances = DEFAULT_TOLERANCES,
                      link: str = "sensor") -> np.ndarray:
    """Componentwise sup_t |y_hat_e,i(t)| (THEORY section 2, tight bound): the all-time
    bound of :func:`spike_error_bounds`."""
    return spike_error_bounds(low, encoder, tol=tol, link=link)[1]


def spike_error_bounds(low: LoweredLoop, encoder: AbstractEncoder, *, tol: Tolerances = DEFAULT_TOLERANCES,
                       link: str = "sensor") -> tuple[np.ndarray, np.ndarray]:
    """Componentwise limsup and sup over t of |y_hat_e,i(t)| (THEORY section 2, tight bound;
    9.2 for a leaky encoder).

    y_hat_e(t) = C_f B_f E(t) + int_0^t C_f A_f exp(A_f s) B_f E(t - s) ds, with
    E(t) in the box of :meth:`Encoder.error_box` (threshold units; the encoder gain
    is in the lowered B_f); the filter of the link named ``link`` (default the sensor's).
    Against the encoder's :meth:`~spikecert.model.encoders.AbstractEncoder.error_functional`
    (:func:`error_response`): the two bounds are one for the ideal encoder.
    """
    fn = encoder.error_functional()
    _, pos, neg = _kernels(low, tol, link)
    # The direct term is the kernel's atom at s = 0: E(t) is one of the E(t - s), so
    # it joins the same linear functional (maximising it separately is sound but loose).
    A, B, C = low.link(link).filter
    D = C @ B
    return error_response(fn, pos + np.maximum(D, 0), neg + np.maximum(-D, 0), A=A, B=B, R=C, tol=tol)
