"""The refractory integrate-and-fire encoder in the postpone semantics (THEORY 9.1.1-9.1.2).

After neuron (i,l) fires at t_k it is refractory on [t_k, t_k + tau_r): its potential keeps
integrating, its threshold is not tested, and at the window's end it fires at once if
xi >= Delta (reset by subtraction, a new window).  Where the window never binds (check
``refractory_never_binds``: tau_r Y_il <= Delta_il for every neuron, Y the ideal
certificate's all-time bound of the neuron's input) the trajectory is the ideal one
(Theorem 9.1.2), so this kind's box and dwell time are integrate-and-fire's and its
certificate is the ideal one with that one more condition.  The clamp semantics (9.1.4)
and the postpone semantics where the window may bind (9.1.3) are not implemented: the
first is refused by the loader, the second fails the check.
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

__all__ = ["RefractoryIntegrateAndFire", "REFRACTORY_MODES"]

#: The refractory semantics a spec may name, and whether each is implemented.
REFRACTORY_MODES: dict[str, bool] = {"postpone": True, "clamp": False}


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
    spec_keys: ClassVar[dict[str, str]] = {
        **IntegrateAndFire.spec_keys,
        "refractory": "tau_r in seconds, >= 0 (default 0): after a spike the threshold is not tested for tau_r",
        "refractory_mode": '"postpone" (required when refractory > 0; "clamp" is not supported yet)',
    }
    conditions: ClassVar[tuple[str, ...]] = ("amplitude_threshold", "refractory_never_binds")

    def __init__(self, thresholds: ArrayLike, amplitudes: ArrayLike | None = None,
                 initial_potential: ArrayLike | None = None, *, refractory: ArrayLike = 0.0,
                 mode: str = "postpone", name: str = "encoder") -> None:
        super().__init__(thresholds, amplitudes, initial_potential, name=name)
        tau = np.broadcast_to(np.asarray(refractory, dtype=float), self.thresholds.shape).copy() \
            if np.ndim(refractory) == 0 else np.asarray(refractory, dtype=float)
        if tau.shape != self.thresholds.shape:
            raise SpecError(f"has shape {tau.shape}", path=f"{name}.refractory",
                            expected=f"one number or the shape of the thresholds {self.thresholds.shape}")
        if not np.all(np.isfinite(tau)) or np.any(tau < 0):
            raise SpecError("is not a finite number >= 0", path=f"{name}.refractory", found=tau.tolist(),
                            expected="the refractory period in seconds, >= 0")
        if REFRACTORY_MODES.get(mode) is not True:
            raise SpecError("is not a supported refractory semantics", path=f"{name}.refractory_mode", found=mode,
                            expected='"postpone"')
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
        encoder table at ``prefix``: the mode is required when refractory > 0, and only
        "postpone" is supported (THEORY 9.1.4's clamp is not implemented yet)."""
        tau = table.get("refractory", 0.0)
        if isinstance(tau, bool) or not isinstance(tau, (int, float)) or not np.isfinite(tau) or tau < 0:
            raise SpecError("is not a number of seconds >= 0", path=f"{prefix}.refractory", found=tau,
                            expected="the refractory period tau_r in seconds, e.g. 1e-3")
        mode = table.get("refractory_mode")
        if mode is None:
            if tau > 0:
                raise SpecError("is missing", path=f"{prefix}.refractory_mode",
                                expected='"postpone" (required when refractory > 0)')
            mode = "postpone"
        elif mode not in REFRACTORY_MODES:
            raise SpecError("is not a known refractory semantics", path=f"{prefix}.refractory_mode", found=mode,
                            expected=" or ".join(f'"{m}"' for m in REFRACTORY_MODES))
        elif not REFRACTORY_MODES[mode]:
            raise SpecError("is not supported yet (THEORY 9.1.4: the clamp's lost charge is not certified)",
                            path=f"{prefix}.refractory_mode", found=mode, expected='"postpone"')
        return {"refractory": float(tau), "mode": mode}

    @classmethod
    def from_spec(cls, thresholds: np.ndarray, ratio: np.ndarray, initial_fraction: np.ndarray,
                  **params: Any) -> "RefractoryIntegrateAndFire":
        """The encoder of a spec's table at ``thresholds`` (``params``: :meth:`read_params`)."""
        return cls(thresholds=thresholds, amplitudes=thresholds * ratio,
                   initial_potential=thresholds * initial_fraction, **params)

    def with_thresholds(self, thresholds: np.ndarray, *, name: str = "encoder") -> "RefractoryIntegrateAndFire":
        """The same encoder at other thresholds (the refractory periods unchanged)."""
        return type(self)(thresholds=thresholds, amplitudes=thresholds * self.ratios,
                          initial_potential=thresholds * self.initial_potential / self.thresholds,
                          refractory=self.refractory, mode=self.mode, name=name)
