"""Fixtures of the model tests: expressions for nonlinearities and signals."""

from __future__ import annotations

import importlib

import pytest


@pytest.fixture(scope="session")
def parse():
    """``parse_expr`` of the expression language: ``spikecert.expr`` once issue 9 has moved it
    out of ``spikecert.spec.expr`` (both are accepted, so these tests do not depend on the move)."""
    try:
        module = importlib.import_module("spikecert.expr")
    except ModuleNotFoundError as exc:
        if exc.name != "spikecert.expr":
            raise
        module = importlib.import_module("spikecert.spec.expr")
    return module.parse_expr
