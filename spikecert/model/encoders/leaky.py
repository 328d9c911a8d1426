"""The leaky integrate-and-fire encoder (THEORY 9.2).

Each neuron integrates d xi_il / dt = -a_il xi_il + s_i^+ (resp. s_i^-), fires at Delta_il
and resets to 0.  Its potentials stay in [0, Delta_il], so Xi_i = xi_i1 - xi_i2 lives in
[-Delta_i2, Delta_i1] for all t; its integrated error is not in the ideal E-box
(:meth:`IntegrateAndFire.error_box`): E_enc = Xi(t) - Xi(0) + int (a_1 xi_1 - a_2 xi_2), and
certify bounds a row's part with the kernel H + a K against the potentials' box
(:meth:`LeakyIntegrateAndFire.error_functional`, the Theorem of 9.2).  Inputs below a_il
Delta_il are never transmitted (check ``leak_silence``); the dwell time is the leak's
(1/a) ln(Y / (Y - a Delta)), infinite when Y <= a Delta.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from ..._matrix import frozen
from ...errors import SpecError
from .base import AbstractEncoder, ErrorFunctional
from .iaf import IntegrateAndFire

__all__ = ["LeakyIntegrateAndFire"]


@dataclass(frozen=True, init=False)
class LeakyIntegrateAndFire(IntegrateAndFire):
    """Integrate-and-fire with a leak a_il per neuron (``leak``, n_y x 2, 1/s, >= 0): the
    kind ``"lif"`` of :data:`~spikecert.model.ENCODERS`, which an encoder table with
    ``leak`` selects.  At a = 0 it is integrate-and-fire (its box and dwell time too)."""

    leak: np.ndarray

    kind: ClassVar[str] = "lif"
    kernel_code: ClassVar[int] = 3
    spec_keys: ClassVar[dict[str, str]] = {
        **IntegrateAndFire.spec_keys,
        "leak": "a in 1/s, >= 0 (default 0): the potential decays as xi' = -a xi + s^+- (THEORY 9.2)",
    }
    conditions: ClassVar[tuple[str, ...]] = ("amplitude_threshold", "leak_silence")

    def __init__(self, thresholds: ArrayLike, amplitudes: ArrayLike | None = None,
                 initial_potential: ArrayLike | None = None, *, leak: ArrayLike = 0.0,
                 name: str = "encoder") -> None:
        super().__init__(thresholds, amplitudes, initial_potential, name=name)
        a = np.broadcast_to(np.asarray(leak, dtype=float), self.thresholds.shape).copy() \
            if np.ndim(leak) == 0 else np.asarray(leak, dtype=float)
        if a.shape != self.thresholds.shape:
            raise SpecError(f"has shape {a.shape}", path=f"{name}.leak",
                            expected=f"one number or the shape of the thresholds {self.thresholds.shape}")
        if not np.all(np.isfinite(a)) or np.any(a < 0):
            raise SpecError("is not a finite number >= 0", path=f"{name}.leak", found=a.tolist(),
                            expected="the leak rate a in 1/s, >= 0")
        object.__setattr__(self, "leak", frozen(a))

    def error_functional(self) -> ErrorFunctional:
        """THEORY 9.2: the potentials' box [-Delta_2, Delta_1] against H + a_il K per neuron,
        and |Xi(0)| = |xi_1(0) - xi_2(0)| for the all-time term sup |K| |Xi(0)|; without a
        leak, integrate-and-fire's E-box (the ideal certificate, unchanged)."""
        if not np.any(self.leak > 0):
            return super().error_functional()
        xi0 = self.initial_potential
        return ErrorFunctional(lo=-self.thresholds[:, 1].copy(), hi=self.thresholds[:, 0].copy(),
                               leak=self.leak.copy(), initial=np.abs(xi0[:, 0] - xi0[:, 1]))

    def silence_thresholds(self) -> np.ndarray:
        """a_il Delta_il per neuron: an input at or below it is never transmitted (THEORY 9.2)."""
        return self.leak * self.thresholds

    def dwell_time(self, pos: np.ndarray, neg: np.ndarray) -> np.ndarray:
        """(1/a) ln(Y / (Y - a Delta)) per neuron (THEORY 9.2): from 0 after a reset,
        xi' <= Y - a xi, so the potential needs at least that long to reach Delta; inf when
        Y <= a Delta (the neuron never fires again); Delta / Y at a = 0."""
        Y = np.stack([np.asarray(pos, dtype=float), np.asarray(neg, dtype=float)], axis=1)
        th, a = self.thresholds, self.leak
        ideal = IntegrateAndFire.dwell_time(self, pos, neg)
        with np.errstate(divide="ignore", invalid="ignore"):
            x = a * th / Y  # in (0, 1) where the neuron can fire
            leaky = np.where(x < 1, -np.log1p(-np.minimum(x, 1.0)) / np.where(a > 0, a, 1.0), np.inf)
        return np.where(a > 0, leaky, ideal)

    def input_bound(self, dwell: np.ndarray) -> np.ndarray:
        """The input bound Y per neuron whose leak dwell time is ``dwell``: a Delta /
        (1 - exp(-a dwell)) (Delta / dwell at a = 0); a Delta for a neuron that never fires
        (dwell inf: its input is at most that)."""
        d = np.asarray(dwell, dtype=float)
        a, th = self.leak, self.thresholds
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            leaky = a * th / -np.expm1(-a * np.where(a > 0, d, 1.0))
        return np.where(a > 0, leaky, IntegrateAndFire.input_bound(self, d))

    def for_channels(self, n: int) -> "LeakyIntegrateAndFire":
        if not self.broadcast:
            return self
        rows = (n, 2)
        return type(self)(thresholds=np.broadcast_to(self.thresholds, rows),
                          amplitudes=np.broadcast_to(self.amplitudes, rows),
                          initial_potential=np.broadcast_to(self.initial_potential, rows),
                          leak=np.broadcast_to(self.leak, rows))

    @classmethod
    def stack(cls, encoders: "tuple[AbstractEncoder, ...]") -> "LeakyIntegrateAndFire":
        """One encoder of the rows of ``encoders``, all of this kind (``spikecert.model.stacked_encoder``)."""
        mine = [e for e in encoders if isinstance(e, LeakyIntegrateAndFire)]
        assert len(mine) == len(encoders), "one kind"
        return cls(thresholds=np.vstack([e.thresholds for e in mine]),
                   amplitudes=np.vstack([e.amplitudes for e in mine]),
                   initial_potential=np.vstack([e.initial_potential for e in mine]),
                   leak=np.vstack([e.leak for e in mine]))

    @classmethod
    def read_params(cls, table: Mapping[str, Any], prefix: str) -> dict[str, Any]:
        """``leak`` (a number of 1/s, >= 0, finite) of a spec's encoder table at ``prefix``
        (the loader refuses ``refractory`` beside it: a leaky refractory neuron is not
        certified yet)."""
        a = table.get("leak", 0.0)
        if isinstance(a, bool) or not isinstance(a, (int, float)) or not np.isfinite(a) or a < 0:
            raise SpecError("is not a finite number >= 0", path=f"{prefix}.leak", found=a,
                            expected="the leak rate a in 1/s, e.g. 2.0")
        return {"leak": float(a)}

    def with_thresholds(self, thresholds: np.ndarray, *, name: str = "encoder") -> "LeakyIntegrateAndFire":
        """The same encoder at other thresholds (the leaks unchanged)."""
        return type(self)(thresholds=thresholds, amplitudes=thresholds * self.ratios,
                          initial_potential=thresholds * self.initial_potential / self.thresholds,
                          leak=self.leak, name=name)
