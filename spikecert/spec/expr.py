"""Safe arithmetic expressions for spec files.

Spec files hold formulas as strings (``"-a*sin(z1 + x1s)"``).  They are data: this
module parses them with :func:`ast.parse` and a strict whitelist into an immutable
tree of :class:`Expr` nodes, and never evaluates Python code.  The tree can be
evaluated, differentiated, bounded over a box (interval arithmetic), recognised as a
sum of sinusoids, printed back to source and compiled to a postfix program for the
numba interpreter in :mod:`spikecert.simulate.program`.

Numeric semantics
-----------------
:meth:`Expr.evaluate` uses IEEE float64 arithmetic and the C library functions
behind :mod:`math` (the same ones numba calls), so compiled programs return the
same numbers.  Where :mod:`math` raises (``log(0)``, ``1/0``, overflow, ``sin(inf)``)
the IEEE value is returned instead (``-inf``, ``inf``, ``nan``), exactly as numpy
and the compiled program do.  Nothing raises for a numeric reason.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from keyword import iskeyword
from numbers import Real

import numpy as np

from spikecert.errors import SpecError

__all__ = [
    "FUNCTIONS",
    "CONSTANTS",
    "OPCODES",
    "MAX_LENGTH",
    "MAX_DEPTH",
    "Expr",
    "Const",
    "Var",
    "Neg",
    "Call",
    "BinOp",
    "parse_expr",
    "interval_sup_abs",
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
_NUMPY = {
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

FUNCTIONS: frozenset[str] = frozenset(_MATH)
"""The unary functions an expression may call."""

CONSTANTS: dict[str, float] = {"pi": math.pi, "e": math.e}
"""Names that always denote these numbers."""

BINARY_OPERATORS = ("+", "-", "*", "/", "**")

OPCODES: dict[str, int] = {
    "const": 0,
    "var": 1,
    "+": 2,
    "-": 3,
    "*": 4,
    "/": 5,
    "**": 6,
    "neg": 7,
    **{name: 8 + i for i, name in enumerate(_MATH)},
}
"""Opcodes of compiled programs (see :meth:`Expr.to_program`): push a constant, push a
variable, the binary operators (contiguous, 2..6), negation, then one per function."""

MAX_LENGTH = 2000
"""Longest expression text accepted."""

MAX_DEPTH = 100
"""Deepest expression tree accepted by :func:`parse_expr`."""

TRANSCENDENTAL_ULPS = 4
"""Outward widening (in ulps) of bounds computed by library functions; glibc and
numpy document at most 2 ulps of error for the functions used here."""

_EXPECTED = (
    "an arithmetic expression of numbers, names, + - * / ** and the functions "
    + ", ".join(_MATH)
)

Interval = tuple[float, float]
_FULL: Interval = (-math.inf, math.inf)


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


class Expr:
    """An immutable, hashable expression tree.

    Build one with :func:`parse_expr`.  Nodes are :class:`Const`, :class:`Var`,
    :class:`Neg`, :class:`Call` and :class:`BinOp`.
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
        """Evaluate in float64 (see the module notes on IEEE semantics).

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
                return float(_lookup(env, name, self))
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
                return _neg(arg.substitute(env))
            case Call(func, arg):
                return _call(func, arg.substitute(env))
            case BinOp(op, left, right):
                return _binop(op, left.substitute(env), right.substitute(env))
        return self

    def derivative(self, name: str) -> Expr:
        """Symbolic derivative with respect to `name`, constant-folded.

        Notes
        -----
        ``d|u| = u/|u| du`` (undefined at ``u = 0``, like the derivative itself).
        """
        return _derivative(self.substitute({}), name)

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

        Notes
        -----
        Interval arithmetic with outward rounding: every computed bound is moved
        outwards with :func:`math.nextafter` (by :data:`TRANSCENDENTAL_ULPS` after
        library functions); ``0*inf`` is 0 because the box holds only reals.
        ``sin``/``cos`` ranges are exact up to rounding; integer powers are exact.
        """
        match self:
            case Const(number):
                return (number, number)
            case Var(name):
                return _check_interval(name, _lookup(env, name, self))
            case Neg(arg):
                lo, hi = arg.interval(env)
                return (-hi, -lo)
            case Call(func, arg):
                return _FUNCTION_INTERVALS[func](*arg.interval(env))
            case BinOp("**", base, exponent):
                return _pow_interval(base.interval(env), exponent, env)
            case BinOp(op, left, right):
                return _BINARY_INTERVALS[op](left.interval(env), right.interval(env))
        raise TypeError(f"not an expression node: {self!r}")

    def to_source(self) -> str:
        """Readable source text; :func:`parse_expr` reads it back to an equal value."""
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

        parts = _linear(self.substitute({}), wave)
        if parts is None:
            return None
        constant = 0.0
        waves = []
        for amplitude, key in parts:
            if key == _UNIT:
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

    def to_program(self, slots: Mapping[str, int]) -> tuple[np.ndarray, np.ndarray]:
        """Compile to a postfix program for :func:`spikecert.simulate.program.run_program`.

        Parameters
        ----------
        slots
            Index into the value vector ``v`` of every free name.

        Returns
        -------
        code : ndarray of int64
            Instructions as pairs ``(opcode, argument)`` (see :data:`OPCODES`);
            the argument indexes `consts` for ``const``, ``v`` for ``var`` and is
            0 otherwise.
        consts : ndarray of float64
            The program's constants.

        Raises
        ------
        SpecError
            If a free name has no slot.
        """
        missing = self.free_names() - set(slots)
        if missing:
            raise SpecError(
                f"no slot for {', '.join(sorted(missing))}",
                found=self.to_source(),
                expected=f"names among {', '.join(sorted(slots)) or '(none)'}",
            )
        code: list[int] = []
        consts: list[float] = []
        _emit(self, slots, code, consts)
        return np.array(code, dtype=np.int64), np.array(consts, dtype=np.float64)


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
            raise SpecError("unknown function", found=self.func, expected=_EXPECTED)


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


def _lookup(env: Mapping[str, object], name: str, node: Expr) -> object:
    try:
        return env[name]
    except KeyError:
        raise SpecError(
            f"no value for name {name!r}",
            found=node.to_source(),
            expected=f"values for {', '.join(sorted(env)) or '(none)'} plus {name!r}",
        ) from None


# -- folding constructors ---------------------------------------------------------


def _folded(number: float) -> Const | None:
    return Const(number) if math.isfinite(number) else None


def _is(node: Expr, number: float) -> bool:
    return isinstance(node, Const) and node.number == number


def _neg(arg: Expr) -> Expr:
    if isinstance(arg, Const):
        return Const(-arg.number)
    if isinstance(arg, Neg):
        return arg.arg
    return Neg(arg)


def _call(func: str, arg: Expr) -> Expr:
    if isinstance(arg, Const) and (folded := _folded(apply_function(func, arg.number))):
        return folded
    return Call(func, arg)


def _binop(op: str, a: Expr, b: Expr) -> Expr:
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
            return _neg(b)
    elif op == "*":
        if _is(a, 0.0) or _is(b, 0.0):
            return ZERO
        for one, other in ((a, b), (b, a)):
            if _is(one, 1.0):
                return other
            if _is(one, -1.0):
                return _neg(other)
    elif op == "/":
        if _is(a, 0.0):
            return ZERO
        if _is(b, 1.0):
            return a
        if _is(b, -1.0):
            return _neg(a)
    elif op == "**":
        if _is(b, 0.0):
            return ONE
        if _is(b, 1.0):
            return a
    return BinOp(op, a, b)


# -- derivative -------------------------------------------------------------------


def _outer_derivative(func: str, u: Expr) -> Expr:
    """f'(u) for a whitelisted f."""
    match func:
        case "sin":
            return _call("cos", u)
        case "cos":
            return _neg(_call("sin", u))
        case "tan":
            return _binop("/", ONE, _binop("**", _call("cos", u), TWO))
        case "exp":
            return _call("exp", u)
        case "log":
            return _binop("/", ONE, u)
        case "sqrt":
            return _binop("/", ONE, _binop("*", TWO, _call("sqrt", u)))
        case "tanh":
            return _binop("-", ONE, _binop("**", _call("tanh", u), TWO))
        case "sinh":
            return _call("cosh", u)
        case "cosh":
            return _call("sinh", u)
        case "atan":
            return _binop("/", ONE, _binop("+", ONE, _binop("**", u, TWO)))
        case "abs":
            return _binop("/", u, _call("abs", u))
    raise SpecError("unknown function", found=func, expected=_EXPECTED)


def _derivative(node: Expr, x: str) -> Expr:
    match node:
        case Const():
            return ZERO
        case Var(name):
            return ONE if name == x else ZERO
        case Neg(a):
            return _neg(_derivative(a, x))
        case Call(func, a):
            return _binop("*", _outer_derivative(func, a), _derivative(a, x))
        case BinOp("+" | "-" as op, a, b):
            return _binop(op, _derivative(a, x), _derivative(b, x))
        case BinOp("*", a, b):
            return _binop(
                "+",
                _binop("*", _derivative(a, x), b),
                _binop("*", a, _derivative(b, x)),
            )
        case BinOp("/", a, b):
            return _binop(
                "-",
                _binop("/", _derivative(a, x), b),
                _binop("/", _binop("*", a, _derivative(b, x)), _binop("**", b, TWO)),
            )
        case BinOp("**", a, b):
            da, db = _derivative(a, x), _derivative(b, x)
            if x not in b.free_names():
                return _binop("*", _binop("*", b, _binop("**", a, _binop("-", b, ONE))), da)
            if x not in a.free_names():
                return _binop("*", _binop("*", node, _call("log", a)), db)
            return _binop(
                "*",
                node,
                _binop("+", _binop("*", db, _call("log", a)), _binop("/", _binop("*", b, da), a)),
            )
    raise TypeError(f"not an expression node: {node!r}")


# -- interval arithmetic ------------------------------------------------------------


def _widen(lo: float, hi: float, ulps: int = 1) -> Interval:
    """Move both bounds `ulps` floats outwards; NaN bounds give the full line."""
    if math.isnan(lo) or math.isnan(hi):
        return _FULL
    for _ in range(ulps):
        lo, hi = math.nextafter(lo, -math.inf), math.nextafter(hi, math.inf)
    return lo, hi


def _clamp(iv: Interval, floor: float, ceiling: float) -> Interval:
    return max(iv[0], floor), min(iv[1], ceiling)


def _check_interval(name: str, iv: object) -> Interval:
    try:
        lo, hi = (float(b) for b in iv)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise SpecError(
            f"bad interval for {name!r}", found=iv, expected="a pair (lo, hi) of numbers"
        ) from None
    if not lo <= hi or lo == math.inf or hi == -math.inf:
        raise SpecError(
            f"bad interval for {name!r}", found=iv, expected="lo <= hi, lo < inf, hi > -inf"
        )
    return lo, hi


def _times(a: float, b: float) -> float:
    """Product of interval bounds: 0 times an infinite bound is 0."""
    return 0.0 if a == 0.0 or b == 0.0 else a * b


def _mul_interval(x: Interval, y: Interval) -> Interval:
    products = [_times(a, b) for a in x for b in y]
    return _widen(min(products), max(products))


def _div_interval(x: Interval, y: Interval) -> Interval:
    if y[0] <= 0.0 <= y[1]:
        return _FULL
    return _mul_interval(x, _widen(1.0 / y[1], 1.0 / y[0]))


_BINARY_INTERVALS: dict[str, Callable[[Interval, Interval], Interval]] = {
    "+": lambda x, y: _widen(x[0] + y[0], x[1] + y[1]),
    "-": lambda x, y: _widen(x[0] - y[1], x[1] - y[0]),
    "*": _mul_interval,
    "/": _div_interval,
}


def _library(func: str, lo: float, hi: float) -> Interval:
    """Bounds ``func(lo), func(hi)`` of a nondecreasing function, widened."""
    return _widen(apply_function(func, lo), apply_function(func, hi), TRANSCENDENTAL_ULPS)


def _may_contain(lo: float, hi: float, offset: float, period: float) -> bool:
    """Whether [lo, hi] may contain ``offset + k*period`` for an integer k (errs to True)."""
    a, b = (lo - offset) / period, (hi - offset) / period
    slack = 1e-9 * (1.0 + abs(a) + abs(b))
    return math.floor(b + slack) >= math.ceil(a - slack)


def _trig_interval(func: str, peak: float) -> Callable[[float, float], Interval]:
    """Range of sin or cos, whose maxima sit at ``peak + 2*k*pi``."""

    def bound(lo: float, hi: float) -> Interval:
        if not hi - lo < 2 * math.pi:
            return (-1.0, 1.0)
        ends = (apply_function(func, lo), apply_function(func, hi))
        top = 1.0 if _may_contain(lo, hi, peak, 2 * math.pi) else max(ends)
        bottom = -1.0 if _may_contain(lo, hi, peak + math.pi, 2 * math.pi) else min(ends)
        return _clamp(_widen(bottom, top, TRANSCENDENTAL_ULPS), -1.0, 1.0)

    return bound


def _tan_interval(lo: float, hi: float) -> Interval:
    if not hi - lo < math.pi or _may_contain(lo, hi, math.pi / 2, math.pi):
        return _FULL
    return _library("tan", lo, hi)


def _cosh_interval(lo: float, hi: float) -> Interval:
    if lo >= 0.0:
        low, high = _library("cosh", lo, hi)
    elif hi <= 0.0:
        low, high = _library("cosh", -hi, -lo)
    else:
        low, high = 1.0, _library("cosh", 0.0, max(-lo, hi))[1]
    return max(low, 1.0), high


def _domain_nonnegative(func: str) -> Callable[[float, float], Interval]:
    def bound(lo: float, hi: float) -> Interval:
        return _FULL if lo < 0.0 else _library(func, lo, hi)

    return bound


_FUNCTION_INTERVALS: dict[str, Callable[[float, float], Interval]] = {
    "sin": _trig_interval("sin", math.pi / 2),
    "cos": _trig_interval("cos", 0.0),
    "tan": _tan_interval,
    "exp": lambda lo, hi: _clamp(_library("exp", lo, hi), 0.0, math.inf),
    "log": _domain_nonnegative("log"),
    "sqrt": lambda lo, hi: _clamp(_domain_nonnegative("sqrt")(lo, hi), 0.0, math.inf),
    "tanh": lambda lo, hi: _clamp(_library("tanh", lo, hi), -1.0, 1.0),
    "sinh": lambda lo, hi: _library("sinh", lo, hi),
    "cosh": _cosh_interval,
    "atan": lambda lo, hi: _library("atan", lo, hi),
    "abs": lambda lo, hi: (max(lo, -hi, 0.0), max(-lo, hi)),
}


def _pow_interval(base: Interval, exponent: Expr, env: Mapping[str, Interval]) -> Interval:
    lo, hi = base
    n = exponent.value() if exponent.is_constant() else math.nan
    if n.is_integer():
        if n == 0.0:
            return (1.0, 1.0)
        if n < 0.0 and lo <= 0.0 <= hi:
            return _FULL
        ends = (apply_binary("**", lo, n), apply_binary("**", hi, n))
        low, high = _widen(min(ends), max(ends), TRANSCENDENTAL_ULPS)
        if n % 2.0 == 0.0:
            low = 0.0 if lo < 0.0 < hi else max(low, 0.0)
        return low, high
    if lo < 0.0:
        return _FULL
    product = _mul_interval(_FUNCTION_INTERVALS["log"](lo, hi), exponent.interval(env))
    return _FUNCTION_INTERVALS["exp"](*product)


def interval_sup_abs(expr: Expr, env: Mapping[str, tuple[float, float]]) -> float:
    """A sound upper bound of ``|expr|`` over a box (``math.inf`` when unbounded).

    See :meth:`Expr.interval` for the meaning of `env`.
    """
    lo, hi = expr.interval(env)
    return max(abs(lo), abs(hi))


# -- sinusoids ----------------------------------------------------------------------

_UNIT = "1"
Terms = list[tuple[float, object]]


def _scaled(terms: Terms | None, factor: float) -> Terms | None:
    if terms is None or not math.isfinite(factor):
        return None
    return [(factor * c, key) for c, key in terms]


def _linear(node: Expr, atom: Callable[[Expr], object]) -> Terms | None:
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


# -- source text and programs ---------------------------------------------------------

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


# -- parsing ------------------------------------------------------------------------

_CONSTRUCTS: dict[type, str] = {
    ast.Attribute: "attributes (x.y)",
    ast.Subscript: "subscripts",
    ast.Lambda: "lambda",
    ast.IfExp: "conditional expressions",
    ast.Compare: "comparisons",
    ast.BoolOp: "boolean operators",
    ast.NamedExpr: "assignment expressions (:=)",
    ast.JoinedStr: "f-strings",
    ast.Starred: "starred arguments",
    ast.ListComp: "comprehensions",
    ast.SetComp: "comprehensions",
    ast.DictComp: "comprehensions",
    ast.GeneratorExp: "comprehensions",
    ast.List: "lists",
    ast.Tuple: "tuples",
    ast.Set: "sets",
    ast.Dict: "dicts",
}
_OPERATORS: dict[type, str] = {
    ast.Add: "+",
    ast.Sub: "-",
    ast.Mult: "*",
    ast.Div: "/",
    ast.Pow: "**",
}

_FORBIDDEN_OPERATORS: dict[type, str] = {
    ast.Mod: "%",
    ast.FloorDiv: "//",
    ast.MatMult: "@",
    ast.LShift: "<<",
    ast.RShift: ">>",
    ast.BitOr: "|",
    ast.BitXor: "^",
    ast.BitAnd: "&",
    ast.Invert: "~",
    ast.Not: "not",
}


class _Parser:
    """Turns a Python AST into :class:`Expr` nodes, rejecting everything else."""

    def __init__(self, text: str, names: frozenset[str] | None, path: str | None) -> None:
        self.text = text
        self.names = names
        self.path = path
        self.indent = len(text) - len(text.lstrip())

    def fail(self, message: str, node: ast.AST | None = None) -> SpecError:
        if node is not None:
            message += f" (column {node.col_offset + 1 + self.indent})"
        return SpecError(message, path=self.path, found=self.text, expected=_EXPECTED)

    def build(self, node: ast.AST, depth: int = 0) -> Expr:
        if depth > MAX_DEPTH:
            raise self.fail(f"expression is nested too deeply (more than {MAX_DEPTH} levels)")
        match node:
            case ast.Constant(value=value):
                return self.number(value, node)
            case ast.Name(id=name):
                return self.name(name, node)
            case ast.UnaryOp(op=ast.USub(), operand=operand):
                return Neg(self.build(operand, depth + 1))
            case ast.UnaryOp(op=ast.UAdd(), operand=operand):
                return self.build(operand, depth + 1)
            case ast.BinOp(op=op, left=left, right=right) if type(op) in _OPERATORS:
                return BinOp(
                    _OPERATORS[type(op)], self.build(left, depth + 1), self.build(right, depth + 1)
                )
            case ast.BinOp(op=op) | ast.UnaryOp(op=op):
                symbol = _FORBIDDEN_OPERATORS.get(type(op), type(op).__name__)
                raise self.fail(f"operator {symbol!r} is not allowed", node)
            case ast.Call():
                return self.call(node, depth)
        construct = _CONSTRUCTS.get(type(node), f"{type(node).__name__} expressions")
        raise self.fail(f"{construct} are not allowed", node)

    def number(self, value: object, node: ast.AST | None = None) -> Const:
        if isinstance(value, bool):
            raise self.fail("boolean literals are not allowed", node)
        if not isinstance(value, (int, float)):
            kind = "complex numbers" if isinstance(value, complex) else f"{type(value).__name__} literals"
            raise self.fail(f"{kind} are not allowed", node)
        try:
            number = float(value)
        except OverflowError:
            number = math.inf
        if not math.isfinite(number):
            raise self.fail("number is too large for float64", node)
        return Const(number)

    def name(self, name: str, node: ast.AST) -> Expr:
        if name in CONSTANTS:
            return Const(CONSTANTS[name])
        if name in FUNCTIONS:
            raise self.fail(f"function {name!r} is used without an argument", node)
        if self.names is not None and name not in self.names:
            allowed = ", ".join(sorted(self.names | CONSTANTS.keys()))
            raise self.fail(f"unknown name {name!r}; allowed names are {allowed}", node)
        return Var(name)

    def call(self, node: ast.Call, depth: int) -> Expr:
        func = node.func
        if not isinstance(func, ast.Name):
            raise self.fail("calls of anything but a function name are not allowed", node)
        if func.id not in FUNCTIONS:
            raise self.fail(
                f"call of {func.id!r} is not allowed; allowed functions are {', '.join(_MATH)}",
                node,
            )
        if node.keywords:
            raise self.fail(f"keyword arguments are not allowed in {func.id}()", node)
        if len(node.args) != 1:
            raise self.fail(
                f"{func.id}() takes exactly one argument, got {len(node.args)}", node
            )
        return Call(func.id, self.build(node.args[0], depth + 1))


def parse_expr(
    text: str | int | float,
    *,
    names: Iterable[str] | None = None,
    path: str | None = None,
) -> Expr:
    """Parse an expression from a spec file.

    Parameters
    ----------
    text
        The expression text, or a number (not a bool).
    names
        The names allowed as variables; None allows any identifier that is not a
        function name.  ``pi`` and ``e`` always denote the constants.
    path
        Where the expression sits in the spec, for error messages.

    Returns
    -------
    Expr
        The tree, exactly as written (no folding).

    Raises
    ------
    SpecError
        For anything but numbers, names, unary ``+ -``, binary ``+ - * / **``,
        parentheses and calls ``f(x)`` of a function in :data:`FUNCTIONS`; for
        unknown names; for syntax errors, texts longer than :data:`MAX_LENGTH` and
        trees deeper than :data:`MAX_DEPTH`.
    """
    if isinstance(text, bool) or not isinstance(text, (str, int, float)):
        raise SpecError(
            "an expression must be a string or a number", path=path, found=text, expected=_EXPECTED
        )
    allowed = None if names is None else frozenset(names)
    parser = _Parser(str(text), allowed, path)
    if not isinstance(text, str):
        return parser.number(text)
    if len(text) > MAX_LENGTH:
        raise parser.fail(f"expression is longer than {MAX_LENGTH} characters")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        column = (exc.offset or 0) + parser.indent
        raise parser.fail(f"syntax error at column {column}: {exc.msg}") from None
    except (ValueError, RecursionError, MemoryError):
        raise parser.fail("expression cannot be parsed (null bytes or too deeply nested)") from None
    return parser.build(tree.body)
