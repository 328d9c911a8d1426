"""spikecert: certify and simulate feedback loops with spiking sensor links.

The public API (imported lazily, so ``import spikecert`` stays cheap for the pytest
plugin and the CLI's ``--help``)::

    from spikecert import load_spec, run_study, simulate_batch, simulate_one
    from spikecert import ClosedLoop, Plant, Encoder, Decoder, LTIController, Signal
    from spikecert.certify import certify   # (``spikecert.certify`` is the subpackage)
    from spikecert import peak_to_peak_gain, is_stabilizable, is_detectable, invariant_zeros  # spikecert.lti
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

_EXPORTS = {
    "load_spec": "spikecert.spec",
    "load_spec_data": "spikecert.spec",
    "Certificate": "spikecert.certify",
    "run_study": "spikecert.simulate",
    "simulate_batch": "spikecert.simulate",
    "simulate_one": "spikecert.simulate",
    "design_observer_controller": "spikecert.design",
    "ClosedLoop": "spikecert.model",
    "Plant": "spikecert.model",
    "Nonlinearity": "spikecert.model",
    "Encoder": "spikecert.model",
    "Decoder": "spikecert.model",
    "LTIController": "spikecert.model",
    "ObserverController": "spikecert.model",
    "Signal": "spikecert.model",
    "peak_to_peak_gain": "spikecert.lti",
    "PeakToPeakGain": "spikecert.lti",
    "is_stabilizable": "spikecert.lti",
    "is_detectable": "spikecert.lti",
    "PBHResult": "spikecert.lti",
    "invariant_zeros": "spikecert.lti",
    "SpikecertError": "spikecert.errors",
    "SpecError": "spikecert.errors",
    "DesignError": "spikecert.errors",
    "SimulationError": "spikecert.errors",
}

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'spikecert' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
