"""Tests of the outward-rounded interval arithmetic (spikecert.expr.interval)."""

from __future__ import annotations

import math

import pytest
from expr_strategies import NAMES, expressions
from hypothesis import given, settings
from hypothesis import strategies as st
from tiers import examples

from spikecert.errors import SpecError
from spikecert.expr import Expr, interval_sup_abs, parse_expr

boxes = st.fixed_dictionaries(
    {name: st.tuples(st.floats(-5, 5), st.floats(0, 4)) for name in NAMES}
).map(lambda box: {name: (lo, lo + width) for name, (lo, width) in box.items()})


@settings(max_examples=examples(400), deadline=None)
@given(expressions, boxes, st.lists(st.floats(0, 1), min_size=1, max_size=8))
def test_interval_encloses_point_values(
    expr: Expr, box: dict[str, tuple[float, float]], fractions: list[float]
) -> None:
    lo, hi = expr.interval(box)
    assert not (math.isnan(lo) or math.isnan(hi))
    assert lo <= hi
    for f in [0.0, 1.0, *fractions]:
        env = {name: a + f * (b - a) for name, (a, b) in box.items()}
        value = expr.evaluate(env)
        if math.isfinite(value):
            assert lo <= value <= hi, (expr.to_source(), env, value)


@settings(max_examples=examples(200), deadline=None)
@given(expressions, st.lists(st.floats(-1e3, 1e3), min_size=1, max_size=5))
def test_interval_encloses_on_unbounded_boxes(expr: Expr, xs: list[float]) -> None:
    box = {"x": (-math.inf, math.inf), "y": (0.0, math.inf)}
    lo, hi = expr.interval(box)
    for x in xs:
        value = expr.evaluate({"x": x, "y": abs(x)})
        if math.isfinite(value):
            assert lo <= value <= hi


P = math.pi


@pytest.mark.parametrize(
    ("text", "box", "expected"),
    [
        ("sin(x)", (0.0, P / 2), (0.0, 1.0)),
        ("sin(x)", (P / 6, 5 * P / 6), (0.5, 1.0)),
        ("sin(x)", (-0.5, 0.3), (math.sin(-0.5), math.sin(0.3))),
        ("sin(x)", (4.0, 4.0 + 2 * P), (-1.0, 1.0)),
        ("sin(x)", (-math.inf, math.inf), (-1.0, 1.0)),
        ("sin(x)", (2.0, 4.0), (math.sin(4.0), math.sin(2.0))),
        ("cos(x)", (0.0, P), (-1.0, 1.0)),
        ("cos(x)", (P / 3, 2 * P / 3), (-0.5, 0.5)),
        ("cos(x)", (-1.0, 2.0), (math.cos(2.0), 1.0)),
        ("cos(x)", (3.0, 7.0), (-1.0, 1.0)),
        ("cos(x)", (0.5, 1.5), (math.cos(1.5), math.cos(0.5))),
        ("tan(x)", (0.0, 1.0), (0.0, math.tan(1.0))),
        ("tan(x)", (1.0, 2.0), (-math.inf, math.inf)),
        ("x**2", (-2.0, 1.0), (0.0, 4.0)),
        ("x**3", (-2.0, 1.0), (-8.0, 1.0)),
        ("x**-2", (1.0, 2.0), (0.25, 1.0)),
        ("x**-1", (-1.0, 2.0), (-math.inf, math.inf)),
        ("x**0.5", (0.0, 4.0), (0.0, 2.0)),
        ("x**0.5", (-1.0, 4.0), (-math.inf, math.inf)),
        ("1/x", (-1.0, 1.0), (-math.inf, math.inf)),
        ("1/x", (2.0, 4.0), (0.25, 0.5)),
        ("log(x)", (-1.0, 1.0), (-math.inf, math.inf)),
        ("log(x)", (1.0, math.e), (0.0, 1.0)),
        ("sqrt(x)", (0.0, 4.0), (0.0, 2.0)),
        ("exp(x)", (-math.inf, 0.0), (0.0, 1.0)),
        ("tanh(x)", (-math.inf, math.inf), (-1.0, 1.0)),
        ("atan(x)", (0.0, math.inf), (0.0, P / 2)),
        ("cosh(x)", (-1.0, 2.0), (1.0, math.cosh(2.0))),
        ("sinh(x)", (-1.0, 2.0), (math.sinh(-1.0), math.sinh(2.0))),
        ("abs(x)", (-3.0, 2.0), (0.0, 3.0)),
        ("abs(x)", (-3.0, -2.0), (2.0, 3.0)),
        ("x*0", (-math.inf, math.inf), (0.0, 0.0)),
        ("x - x", (1.0, 2.0), (-1.0, 1.0)),
    ],
)
def test_known_ranges(text: str, box: tuple[float, float], expected: tuple[float, float]) -> None:
    lo, hi = parse_expr(text).interval({"x": box})
    assert lo <= expected[0] <= lo + 1e-14 * max(1.0, abs(lo)) or lo == expected[0]
    assert hi >= expected[1] >= hi - 1e-14 * max(1.0, abs(hi)) or hi == expected[1]


def test_interval_of_derivative_over_the_line() -> None:
    d = parse_expr("-0.1*sin(z + 4.71)").derivative("z")
    bound = interval_sup_abs(d, {"z": (-math.inf, math.inf)})
    assert 0.1 <= bound <= 0.1 + 1e-12


def test_interval_sup_abs() -> None:
    box = {"x": (-1.0, 2.0), "y": (-1.5, 0.5)}
    assert interval_sup_abs(parse_expr("x - 2*y"), box) == pytest.approx(5.0, rel=1e-14)
    assert interval_sup_abs(parse_expr("x/y"), box) == math.inf


def test_interval_rejects_bad_boxes() -> None:
    with pytest.raises(SpecError, match="no value for name 'y'"):
        parse_expr("x + y").interval({"x": (0.0, 1.0)})
    with pytest.raises(SpecError, match="bad interval for 'x'"):
        parse_expr("x").interval({"x": (1.0, 0.0)})
    with pytest.raises(SpecError, match="bad interval for 'x'"):
        parse_expr("x").interval({"x": (math.nan, 0.0)})
