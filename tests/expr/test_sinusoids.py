"""Tests of the recognition of sums of sinusoids (spikecert.expr.sinusoids)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spikecert.expr import parse_expr

P = math.pi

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
