"""The ``leak`` key of an encoder table (THEORY 9.2): 1/s, default 0, >= 0 and finite, one
number for the link's neurons, read into the leaky integrate-and-fire kind "lif"; refused
beside ``refractory`` (not supported yet) and beside a kind that has no leak."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from spikecert.errors import SpecError
from spikecert.model.encoders import IntegrateAndFire, LeakyIntegrateAndFire
from spikecert.spec import load_spec

LOOP_T = Path(__file__).resolve().parents[1] / "certify" / "specs" / "leaky_loop_t.toml"
KEYS = "leak = 2.0\n"


def _spec(tmp_path: Path, keys: str) -> Path:
    text = LOOP_T.read_text(encoding="utf-8")
    assert KEYS in text
    path = tmp_path / "loop.toml"
    path.write_text(text.replace(KEYS, keys, 1), encoding="utf-8")
    return path


def test_the_leak_key_makes_the_leaky_kind(tmp_path):
    enc = load_spec(_spec(tmp_path, KEYS)).loops[0].encoder
    assert type(enc) is LeakyIntegrateAndFire and enc.kind == "lif"
    np.testing.assert_array_equal(enc.leak, np.full((1, 2), 2.0))
    assert "leak_silence" in enc.conditions
    other = enc.with_thresholds(np.full((1, 2), 0.2))  # another case keeps the leak
    np.testing.assert_array_equal(other.leak, enc.leak)
    np.testing.assert_array_equal(other.silence_thresholds(), np.full((1, 2), 0.4))
    assert type(load_spec(_spec(tmp_path, 'kind = "lif"\n')).loops[0].encoder) is LeakyIntegrateAndFire
    assert type(load_spec(_spec(tmp_path, "")).loops[0].encoder) is IntegrateAndFire


@pytest.mark.parametrize("keys, path, words", [
    ("leak = -2.0\n", "encoder.leak", "finite number >= 0"),
    ("leak = inf\n", "encoder.leak", "finite number >= 0"),
    ("leak = nan\n", "encoder.leak", "finite number >= 0"),
    ('leak = "2/s"\n', "encoder.leak", "finite number >= 0"),
    ("leak = true\n", "encoder.leak", "finite number >= 0"),
    ("leak = [2.0]\n", "encoder.leak", "finite number >= 0"),
    ("leek = 2.0\n", "encoder.leek", "did you mean 'leak'"),
    ('leak = 2.0\nrefractory = 0.001\nrefractory_mode = "postpone"\n', "encoder.refractory", "not supported yet"),
    ('leak = 2.0\nrefractory_mode = "postpone"\n', "encoder.refractory_mode", "not supported yet"),
    ('kind = "iaf-refractory"\nleak = 2.0\n', "encoder.leak", 'not a key of the encoder kind "iaf-refractory"'),
    ('kind = "lif"\nrefractory = 0.001\n', "encoder.refractory", "not supported yet"),
])
def test_bad_leak_keys_are_refused_naming_file_and_key(tmp_path, keys, path, words):
    with pytest.raises(SpecError, match=words) as err:
        load_spec(_spec(tmp_path, keys))
    assert err.value.path == path
    assert "loop.toml" in str(err.value) and path in str(err.value)


def test_leak_with_refractory_is_refused_by_the_cli_with_exit_2(tmp_path, cli):
    res = cli("certify", _spec(tmp_path, 'leak = 2.0\nrefractory = 0.001\nrefractory_mode = "postpone"\n'))
    assert res.code == 2 and res.out == ""
    assert "encoder.refractory" in res.err and "not supported yet" in res.err and "Traceback" not in res.err


BOTH = """
[links.sensor]
kind = "spiking"
encoder = {{ {sensor} }}
decoder = {{ A = [[-20]], B = [[20]] }}

[links.actuator]
kind = "spiking"
encoder = {{ {actuator} }}
decoder = {{ A = [[-30]], B = [[30]] }}
"""


def _both(tmp_path: Path, sensor: str, actuator: str) -> Path:
    text = LOOP_T.read_text(encoding="utf-8").replace("version = 1", "version = 2", 1)
    start, end = text.index("[encoder]"), text.index("[controller]")
    text = text[:start] + BOTH.format(sensor=sensor, actuator=actuator).lstrip() + "\n" + text[end:]
    path = tmp_path / "both.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_both_links_stack_their_leaks(tmp_path):
    loop = load_spec(_both(tmp_path, "leak = 2.0", "leak = 0")).loops[0]
    enc = loop.spike_encoder
    assert type(enc) is LeakyIntegrateAndFire
    np.testing.assert_array_equal(enc.leak, [[2.0, 2.0], [0.0, 0.0]])


def test_a_leaky_link_and_an_ideal_one_are_two_kinds(tmp_path):
    with pytest.raises(SpecError, match="lif") as err:
        load_spec(_both(tmp_path, "leak = 2.0", ""))
    assert err.value.path == "links.actuator.encoder"
    with pytest.raises(SpecError, match="finite number >= 0") as err:
        load_spec(_both(tmp_path, "leak = 2.0", "leak = -1"))
    assert err.value.path == "links.actuator.encoder.leak"
