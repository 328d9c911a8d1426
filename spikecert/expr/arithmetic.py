"""The numbers, operators and functions of the expression language, with IEEE semantics.

Every other module of :mod:`spikecert.expr` computes through :func:`apply_function`
and :func:`apply_binary`: float64 arithmetic and the C library functions behind
:mod:`math` (the ones numba calls, so compiled programs return the same numbers).
Where :mod:`math` raises (``log(0)``, ``1/0``, overflow, ``sin(inf)``) the IEEE value
is returned instead (``-inf``, ``inf``, ``nan``), exactly as numpy and the compiled
program do.  Nothing raises for a numeric reason.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

__all__ = [
    "FUNCTION_NAMES",
    "FUNCTIONS",
    "CONSTANTS",
    "BINARY_OPERATORS",
    "EXPECTED",
    "apply_function",
    "apply_binary",
]

_MATH: dict[str, Callable[[float], float]] = {
    "sin": math.sin,
    "cos": math.cos,
    "tan": math.tan,
    "exp": math.exp,
    "log": math.log,
    "sqrt": math.sqrt,
    "tanh": math.tanh,
    "sinh": math.sinh,
    "cosh": math.cosh,
    "atan": math.atan,
    "abs": math.fabs,
}
_NUMPY: dict[str, Callable[[float], np.floating]] = {
    "sin": np.sin,
    "cos": np.cos,
    "tan": np.tan,
    "exp": np.exp,
    "log": np.log,
    "sqrt": np.sqrt,
    "tanh": np.tanh,
    "sinh": np.sinh,
    "cosh": np.cosh,
    "atan": np.arctan,
    "abs": np.abs,
}

FUNCTION_NAMES: tuple[str, ...] = tuple(_MATH)
"""The unary functions an expression may call, in their fixed order (opcodes, messages)."""

FUNCTIONS: frozenset[str] = frozenset(FUNCTION_NAMES)
"""The unary functions an expression may call."""

CONSTANTS: dict[str, float] = {"pi": math.pi, "e": math.e}
"""Names that always denote these numbers."""

BINARY_OPERATORS = ("+", "-", "*", "/", "**")
"""The binary operators, in opcode order."""

EXPECTED = (
    "an arithmetic expression of numbers, names, + - * / ** and the functions "
    + ", ".join(FUNCTION_NAMES)
)
"""The ``expected`` text of every :class:`~spikecert.errors.SpecError` about the language."""


def apply_function(name: str, x: float) -> float:
    """Apply a whitelisted function with IEEE special values instead of exceptions."""
    try:
        return _MATH[name](x)
    except (ValueError, OverflowError):
        with np.errstate(all="ignore"):
            return float(_NUMPY[name](x))


def apply_binary(op: str, a: float, b: float) -> float:
    """Apply a binary operator with IEEE special values instead of exceptions."""
    if op == "+":
        return a + b
    if op == "-":
        return a - b
    if op == "*":
        return a * b
    try:
        return a / b if op == "/" else math.pow(a, b)
    except (ZeroDivisionError, ValueError, OverflowError):
        with np.errstate(all="ignore"):
            return float(np.divide(a, b) if op == "/" else np.power(a, b))
