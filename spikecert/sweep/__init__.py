"""Sweeps: certify (and simulate) a spec at every point of a grid of parameters,
thresholds and initial-condition counts; one table row per (point, case).

``spikecert.sweep(spec, {"wf": [5, 10, 20], "delta": "logspace(-4, -2, 3)"})`` is
:func:`~spikecert.sweep.run.sweep` (the subpackage is callable, like
``spikecert.certify``); ``spikecert sweep SPEC --grid NAME=VALUES ...`` is the command.  Its modules:

:mod:`~spikecert.sweep.grid`
    The axes: ``NAME=VALUES`` parsed safely and checked against the spec.
:mod:`~spikecert.sweep.run`
    The tasks (a point and a chunk of its initial conditions) and their execution on
    a process pool or any :class:`concurrent.futures.Executor` (e.g. Dask's).
:mod:`~spikecert.sweep.results`
    The table's columns, rows and files (Parquet, CSV; :func:`read_sweep`).
:mod:`~spikecert.sweep.cluster`
    Dask clusters: the scheduler address checked, a cluster without workers given up on.
"""

from .grid import Axis as Axis
from .grid import parse_axis as parse_axis
from .grid import parse_values as parse_values
from .results import COLUMNS as COLUMNS
from .results import read_sweep as read_sweep
from .results import write_sweep as write_sweep
from .run import sweep as sweep

__all__ = ["Axis", "COLUMNS", "parse_axis", "parse_values", "read_sweep", "sweep", "write_sweep"]

from .._callable import make_callable  # noqa: E402  (spikecert.sweep(spec, grid) calls sweep(spec, grid))

make_callable(__name__)
