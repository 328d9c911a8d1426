"""Tests of the safe expression language (spikecert.expr)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from spikecert.errors import SpecError
from spikecert.expr import (
    CONSTANTS,
    FUNCTIONS,
    MAX_DEPTH,
    MAX_LENGTH,
    BinOp,
    Call,
    Const,
    Expr,
    Neg,
    Var,
    interval_sup_abs,
    parse_expr,
)

NAMES = ("x", "y")

leaves = st.one_of(
    st.floats(-10, 10, allow_nan=False).map(Const),
    st.sampled_from([Const(math.pi), Const(-math.e), Const(2.0), Const(-0.0), Const(3.0)]),
    st.sampled_from(NAMES).map(Var),
)


def _extend(children: st.SearchStrategy[Expr]) -> st.SearchStrategy[Expr]:
    return st.one_of(
        children.map(Neg),
        st.builds(Call, st.sampled_from(sorted(FUNCTIONS)), children),
        st.builds(BinOp, st.sampled_from(["+", "-", "*", "/", "**"]), children, children),
    )


expressions = st.recursive(leaves, _extend, max_leaves=12)
points = st.fixed_dictionaries({name: st.floats(-5, 5) for name in NAMES})


def same_float(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


# -- parsing and evaluation ---------------------------------------------------------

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


def test_numbers_parse_to_constants() -> None:
    assert parse_expr(3) == Const(3.0)
    assert parse_expr(-2.5).value() == -2.5
    with pytest.raises(SpecError, match="string or a number"):
        parse_expr(True)  # type: ignore[arg-type]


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


# -- source round trip --------------------------------------------------------------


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


@settings(max_examples=300, deadline=None)
@given(expressions, points)
def test_source_round_trip(expr: Expr, env: dict[str, float]) -> None:
    again = parse_expr(expr.to_source())
    assert same_float(again.evaluate(env), expr.evaluate(env))
    assert parse_expr(again.to_source()) == again


# -- rejected input -----------------------------------------------------------------

REJECTED = [
    ("__import__('os')", "call of '__import__' is not allowed"),
    ("eval('1')", "call of 'eval' is not allowed"),
    ("().__class__", r"attributes \(x.y\) are not allowed"),
    ("x.y", r"attributes \(x.y\) are not allowed \(column 1\)"),
    ("a[0]", "subscripts"),
    ("lambda: 1", "lambda"),
    ('"s"', "str literals"),
    ("b'x'", "bytes literals"),
    ("1 if a else 2", "conditional expressions"),
    ("a < b", "comparisons"),
    ("a and b", "boolean operators"),
    ("not a", "operator 'not'"),
    ("~a", "operator '~'"),
    ("f(x, y)", "call of 'f'"),
    ("sin(x, y)", r"sin\(\) takes exactly one argument, got 2"),
    ("sin()", "got 0"),
    ("sin(x=1)", "keyword arguments"),
    ("sin(*x)", "starred arguments"),
    ("(x + 1)(x)", "calls of anything but a function name"),
    ("x.sin(1)", "calls of anything but a function name"),
    ("1j", "complex numbers"),
    ("True", "boolean literals"),
    ("None", "NoneType literals"),
    ("x % 2", "operator '%'"),
    ("x // 2", "operator '//'"),
    ("x & 1", "operator '&'"),
    ("x ^ 1", r"operator '\^'"),
    ("x << 1", "operator '<<'"),
    ("x @ y", "operator '@'"),
    ("(y := 2)", "assignment expressions"),
    ("f'{x}'", "f-strings"),
    ("[x for x in y]", "comprehensions"),
    ("[1, 2]", "lists"),
    ("1, 2", "tuples"),
    ("{1: 2}", "dicts"),
    ("sin + 1", "function 'sin' is used without an argument"),
    ("1e999", "too large"),
    ("1" + "0" * 400, "too large"),
    ("x +", "syntax error"),
    ("", "syntax error"),
    ("x\0", "cannot be parsed|syntax error"),
    ("x" * (MAX_LENGTH + 1), "longer than 2000 characters"),
    ("sin(" * (MAX_DEPTH + 1) + "x" + ")" * (MAX_DEPTH + 1), "nested too deeply"),
    ("-" * (MAX_DEPTH + 5) + "x", "nested too deeply"),
    ("+".join(["x"] * (MAX_DEPTH + 5)), "nested too deeply"),
]


@pytest.mark.parametrize(("text", "match"), REJECTED)
def test_rejected_constructs(text: str, match: str) -> None:
    with pytest.raises(SpecError, match=match) as info:
        parse_expr(text, path="plant.f[0]")
    assert info.value.path == "plant.f[0]"
    assert info.value.found == text
    assert "sin, cos" in (info.value.expected or "")


def test_column_is_reported() -> None:
    with pytest.raises(SpecError, match=r"comparisons are not allowed \(column 6\)"):
        parse_expr("1 + (a < b)")
    with pytest.raises(SpecError, match=r"call of 'f' is not allowed.*\(column 7\)"):
        parse_expr("  x + f(x)")


def test_unknown_name_lists_allowed_names() -> None:
    with pytest.raises(SpecError, match="unknown name 'z'; allowed names are e, pi, x, y"):
        parse_expr("x + z", names=["x", "y"])
    assert parse_expr("x + pi", names=["x"]).free_names() == {"x"}
    assert parse_expr("e", names=["e"]) == Const(CONSTANTS["e"])


# -- derivatives --------------------------------------------------------------------

DERIVATIVE_CASES = [f"{func}(0.7*x - 0.2*y)" for func in sorted(FUNCTIONS)] + [
    "x**3 - 2*x*y",
    "x**y",
    "2**x + y**x",
    "x/y - y/x",
    "-x*y**2/(1 + x**2)",
    "sin(x)*exp(-y*x)",
    "abs(x - 2)",
]


@pytest.mark.parametrize("text", DERIVATIVE_CASES)
def test_derivative_matches_finite_differences(text: str) -> None:
    expr = parse_expr(text)
    rng = np.random.default_rng(3)
    h = 1e-6
    for name in NAMES:
        d = expr.derivative(name)
        for x, y in rng.uniform(0.5, 1.2, size=(10, 2)):
            env = {"x": x, "y": y}
            plus, minus = dict(env), dict(env)
            plus[name] += h
            minus[name] -= h
            numeric = (expr.evaluate(plus) - expr.evaluate(minus)) / (2 * h)
            assert d.evaluate(env) == pytest.approx(numeric, rel=1e-6, abs=1e-8)


def test_derivative_is_simplified() -> None:
    assert parse_expr("3*x").derivative("x") == Const(3.0)
    assert parse_expr("y*sin(x)").derivative("z") == Const(0.0)
    assert parse_expr("x**2").derivative("x").to_source() == "2*x"
    assert parse_expr("-0.1*sin(z + 4.71)").derivative("z").to_source() == "-0.1*cos(z + 4.71)"


# -- intervals ----------------------------------------------------------------------

boxes = st.fixed_dictionaries(
    {name: st.tuples(st.floats(-5, 5), st.floats(0, 4)) for name in NAMES}
).map(lambda box: {name: (lo, lo + width) for name, (lo, width) in box.items()})


@settings(max_examples=400, deadline=None)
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


@settings(max_examples=200, deadline=None)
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


# -- sinusoids ----------------------------------------------------------------------

SIGNALS = [
    ("0.2*sin(2*pi*f1*t) + 0.5*cos(2*pi*500*t)", {"f1": 20.0}),
    ("-sin(t)/2", {}),
    ("sin(t + pi/4)*0.1", {}),
    ("cos(2*pi*500*t)*0.5", {}),
    ("3 - 2*cos(-4*t + 1)", {}),
    ("0.7", {}),
    ("sin(t)*2 + cos(3*(t - 1))/4 - 1.5 + sin(0*t + 1)", {}),
    ("-(0.3*sin(-(t*5 - 2)/2))", {}),
]


@pytest.mark.parametrize(("text", "params"), SIGNALS)
def test_sinusoids_reproduce_the_signal(text: str, params: dict[str, float]) -> None:
    expr = parse_expr(text).substitute(params)
    terms = expr.sinusoids()
    assert terms is not None
    for amplitude, omega, phase in terms:
        assert omega >= 0.0
        assert amplitude >= 0.0 or omega == 0.0
        assert -P <= phase <= P
    for t in np.linspace(-10.0, 10.0, 301):
        signal = sum(a * math.cos(w * t + p) for a, w, p in terms)
        assert signal == pytest.approx(expr.evaluate({"t": t}), abs=1e-12)


def test_sinusoid_parameters() -> None:
    terms = parse_expr("0.2*sin(2*pi*f1*t)").substitute({"f1": 20}).sinusoids()
    np.testing.assert_allclose(terms, [(0.2, 2 * P * 20, -P / 2)], rtol=1e-15)
    np.testing.assert_allclose(parse_expr("-sin(t)/2").sinusoids(), [(0.5, 1.0, P / 2)])
    np.testing.assert_allclose(parse_expr("0.7 + cos(u)").sinusoids("u"), [(0.7, 0, 0), (1, 1, 0)])


@pytest.mark.parametrize(
    "text",
    ["sin(t)**2", "t*sin(t)", "sin(sin(t))", "exp(-t)", "t", "a*sin(t)", "sin(t*t)", "sin(t)/t"],
)
def test_non_sinusoids(text: str) -> None:
    assert parse_expr(text).sinusoids() is None
