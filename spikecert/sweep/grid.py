"""The axes of a sweep: ``NAME=VALUES`` parsed safely, checked against the spec.

An axis is a named parameter of the spec's ``[parameters]`` table, the thresholds of
the spiking links (``delta``: every neuron of every link; ``delta.<link>``, e.g.
``delta.sensor``: one link of a loop where several spike) or ``ics`` (the first N
initial conditions, evenly subsampled like ``--max-ics``).  VALUES is a list
``0.1,0.2,0.5``, ``linspace(a, b, n)`` or ``logspace(a, b, n)`` (a and b exponents, as
:func:`numpy.logspace`); every number is read by the spec's expression parser
(:func:`spikecert.expr.parse_expr`, never ``eval``), so ``pi/4`` or ``1e-3`` are fine.
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

from ..errors import SpecError

__all__ = ["Axis", "AxisKind", "DELTA", "ICS", "RESERVED_COLUMNS", "parse_axis", "parse_values",
           "axes_from_grid", "check_axes", "points"]

#: The axis of every threshold, of one link's thresholds (``delta.sensor``), of the initial conditions.
DELTA = "delta"
ICS = "ics"


def _links() -> tuple[str, ...]:
    """The names of the links (their roles', spikecert.model.LINKS), read when an axis is:
    the model imports numpy, which the CLI's --help must not."""
    from ..model import LINKS

    return LINKS

#: Columns of the sweep table an axis may not be named after (``delta`` is an axis and the column).
RESERVED_COLUMNS = frozenset({"point", "case", "continuous", "verdict", "certified", "bounds_certified",
                              "failed_checks", "ultimate_bound", "envelope_c", "envelope_sigma", "envelope_b",
                              "dwell_time", "mean_spike_rate", "mean_window_max", "worst_window_max",
                              "worst_margin", "envelope_violations", "conservatism", "validation", "n_ics",
                              "error"})
#: At most this many values on one axis (a sweep point is a certification).
MAX_AXIS_VALUES = 10_000
OPTION = "--grid"

AxisKind = Literal["parameter", "delta", "ics"]
_SPACE = re.compile(r"^\s*(linspace|logspace)\s*\((.*)\)\s*$", re.DOTALL)


@dataclass(frozen=True)
class Axis:
    """One axis of a sweep: its name (the column of the table), kind and values.

    ``link`` is the spiking link of a ``delta.<link>`` axis (None
    for ``delta``: every link).
    """

    name: str
    kind: AxisKind
    values: tuple[float, ...]
    link: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return dict(name=self.name, values=list(self.values))


def _bad(text: str, why: str, expected: str | None = None) -> SpecError:
    return SpecError(why, path=OPTION, found=text,
                     expected=expected or "NAME=VALUES with VALUES a list 0.1,0.2,0.5, linspace(a, b, n) or "
                                          "logspace(a, b, n)")


def _number(text: str, whole: str) -> float:
    from ..expr import parse_expr

    try:
        value = parse_expr(text.strip(), names=set(), path=OPTION).value()
    except SpecError as exc:
        raise _bad(whole, f"has a value that is not a number ({exc.message})") from None
    if not math.isfinite(value):
        raise _bad(whole, f"has a non-finite value {text.strip()!r}")
    return float(value)


def _split(text: str) -> list[str]:
    """``text`` split at the commas outside parentheses."""
    parts, depth, start = [], 0, 0
    for k, ch in enumerate(text):
        if ch == "(":
            depth += 1
        elif ch == ")":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(text[start:k])
            start = k + 1
    parts.append(text[start:])
    return parts


def parse_values(text: str) -> tuple[float, ...]:
    """The values of ``VALUES``: a comma-separated list, ``linspace(a, b, n)`` or
    ``logspace(a, b, n)`` (10**a to 10**b).

    Raises
    ------
    SpecError
        Naming ``--grid`` and the text: an empty list, a value that is not a finite
        number, ``n`` not a positive integer.
    """
    import numpy as np

    space = _SPACE.match(text)
    if space:
        kind, inner = space.groups()
        args = _split(inner)
        if len(args) != 3:
            raise _bad(text, f"{kind} takes 3 arguments (a, b, n), got {len(args)}")
        a, b, n = (_number(arg, text) for arg in args)
        if n != int(n) or n < 1 or n > MAX_AXIS_VALUES:
            raise _bad(text, f"{kind}: n = {args[2].strip()} is not a positive integer",
                       expected=f"an integer 1 <= n <= {MAX_AXIS_VALUES}")
        fn = np.linspace if kind == "linspace" else np.logspace
        values = tuple(float(v) for v in fn(a, b, int(n)))
    else:
        items = _split(text)
        if not text.strip() or any(not item.strip() for item in items):
            raise _bad(text, "has an empty value")
        values = tuple(_number(item, text) for item in items)
    if len(values) > MAX_AXIS_VALUES:
        raise _bad(text, f"has {len(values)} values", expected=f"at most {MAX_AXIS_VALUES} per axis")
    if any(not math.isfinite(v) for v in values):
        raise _bad(text, "has a non-finite value")
    return values


def _axis(name: str, values: tuple[float, ...], text: str) -> Axis:
    name = name.strip()
    if not values:
        raise _bad(text, f"axis {name!r} has no values")
    if name == DELTA:
        kind: AxisKind = "delta"
        link = None
    elif name.startswith(DELTA + "."):
        link = name.split(".", 1)[1]
        if link not in _links():
            raise _bad(text, f"names the link {link!r}",
                       expected="delta, " + " or ".join(f"delta.{name}" for name in _links()))
        kind = "delta"
    elif name == ICS:
        kind, link = "ics", None
        if any(v != int(v) or v < 1 for v in values):
            raise _bad(text, "ics: a count of initial conditions is not a positive integer",
                       expected="ics=N or ics=N1,N2 with positive integers")
        values = tuple(float(int(v)) for v in values)
    elif name.isidentifier():
        kind, link = "parameter", None
    else:
        raise _bad(text, f"names {name!r}", expected="a parameter of the spec, delta, "
                                                     + ", ".join(f"delta.{n}" for n in _links()) + " or ics")
    if kind == "delta" and any(v <= 0 for v in values):
        raise _bad(text, "has a threshold <= 0", expected="positive thresholds")
    if name in RESERVED_COLUMNS:
        raise _bad(text, f"axis {name!r} is a column of the sweep table",
                   expected=f"a parameter named otherwise than {sorted(RESERVED_COLUMNS)}")
    return Axis(name=name, kind=kind, values=values, link=link)


def parse_axis(text: str) -> Axis:
    """One ``--grid NAME=VALUES`` option as an :class:`Axis` (not yet checked against a spec)."""
    name, sep, values = text.partition("=")
    if not sep or not name.strip():
        raise _bad(text, "is not NAME=VALUES")
    return _axis(name, parse_values(values), text)


def axes_from_grid(grid: Mapping[str, Any] | Iterable[str]) -> list[Axis]:
    """The axes of ``grid``: a mapping ``name -> values`` (a sequence of numbers or a
    VALUES text) or ``--grid`` texts ``NAME=VALUES``.  Names are unique."""
    if isinstance(grid, Mapping):
        axes = []
        for name, raw in grid.items():
            text = f"{name}={raw}"
            if isinstance(raw, str):
                values = parse_values(raw)
            else:
                try:
                    values = tuple(float(v) for v in _as_sequence(raw))
                except (TypeError, ValueError):
                    raise _bad(text, "has values that are not numbers") from None
                if any(not math.isfinite(v) for v in values):
                    raise _bad(text, "has a non-finite value")
            axes.append(_axis(str(name), values, text))
    else:
        axes = [parse_axis(text) for text in grid]
    names = [a.name for a in axes]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise SpecError(f"names the axis {twice[0]!r} twice", path=OPTION, expected="one axis per name")
    if DELTA in names and any(a.kind == "delta" and a.link for a in axes):
        raise SpecError("has both delta and a per-link delta axis", path=OPTION,
                        expected="either delta (every link) or " + " / ".join(f"delta.{n}" for n in _links()))
    return axes


def _as_sequence(raw: Any) -> Sequence[Any]:
    import numpy as np

    arr = np.asarray(raw, dtype=float)
    return list(arr.ravel()) if arr.ndim else [float(arr)]


def check_axes(axes: Sequence[Axis], data: Mapping[str, Any] | None, spiking: Sequence[str]) -> None:
    """Check ``axes`` against a spec: ``data`` is its parsed mapping (None for a loop
    built in Python: no parameters), ``spiking`` the names of its spiking links.

    Raises
    ------
    SpecError
        For a parameter the spec does not have (listing the ones it has), a link that
        does not spike, a per-link axis of a loop with one spiking link.
    """
    params = data.get("parameters") if data is not None else None
    names = sorted(params) if isinstance(params, Mapping) else []
    for axis in axes:
        if axis.kind == "parameter" and axis.name not in names:
            if data is None:
                raise SpecError(f"names the parameter {axis.name!r} but a loop built in Python has no "
                                "[parameters]", path=OPTION, expected="a spec file, or the axes delta and ics")
            raise SpecError(f"names {axis.name!r}, not a parameter of the spec", path=OPTION, found=axis.name,
                            expected="one of the spec's [parameters]: " + (", ".join(names) or "(none)")
                                     + "; or delta, " + ", ".join(f"delta.{n}" for n in _links()) + ", ics")
        if axis.kind == "delta" and axis.link is not None:
            if axis.link not in spiking:
                raise SpecError(f"names the {axis.link} link, which does not spike", path=OPTION,
                                found=axis.name, expected=f"delta or a spiking link: {', '.join(spiking)}")
            if data is None and len(spiking) > 1:
                raise SpecError("per-link thresholds of a loop built in Python", path=OPTION, found=axis.name,
                                expected="delta (every neuron of every link), or a spec file")


def points(axes: Sequence[Axis]) -> list[dict[str, float]]:
    """The cartesian product of the axes' values, the first axis slowest (one mapping
    ``axis name -> value`` per point; no axes: one point)."""
    return [dict(zip([a.name for a in axes], combo)) for combo in itertools.product(*(a.values for a in axes))]
