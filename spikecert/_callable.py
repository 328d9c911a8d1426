"""Subpackages that can be called: ``spikecert.certify(...)`` and ``spikecert.simulate(...)``.

The stages are subpackages (``spikecert.certify.registry``, ``spikecert.simulate.study``)
and also the two verbs of the Python API.  A module cannot be both unless it is callable,
so each of the two sets its class to :class:`CallableModule` and calling it calls its
function of the same name (``spikecert.certify(loop)`` is
``spikecert.certify.certify(loop)``).  Static type checkers do not know that a module can
be called: typed code can use the function itself (``from spikecert.certify import certify``).
"""

from __future__ import annotations

import sys
import types
from typing import Any

__all__ = ["make_callable"]


class CallableModule(types.ModuleType):
    """A module whose call is its function of the same name."""

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return getattr(self, self.__name__.rsplit(".", 1)[-1])(*args, **kwargs)


def make_callable(module_name: str) -> None:
    """Make the module ``module_name`` (already in ``sys.modules``) callable."""
    sys.modules[module_name].__class__ = CallableModule
