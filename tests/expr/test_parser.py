"""Tests of the safe parser (spikecert.expr.parser)."""

from __future__ import annotations

import pytest

from spikecert.errors import SpecError
from spikecert.expr import CONSTANTS, MAX_DEPTH, MAX_LENGTH, Const, parse_expr


def test_numbers_parse_to_constants() -> None:
    assert parse_expr(3) == Const(3.0)
    assert parse_expr(-2.5).value() == -2.5
    with pytest.raises(SpecError, match="string or a number"):
        parse_expr(True)  # type: ignore[arg-type]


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
