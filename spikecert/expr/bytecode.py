"""Compilation of expression trees to postfix programs for the numba interpreter.

:func:`to_program` implements :meth:`Expr.to_program <spikecert.expr.Expr.to_program>`:
a program is an int64 array of ``(opcode, argument)`` pairs, executed left to right on
a value stack, plus a float64 constant table.  :mod:`spikecert.expr.interpreter` runs
programs inside compiled loops.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from spikecert.errors import SpecError

from .arithmetic import FUNCTION_NAMES
from .nodes import BinOp, Call, Const, Expr, Neg, Var

__all__ = ["OPCODES", "to_program"]

OPCODES: dict[str, int] = {
    "const": 0,
    "var": 1,
    "+": 2,
    "-": 3,
    "*": 4,
    "/": 5,
    "**": 6,
    "neg": 7,
    **{name: 8 + i for i, name in enumerate(FUNCTION_NAMES)},
}
"""Opcodes of compiled programs (see :meth:`Expr.to_program <spikecert.expr.Expr.to_program>`):
push a constant, push a variable, the binary operators (contiguous, 2..6), negation,
then one per function."""


def to_program(expr: Expr, slots: Mapping[str, int]) -> tuple[np.ndarray, np.ndarray]:
    """The program of :meth:`Expr.to_program <spikecert.expr.Expr.to_program>` (see there)."""
    missing = expr.free_names() - set(slots)
    if missing:
        raise SpecError(
            f"no slot for {', '.join(sorted(missing))}",
            found=expr.to_source(),
            expected=f"names among {', '.join(sorted(slots)) or '(none)'}",
        )
    code: list[int] = []
    consts: list[float] = []
    _emit(expr, slots, code, consts)
    return np.array(code, dtype=np.int64), np.array(consts, dtype=np.float64)


def _emit(node: Expr, slots: Mapping[str, int], code: list[int], consts: list[float]) -> None:
    match node:
        case Const(number):
            code += (OPCODES["const"], len(consts))
            consts.append(number)
        case Var(name):
            code += (OPCODES["var"], int(slots[name]))
        case Neg(arg):
            _emit(arg, slots, code, consts)
            code += (OPCODES["neg"], 0)
        case Call(func, arg):
            _emit(arg, slots, code, consts)
            code += (OPCODES[func], 0)
        case BinOp(op, left, right):
            _emit(left, slots, code, consts)
            _emit(right, slots, code, consts)
            code += (OPCODES[op], 0)
