"""Optional dependencies: the one place that imports them and says how to install them.

pandas, pyarrow, xarray and Dask's ``distributed`` are extras of spikecert (pyproject.toml's
``[project.optional-dependencies]``): ``data`` (pandas, xarray: ``to_frame``,
``to_xarray``) and ``sweep`` (pandas, pyarrow, Dask: ``spikecert sweep``).  Code that needs
one calls :func:`require`; a command calls it for everything it will need before it
computes anything, so a missing package costs a second, not the run (issue 24.3).

:class:`~spikecert.errors.MissingDependency` is both a
:class:`~spikecert.errors.SpikecertError` (the CLI: exit 2, one line with the ``pip
install`` line) and an :class:`ImportError` (what Python code catches for a missing
package).  This module imports only the standard library.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from .errors import MissingDependency

__all__ = ["require"]


def require(name: str, extra: str, purpose: str) -> ModuleType:
    """Import the optional module ``name`` (e.g. ``"pyarrow.parquet"``), or raise
    :class:`~spikecert.errors.MissingDependency`: ``"PURPOSE needs pyarrow, an optional
    dependency of spikecert, which does not import (WHY): pip install 'spikecert[EXTRA]'"``.

    Parameters
    ----------
    name
        The module to import.
    extra
        The extra of spikecert that installs it (``"data"``, ``"sweep"``).
    purpose
        What needs it, as the message starts: ``"--out sweep.parquet"``, ``"to_frame()"``.
    """
    try:
        return importlib.import_module(name)
    except ImportError as exc:
        package = name.split(".")[0]
        raise MissingDependency(f"{purpose} needs {package}, an optional dependency of spikecert, which does not "
                                f"import ({exc}): pip install 'spikecert[{extra}]'") from None
