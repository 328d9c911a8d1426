"""The refractory integrate-and-fire encoder in the postpone semantics (THEORY 9.1.1-9.1.2)
and in the clamp semantics (9.1.4, :class:`ClampedIntegrateAndFire`).

After neuron (i,l) fires at t_k it is refractory on [t_k, t_k + tau_r): its potential keeps
integrating, its threshold is not tested, and at the window's end it fires at once if
xi >= Delta (reset by subtraction, a new window).  Where the window never binds (check
``refractory_never_binds``: tau_r Y_il <= Delta_il for every neuron, Y the ideal
certificate's all-time bound of the neuron's input) the trajectory is the ideal one
(Theorem 9.1.2), so this kind's box and dwell time are integrate-and-fire's and its
certificate is the ideal one with that one more condition.  The postpone semantics where
the window may bind (9.1.3) is not implemented: it fails the check.

In the clamp semantics the potential is held at 0 during the window: the charge arriving
then is lost, so the trajectory is never the ideal one.  The lost charge is one more error
term whose all-time bound is a fixed point (THEORY 9.1.4, ``certify.linkterms``); the
potentials stay in [0, Delta], so the ideal box is still the box of the rest of the error.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from ..._matrix import frozen
from ...errors import SpecError
from .base import AbstractEncoder
from .iaf import IntegrateAndFire

__all__ = ["RefractoryIntegrateAndFire", "ClampedIntegrateAndFire", "REFRACTORY_MODES"]

#: The refractory semantics a spec may name, and whether each is implemented.
REFRACTORY_MODES: dict[str, bool] = {"postpone": True, "clamp": True}


@dataclass(frozen=True, init=False)
class RefractoryIntegrateAndFire(IntegrateAndFire):
    """Integrate-and-fire with a refractory period tau_r per neuron (``refractory``,
    n_y x 2, seconds, >= 0) in the postpone semantics: the kind ``"iaf-refractory"`` of
    :data:`~spikecert.model.ENCODERS`, which an encoder table with ``refractory`` selects.

    Its error box and dwell time are integrate-and-fire's: they hold when its condition
    ``refractory_never_binds`` passes (THEORY 9.1.2), and a loop whose check fails is not
    certified.
    """

    refractory: np.ndarray
    mode: str

    kind: ClassVar[str] = "iaf-refractory"
    kernel_code: ClassVar[int] = 1
    #: Its refractory semantics (``refractory_mode``).
    semantics: ClassVar[str] = "postpone"
    spec_keys: ClassVar[dict[str, str]] = {
        **IntegrateAndFire.spec_keys,
        "refractory": "tau_r in seconds, >= 0 (default 0): after a spike the threshold is not tested for tau_r",
        "refractory_mode": '"postpone" or "clamp" (required when refractory > 0)',
    }
    conditions: ClassVar[tuple[str, ...]] = ("amplitude_threshold", "refractory_never_binds")

    def __init__(self, thresholds: ArrayLike, amplitudes: ArrayLike | None = None,
                 initial_potential: ArrayLike | None = None, *, refractory: ArrayLike = 0.0,
                 mode: str | None = None, name: str = "encoder") -> None:
        mode = self.semantics if mode is None else mode
        super().__init__(thresholds, amplitudes, initial_potential, name=name)
        tau = np.broadcast_to(np.asarray(refractory, dtype=float), self.thresholds.shape).copy() \
            if np.ndim(refractory) == 0 else np.asarray(refractory, dtype=float)
        if tau.shape != self.thresholds.shape:
            raise SpecError(f"has shape {tau.shape}", path=f"{name}.refractory",
                            expected=f"one number or the shape of the thresholds {self.thresholds.shape}")
        if not np.all(np.isfinite(tau)) or np.any(tau < 0):
            raise SpecError("is not a finite number >= 0", path=f"{name}.refractory", found=tau.tolist(),
                            expected="the refractory period in seconds, >= 0")
        if mode != self.semantics:
            raise SpecError(f"is not the semantics of the kind {self.kind!r}", path=f"{name}.refractory_mode",
                            found=mode, expected=f'"{self.semantics}"')
        object.__setattr__(self, "refractory", frozen(tau))
        object.__setattr__(self, "mode", mode)

    @property
    def refractory_period(self) -> float:
        """The largest tau_r of its neurons (0: the encoder is the ideal one)."""
        return float(self.refractory.max(initial=0.0))

    def for_channels(self, n: int) -> "RefractoryIntegrateAndFire":
        if not self.broadcast:
            return self
        rows = (n, 2)
        return type(self)(thresholds=np.broadcast_to(self.thresholds, rows),
                          amplitudes=np.broadcast_to(self.amplitudes, rows),
                          initial_potential=np.broadcast_to(self.initial_potential, rows),
                          refractory=np.broadcast_to(self.refractory, rows), mode=self.mode)

    @classmethod
    def stack(cls, encoders: "tuple[AbstractEncoder, ...]") -> "RefractoryIntegrateAndFire":
        """One encoder of the rows of ``encoders``, all of this kind and semantics
        (``spikecert.model.stacked_encoder``)."""
        mine = [e for e in encoders if isinstance(e, RefractoryIntegrateAndFire)]
        assert len(mine) == len(encoders) and len({e.mode for e in mine}) == 1, "one kind, one semantics"
        return cls(thresholds=np.vstack([e.thresholds for e in mine]),
                   amplitudes=np.vstack([e.amplitudes for e in mine]),
                   initial_potential=np.vstack([e.initial_potential for e in mine]),
                   refractory=np.vstack([e.refractory for e in mine]), mode=mine[0].mode)

    @classmethod
    def read_params(cls, table: Mapping[str, Any], prefix: str) -> dict[str, Any]:
        """``refractory`` (a number of seconds >= 0) and ``refractory_mode`` of a spec's
        encoder table at ``prefix``: the mode is required when refractory > 0 (the
        loader picks the kind of the mode, :class:`ClampedIntegrateAndFire` for "clamp")."""
        tau = table.get("refractory", 0.0)
        if isinstance(tau, bool) or not isinstance(tau, (int, float)) or not np.isfinite(tau) or tau < 0:
            raise SpecError("is not a number of seconds >= 0", path=f"{prefix}.refractory", found=tau,
                            expected="the refractory period tau_r in seconds, e.g. 1e-3")
        mode = table.get("refractory_mode")
        if mode is None:
            if tau > 0:
                raise SpecError("is missing", path=f"{prefix}.refractory_mode",
                                expected='"postpone" or "clamp" (required when refractory > 0)')
            mode = cls.semantics
        elif mode not in REFRACTORY_MODES:
            raise SpecError("is not a known refractory semantics", path=f"{prefix}.refractory_mode", found=mode,
                            expected=" or ".join(f'"{m}"' for m in REFRACTORY_MODES))
        return {"refractory": float(tau), "mode": mode}

    def with_thresholds(self, thresholds: np.ndarray, *, name: str = "encoder") -> "RefractoryIntegrateAndFire":
        """The same encoder at other thresholds (the refractory periods unchanged)."""
        return type(self)(thresholds=thresholds, amplitudes=thresholds * self.ratios,
                          initial_potential=thresholds * self.initial_potential / self.thresholds,
                          refractory=self.refractory, mode=self.mode, name=name)


@dataclass(frozen=True, init=False)
class ClampedIntegrateAndFire(RefractoryIntegrateAndFire):
    """Integrate-and-fire with a refractory period tau_r per neuron in the clamp semantics
    (THEORY 9.1.4): after a spike the potential is held at 0 for tau_r, and the charge
    arriving then is lost.  The kind ``"iaf-clamp"`` of :data:`~spikecert.model.ENCODERS`,
    which an encoder table with ``refractory_mode = "clamp"`` selects.

    Its error box is integrate-and-fire's (the potentials stay in [0, Delta]); the lost
    charge is a further term of the error, certified by the fixed point of its condition
    ``refractory_clamp_closes``.  A neuron's spikes are at least tau_r + Delta / Y apart.
    """

    kind: ClassVar[str] = "iaf-clamp"
    kernel_code: ClassVar[int] = 2
    semantics: ClassVar[str] = "clamp"
    conditions: ClassVar[tuple[str, ...]] = ("amplitude_threshold", "refractory_clamp_closes")

    def dwell_time(self, pos: np.ndarray, neg: np.ndarray) -> np.ndarray:
        """tau_r + Delta_il / sup y_i^+- per neuron (THEORY 9.1.4: held at 0 for tau_r after a
        spike, then charged from 0 to Delta at a rate at most the bound)."""
        return super().dwell_time(pos, neg) + self.refractory
