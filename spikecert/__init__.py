"""spikecert: certify and simulate feedback loops with spiking sensor and actuator links.

The Python API mirrors the CLI (everything is imported lazily, so ``import spikecert``
stays cheap for the pytest plugin and the CLI's ``--help``)::

    import control, spikecert
    loop = spikecert.ClosedLoop.from_control(plant_ss, decoder_ss, controller_ss, thresholds=0.01)
    cert = spikecert.certify(loop)                 # or a spec file's path
    run = spikecert.simulate(loop, cert, initial_conditions=[[0.1, 0, 0, 0]])
    spikecert.report(cert, run, "report.html")

``spikecert.certify`` and ``spikecert.simulate`` are the subpackages of those stages and
can be called (:mod:`spikecert._callable`); their functions are also
``spikecert.certify.certify`` and ``spikecert.simulate.simulate``.  So is
``spikecert.sweep(spec, {"delta": [...]})`` (:func:`spikecert.sweep.sweep`: a table,
one row per grid point and case), and ``spikecert.verify(spec, "cert.json")``
(:func:`spikecert.verify.verify`: re-check a stored certificate from its witnesses,
calling no solver).  Also exported:
``load_spec``, ``run_study``, ``simulate_batch``, ``simulate_one``, the model classes
(``ClosedLoop``, ``Plant``, ``Encoder``, ``Decoder``, ``LTIController``, ``Signal``, ...)
and the verified LTI utilities of :mod:`spikecert.lti` (``peak_to_peak_gain``,
``is_stabilizable``, ``is_detectable``, ``invariant_zeros``).
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.3.0"

#: The stages that are also verbs: ``spikecert.certify(loop)`` calls the subpackage.
_CALLABLE_SUBPACKAGES = ("certify", "simulate", "sweep", "verify")

_EXPORTS = {
    "report": "spikecert.reports",
    "ActuatorLink": "spikecert.model",
    "Study": "spikecert.model",
    "StudyRun": "spikecert.simulate",
    "LinearLoop": "spikecert.control_io",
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

__all__ = ["__version__", *_CALLABLE_SUBPACKAGES, *_EXPORTS]


def __getattr__(name: str) -> Any:
    if name in _CALLABLE_SUBPACKAGES:
        return importlib.import_module(f"spikecert.{name}")
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'spikecert' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
