"""The warning filters every spikecert process runs its work under."""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Iterator

__all__ = ["quiet_float_warnings"]


@contextlib.contextmanager
def quiet_float_warnings() -> Iterator[None]:
    """Silence numpy's and scipy's floating-point warnings inside the block.

    They are not messages for the user: every result they could concern is checked
    (finite, verified) where it is used.  The CLI runs every command inside this, and
    so does every worker process (sweep tasks, ``check --jobs``), which does not
    inherit the parent's filters.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        warnings.filterwarnings("ignore", module=r"scipy\..*")
        yield
