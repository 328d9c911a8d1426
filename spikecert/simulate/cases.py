"""How the simulator runs one certified case: its certified dwell time and the Zeno
guard sized from it.

The cases themselves (:class:`spikecert.cases.Case`), their labels and their bounds
(:meth:`spikecert.certify.Certificate.bound`) are shared by every stage.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from ..certify import BoundEntry

__all__ = ["ZENO_GUARD_SAFETY", "certified_dwell_time", "guard_rate"]

#: The Zeno guard of a case with a certified dwell time d_k (per neuron) is at least
#: this factor times the certified maximal rate max_k 1/d_k (THEORY 3.9).
ZENO_GUARD_SAFETY = 4.0


def certified_dwell_time(bound: BoundEntry | None) -> np.ndarray | None:
    """The certified minimum inter-spike time valid from t = 0 (n_y x 2), or None when
    the bound has none or it is not a positive number for every neuron (``inf`` = a
    neuron that cannot fire is allowed)."""
    if bound is None or bound.dwell_time_from_t0 is None:
        return None
    try:
        arr = np.asarray(bound.dwell_time_from_t0, dtype=float)
    except (TypeError, ValueError):
        return None
    if arr.size == 0 or np.any(np.isnan(arr)) or np.any(arr <= 0):
        return None
    return arr


def guard_rate(default: float, bound: BoundEntry | None) -> float:
    """The Zeno guard rate (spikes/s per neuron) of one case: ``default``, raised to
    ``ZENO_GUARD_SAFETY`` times the certified maximal rate when the certificate has a
    dwell time; a certified loop can then never trip it (it fires at most t/d + 1 times
    by t, and the guard allows rate t + burst, burst >= 1)."""
    d = certified_dwell_time(bound)
    if d is None:
        return float(default)
    rate = float(np.max(1.0 / d))
    return max(float(default), ZENO_GUARD_SAFETY * rate) if math.isfinite(rate) else float(default)
