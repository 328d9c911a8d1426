"""Recognition of sums of sinusoids (:meth:`Expr.sinusoids <spikecert.expr.Expr.sinusoids>`).

A signal such as ``0.2*sin(2*pi*20*t) + 0.5*cos(2*pi*500*t)`` is written as
``sum(a*cos(omega*t + phase))``, so the simulator can evaluate it in closed form and
integrate it exactly, and certify can bound it by the sum of its amplitudes.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from enum import Enum
from typing import Literal, TypeVar

from .arithmetic import apply_binary
from .nodes import BinOp, Call, Expr, Neg, Var

__all__ = ["sinusoid_terms"]


class _Unit(Enum):
    """The key of the constant term of a linear combination."""

    UNIT = "1"


_UNIT = _Unit.UNIT
_K = TypeVar("_K")
_Terms = list[tuple[float, _K | Literal[_Unit.UNIT]]]


def sinusoid_terms(expr: Expr, var: str = "t") -> list[tuple[float, float, float]] | None:
    """The terms of :meth:`Expr.sinusoids <spikecert.expr.Expr.sinusoids>` (see there)."""
    unit = Var(var)

    def wave(node: Expr) -> tuple[float, float] | None:
        match node:
            case Call("sin" | "cos" as func, arg):
                parts = _linear(arg, lambda leaf: "var" if leaf == unit else None)
                if parts is None:
                    return None
                omega = math.fsum(c for c, key in parts if key == "var")
                phase = math.fsum(c for c, key in parts if key == _UNIT)
                return omega, phase - (math.pi / 2 if func == "sin" else 0.0)
        return None

    parts = _linear(expr.substitute({}), wave)
    if parts is None:
        return None
    constant = 0.0
    waves = []
    for amplitude, key in parts:
        if key is _UNIT:
            constant += amplitude
            continue
        omega, phase = key
        if omega == 0.0:
            constant += amplitude * math.cos(phase)
            continue
        if omega < 0.0:
            omega, phase = -omega, -phase
        if amplitude < 0.0:
            amplitude, phase = -amplitude, phase + math.pi
        waves.append((amplitude, omega, math.remainder(phase, 2 * math.pi)))
    return ([(constant, 0.0, 0.0)] if constant != 0.0 else []) + waves


def _scaled(terms: _Terms[_K] | None, factor: float) -> _Terms[_K] | None:
    if terms is None or not math.isfinite(factor):
        return None
    return [(factor * c, key) for c, key in terms]


def _linear(node: Expr, atom: Callable[[Expr], _K | None]) -> _Terms[_K] | None:
    """Write `node` as ``sum(c_k * a_k)`` with constants ``c_k``.

    Each ``a_k`` is a subtree for which ``atom`` returns a non-None key, or the
    constant 1 (key ``_UNIT``).  None if `node` is not such a linear combination.
    """
    if node.is_constant():
        c = node.value()
        return [(c, _UNIT)] if math.isfinite(c) else None
    match node:
        case BinOp("+" | "-" as op, a, b):
            left, right = _linear(a, atom), _linear(b, atom)
            right = _scaled(right, 1.0 if op == "+" else -1.0)
            return None if left is None or right is None else left + right
        case Neg(a):
            return _scaled(_linear(a, atom), -1.0)
        case BinOp("*", a, b) if a.is_constant():
            return _scaled(_linear(b, atom), a.value())
        case BinOp("*", a, b) if b.is_constant():
            return _scaled(_linear(a, atom), b.value())
        case BinOp("/", a, b) if b.is_constant():
            return _scaled(_linear(a, atom), apply_binary("/", 1.0, b.value()))
    key = atom(node)
    return None if key is None else [(1.0, key)]
