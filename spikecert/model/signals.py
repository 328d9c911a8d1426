"""The exogenous signals of the loop: noise w and disturbance d, per channel a known
expression of t and/or a declared bound on its sup-norm."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import SpecError
from ..expr import Expr
from ._checks import _channel_tuple, _check_expr, _declared_bound

__all__ = ["Signal", "NO_SIGNAL"]


@dataclass(frozen=True)
class Signal:
    """A known signal per channel (expression of t, or None = zero) and/or a
    declared bound on sup|s_i| (None = derive it from the expression).

    ``expressions`` and ``bounds`` have one entry per channel.  An expression is a
    parsed :class:`~spikecert.expr.Expr` of ``t`` only (:func:`spikecert.expr.parse_expr`);
    a bound is a finite number >= 0.  Both are stored as tuples, the bounds as floats.

    Raises
    ------
    SpecError
        For lengths that differ, an expression that is not parsed or uses another name
        than ``t``, and a bound that is not a finite number >= 0 (a negative bound on
        sup|s_i| would be taken for a tighter bound than any true one).
    """

    expressions: tuple["Expr | None", ...]
    bounds: tuple[float | None, ...]

    def __post_init__(self) -> None:
        exprs = _channel_tuple(self.expressions, "signal.expressions")
        bounds = _channel_tuple(self.bounds, "signal.bounds")
        if len(bounds) != len(exprs):
            raise SpecError(f"has {len(bounds)} entries", path="signal.bounds",
                            expected=f"one per channel of signal.expressions ({len(exprs)}): a bound or None")
        for i, expr in enumerate(exprs):
            if expr is not None:
                _check_expr(expr, {"t"}, f"signal.expressions[{i}]", "an expression of t, or None for a zero channel")
        object.__setattr__(self, "expressions", exprs)
        object.__setattr__(self, "bounds", tuple(_declared_bound(b, f"signal.bounds[{i}]")
                                                 for i, b in enumerate(bounds)))

    @classmethod
    def zero(cls, n: int) -> "Signal":
        return cls(expressions=(None,) * n, bounds=(0.0,) * n)

    @classmethod
    def of(cls, signals: "Sequence[str | float | Expr | None]", bounds: "Sequence[float | None] | None" = None,
           *, name: str = "signal") -> "Signal":
        """A signal from one expression of ``t`` per channel, as a spec file writes it
        (``Signal.of(["0.01*sin(100*t)"])``), parsed by the safe expression parser (never
        evaluated as Python); a number is a constant channel, None a zero one.  ``bounds``
        (one per channel, None = derive from the expression) as in the spec's ``bounds``.
        """
        from ..expr import parse_expr

        items = _channel_tuple(signals, f"{name}.signals")
        exprs: list[Expr | None] = []
        for i, item in enumerate(items):
            if item is None or isinstance(item, Expr):
                exprs.append(item)
                continue
            e = parse_expr(item, names=("t",), path=f"{name}.signals[{i}]")
            exprs.append(None if e.is_constant() and e.value() == 0.0 else e)
        given = (None,) * len(exprs) if bounds is None else _channel_tuple(bounds, f"{name}.bounds")
        return cls(expressions=tuple(exprs),
                   bounds=tuple(0.0 if e is None and b is None else b for e, b in zip(exprs, given))
                   if len(given) == len(exprs) else given)

    @property
    def n(self) -> int:
        return len(self.expressions)

    def is_zero(self) -> bool:
        return all(e is None for e in self.expressions) and all(b == 0.0 for b in self.bounds)

    def values(self, t: float) -> np.ndarray:
        return np.array([0.0 if e is None else e.evaluate({"t": float(t)}) for e in self.expressions])


#: The default of ``ClosedLoop.noise`` / ``disturbance``: no signal (replaced by
#: ``Signal.zero(n)`` of the right size when the loop is built).
NO_SIGNAL = Signal(expressions=(), bounds=())
