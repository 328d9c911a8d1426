"""Fixtures of the model tests: expressions for nonlinearities and signals."""

from __future__ import annotations

import pytest

from spikecert.expr import parse_expr


@pytest.fixture(scope="session")
def parse():
    """``parse_expr`` of the expression language (:mod:`spikecert.expr`)."""
    return parse_expr
