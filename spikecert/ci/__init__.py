"""CI gates for controller designs: ``spikecert check``, JUnit XML, baselines, a pytest plugin.

* :mod:`spikecert.ci.runner`: find specs, certify each one (:func:`check_spec`), the
  exit code (:func:`exit_code`);
* :mod:`spikecert.ci.baseline`: save and compare certificate figures;
* :mod:`spikecert.ci.validation`: short simulations against the certified envelopes;
* :mod:`spikecert.ci.junit`: the JUnit XML report;
* :mod:`spikecert.ci.pytest_plugin`: ``*.spikecert.toml`` files as pytest items
  (entry point ``pytest11``).

The re-exports below are resolved lazily: the pytest plugin is imported by every pytest
run in an environment where spikecert is installed, and must not pull in the solvers
and the compiler until a spec is actually collected.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__all__ = [
    "SpecOutcome",
    "check_spec",
    "discover_specs",
    "exit_code",
    "summarize",
    "BaselineComparison",
    "compare",
    "figures",
    "read_baseline",
    "baseline_payload",
    "baseline_file",
    "format_comparison",
    "Validation",
    "validate",
    "junit_xml",
]

_WHERE = {
    "SpecOutcome": "runner", "check_spec": "runner", "discover_specs": "runner", "exit_code": "runner",
    "summarize": "runner", "BaselineComparison": "baseline", "compare": "baseline", "figures": "baseline",
    "read_baseline": "baseline", "baseline_payload": "baseline", "baseline_file": "baseline",
    "format_comparison": "baseline", "Validation": "validation", "validate": "validation", "junit_xml": "junit",
}

if TYPE_CHECKING:  # pragma: no cover
    from .baseline import BaselineComparison as BaselineComparison
    from .baseline import baseline_file as baseline_file
    from .baseline import baseline_payload as baseline_payload
    from .baseline import compare as compare
    from .baseline import figures as figures
    from .baseline import format_comparison as format_comparison
    from .baseline import read_baseline as read_baseline
    from .junit import junit_xml as junit_xml
    from .runner import SpecOutcome as SpecOutcome
    from .runner import check_spec as check_spec
    from .runner import discover_specs as discover_specs
    from .runner import exit_code as exit_code
    from .runner import summarize as summarize
    from .validation import Validation as Validation
    from .validation import validate as validate


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        value = getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
