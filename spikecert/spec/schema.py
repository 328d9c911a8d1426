"""The spec's allowed keys per table (unknown keys are errors, pyhf-style).

:data:`KEYS` is the one declaration of the spec's tables; :func:`check_spec_keys` walks
a parsed spec against it once, before anything is built, so no table can be forgotten.
Section names: ``""`` is the top level, ``"a.b"`` the table ``b`` inside ``a``, and
``"a.b[]"`` every table entry of the array ``a.b`` (a grid axis ``{start, stop, ...}``).
"""

from __future__ import annotations

from collections.abc import Mapping
from difflib import get_close_matches
from typing import Any

from ..errors import SpecError

__all__ = ["FREE_TABLES", "KEYS", "NETWORK_KEYS", "SUPPORTED_VERSIONS", "check_keys", "check_network_keys",
           "check_spec_keys"]

SUPPORTED_VERSIONS = frozenset({1, 2})

#: The keys of an encoder table: its ``kind`` and every kind's own (the ``spec_keys`` of
#: spikecert.model.ENCODERS; written out so that reading the spec's keys imports no
#: numpy, tests/spec/test_schema.py holds them equal).
ENCODER_KEYS: frozenset[str] = frozenset({"kind", "threshold", "amplitude_ratio", "initial_potential", "refractory",
                                          "refractory_mode",
                                          "leak"})

KEYS: dict[str, frozenset[str]] = {
    "": frozenset({"version", "name", "description", "parameters", "plant", "encoder", "decoder", "links",
                   "controller", "noise", "disturbance", "analysis", "simulation", "design"}),
    "plant": frozenset({"A", "B", "C", "F", "y0", "states", "inputs", "outputs", "nonlinearity"}),
    "plant.nonlinearity": frozenset({"offset", "G", "H", "phi", "lipschitz", "region"}),
    "encoder": ENCODER_KEYS,
    "decoder": frozenset({"A", "B", "C"}),
    # version 2: each link continuous or spiking, with its encoder and decoder (THEORY section 7)
    "links": frozenset({"sensor", "actuator"}),
    "links.sensor": frozenset({"kind", "encoder", "decoder"}),
    "links.sensor.encoder": ENCODER_KEYS,
    "links.sensor.decoder": frozenset({"A", "B", "C"}),
    "links.actuator": frozenset({"kind", "encoder", "decoder"}),
    "links.actuator.encoder": ENCODER_KEYS,
    "links.actuator.decoder": frozenset({"A", "B", "C"}),
    "controller": frozenset({"type", "A", "B", "C", "D", "u0", "state_poles", "observer_poles",
                             "copy_nonlinearity"}),
    "noise": frozenset({"signals", "bounds"}),
    "disturbance": frozenset({"signals", "bounds"}),
    "analysis": frozenset({"thresholds"}),
    "simulation": frozenset({"horizon", "window", "grid", "initial_conditions", "x_f0", "x_c0",
                             "figure_x0"}),
    "simulation.grid[]": frozenset({"start", "stop", "num", "endpoint"}),
    # spikecert design (spikecert/synthesis/problem.py reads the values; other commands ignore the table)
    "design": frozenset({"objective", "weights", "budget", "front", "target", "thresholds", "decoder",
                         "controller"}),
    "design.target": frozenset({"ultimate_bound", "components", "outputs", "transient"}),
    "design.target.transient": frozenset({"time", "bound"}),
    "design.thresholds": frozenset({"share", "min", "max"}),
    "design.decoder": frozenset({"poles"}),
    "design.controller": frozenset({"state_pole_scale", "observer_pole_scale"}),
}

#: The keys of a network spec (version 2, THEORY section 10; spikecert/spec/network.py): a
#: document of its own beside the single loop's :data:`KEYS` (no JSON Schema yet).
NETWORK_KEYS: dict[str, frozenset[str]] = {
    "": frozenset({"version", "name", "description", "parameters", "network"}),
    "network": frozenset({"agents", "links"}),
    "network.agents[]": frozenset({"name", "count", "A", "B", "C", "F", "x0", "per_agent", "controller",
                                   "disturbance", "noise"}),
    "network.agents[].controller": frozenset({"A", "B", "C", "D"}),
    "network.agents[].disturbance": frozenset({"signals", "bounds"}),
    "network.agents[].noise": frozenset({"bounds"}),
    "network.links[]": frozenset({"topology", "agents", "edges", "center", "bidirectional", "signal", "encoder",
                                  "decoder"}),
    "network.links[].encoder": frozenset({"threshold", "initial_potential"}),
    "network.links[].decoder": frozenset({"A", "B", "C"}),
}

# Tables whose keys are the user's names (checked where they are read, not here).
FREE_TABLES = frozenset({"parameters"})


def check_keys(table: Mapping[str, Any], section: str, *, label: str | None = None,
               keys: Mapping[str, frozenset[str]] = KEYS) -> None:
    """Raise :class:`SpecError` for a key of ``table`` not allowed in ``section`` (of ``keys``)."""
    allowed = keys[section]
    for key in table:
        if key not in allowed:
            where = label or section
            path = f"{where}.{key}" if where else str(key)
            lowered = {a.lower(): a for a in allowed}
            hint = [lowered[m] for m in get_close_matches(str(key).lower(), lowered, n=1)]
            extra = f" (did you mean {hint[0]!r}?)" if hint else ""
            raise SpecError(f"is not a known key{extra}", path=path,
                            expected=f"one of {sorted(allowed)}")


def check_spec_keys(data: Mapping[str, Any]) -> None:
    """Walk a parsed spec against :data:`KEYS`; raise :class:`SpecError` at the first
    unknown key of any table (nested tables and table entries of arrays included).

    Values of the wrong type (a number where a table belongs, ...) are left to the
    readers of the loader, which know what is expected there.
    """
    _walk(data, "", "", KEYS)


def check_network_keys(data: Mapping[str, Any]) -> None:
    """:func:`check_spec_keys` for a network spec (:data:`NETWORK_KEYS`)."""
    _walk(data, "", "", NETWORK_KEYS)


def _walk(table: Mapping[str, Any], section: str, path: str, keys: Mapping[str, frozenset[str]]) -> None:
    check_keys(table, section, label=path, keys=keys)
    for key, value in table.items():
        sub = f"{section}.{key}" if section else str(key)
        where = f"{path}.{key}" if path else str(key)
        if isinstance(value, Mapping) and sub in keys:
            _walk(value, sub, where, keys)
        elif isinstance(value, list) and f"{sub}[]" in keys:
            for i, item in enumerate(value):
                if isinstance(item, Mapping):
                    _walk(item, f"{sub}[]", f"{where}[{i}]", keys)
