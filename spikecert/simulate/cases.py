"""The cases of a study as the simulator sees them: one label function for a threshold,
and the lookup of a case's bounds in a certificate.

A threshold reaches the simulator as ``None`` (the continuous baseline), a float (all
neurons equal) or a per-neuron nested tuple/list (n_y x 2), as the spec loader and
:func:`spikecert.certify.certify` build them.  Every table row, message and JSON label
of :mod:`spikecert.simulate`, ``spikecert simulate`` and ``check --validate`` comes
from :func:`case_label` / :func:`delta_text`, never from formatting the value itself.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..errors import SpecError

if TYPE_CHECKING:  # pragma: no cover
    from ..certify import BoundEntry, Certificate

__all__ = ["MissingBoundError", "case_label", "delta_text", "find_bound", "certified_dwell_time",
           "ZENO_GUARD_SAFETY", "guard_rate"]

#: The Zeno guard of a case with a certified dwell time d_k (per neuron) is at least
#: this factor times the certified maximal rate max_k 1/d_k (THEORY 3.9).
ZENO_GUARD_SAFETY = 4.0


class MissingBoundError(SpecError):
    """A case asked to be simulated has no bound entry in the certificate."""


def delta_text(delta) -> str:
    """The threshold as a table cell: ``continuous``, ``0.01`` or ``[[0.001, 0.002], ...]``."""
    if delta is None:
        return "continuous"
    arr = np.asarray(delta, dtype=float)
    if arr.ndim == 0:
        return f"{float(arr):g}"
    if arr.size and np.all(arr == arr.flat[0]):
        return f"{float(arr.flat[0]):g}"
    return _nested(arr)


def _nested(arr: np.ndarray) -> str:
    if arr.ndim == 0:
        return f"{float(arr):g}"
    return "[" + ", ".join(_nested(a) for a in arr) + "]"


def case_label(delta) -> str:
    """The case in words: ``continuous`` or ``Delta = <delta_text>``."""
    return "continuous" if delta is None else f"Delta = {delta_text(delta)}"


def _as_thresholds(delta, shape: tuple[int, ...]) -> np.ndarray | None:
    try:
        arr = np.asarray(delta, dtype=float)
        return np.broadcast_to(arr, shape) if arr.shape != shape else arr
    except (TypeError, ValueError):
        return None


def find_bound(certificate: Certificate, delta, thresholds: np.ndarray | None = None) -> BoundEntry:
    """The bound entry of one case.

    Parameters
    ----------
    certificate
        The certificate of the study.
    delta
        The case: ``None`` for the continuous baseline, else the threshold label.
    thresholds
        The thresholds (n_y x 2) of the loop actually simulated; an entry matches when its
        label, broadcast to this shape, equals them exactly (a float label, a per-neuron
        tuple and its JSON list form all match the array they were built into).  Default:
        ``delta`` itself.

    Raises
    ------
    MissingBoundError
        When no entry matches: naming the case and the thresholds the certificate has.
    """
    for b in certificate.bounds:
        if delta is None or b.delta is None:
            if delta is None and b.delta is None:
                return b
            continue
        want = np.asarray(delta if thresholds is None else thresholds, dtype=float)
        have = _as_thresholds(b.delta, want.shape)
        if have is not None and np.array_equal(have, want):
            return b
    has = ", ".join(case_label(b.delta) for b in certificate.bounds) or "none"
    raise MissingBoundError(
        f"{case_label(delta)} has no bound in the certificate (it has: {has})",
        file=certificate.spec_path, path="simulate.cases",
        expected="thresholds that were certified: certify with the same thresholds as are simulated "
                 "(e.g. the same --delta values)")


def certified_dwell_time(bound: BoundEntry | None) -> np.ndarray | None:
    """The certified minimum inter-spike time valid from t = 0 (n_y x 2), or None when
    the bound has none or it is not a positive number for every neuron (``inf`` = a
    neuron that cannot fire is allowed)."""
    if bound is None:
        return None
    d = bound.details.get("min_interspike_time_from_t0")
    if d is None:
        return None
    try:
        arr = np.asarray(d, dtype=float)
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
