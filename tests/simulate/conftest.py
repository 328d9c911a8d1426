"""Fixtures of the simulator tests (the loops themselves live in ``simloops``)."""

from __future__ import annotations

import pytest
from simloops import manipulator_loop


@pytest.fixture(scope="session")
def manipulator():
    """``manipulator(delta) -> ClosedLoop``: the reference example (THEORY section 6)."""
    return manipulator_loop
