"""Hypothesis strategies of expression trees shared by the tests of spikecert.expr.

A plain module (not ``conftest``) so that test modules can import it by a name no
other test folder uses."""

from __future__ import annotations

import math

from hypothesis import strategies as st

from spikecert.expr import FUNCTIONS, BinOp, Call, Const, Expr, Neg, Var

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
