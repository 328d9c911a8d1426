"""Tests of the numba expression interpreter (spikecert.expr.interpreter)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spikecert.expr import FUNCTIONS, OPCODES, parse_expr
from spikecert.expr.interpreter import (
    pack_programs,
    program_stack_depth,
    run_packed,
    run_program,
)

SLOTS = {"x": 0, "y": 1, "z": 2}

EXPRESSIONS = [
    "x",
    "2.5",
    "-x",
    "x + y - z",
    "x*y/z",
    "x**y",
    "x**-3 + 2**x",
    "-y*sin(z + x)",
    "0.2*sin(2*pi*20*x) + 0.5*cos(2*pi*500*x)",
    "(x - z)*y",
    "x - (y - (z - (x*y - 1)))",
    "1/x",
    "log(x - 1)",
    "sqrt(z)",
    "exp(1000*x)",
    "x**0.5",
    *[f"{func}(0.3*x - y/7)" for func in sorted(FUNCTIONS)],
    "tanh(sinh(x)*cosh(y)) + atan(exp(-z**2))/abs(y - 3)",
]


def _random_points(n: int) -> np.ndarray:
    rng = np.random.default_rng(11)
    points = rng.uniform(-3.0, 3.0, size=(n, 3))
    points[:4] = [[0.0, 0.0, 0.0], [1.0, -1.0, 0.0], [-2.0, 0.5, -1.0], [3.0, 2.0, 1.0]]
    return points


def _run(code: np.ndarray, consts: np.ndarray, v: np.ndarray) -> float:
    stack = np.empty(program_stack_depth(code))
    return run_program(code, consts, v, stack)


@pytest.mark.parametrize("text", EXPRESSIONS)
def test_program_matches_evaluate(text: str) -> None:
    expr = parse_expr(text)
    code, consts = expr.to_program(SLOTS)
    assert code.dtype == np.int64 and consts.dtype == np.float64
    got, want = [], []
    for v in _random_points(50):
        got.append(_run(code, consts, v))
        want.append(expr.evaluate(dict(zip(SLOTS, v))))
    np.testing.assert_allclose(got, want, rtol=1e-14, atol=0.0, equal_nan=True)


@pytest.mark.parametrize(
    ("text", "x", "expected"),
    [
        ("1/x", 0.0, math.inf),
        ("x/x", 0.0, math.nan),
        ("log(x)", 0.0, -math.inf),
        ("log(x)", -1.0, math.nan),
        ("sqrt(x)", -1.0, math.nan),
        ("x**-1", 0.0, math.inf),
        ("x**(1/3)", -8.0, math.nan),
        ("exp(x)", 1000.0, math.inf),
        ("sin(1/x)", 0.0, math.nan),
    ],
)
def test_program_follows_ieee_like_evaluate(text: str, x: float, expected: float) -> None:
    expr = parse_expr(text)
    value = _run(*expr.to_program({"x": 0}), np.array([x]))
    assert value == expected or (math.isnan(value) and math.isnan(expected))
    assert value == expr.evaluate({"x": x}) or math.isnan(value)


def test_stack_depth() -> None:
    assert program_stack_depth(parse_expr("x + 2*y").to_program({"x": 1, "y": 0})[0]) == 3
    assert program_stack_depth(parse_expr("((x + y) + z) + x").to_program(SLOTS)[0]) == 2
    assert program_stack_depth(parse_expr("sin(cos(x))").to_program(SLOTS)[0]) == 1


@pytest.mark.parametrize(
    ("code", "match"),
    [
        ([OPCODES["+"], 0], "underflow"),
        ([OPCODES["var"], 0, OPCODES["var"], 1], "leaves 2 values"),
        ([99, 0], "bad instruction"),
        ([OPCODES["var"]], "pairs"),
    ],
)
def test_malformed_programs_are_rejected(code: list[int], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        program_stack_depth(np.array(code, dtype=np.int64))


def test_packed_programs() -> None:
    texts = ["x*y + 3", "sin(z)**2 - 0.5/x", "-(y - 1.25)"]
    exprs = [parse_expr(text) for text in texts]
    code_all, code_off, consts_all, const_off, depth = pack_programs(
        [expr.to_program(SLOTS) for expr in exprs]
    )
    assert code_off.tolist()[0] == 0 and code_off[-1] == len(code_all) and len(code_off) == 4
    assert const_off.tolist() == [0, 1, 3, 4]
    assert consts_all.tolist() == [3.0, 2.0, 0.5, 1.25]
    assert depth == 3
    stack = np.empty(depth)
    for v in _random_points(20):
        env = dict(zip(SLOTS, v))
        for k, expr in enumerate(exprs):
            value = run_packed(k, code_all, code_off, consts_all, const_off, v, stack)
            assert value == pytest.approx(expr.evaluate(env), rel=1e-14, abs=0.0)


def test_pack_rejects_out_of_range_constants() -> None:
    code, _ = parse_expr("x + 1").to_program(SLOTS)
    with pytest.raises(ValueError, match="program 0 refers to a constant"):
        pack_programs([(code, np.empty(0))])
