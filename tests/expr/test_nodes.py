"""Tests of the expression tree (spikecert.expr.nodes): evaluation, names, substitution, source text."""

from __future__ import annotations

import math

import pytest
from expr_strategies import expressions, points, same_float
from hypothesis import given, settings
from tiers import examples

from spikecert.errors import SpecError
from spikecert.expr import BinOp, Const, Expr, Var, parse_expr

# -- evaluation ---------------------------------------------------------------------

ENV = {"a": 0.3, "z1": 0.2, "x1s": 1.1, "x3s": -0.4, "c": 2.5, "t": 0.0137, "x": 0.7, "y": 1.9}

EVALUATIONS = [
    ("-a*sin(z1 + x1s)", -0.3 * math.sin(0.2 + 1.1)),
    (
        "0.2*sin(2*pi*20*t) + 0.5*cos(2*pi*500*t)",
        0.2 * math.sin(2 * math.pi * 20 * 0.0137) + 0.5 * math.cos(2 * math.pi * 500 * 0.0137),
    ),
    ("(x1s - x3s)*c", (1.1 + 0.4) * 2.5),
    ("2**3**2", 512.0),
    ("-2**2", -4.0),
    ("(-2)**2", 4.0),
    ("1/4/2", 0.125),
    ("2 - 3 - 4", -5.0),
    ("+x", 0.7),
    ("e**x", math.e**0.7),
    ("exp(log(y))", math.exp(math.log(1.9))),
    ("sqrt(y) + tan(x)", math.sqrt(1.9) + math.tan(0.7)),
    ("tanh(x) - sinh(x)*cosh(y)", math.tanh(0.7) - math.sinh(0.7) * math.cosh(1.9)),
    ("atan(y)/abs(-x)", math.atan(1.9) / 0.7),
    ("1e-3*x + 2.5E2", 1e-3 * 0.7 + 250.0),
    ("  x*y  ", 0.7 * 1.9),
    ("pi", math.pi),
    ("3", 3.0),
]


@pytest.mark.parametrize(("text", "expected"), EVALUATIONS)
def test_evaluate_matches_math(text: str, expected: float) -> None:
    assert parse_expr(text).evaluate(ENV) == pytest.approx(expected, rel=1e-15, abs=0.0)


@pytest.mark.parametrize(
    ("text", "x", "expected"),
    [
        ("1/x", 0.0, math.inf),
        ("-1/x", 0.0, -math.inf),
        ("log(x)", 0.0, -math.inf),
        ("log(x)", -1.0, math.nan),
        ("sqrt(x)", -1.0, math.nan),
        ("x**0.5", -1.0, math.nan),
        ("x**-1", 0.0, math.inf),
        ("exp(x)", 1000.0, math.inf),
        ("x**x", 1000.0, math.inf),
        ("x/x", 0.0, math.nan),
    ],
)
def test_evaluate_follows_ieee(text: str, x: float, expected: float) -> None:
    assert same_float(parse_expr(text).evaluate({"x": x}), expected)


def test_missing_name_is_a_spec_error() -> None:
    with pytest.raises(SpecError, match="no value for name 'y'"):
        parse_expr("x + y").evaluate({"x": 1.0})


def test_free_names_constant_and_value() -> None:
    expr = parse_expr("a*x + b*pi", names=["a", "b", "x"])
    assert expr.free_names() == {"a", "b", "x"}
    assert not expr.is_constant()
    with pytest.raises(SpecError, match="depends on a, b, x"):
        expr.value()
    assert parse_expr("2*pi + e").value() == 2 * math.pi + math.e


def test_nodes_are_immutable_and_hashable() -> None:
    expr = parse_expr("x + 1")
    assert {expr, parse_expr("x+1"), parse_expr("x + 2")} == {expr, parse_expr("x + 2")}
    with pytest.raises(AttributeError):
        expr.op = "-"  # type: ignore[misc]
    with pytest.raises(SpecError, match="finite"):
        Const(math.inf)


def test_substitute_folds_constants() -> None:
    expr = parse_expr("a*x + b").substitute({"a": 2, "b": parse_expr("c*3")})
    assert expr.free_names() == {"x", "c"}
    folded = expr.substitute({"x": 1.5, "c": 0.25})
    assert folded == Const(3.75)
    assert parse_expr("0*x + y*1 - 0").substitute({}) == Var("y")
    assert parse_expr("2*pi*f*t").substitute({"f": 20}) == BinOp("*", Const(2 * math.pi * 20), Var("t"))
    assert parse_expr("1/x").substitute({"x": 0}).value() == math.inf
    with pytest.raises(SpecError, match="cannot substitute 'x'"):
        parse_expr("x").substitute({"x": "1"})  # type: ignore[dict-item]


# -- source text --------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "source"),
    [
        ("-a*sin(z1 + x1s)", "-a*sin(z1 + x1s)"),
        ("(x1s - x3s)*c", "(x1s - x3s)*c"),
        ("a - (b - c)", "a - (b - c)"),
        ("a*(b*c)", "a*(b*c)"),
        ("(a**b)**c", "(a**b)**c"),
        ("a**b**c", "a**b**c"),
        ("(-a)**2", "(-a)**2"),
        ("-(a*b)", "-(a*b)"),
        ("2*pi*t", "2*pi*t"),
        ("0.1 + 2.0", "0.1 + 2"),
    ],
)
def test_to_source_is_readable(text: str, source: str) -> None:
    assert parse_expr(text).to_source() == source


@settings(max_examples=examples(300), deadline=None)
@given(expressions, points)
def test_source_round_trip(expr: Expr, env: dict[str, float]) -> None:
    again = parse_expr(expr.to_source())
    assert same_float(again.evaluate(env), expr.evaluate(env))
    assert parse_expr(again.to_source()) == again
