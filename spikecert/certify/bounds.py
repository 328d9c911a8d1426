"""Explicit bounds of THEORY sections 2 and 4.

* :func:`seed_constants`: gamma_z, c_z, gamma_s and the seed bound on |x_fe|.
* :func:`spike_error_bound`: the tight componentwise bound on y_hat_e = C_f x_fe
  from the box E(t) lives in.
* :func:`box_response`: the bound of a kernel response int H(s) E(t - s) ds against
  that box (used for y_hat_e and, in the LTI case, directly for x_p).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..model import AbstractEncoder, LoweredLoop
from ..tolerances import DEFAULT_TOLERANCES, Tolerances
from .kernels import exp_bound, l1_parts, l1_spectral

__all__ = ["seed_constants", "box_response", "spike_error_bound"]


def box_response(pos: np.ndarray, neg: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """sup |int_0^t H_i(s) E(t - s) ds| with int H^+ = pos, int H^- = neg, E in [lo, hi]."""
    up = pos @ hi + neg @ (-lo)
    down = pos @ (-lo) + neg @ hi
    return np.maximum(up, down)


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
    A_g, B_g, C_g: THEORY section 7); default the sensor decoder.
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
    return dict(gamma_z=gamma_z, c_z=c_z, gamma_s=2 * (c_z + 2 * gamma_z * np.sqrt(n_y)),
                x_fe_bound=xfe, y_hat_e_bound=float(np.linalg.norm(C, 2)) * xfe, alpha_norm=alpha)


def spike_error_bound(low: LoweredLoop, encoder: AbstractEncoder, *, tol: Tolerances = DEFAULT_TOLERANCES,
                      link: str = "sensor") -> np.ndarray:
    """Componentwise sup_t |y_hat_e,i(t)| (THEORY section 2, tight bound).

    y_hat_e(t) = C_f B_f E(t) + int_0^t C_f A_f exp(A_f s) B_f E(t - s) ds, with
    E(t) in the box of :meth:`Encoder.error_box` (threshold units; the encoder gain
    is in the lowered B_f); the filter of the link named ``link`` (default the sensor's).
    """
    lo, hi = encoder.error_box()
    _, pos, neg = _kernels(low, tol, link)
    # The direct term is the kernel's atom at s = 0: E(t) is one of the E(t - s), so
    # it joins the same linear functional (maximising it separately is sound but loose).
    _, B, C = low.link(link).filter
    D = C @ B
    return box_response(pos + np.maximum(D, 0), neg + np.maximum(-D, 0), lo, hi)
