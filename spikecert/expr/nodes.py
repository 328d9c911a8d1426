"""The expression tree: nodes, evaluation, substitution, simplifying constructors, source text.

An expression is an immutable, hashable tree of :class:`Const`, :class:`Var`,
:class:`Neg`, :class:`Call` and :class:`BinOp` nodes (build one with
:func:`spikecert.expr.parse_expr`).  :class:`Expr` carries the whole API as methods;
the analyses live in their own modules and the methods delegate to them:
:meth:`Expr.derivative` to :mod:`~spikecert.expr.derivative`, :meth:`Expr.interval` to
:mod:`~spikecert.expr.interval`, :meth:`Expr.sinusoids` to
:mod:`~spikecert.expr.sinusoids` and :meth:`Expr.to_program` to
:mod:`~spikecert.expr.bytecode`.

The simplifying constructors :func:`neg`, :func:`call` and :func:`binop` build the
same nodes as :class:`Neg`, :class:`Call` and :class:`BinOp` but constant-fold and
drop neutral operands; :meth:`Expr.substitute` and the derivative are built with them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from keyword import iskeyword
from numbers import Real
from typing import TYPE_CHECKING, TypeVar

from spikecert.errors import SpecError

from .arithmetic import BINARY_OPERATORS, CONSTANTS, EXPECTED, FUNCTIONS, apply_binary, apply_function

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np

__all__ = [
    "Expr",
    "Const",
    "Var",
    "Neg",
    "Call",
    "BinOp",
    "ZERO",
    "ONE",
    "TWO",
    "lookup",
    "neg",
    "call",
    "binop",
]

_T = TypeVar("_T")


class Expr:
    """An immutable, hashable expression tree.

    Build one with :func:`~spikecert.expr.parse_expr`.  Nodes are :class:`Const`,
    :class:`Var`, :class:`Neg`, :class:`Call` and :class:`BinOp`.
    """

    __slots__ = ()

    def __str__(self) -> str:
        return self.to_source()

    def free_names(self) -> frozenset[str]:
        """Names of the variables the expression depends on."""
        match self:
            case Var(name):
                return frozenset((name,))
            case Neg(arg) | Call(_, arg):
                return arg.free_names()
            case BinOp(_, left, right):
                return left.free_names() | right.free_names()
        return frozenset()

    def is_constant(self) -> bool:
        """Whether the expression has no free names."""
        return not self.free_names()

    def value(self) -> float:
        """The value of a constant expression.

        Raises
        ------
        SpecError
            If the expression has free names.
        """
        names = self.free_names()
        if names:
            raise SpecError(
                f"expression depends on {', '.join(sorted(names))}",
                found=self.to_source(),
                expected="a constant expression",
            )
        return self.evaluate({})

    def evaluate(self, env: Mapping[str, float]) -> float:
        """Evaluate in float64 (see :mod:`spikecert.expr.arithmetic` on IEEE semantics).

        Parameters
        ----------
        env
            A value for every free name.

        Raises
        ------
        SpecError
            If a free name has no value in `env`.
        """
        match self:
            case Const(number):
                return number
            case Var(name):
                return float(lookup(env, name, self))
            case Neg(arg):
                return -arg.evaluate(env)
            case Call(func, arg):
                return apply_function(func, arg.evaluate(env))
            case BinOp(op, left, right):
                return apply_binary(op, left.evaluate(env), right.evaluate(env))
        raise TypeError(f"not an expression node: {self!r}")

    def substitute(self, env: Mapping[str, float | Expr]) -> Expr:
        """Replace names by numbers or expressions, then constant-fold.

        Folding computes constant subtrees with :meth:`evaluate` semantics (kept only
        when the result is finite) and simplifies ``0*x``, ``x*1``, ``x + 0``,
        ``x**1``, ``x**0`` and the like.
        """
        match self:
            case Var(name) if name in env:
                new = env[name]
                if isinstance(new, Expr):
                    return new.substitute({})
                if isinstance(new, bool) or not isinstance(new, Real):
                    raise SpecError(
                        f"cannot substitute {name!r}",
                        found=new,
                        expected="a real number or an expression",
                    )
                return Const(float(new))
            case Neg(arg):
                return neg(arg.substitute(env))
            case Call(func, arg):
                return call(func, arg.substitute(env))
            case BinOp(op, left, right):
                return binop(op, left.substitute(env), right.substitute(env))
        return self

    def derivative(self, name: str) -> Expr:
        """Symbolic derivative with respect to `name`, constant-folded.

        Notes
        -----
        ``d|u| = u/|u| du`` (undefined at ``u = 0``, like the derivative itself).
        """
        from .derivative import differentiate

        return differentiate(self.substitute({}), name)

    def interval(self, env: Mapping[str, tuple[float, float]]) -> tuple[float, float]:
        """A sound enclosure of the range over a box.

        Parameters
        ----------
        env
            A closed interval ``(lo, hi)`` for every free name; bounds may be infinite.

        Returns
        -------
        tuple of float
            ``(lo, hi)`` containing the expression's value (and its float64
            evaluation, when finite) at every point of the box.  Infinite bounds
            mean "could not bound", e.g. division by an interval containing 0 or
            ``log`` of an interval reaching below 0.

        Raises
        ------
        SpecError
            If a free name has no interval in `env`, or an interval is not a pair
            ``lo <= hi`` of numbers with ``lo < inf`` and ``hi > -inf``.

        Notes
        -----
        Interval arithmetic with outward rounding (:mod:`spikecert.expr.interval`):
        every computed bound is moved outwards with :func:`math.nextafter` (by
        :data:`~spikecert.expr.interval.TRANSCENDENTAL_ULPS` after library
        functions); ``0*inf`` is 0 because the box holds only reals.  ``sin``/``cos``
        ranges are exact up to rounding; integer powers are exact.
        """
        from .interval import enclose

        return enclose(self, env)

    def to_source(self) -> str:
        """Readable source text; :func:`~spikecert.expr.parse_expr` reads it back to an equal value."""
        return _source(self)[0]

    def sinusoids(self, var: str = "t") -> list[tuple[float, float, float]] | None:
        """Recognise a sum of constants and sinusoids in `var`.

        Returns
        -------
        list of (amplitude, omega, phase) or None
            The folded expression equals ``sum(a*cos(omega*var + phase))``; the
            constant part (if nonzero) is one term ``(c, 0.0, 0.0)`` first, every
            other term has ``amplitude >= 0``, ``omega > 0`` and phase in
            ``[-pi, pi]``.  None when the expression is not of that form (e.g.
            ``sin(t)**2``, ``t*sin(t)``, or it depends on another name).
        """
        from .sinusoids import sinusoid_terms

        return sinusoid_terms(self, var)

    def to_program(self, slots: Mapping[str, int]) -> tuple[np.ndarray, np.ndarray]:
        """Compile to a postfix program for :func:`spikecert.expr.interpreter.run_program`.

        Parameters
        ----------
        slots
            Index into the value vector ``v`` of every free name.

        Returns
        -------
        code : ndarray of int64
            Instructions as pairs ``(opcode, argument)`` (see
            :data:`~spikecert.expr.bytecode.OPCODES`); the argument indexes `consts`
            for ``const``, ``v`` for ``var`` and is 0 otherwise.
        consts : ndarray of float64
            The program's constants.

        Raises
        ------
        SpecError
            If a free name has no slot.
        """
        from .bytecode import to_program

        return to_program(self, slots)


@dataclass(frozen=True, slots=True)
class Const(Expr):
    """A finite number."""

    number: float

    def __post_init__(self) -> None:
        if not math.isfinite(self.number):
            raise SpecError("numbers in expressions must be finite", found=self.number)
        object.__setattr__(self, "number", float(self.number))


@dataclass(frozen=True, slots=True)
class Var(Expr):
    """A named variable."""

    name: str

    def __post_init__(self) -> None:
        if (
            not self.name.isidentifier()
            or iskeyword(self.name)
            or self.name in FUNCTIONS
            or self.name in CONSTANTS
        ):
            raise SpecError(
                "invalid variable name",
                found=self.name,
                expected="an identifier that is not a function or constant name",
            )


@dataclass(frozen=True, slots=True)
class Neg(Expr):
    """Negation ``-arg``."""

    arg: Expr


@dataclass(frozen=True, slots=True)
class Call(Expr):
    """A whitelisted function applied to one argument."""

    func: str
    arg: Expr

    def __post_init__(self) -> None:
        if self.func not in FUNCTIONS:
            raise SpecError("unknown function", found=self.func, expected=EXPECTED)


@dataclass(frozen=True, slots=True)
class BinOp(Expr):
    """A binary operation ``left op right`` with op in ``+ - * / **``."""

    op: str
    left: Expr
    right: Expr

    def __post_init__(self) -> None:
        if self.op not in BINARY_OPERATORS:
            raise SpecError("unknown operator", found=self.op, expected="+ - * / **")


ZERO = Const(0.0)
ONE = Const(1.0)
TWO = Const(2.0)


def lookup(env: Mapping[str, _T], name: str, node: Expr) -> _T:
    """``env[name]``, or a :class:`SpecError` naming `node` and the names `env` has."""
    try:
        return env[name]
    except KeyError:
        raise SpecError(
            f"no value for name {name!r}",
            found=node.to_source(),
            expected=f"values for {', '.join(sorted(env)) or '(none)'} plus {name!r}",
        ) from None


# -- simplifying constructors -----------------------------------------------------


def _folded(number: float) -> Const | None:
    return Const(number) if math.isfinite(number) else None


def _is(node: Expr, number: float) -> bool:
    return isinstance(node, Const) and node.number == number


def neg(arg: Expr) -> Expr:
    """``-arg``, folded: a negated constant, or ``--a`` back to ``a``."""
    if isinstance(arg, Const):
        return Const(-arg.number)
    if isinstance(arg, Neg):
        return arg.arg
    return Neg(arg)


def call(func: str, arg: Expr) -> Expr:
    """``func(arg)``, computed when `arg` is a constant and the value is finite."""
    if isinstance(arg, Const) and (folded := _folded(apply_function(func, arg.number))):
        return folded
    return Call(func, arg)


def binop(op: str, a: Expr, b: Expr) -> Expr:
    """``a op b``, computed when both are constants (and the value is finite), else
    without neutral or absorbing operands (``0*x``, ``x*1``, ``x + 0``, ``x**1``, ...)."""
    if isinstance(a, Const) and isinstance(b, Const):
        if folded := _folded(apply_binary(op, a.number, b.number)):
            return folded
    if op == "+":
        if _is(a, 0.0):
            return b
        if _is(b, 0.0):
            return a
    elif op == "-":
        if _is(b, 0.0):
            return a
        if _is(a, 0.0):
            return neg(b)
    elif op == "*":
        if _is(a, 0.0) or _is(b, 0.0):
            return ZERO
        for one, other in ((a, b), (b, a)):
            if _is(one, 1.0):
                return other
            if _is(one, -1.0):
                return neg(other)
    elif op == "/":
        if _is(a, 0.0):
            return ZERO
        if _is(b, 1.0):
            return a
        if _is(b, -1.0):
            return neg(a)
    elif op == "**":
        if _is(b, 0.0):
            return ONE
        if _is(b, 1.0):
            return a
    return BinOp(op, a, b)


# -- source text --------------------------------------------------------------------

_PRECEDENCE = {"+": 1, "-": 1, "*": 2, "/": 2}
_UNARY, _POWER, _ATOM = 3, 4, 5


def _number_source(number: float) -> str:
    for name, constant in CONSTANTS.items():
        if abs(number) == constant:
            return name if number > 0 else "-" + name
    text = repr(number)
    return text[:-2] if text.endswith(".0") else text


def _source(node: Expr) -> tuple[str, int]:
    """Source text of `node` and its precedence level."""
    match node:
        case Const(number):
            text = _number_source(number)
            return text, _UNARY if text.startswith("-") else _ATOM
        case Var(name):
            return name, _ATOM
        case Call(func, arg):
            return f"{func}({_source(arg)[0]})", _ATOM
        case Neg(arg):
            return "-" + _wrapped(arg, _POWER), _UNARY
        case BinOp("**", left, right):
            return f"{_wrapped(left, _ATOM)}**{_wrapped(right, _UNARY)}", _POWER
        case BinOp(op, left, right):
            level = _PRECEDENCE[op]
            space = " " if level == 1 else ""
            return f"{_wrapped(left, level)}{space}{op}{space}{_wrapped(right, level + 1)}", level
    raise TypeError(f"not an expression node: {node!r}")


def _wrapped(node: Expr, level: int) -> str:
    text, own = _source(node)
    return text if own >= level else f"({text})"
