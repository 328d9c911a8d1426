"""Symbolic differentiation of expression trees (:meth:`Expr.derivative <spikecert.expr.Expr.derivative>`).

The derivative is built with the simplifying constructors of
:mod:`spikecert.expr.nodes`, so it comes out constant-folded (``d(3*x)/dx`` is ``3``).
"""

from __future__ import annotations

from spikecert.errors import SpecError

from .arithmetic import EXPECTED
from .nodes import ONE, TWO, ZERO, BinOp, Call, Const, Expr, Neg, Var, binop, call, neg

__all__ = ["differentiate"]


def _outer_derivative(func: str, u: Expr) -> Expr:
    """f'(u) for a whitelisted f."""
    match func:
        case "sin":
            return call("cos", u)
        case "cos":
            return neg(call("sin", u))
        case "tan":
            return binop("/", ONE, binop("**", call("cos", u), TWO))
        case "exp":
            return call("exp", u)
        case "log":
            return binop("/", ONE, u)
        case "sqrt":
            return binop("/", ONE, binop("*", TWO, call("sqrt", u)))
        case "tanh":
            return binop("-", ONE, binop("**", call("tanh", u), TWO))
        case "sinh":
            return call("cosh", u)
        case "cosh":
            return call("sinh", u)
        case "atan":
            return binop("/", ONE, binop("+", ONE, binop("**", u, TWO)))
        case "abs":
            return binop("/", u, call("abs", u))
    raise SpecError("unknown function", found=func, expected=EXPECTED)


def differentiate(node: Expr, x: str) -> Expr:
    """d(node)/dx, built with folding constructors (fold `node` first for the simplest result)."""
    match node:
        case Const():
            return ZERO
        case Var(name):
            return ONE if name == x else ZERO
        case Neg(a):
            return neg(differentiate(a, x))
        case Call(func, a):
            return binop("*", _outer_derivative(func, a), differentiate(a, x))
        case BinOp("+" | "-" as op, a, b):
            return binop(op, differentiate(a, x), differentiate(b, x))
        case BinOp("*", a, b):
            return binop(
                "+",
                binop("*", differentiate(a, x), b),
                binop("*", a, differentiate(b, x)),
            )
        case BinOp("/", a, b):
            return binop(
                "-",
                binop("/", differentiate(a, x), b),
                binop("/", binop("*", a, differentiate(b, x)), binop("**", b, TWO)),
            )
        case BinOp("**", a, b):
            da, db = differentiate(a, x), differentiate(b, x)
            if x not in b.free_names():
                return binop("*", binop("*", b, binop("**", a, binop("-", b, ONE))), da)
            if x not in a.free_names():
                return binop("*", binop("*", node, call("log", a)), db)
            return binop(
                "*",
                node,
                binop("+", binop("*", db, call("log", a)), binop("/", binop("*", b, da), a)),
            )
    raise TypeError(f"not an expression node: {node!r}")
