"""Tests of the symbolic derivative (spikecert.expr.derivative)."""

from __future__ import annotations

import numpy as np
import pytest
from expr_strategies import NAMES

from spikecert.expr import FUNCTIONS, Const, parse_expr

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
