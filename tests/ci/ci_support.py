"""Helpers shared by the CI-gate tests (imported by name: ``from ci_support import ...``)."""

from __future__ import annotations

import re
from pathlib import Path

DATA = Path(__file__).resolve().parent / "data"
PASSING = DATA / "first_order.toml"  # certified, ~1 s
FAILING = DATA / "unstable_poles.toml"  # fails iss_lmi and small_gain, fast
XSD = DATA / "junit-10.xsd"
BROKEN_TEXT = 'version = 1\nname = "broken"\n[plant]\nA = [[1, 2]]\n'  # plant.B missing


def write_spec(path: Path, source: Path = PASSING, **parameters: float) -> Path:
    """Copy ``source`` to ``path``, overriding ``name = value`` lines of its [parameters]."""
    text = source.read_text(encoding="utf-8")
    for name, value in parameters.items():
        text, n = re.subn(rf"^{name} = \S+", f"{name} = {value!r}", text, count=1, flags=re.M)
        assert n == 1, f"parameter {name} not in {source}"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path


_FAILS = re.compile(r"^#\s*fails:\s*([\w.]+)\s*$")


def declared_failure(path: Path) -> str | None:
    """The check id of a ``# fails: <check_id>`` line in the leading comments, if any."""
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            break
        if m := _FAILS.match(line):
            return m.group(1)
    return None
