"""The spec's allowed keys per table (unknown keys are errors, pyhf-style)."""

from __future__ import annotations

from collections.abc import Mapping
from difflib import get_close_matches
from typing import Any

from ..errors import SpecError

__all__ = ["SUPPORTED_VERSIONS", "KEYS", "check_keys"]

SUPPORTED_VERSIONS = frozenset({1})

KEYS: dict[str, frozenset[str]] = {
    "": frozenset({"version", "name", "description", "parameters", "plant", "encoder", "decoder",
                   "controller", "noise", "disturbance", "analysis", "simulation"}),
    "plant": frozenset({"A", "B", "C", "F", "y0", "states", "nonlinearity"}),
    "plant.nonlinearity": frozenset({"offset", "G", "H", "phi", "lipschitz", "region"}),
    "encoder": frozenset({"threshold", "amplitude_ratio", "initial_potential"}),
    "decoder": frozenset({"A", "B", "C"}),
    "controller": frozenset({"type", "A", "B", "C", "D", "u0", "state_poles", "observer_poles",
                             "copy_nonlinearity"}),
    "noise": frozenset({"signals", "bounds"}),
    "disturbance": frozenset({"signals", "bounds"}),
    "analysis": frozenset({"thresholds"}),
    "simulation": frozenset({"horizon", "window", "grid", "initial_conditions", "x_f0", "x_c0",
                             "figure_x0"}),
    "simulation.grid.axis": frozenset({"start", "stop", "num", "endpoint"}),
}


def check_keys(table: Mapping[str, Any], section: str, *, label: str | None = None) -> None:
    """Raise :class:`SpecError` for a key of ``table`` not allowed in ``section``."""
    allowed = KEYS[section]
    for key in table:
        if key not in allowed:
            where = label or section
            path = f"{where}.{key}" if where else str(key)
            lowered = {a.lower(): a for a in allowed}
            hint = [lowered[m] for m in get_close_matches(str(key).lower(), lowered, n=1)]
            extra = f" (did you mean {hint[0]!r}?)" if hint else ""
            raise SpecError(f"is not a known key{extra}", path=path,
                            expected=f"one of {sorted(allowed)}")
