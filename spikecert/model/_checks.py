"""Argument checks shared by the model's constructors: what a wrong value is called in an
error, and the checks of names, expressions, channel tuples and declared bounds."""

from __future__ import annotations

import math
import numbers

from ..errors import SpecError
from ..expr import Expr


def _names(value: object, n: int, path: str) -> tuple[str, ...] | None:
    """``value`` as a tuple of ``n`` distinct non-empty names, or None."""
    if value is None:
        return None
    if isinstance(value, str) or not isinstance(value, (tuple, list)) or \
            not all(isinstance(v, str) and v.strip() for v in value):
        raise SpecError(_type_found(value) if not isinstance(value, (tuple, list)) else "is not a list of names",
                        path=path, found=value, expected=f"a list of {n} non-empty names")
    if len(value) != n:
        raise SpecError(f"has {len(value)} names", path=path, expected=f"{n} names")
    if len(set(value)) != n:
        raise SpecError("has a name twice", path=path, found=list(value), expected=f"{n} distinct names")
    return tuple(value)


_BOUND = "a finite bound >= 0 on sup|s(t)|, or None to derive it from the expression"


def _channel_tuple(value: object, path: str) -> tuple:
    """One entry per channel: a tuple or list (not a string), returned as a tuple."""
    if isinstance(value, (tuple, list)):
        return tuple(value)
    raise SpecError(_type_found(value), path=path, expected="a tuple with one entry per channel")


def _check_expr(expr: object, names: set[str], path: str, expected: str) -> None:
    """``expr`` must be a parsed expression using no other variable than ``names``."""
    if not isinstance(expr, Expr):
        raise SpecError(_type_found(expr), path=path, found=expr,
                        expected=f"a parsed expression (spikecert.expr.parse_expr): {expected}")
    extra = expr.free_names() - names
    if extra:
        raise SpecError(f"uses {sorted(extra)}", path=path, expected=expected)


def _declared_bound(value: object, path: str) -> float | None:
    """A declared bound on sup|s|: None, or a finite float >= 0."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise SpecError(_type_found(value), path=path, found=value, expected=_BOUND)
    bound = float(value)
    if not math.isfinite(bound):
        raise SpecError("is not finite", path=path, found=value, expected=_BOUND)
    if bound < 0:
        raise SpecError("is negative", path=path, found=value, expected=_BOUND)
    return bound


def _type_found(value: object) -> str:
    """``is None`` / ``is of type control.StateSpace``, for a part of the wrong type."""
    if value is None:
        return "is None"
    cls = type(value)
    package = cls.__module__.split(".")[0]
    name = cls.__name__ if package in ("builtins", "__main__", "spikecert") else f"{package}.{cls.__name__}"
    return f"is of type {name}"


def _convert_hint(key: str, value: object) -> str:
    """How to turn a python-control system into the plant or the decoder."""
    if type(value).__module__.split(".")[0] != "control":
        return ""
    if key == "plant":
        return ": convert a control.StateSpace or TransferFunction with Plant.from_statespace(sys)"
    if key == "decoder":
        return ": build Decoder(A=sys.A, B=sys.B, C=sys.C) from a control.StateSpace"
    return ""
