"""Tests of the compiler to postfix programs (spikecert.expr.bytecode)."""

from __future__ import annotations

import numpy as np
import pytest

from spikecert.errors import SpecError
from spikecert.expr import FUNCTIONS, OPCODES, parse_expr


def test_program_layout() -> None:
    code, consts = parse_expr("x + 2*y").to_program({"x": 1, "y": 0})
    assert code.dtype == np.int64 and consts.dtype == np.float64
    assert code.tolist() == [
        OPCODES["var"], 1,
        OPCODES["const"], 0,
        OPCODES["var"], 0,
        OPCODES["*"], 0,
        OPCODES["+"], 0,
    ]  # fmt: skip
    assert consts.tolist() == [2.0]


def test_opcodes_are_fixed() -> None:
    """The interpreter relies on this layout (binary opcodes contiguous right after var)."""
    assert [OPCODES[k] for k in ("const", "var", "+", "-", "*", "/", "**", "neg")] == list(range(8))
    assert sorted(OPCODES[f] for f in FUNCTIONS) == list(range(8, 8 + len(FUNCTIONS)))
    assert len(set(OPCODES.values())) == len(OPCODES)


def test_missing_slot_is_a_spec_error() -> None:
    with pytest.raises(SpecError, match="no slot for y"):
        parse_expr("x + y").to_program({"x": 0})
