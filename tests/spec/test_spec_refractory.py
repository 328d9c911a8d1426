"""The refractory keys of an encoder table (THEORY 9.1): ``refractory`` (s, default 0) and
``refractory_mode`` ("postpone" or "clamp"; required when refractory > 0), read into the
refractory integrate-and-fire kind of the mode."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from spikecert.errors import SpecError
from spikecert.model.encoders import ClampedIntegrateAndFire, IntegrateAndFire, RefractoryIntegrateAndFire
from spikecert.spec import load_spec

LOOP_T = Path(__file__).resolve().parents[1] / "certify" / "specs" / "refractory_loop_t.toml"
KEYS = 'refractory = 0.01\nrefractory_mode = "postpone"\n'


def _spec(tmp_path: Path, keys: str) -> Path:
    text = LOOP_T.read_text(encoding="utf-8")
    assert KEYS in text
    path = tmp_path / "loop.toml"
    path.write_text(text.replace(KEYS, keys, 1), encoding="utf-8")
    return path


def test_refractory_keys_make_the_refractory_kind(tmp_path):
    enc = load_spec(_spec(tmp_path, KEYS)).loops[0].encoder
    assert type(enc) is RefractoryIntegrateAndFire and enc.kind == "iaf-refractory"
    np.testing.assert_array_equal(enc.refractory, np.full((1, 2), 0.01))
    assert enc.mode == "postpone" and enc.refractory_period == 0.01
    assert "refractory_never_binds" in enc.conditions
    # the thresholds of another case keep the refractory period
    other = enc.with_thresholds(np.full((1, 2), 0.2))
    np.testing.assert_array_equal(other.refractory, enc.refractory)
    np.testing.assert_array_equal(other.thresholds, np.full((1, 2), 0.2))


def test_the_explicit_kind_and_a_zero_period_read_too(tmp_path):
    enc = load_spec(_spec(tmp_path, 'kind = "iaf-refractory"\nrefractory = 0\n')).loops[0].encoder
    assert type(enc) is RefractoryIntegrateAndFire and enc.refractory_period == 0.0
    assert type(load_spec(_spec(tmp_path, "")).loops[0].encoder) is IntegrateAndFire


@pytest.mark.parametrize("keys, path, words", [
    ("refractory = 0.01\n", "encoder.refractory_mode", "is missing"),
    ('kind = "iaf-refractory"\nrefractory = 0.01\nrefractory_mode = "clamp"\n', "encoder.refractory_mode",
     "not the semantics of the kind 'iaf-refractory'"),
    ('kind = "iaf-clamp"\nrefractory = 0.01\nrefractory_mode = "postpone"\n', "encoder.refractory_mode",
     "not the semantics of the kind 'iaf-clamp'"),
    ('refractory = 0.01\nrefractory_mode = "postpon"\n', "encoder.refractory_mode", "not a known refractory"),
    ('refractory = -0.01\nrefractory_mode = "postpone"\n', "encoder.refractory", "seconds >= 0"),
    ('refractory = "1 ms"\nrefractory_mode = "postpone"\n', "encoder.refractory", "seconds >= 0"),
    ('refractory = nan\nrefractory_mode = "postpone"\n', "encoder.refractory", "seconds >= 0"),
    ('refractori = 0.01\nrefractory_mode = "postpone"\n', "encoder.refractori", "did you mean 'refractory'"),
    ('refractory = 0.01\nrefractory_mod = "postpone"\n', "encoder.refractory_mod", "did you mean 'refractory_mode'"),
])
def test_bad_refractory_keys_are_refused_naming_file_and_key(tmp_path, keys, path, words):
    with pytest.raises(SpecError, match=words) as err:
        load_spec(_spec(tmp_path, keys))
    assert err.value.path == path
    assert "loop.toml" in str(err.value) and path in str(err.value)


def test_clamp_makes_the_clamp_kind(tmp_path):
    enc = load_spec(_spec(tmp_path, 'refractory = 0.001\nrefractory_mode = "clamp"\n')).loops[0].encoder
    assert type(enc) is ClampedIntegrateAndFire and enc.kind == "iaf-clamp" and enc.mode == "clamp"
    assert enc.kernel_code == 2 and "refractory_clamp_closes" in enc.conditions
    assert type(enc.with_thresholds(np.full((1, 2), 0.2))) is ClampedIntegrateAndFire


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


def test_both_links_stack_their_refractory_periods(tmp_path):
    loop = load_spec(_both(tmp_path, 'refractory = 0.01, refractory_mode = "postpone"', "refractory = 0")).loops[0]
    enc = loop.spike_encoder
    assert type(enc) is RefractoryIntegrateAndFire
    np.testing.assert_array_equal(enc.refractory, [[0.01, 0.01], [0.0, 0.0]])


def test_a_refractory_link_and_an_ideal_one_are_two_kinds(tmp_path):
    with pytest.raises(SpecError, match="iaf-refractory") as err:
        load_spec(_both(tmp_path, 'refractory = 0.01, refractory_mode = "postpone"', ""))
    assert err.value.path == "links.actuator.encoder"
