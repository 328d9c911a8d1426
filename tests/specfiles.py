"""Which spec files are single loops: the tests that certify, simulate, write or validate
every bundled spec against the single loop's schema leave out the network specs (THEORY
10: ``[network]``, read by spikecert/spec/network.py and tested in tests/*/test_*network*.py)."""

from __future__ import annotations

import tomllib
from collections.abc import Iterable
from pathlib import Path


def is_network_spec(path: Path) -> bool:
    """Whether the TOML spec at ``path`` is a network spec (has a ``[network]`` table)."""
    try:
        return "network" in tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False


def single_loop(paths: Iterable[Path]) -> list[Path]:
    """``paths`` without the network specs, sorted."""
    return sorted(p for p in paths if not is_network_spec(p))
