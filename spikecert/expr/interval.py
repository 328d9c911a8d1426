"""Outward-rounded interval arithmetic over expression trees.

:func:`enclose` implements :meth:`Expr.interval <spikecert.expr.Expr.interval>`: a sound
enclosure ``(lo, hi)`` of an expression's range over a box of closed intervals, one per
free name, whose bounds may be infinite.  Every computed bound is moved outwards with
:func:`math.nextafter` (by :data:`TRANSCENDENTAL_ULPS` after library functions);
``0*inf`` is 0 because the box holds only reals; ``sin``/``cos`` ranges are exact up to
rounding and integer powers are exact.  Infinite bounds mean "could not bound" (division
by an interval containing 0, ``log`` of an interval reaching below 0, ...).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

from spikecert.errors import SpecError

from .arithmetic import apply_binary, apply_function
from .nodes import BinOp, Call, Const, Expr, Neg, Var, lookup

__all__ = ["Interval", "TRANSCENDENTAL_ULPS", "enclose", "interval_sup_abs"]

TRANSCENDENTAL_ULPS = 4
"""Outward widening (in ulps) of bounds computed by library functions; glibc and
numpy document at most 2 ulps of error for the functions used here."""

Interval = tuple[float, float]
"""A closed interval ``(lo, hi)``."""

_FULL: Interval = (-math.inf, math.inf)


def enclose(node: Expr, env: Mapping[str, Interval]) -> Interval:
    """The enclosure of :meth:`Expr.interval <spikecert.expr.Expr.interval>` (see there)."""
    match node:
        case Const(number):
            return (number, number)
        case Var(name):
            return _check_interval(name, lookup(env, name, node))
        case Neg(arg):
            lo, hi = enclose(arg, env)
            return (-hi, -lo)
        case Call(func, arg):
            return _FUNCTION_INTERVALS[func](*enclose(arg, env))
        case BinOp("**", base, exponent):
            return _pow_interval(enclose(base, env), exponent, env)
        case BinOp(op, left, right):
            return _BINARY_INTERVALS[op](enclose(left, env), enclose(right, env))
    raise TypeError(f"not an expression node: {node!r}")


def interval_sup_abs(expr: Expr, env: Mapping[str, Interval]) -> float:
    """A sound upper bound of ``|expr|`` over a box (``math.inf`` when unbounded).

    See :meth:`Expr.interval <spikecert.expr.Expr.interval>` for the meaning of `env`.
    """
    lo, hi = enclose(expr, env)
    return max(abs(lo), abs(hi))


def _widen(lo: float, hi: float, ulps: int = 1) -> Interval:
    """Move both bounds `ulps` floats outwards; NaN bounds give the full line."""
    if math.isnan(lo) or math.isnan(hi):
        return _FULL
    for _ in range(ulps):
        lo, hi = math.nextafter(lo, -math.inf), math.nextafter(hi, math.inf)
    return lo, hi


def _clamp(iv: Interval, floor: float, ceiling: float) -> Interval:
    return max(iv[0], floor), min(iv[1], ceiling)


def _check_interval(name: str, iv: Interval) -> Interval:
    """`iv` as a pair of floats; raises for anything else (callers need not be typed)."""
    try:
        lo, hi = (float(b) for b in iv)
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


#: Relative slack of the test whether an interval may contain a critical point of sin/cos
#: (errs to "may": a wider enclosure, never a wrong one).
PERIOD_SLACK = 1e-9


def _may_contain(lo: float, hi: float, offset: float, period: float) -> bool:
    """Whether [lo, hi] may contain ``offset + k*period`` for an integer k (errs to True)."""
    a, b = (lo - offset) / period, (hi - offset) / period
    slack = PERIOD_SLACK * (1.0 + abs(a) + abs(b))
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
    product = _mul_interval(_FUNCTION_INTERVALS["log"](lo, hi), enclose(exponent, env))
    return _FUNCTION_INTERVALS["exp"](*product)
