"""One matrix-coercion helper used everywhere (python-control's ``_ssmatrix`` habit)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .errors import SpecError

__all__ = ["as_float_array", "as_matrix", "as_vector", "frozen"]


def frozen(array: np.ndarray) -> np.ndarray:
    """Return ``array`` as a read-only float64 array (a copy when needed)."""
    out = np.array(array, dtype=float, copy=True)
    out.setflags(write=False)
    return out


def as_float_array(value: object, *, name: str, what: str = "array",
                   expected: str = "numbers") -> np.ndarray:
    """Convert ``value`` to a float64 array of any shape, refusing what is not real numbers.

    Only the conversion: no shape or finiteness check (:func:`as_matrix` and
    :func:`as_vector` add those).  ``what`` ("matrix", "vector", ...) and ``expected``
    word the message.

    Raises
    ------
    SpecError
        For ``None`` (a missing value) or an entry that is ``None``; for complex values,
        a complex array included (``np.array(..., dtype=float)`` would drop the
        imaginary part with only a warning); for an integer too large for a float; for
        anything else that is not a (nested) sequence of real numbers.
    """
    if value is None:
        raise SpecError(f"is not a numeric {what} but None (a missing value)", path=name, expected=expected)
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):  # e.g. ragged nested lists
        raw = None
    if raw is not None and raw.dtype.kind == "O" and any(x is None for x in raw.flat):
        raise SpecError(f"is not a numeric {what}: an entry is None (a missing value)", path=name,
                        found=value, expected=expected)
    if raw is None or raw.dtype.kind == "c":
        raise SpecError(f"is not a numeric {what}", path=name, found=value, expected=expected)
    try:
        return np.array(raw, dtype=float)
    except OverflowError:
        raise SpecError(f"has an entry too large for a float (|x| > {np.finfo(float).max:.4g})", path=name,
                        found=value, expected="finite numbers") from None
    except (TypeError, ValueError):
        raise SpecError(f"is not a numeric {what}", path=name, found=value, expected=expected) from None


def as_matrix(
    value: object,
    *,
    shape: Sequence[int | None] | None = None,
    name: str,
    square: bool = False,
) -> np.ndarray:
    """Coerce ``value`` to a finite, read-only 2-D float array.

    Parameters
    ----------
    value
        Nested sequence or array-like. A scalar is read as a 1x1 matrix.
    shape
        Expected ``(rows, cols)``; ``None`` in a position accepts any size.
    name
        The matrix's name in messages, e.g. ``"plant.A"``.
    square
        Require a square matrix.

    Raises
    ------
    SpecError
        When the value is not numeric (see :func:`as_float_array`), not 2-D, not finite,
        or has the wrong shape.
    """
    arr = as_float_array(value, name=name, what="matrix", expected="a nested list of numbers")
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    if arr.ndim == 1 and arr.size == 0:
        arr = arr.reshape(0, 0)
    if arr.ndim != 2:
        raise SpecError(f"has {arr.ndim} dimensions", path=name,
                        expected="a 2-D matrix (list of rows)")
    if not np.all(np.isfinite(arr)):
        raise SpecError("has non-finite entries", path=name, expected="finite numbers")
    if square and arr.shape[0] != arr.shape[1]:
        raise SpecError(f"is {arr.shape[0]}x{arr.shape[1]}", path=name, expected="a square matrix")
    if shape is not None:
        for axis, want in enumerate(shape):
            if want is not None and arr.shape[axis] != want:
                exp = "x".join("*" if s is None else str(s) for s in shape)
                raise SpecError(f"is {arr.shape[0]}x{arr.shape[1]}", path=name,
                                expected=f"shape {exp}")
    return frozen(arr)


def as_vector(value: object, *, size: int | None = None, name: str) -> np.ndarray:
    """Coerce ``value`` to a finite, read-only 1-D float array of length ``size``."""
    arr = as_float_array(value, name=name, what="vector", expected="a list of numbers")
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim == 2 and 1 in arr.shape:
        arr = arr.ravel()
    if arr.ndim != 1:
        raise SpecError(f"has {arr.ndim} dimensions", path=name, expected="a vector")
    if not np.all(np.isfinite(arr)):
        raise SpecError("has non-finite entries", path=name, expected="finite numbers")
    if size is not None and arr.size != size:
        raise SpecError(f"has length {arr.size}", path=name, expected=f"length {size}")
    return frozen(arr)
