"""The one exception hierarchy of spikecert.

Every error a user can cause derives from :class:`SpikecertError`.  The CLI turns
these into a one-line message and exit code 2; anything else is a bug.
"""

from __future__ import annotations

__all__ = [
    "SpikecertError",
    "SpecError",
    "DesignError",
    "SolverError",
    "NumericalError",
    "SimulationError",
    "MissingDependency",
]


class SpikecertError(Exception):
    """Base class of every error spikecert raises on purpose."""


class SpecError(SpikecertError, ValueError):
    """A spec file (or API input) is malformed.

    Parameters
    ----------
    message
        What is wrong, in words.
    file
        The spec file, when known.
    path
        The place inside the spec, e.g. ``plant.A[1][2]``.
    found
        The offending value (shown with ``repr``), when useful.
    expected
        What would have been accepted.
    """

    def __init__(
        self,
        message: str,
        *,
        file: str | None = None,
        path: str | None = None,
        found: object = None,
        expected: str | None = None,
    ) -> None:
        self.message = message
        self.file = file
        self.path = path
        self.found = found
        self.expected = expected
        super().__init__(self._render())

    def _render(self) -> str:
        where = ""
        if self.file and self.path:
            where = f"{self.file}: {self.path}: "
        elif self.file:
            where = f"{self.file}: "
        elif self.path:
            where = f"{self.path}: "
        text = where + self.message
        if self.found is not None:
            found = repr(self.found)
            if len(found) > 80:
                found = found[:77] + "..."
            text += f" (found {found})"
        if self.expected:
            text += f"; expected {self.expected}"
        return text

    def with_context(self, *, file: str | None = None, prefix: str | None = None) -> "SpecError":
        """Return a copy located in ``file`` and/or below ``prefix`` in the spec."""
        path = self.path
        if prefix:
            path = prefix if not path else (path if path.startswith(prefix) else f"{prefix}.{path}")
        return SpecError(
            self.message,
            file=file or self.file,
            path=path,
            found=self.found,
            expected=self.expected,
        )


class DesignError(SpikecertError, ValueError):
    """A controller cannot be designed from what the spec asks (e.g. an
    uncontrollable mode for a pole-placement request)."""


class SolverError(SpikecertError, RuntimeError):
    """A numerical solve failed in a way that is not a certificate failure."""


class NumericalError(SolverError):
    """A bound could not be computed soundly (ill-conditioned or near-marginal
    matrix, integral that does not converge).

    The message says which stage failed, why, and what to try; ``stage`` names the
    computation (e.g. ``"exp_bound"``, ``"kernel L1 norm"``).
    """

    def __init__(self, message: str, *, stage: str) -> None:
        self.stage = stage
        super().__init__(f"{stage}: {message}")


class SimulationError(SpikecertError, RuntimeError):
    """The simulator stopped: Zeno guard tripped, non-finite state, bad input."""


class MissingDependency(SpikecertError, ImportError):
    """An optional dependency (pandas, pyarrow, xarray, Dask) is not installed or does
    not import; the message names what needed it and the ``pip install
    'spikecert[EXTRA]'`` line.  An ImportError for Python code, exit 2 for the CLI."""
