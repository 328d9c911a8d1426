"""Hybrid event-driven simulation of spiking closed loops (THEORY sections 1, 2, 6).

:func:`simulate_batch` runs many initial conditions in parallel threads;
:func:`simulate_one` gives one trajectory with a dense record for figures;
:func:`warmup` compiles the numba kernels (cached across processes).
"""

from ..cases import Envelope as Envelope
from ..cases import MissingBoundError as MissingBoundError
from ..cases import case_label as case_label
from .results import BatchResult as BatchResult
from .results import EnvelopeCheck as EnvelopeCheck
from .results import SpikeEvents as SpikeEvents
from .results import Trajectory as Trajectory
from .simulator import SimulationOptions as SimulationOptions
from .simulator import simulate_batch as simulate_batch
from .simulator import simulate_one as simulate_one
from .simulator import warmup as warmup
from .study import RunSummary as RunSummary
from .study import StudyRun as StudyRun
from .study import run_study as run_study
from .study import simulate as simulate

__all__ = [
    "BatchResult",
    "MissingBoundError",
    "case_label",
    "Envelope",
    "EnvelopeCheck",
    "SimulationOptions",
    "SpikeEvents",
    "Trajectory",
    "simulate_batch",
    "simulate_one",
    "warmup",
    "RunSummary",
    "StudyRun",
    "run_study",
    "simulate",
]

from .._callable import make_callable  # noqa: E402  (spikecert.simulate(loop) calls simulate(loop))

make_callable(__name__)
