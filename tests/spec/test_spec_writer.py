"""spikecert.spec.writer: parsed spec data written back as TOML reads back identically."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from specfiles import single_loop
from tiers import examples

from spikecert.spec.writer import dumps

ROOT = Path(__file__).resolve().parents[2]
SPECS = single_loop((ROOT / "examples").rglob("*.toml")) + sorted((ROOT / "tests").rglob("specs/*.toml"))


@pytest.mark.parametrize("path", SPECS, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_bundled_spec_round_trips_exactly(path):
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    assert tomllib.loads(dumps(data)) == data


def test_matrices_stay_one_line_and_floats_keep_every_digit():
    text = dumps({"decoder": {"A": [[-0.1 - 0.2, 0.0], [0.0, -1e-300]]}, "x": 1e300})
    assert "A = [[-0.30000000000000004, 0.0], [0.0, -1e-300]]" in text
    assert tomllib.loads(text)["x"] == 1e300


def test_awkward_keys_and_strings_are_quoted():
    data = {"parameters": {"a b": "x\"y\\z\n\u00e9"}, "t": {"u": {"v": [True, False]}}}
    assert tomllib.loads(dumps(data)) == data


def test_non_finite_floats_are_toml_inf_and_nan():
    out = tomllib.loads(dumps({"a": [math.inf, -math.inf], "b": math.nan}))
    assert out["a"] == [math.inf, -math.inf] and math.isnan(out["b"])


def test_what_toml_cannot_hold_is_refused():
    with pytest.raises(TypeError, match="cannot write"):
        dumps({"a": object()})


keys = st.text(min_size=1, max_size=8)
scalars = st.one_of(st.booleans(), st.integers(-2**63, 2**63 - 1), st.floats(allow_nan=False),
                    st.text(max_size=12))
values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                       st.dictionaries(keys, inner, max_size=3)), max_leaves=12)


@settings(max_examples=examples(200), deadline=None)
@given(st.dictionaries(keys, values, max_size=5))
def test_random_data_round_trips(data):
    assert tomllib.loads(dumps(data)) == data


def test_a_key_ending_in_a_newline_is_quoted():
    """Found by hypothesis: a regular expression's "$" also matches before a final "\\n",
    so "0\\n" was written as a bare key (invalid TOML)."""
    for data in ({"0\n": {}}, {"0": False, "0\n": {}}, {"0\n": []}, {"a": {"b\n": 1}}):
        assert tomllib.loads(dumps(data)) == data
