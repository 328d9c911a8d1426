"""Observer-based controller design from pole lists (THEORY section 5).

The augmented pair is A_cont = [[A_p, 0], [B_f C_p, A_f]], B_cont = [B_p; 0],
C_cont = [0, C_f].  State feedback is placed either on the plant alone
(``len(state_poles) == n_p``, K_cont = [K, 0]) or on the augmented pair
(``len(state_poles) == n_p + n_f``); the observer gain places
A_cont - L C_cont.  Placement is :func:`scipy.signal.place_poles` (method
``"YT"``, Tits and Yang 1996; for a single input it reduces to the unique
Ackermann solution).  Before placing, every mode is PBH-tested: an uncontrollable
or unobservable mode raises :class:`DesignError` instead of returning the huge
gains a placement routine produces for a nearly uncontrollable pair; a pair that
passes the rank test but needs ||B K|| > ``tol.gain_ratio_max`` (||A|| + max|pole|)
is refused the same way.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import place_poles

from .errors import DesignError
from .linalg import augmented_pair as linalg_augmented_pair
from .linalg import pbh_modes
from .model import Decoder, ObserverController, Plant
from .tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ["augmented_pair", "place", "design_observer_controller", "GAIN_RATIO_MAX"]

GAIN_RATIO_MAX = DEFAULT_TOLERANCES.gain_ratio_max
"""Largest accepted ||B K|| / (||A|| + max|pole|) of a placement with the default
tolerances (``Tolerances.gain_ratio_max``): above it the pair is nearly uncontrollable
and the gains are refused (the bundled examples need about 5)."""


def augmented_pair(plant: Plant, decoder: Decoder, kappa: np.ndarray | None = None):
    """(A_cont, B_cont, C_cont) of THEORY section 3, check 6."""
    B_f = decoder.B if kappa is None else decoder.B * np.asarray(kappa)[None, :]
    return linalg_augmented_pair(plant.A, plant.B, plant.C, decoder.A, B_f, decoder.C)


def place(A: np.ndarray, B: np.ndarray, poles, *, what: str, tol: Tolerances = DEFAULT_TOLERANCES) -> np.ndarray:
    """Gain K with eig(A - B K) = poles, after a full PBH controllability test.

    ``tol``: the PBH rank test (rank_rel, eig_same_rel), the multiplicity count (poles
    rounded to pole_round_decimals), the gain limit gain_ratio_max and the accuracy
    placement_rel of the achieved poles.

    Raises
    ------
    DesignError
        When a mode of (A, B) is uncontrollable, the pole list has the wrong
        length or multiplicities the input count cannot achieve, or the achieved
        poles miss the requested ones.
    """
    poles = np.asarray(poles, dtype=complex)
    n = A.shape[0]
    if poles.size != n:
        raise DesignError(f"{what}: {poles.size} poles given for a pair of order {n}; give exactly {n}")
    for mode in pbh_modes(A, B, only_unstable=False, tol=tol):
        if mode.deficient:
            raise DesignError(
                f"{what}: mode lambda = {mode.eigenvalue:.6g} is uncontrollable "
                f"(PBH smallest singular value {mode.sigma_min:.3g} <= {mode.threshold:.3g}); "
                "poles cannot be placed. Either change the decoder/plant so that the mode is "
                "reachable (e.g. distinct decoder eigenvalues per input) or give an LTI controller."
            )
    rank_b = np.linalg.matrix_rank(B)
    _, counts = np.unique(np.round(poles, tol.pole_round_decimals), return_counts=True)
    if counts.max() > rank_b:
        raise DesignError(f"{what}: a pole is repeated {counts.max()} times but the pair has "
                          f"only {rank_b} independent inputs; use distinct poles")
    real_poles = poles.real if np.all(poles.imag == 0) else poles
    try:
        res = place_poles(A, B, real_poles, method="YT")
    except ValueError as exc:
        raise DesignError(f"{what}: pole placement failed: {exc}") from None
    K = np.asarray(res.gain_matrix, dtype=float)
    size = float(np.linalg.norm(A, 2)) + float(np.max(np.abs(poles)))
    ratio = float(np.linalg.norm(B @ K, 2)) / max(size, np.finfo(float).tiny)
    if not np.isfinite(ratio) or ratio > tol.gain_ratio_max:
        raise DesignError(f"{what}: the placement needs ||B K|| = {ratio:.3g} x (||A|| + max|pole|) > "
                          f"{tol.gain_ratio_max:.0e}: a mode is nearly uncontrollable (e.g. nearly equal decoder "
                          "eigenvalues per input); change the decoder/plant or the poles, or give an LTI controller")
    achieved = np.sort_complex(np.linalg.eigvals(A - B @ K))
    wanted = np.sort_complex(poles)
    err = np.max(np.abs(achieved - wanted) / np.maximum(1.0, np.abs(wanted)))
    if err > tol.placement_rel:
        raise DesignError(f"{what}: achieved poles {np.round(achieved, 6)} miss the requested "
                          f"ones by {err:.2e} (relative); the pair is close to uncontrollable")
    return K


def design_observer_controller(
    plant: Plant,
    decoder: Decoder,
    state_poles,
    observer_poles,
    *,
    u0=None,
    copy_nonlinearity: bool = True,
    kappa: np.ndarray | None = None,
    tol: Tolerances = DEFAULT_TOLERANCES,
) -> ObserverController:
    """The observer-based controller of THEORY section 5 from pole lists.

    u = K_cont x_c + u0 with A_p + B_p K (or A_cont + B_cont K_cont) at
    ``state_poles``, and A_cont - L C_cont at ``observer_poles``.
    """
    n_p, n_f = plant.n_p, decoder.n_f
    with np.errstate(over="ignore", invalid="ignore"):
        A_cont, B_cont, C_cont = augmented_pair(plant, decoder, kappa)
    if not (np.all(np.isfinite(A_cont)) and np.all(np.isfinite(C_cont))):
        raise DesignError("the augmented matrices A_cont = [[A_p, 0], [B_f C_p, A_f]], C_cont overflow float64; "
                          "rescale the plant/decoder (entries near 1e308)")
    state_poles = list(state_poles)
    if len(state_poles) == n_p:
        K = -place(plant.A, plant.B, state_poles, what="state feedback (A_p, B_p)", tol=tol)
        K_cont = np.hstack([K, np.zeros((plant.n_u, n_f))])
        on = "plant"
    elif len(state_poles) == n_p + n_f:
        K_cont = -place(A_cont, B_cont, state_poles, what="state feedback (A_cont, B_cont)", tol=tol)
        on = "augmented"
    else:
        raise DesignError(f"state feedback: {len(state_poles)} poles given; give n_p = {n_p} "
                          f"(plant only) or n_p + n_f = {n_p + n_f} (augmented pair)")
    L = place(A_cont.T, C_cont.T, observer_poles, what="observer (A_cont, C_cont)", tol=tol).T
    design = dict(
        algorithm="scipy.signal.place_poles, method YT (Tits-Yang); single input: Ackermann",
        state_feedback_on=on,
        state_poles=[complex(p) for p in state_poles],
        observer_poles=[complex(p) for p in observer_poles],
        achieved_state_poles=[complex(p) for p in np.linalg.eigvals(A_cont + B_cont @ K_cont)],
        achieved_observer_poles=[complex(p) for p in np.linalg.eigvals(A_cont - L @ C_cont)],
    )
    return ObserverController(K=K_cont, L=L, u0=u0, copy_nonlinearity=copy_nonlinearity, design=design)
