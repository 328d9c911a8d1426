"""Inputs found by the spec fuzzer (tests/fuzz, benchmarks/fuzz_spec.py) that made the
loader raise something other than a SpecError; each is a regression test."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest

from spikecert.errors import SpecError
from spikecert.spec import load_spec

BASE = Path(__file__).resolve().parents[2] / "tests" / "fuzz" / "corpus" / "lti_static.toml"


def base() -> dict:
    return tomllib.loads(BASE.read_text(encoding="utf-8"))


def load_raises(path: Path, match: str) -> SpecError:
    with pytest.raises(SpecError, match=match) as info:
        load_spec(path)
    assert info.value.file == str(path)
    assert "\n" not in str(info.value)
    return info.value


@pytest.mark.parametrize("depth", [2_000, 100_000])
def test_deeply_nested_json_is_a_spec_error(tmp_path, depth):
    file = tmp_path / "deep.json"
    text = json.dumps(base())[:-1] + ', "extra": ' + "[" * depth + "]" * depth + "}"
    file.write_text(text, encoding="utf-8")
    load_raises(file, "is nested too deeply to be read as JSON")


def test_deeply_nested_toml_is_a_spec_error(tmp_path):
    file = tmp_path / "deep.toml"
    text = BASE.read_text(encoding="utf-8") + "\n[analysis]\nthresholds = " + "[" * 5000 + "]" * 5000 + "\n"
    file.write_text(text, encoding="utf-8")
    load_raises(file, "is nested too deeply to be read as TOML")


CART = Path(__file__).resolve().parents[2] / "examples" / "cart_pendulum.toml"


@pytest.mark.parametrize(("key", "pole"), [("state_poles", -1e12), ("observer_poles", -1e12)])
def test_failed_pole_placement_is_a_one_line_spec_error(tmp_path, key, pole):
    data = tomllib.loads(CART.read_text(encoding="utf-8"))
    data["controller"][key][0] = pole
    file = tmp_path / "poles.json"
    file.write_text(json.dumps(data), encoding="utf-8")
    err = load_raises(file, "achieved poles .* miss the requested ones")
    assert err.path == "controller"


@pytest.mark.parametrize("key", ["state_poles", "observer_poles"])
def test_extreme_poles_give_no_warning_on_stderr(tmp_path, key, recwarn):
    data = tomllib.loads(CART.read_text(encoding="utf-8"))
    data["controller"][key][0] = -1e300
    file = tmp_path / "poles.json"
    file.write_text(json.dumps(data), encoding="utf-8")
    load_raises(file, "controller")
    assert [str(w.message) for w in recwarn] == []


@pytest.mark.parametrize(("text", "size"), [("eye(10000)", "10000x10000"),
                                            ("ones(10000, 10000) + ones(10000, 10000)", "10000x10000"),
                                            ("zeros(2000, 501)", "2000x501")])
def test_helper_matrices_are_capped_before_allocation(tmp_path, text, size):
    # 0.1.0 allocated them (2.4 GB and 38 s for the sum) before the shape check of plant.B.
    data = base()
    data["plant"]["A"] = text
    file = tmp_path / "huge.json"
    file.write_text(json.dumps(data), encoding="utf-8")
    err = load_raises(file, f"of size {size} has .* entries .*; expected at most 1000000 entries")
    assert err.path == "plant.A"


def test_helper_matrix_at_the_cap_is_built(tmp_path):
    data = base()
    data["plant"]["A"] = "eye(1000)"
    file = tmp_path / "big.json"
    file.write_text(json.dumps(data), encoding="utf-8")
    err = load_raises(file, "plant.B")  # built, then refused for the shape of B (1x1)
    assert err.path == "plant.B"


@pytest.mark.parametrize(("value", "match"), [("no_such_name", "unknown name"), (-1, "has a threshold <= 0"),
                                              ([0.1, 0.2], "has length 2"), ({"a": 1}, "not a number")])
def test_encoder_threshold_is_checked_even_when_analysis_gives_thresholds(tmp_path, value, match):
    data = base()
    data["analysis"] = {"thresholds": [0.01, 0.1]}
    data["encoder"]["threshold"] = value
    file = tmp_path / "both.json"
    file.write_text(json.dumps(data), encoding="utf-8")
    err = load_raises(file, match)
    assert err.path == "encoder.threshold"


@pytest.mark.parametrize("ratio", [1e308, [[1e308, 1e308]], [[1e300, 1.0]]])
def test_amplitude_ratio_whose_decoder_gain_overflows_is_refused(tmp_path, recwarn, ratio):
    # 0.1.0 loaded it (with a numpy overflow warning) and certify ended in an internal error (exit 4).
    data = base()
    data["encoder"]["amplitude_ratio"] = ratio
    data["decoder"]["B"] = [[1e10]]
    file = tmp_path / "ratio.json"
    file.write_text(json.dumps(data), encoding="utf-8")
    err = load_raises(file, "is too large: the gain it puts into the decoder")
    assert err.path == "encoder.amplitude_ratio"
    assert [str(w.message) for w in recwarn] == []
