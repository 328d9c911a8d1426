"""Observer-based controller design from pole lists (THEORY section 5).

The augmented pair is A_cont = [[A_p, 0], [B_f C_p, A_f]], B_cont = [B_p; 0],
C_cont = [0, C_f].  State feedback is placed either on the plant alone
(``len(state_poles) == n_p``, K_cont = [K, 0]) or on the augmented pair
(``len(state_poles) == n_p + n_f``); the observer gain places A_cont - L C_cont
(:func:`place_observer`, through the dual pair).  Placement is
:func:`scipy.signal.place_poles` (method ``"YT"``, Tits and Yang 1996; for a single
input it reduces to the unique Ackermann solution).  Before placing, every mode is
PBH-tested: an uncontrollable (state feedback) or unobservable (observer) mode raises
:class:`DesignError` instead of returning the huge gains a placement routine produces
for a nearly uncontrollable pair; a pair that passes the rank test but needs
||B K|| (or ||L C||) > ``tol.gain_ratio_max`` (||A|| + max|pole|) is refused the same way.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import DesignError
from .linalg import augmented_pair as linalg_augmented_pair
from .linalg import pbh_modes, series_pair
from .model import Decoder, ObserverController, Plant
from .tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ["augmented_pair", "place", "place_observer", "design_observer_controller", "GAIN_RATIO_MAX"]


def place_poles(A: np.ndarray, B: np.ndarray, poles: np.ndarray, *, method: str):
    """:func:`scipy.signal.place_poles`, imported when a placement runs: scipy.signal
    (and the scipy.stats it loads) would cost about 0.6 s of every command that reads a
    spec, through the loader's [controller] design (issue 28)."""
    from scipy.signal import place_poles as scipy_place_poles

    return scipy_place_poles(A, B, poles, method=method)


GAIN_RATIO_MAX = DEFAULT_TOLERANCES.gain_ratio_max
"""Largest accepted ||B K|| / (||A|| + max|pole|) of a placement with the default
tolerances (``Tolerances.gain_ratio_max``): above it the pair is nearly uncontrollable
and the gains are refused (the bundled examples need about 5)."""


def augmented_pair(plant: Plant, decoder: Decoder | None, kappa: np.ndarray | None = None, *,
                   actuator: Decoder | None = None, kappa_u: np.ndarray | None = None):
    """(A_cont, B_cont, C_cont) of THEORY sections 3.6 and 7: the plant in series with
    the actuator filter (``actuator``, None: u = u_c) and the sensor filter (``decoder``,
    None: the controller reads y), gains kappa absorbed."""
    n_u, n_y = plant.n_u, plant.n_y
    if decoder is None:
        A_f, B_f, C_f = np.zeros((0, 0)), np.zeros((0, n_y)), np.zeros((n_y, 0))
    else:
        A_f, C_f = decoder.A, decoder.C
        B_f = decoder.B if kappa is None else decoder.B * np.asarray(kappa)[None, :]
    if actuator is None:
        A_g, B_g, C_g = np.zeros((0, 0)), np.zeros((0, n_u)), np.zeros((n_u, 0))
    else:
        A_g, C_g = actuator.A, actuator.C
        B_g = actuator.B if kappa_u is None else actuator.B * np.asarray(kappa_u)[None, :]
    if actuator is None:
        return linalg_augmented_pair(plant.A, plant.B, plant.C, A_f, B_f, C_f)
    return series_pair(plant.A, plant.B, plant.C, A_g, B_g, C_g, A_f, B_f, C_f)


@dataclass(frozen=True)
class _Pair:
    """The words of the messages for a controllability pair (A, B) or, placed through its
    dual (A', C'), an observability pair (A, C)."""

    deficient: str  # what a PBH-deficient mode is
    fix: str  # how to make it placeable, or what to do instead
    gain: str  # the gain norm tested against tol.gain_ratio_max
    channel: str  # what a column of B is


_CONTROLLABILITY = _Pair(
    deficient="uncontrollable", gain="||B K||", channel="input",
    fix="change the decoder/plant so that the mode is reachable (e.g. distinct decoder eigenvalues per input) "
        "or give an LTI controller")
_OBSERVABILITY = _Pair(
    deficient="unobservable", gain="||L C||", channel="output",
    fix="change the decoder/plant so that the mode is observable from y_hat (e.g. distinct decoder eigenvalues "
        "per output, or a plant output that sees it) or, if the mode is stable (the pair is then still detectable), "
        "give an LTI controller; an unstable unobservable mode makes the pair undetectable, which no controller "
        "driven by y_hat can stabilize")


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
    return _place(A, B, poles, what=what, tol=tol, pair=_CONTROLLABILITY)


def place_observer(A: np.ndarray, C: np.ndarray, poles, *, what: str,
                   tol: Tolerances = DEFAULT_TOLERANCES) -> np.ndarray:
    """Gain L with eig(A - L C) = poles, after a full PBH observability test.

    Placement on the dual pair (A', C') (L' = place(A', C')); the refusals are those of
    :func:`place`, worded for observability (an unobservable mode, ||L C||, outputs).

    Raises
    ------
    DesignError
        When a mode of (A, C) is unobservable, the pole list has the wrong length or
        multiplicities the output count cannot achieve, or the achieved poles miss
        the requested ones.
    """
    return _place(A.T, C.T, poles, what=what, tol=tol, pair=_OBSERVABILITY).T


def _place(A: np.ndarray, B: np.ndarray, poles, *, what: str, tol: Tolerances, pair: _Pair) -> np.ndarray:
    """:func:`place` for (A, B), with the messages of ``pair``."""
    poles = np.asarray(poles, dtype=complex)
    n = A.shape[0]
    if poles.size != n:
        raise DesignError(f"{what}: {poles.size} poles given for a pair of order {n}; give exactly {n}")
    for mode in pbh_modes(A, B, only_unstable=False, tol=tol):
        if mode.deficient:
            raise DesignError(
                f"{what}: mode lambda = {mode.eigenvalue:.6g} is {pair.deficient} "
                f"(PBH smallest singular value {mode.sigma_min:.3g} <= {mode.threshold:.3g}); "
                f"poles cannot be placed. Either {pair.fix}."
            )
    rank_b = np.linalg.matrix_rank(B)
    _, counts = np.unique(np.round(poles, tol.pole_round_decimals), return_counts=True)
    if counts.max() > rank_b:
        raise DesignError(f"{what}: a pole is repeated {counts.max()} times but the pair has "
                          f"only {rank_b} independent {pair.channel}s; use distinct poles")
    real_poles = poles.real if np.all(poles.imag == 0) else poles
    try:
        res = place_poles(A, B, real_poles, method="YT")
    except ValueError as exc:
        raise DesignError(f"{what}: pole placement failed: {exc}") from None
    K = np.asarray(res.gain_matrix, dtype=float)
    size = float(np.linalg.norm(A, 2)) + float(np.max(np.abs(poles)))
    ratio = float(np.linalg.norm(B @ K, 2)) / max(size, np.finfo(float).tiny)
    if not np.isfinite(ratio) or ratio > tol.gain_ratio_max:
        raise DesignError(f"{what}: the placement needs {pair.gain} = {ratio:.3g} x (||A|| + max|pole|) > "
                          f"{tol.gain_ratio_max:.0e}: a mode is nearly {pair.deficient} (e.g. nearly equal decoder "
                          f"eigenvalues per {pair.channel}); change the decoder/plant or the poles, or give an "
                          "LTI controller")
    achieved = np.sort_complex(np.linalg.eigvals(A - B @ K))
    wanted = np.sort_complex(poles)
    err = np.max(np.abs(achieved - wanted) / np.maximum(1.0, np.abs(wanted)))
    if err > tol.placement_rel:
        raise DesignError(f"{what}: achieved poles {np.round(achieved, 6)} miss the requested "
                          f"ones by {err:.2e} (relative); the pair is close to {pair.deficient}")
    return K


def design_observer_controller(
    plant: Plant,
    decoder: Decoder | None,
    state_poles,
    observer_poles,
    *,
    u0=None,
    copy_nonlinearity: bool = True,
    kappa: np.ndarray | None = None,
    tol: Tolerances = DEFAULT_TOLERANCES,
    actuator: Decoder | None = None,
    kappa_u: np.ndarray | None = None,
) -> ObserverController:
    """The observer-based controller of THEORY section 5 from pole lists.

    u = K_cont x_c + u0 with A_p + B_p K (or A_cont + B_cont K_cont) at
    ``state_poles``, and A_cont - L C_cont at ``observer_poles``.  ``decoder`` is the
    sensor filter (None: the controller reads y), ``actuator`` the actuator filter
    (None: u = u_c); A_cont is their series connection with the plant (section 7).
    """
    n_p = plant.n_p
    n_f = (0 if decoder is None else decoder.n_f) + (0 if actuator is None else actuator.n_f)
    with np.errstate(over="ignore", invalid="ignore"):
        A_cont, B_cont, C_cont = augmented_pair(plant, decoder, kappa, actuator=actuator, kappa_u=kappa_u)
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
                          f"(plant only) or {'n_p + n_g + n_f' if actuator is not None else 'n_p + n_f'} = "
                          f"{n_p + n_f} (augmented pair)")
    L = place_observer(A_cont, C_cont, observer_poles, what="observer (A_cont, C_cont)", tol=tol)
    design = dict(
        algorithm="scipy.signal.place_poles, method YT (Tits-Yang); single input: Ackermann",
        state_feedback_on=on,
        state_poles=[complex(p) for p in state_poles],
        observer_poles=[complex(p) for p in observer_poles],
        achieved_state_poles=[complex(p) for p in np.linalg.eigvals(A_cont + B_cont @ K_cont)],
        achieved_observer_poles=[complex(p) for p in np.linalg.eigvals(A_cont - L @ C_cont)],
    )
    return ObserverController(K=K_cont, L=L, u0=u0, copy_nonlinearity=copy_nonlinearity, design=design)
