"""The key check is one mechanism driven by the schema (spikecert.spec.schema.KEYS):
a typo'd key in any table of the schema is refused, with the file, the path and a hint.

The cases are generated from KEYS, so a table added to the schema is covered (or this
test fails until FULL below contains it)."""

from __future__ import annotations

import copy
import json
import tomllib
from pathlib import Path

import pytest
from specfiles import single_loop

from spikecert.cli import main
from spikecert.errors import SpecError
from spikecert.spec import load_spec
from spikecert.spec.schema import FREE_TABLES, KEYS

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
REFERENCE_SPEC = EXAMPLES / "single_link_manipulator.toml"
CART_SPEC = EXAMPLES / "cart_pendulum.toml"
FAILING_SPECS = single_loop((EXAMPLES / "failing").glob("*.toml"))
BROKEN_SPECS = sorted((EXAMPLES / "broken").glob("*.toml"))


def full_spec() -> dict:
    """A valid spec that contains every table of the schema (the reference example plus
    a disturbance input, declared noise bounds and its design example's [design] table
    with a transient target)."""
    data = tomllib.loads(REFERENCE_SPEC.read_text(encoding="utf-8"))
    data["plant"]["F"] = [[0], [0], [0], [1]]
    data["disturbance"] = {"signals": ["0.01*sin(t)"], "bounds": [0.01]}
    data["noise"]["bounds"] = ["none", "none", 0.7, 0.1]
    design = tomllib.loads((EXAMPLES / "single_link_manipulator_design.toml").read_text(encoding="utf-8"))["design"]
    design["target"]["transient"] = {"time": 5, "bound": 50}
    data["design"] = design
    return data


FULL = full_spec()


def full_spec_v2() -> dict:
    """A valid version-2 spec with every table of [links] (both links spiking, each with
    its encoder threshold, so no analysis.thresholds: a threshold in both places is refused)."""
    data = tomllib.loads((EXAMPLES / "cart_pendulum_both.toml").read_text(encoding="utf-8"))
    del data["analysis"]
    data["links"]["sensor"]["encoder"]["threshold"] = 1e-3
    data["links"]["actuator"]["encoder"]["threshold"] = 0.1
    return data


FULL_V2 = full_spec_v2()


def full_for(section: str) -> dict:
    """The full spec that holds ``section``: version 2 for [links], else version 1."""
    return FULL_V2 if section.startswith("links") else FULL


def table_at(data: dict, section: str) -> tuple[dict, str]:
    """The table of ``section`` inside ``data`` and its path in error messages."""
    table, path = data, ""
    for part in section.split(".") if section else []:
        if part.endswith("[]"):
            key = part[:-2]
            items = table[key]
            index = next(i for i, item in enumerate(items) if isinstance(item, dict))
            table, path = items[index], f"{path}.{key}[{index}]" if path else f"{key}[{index}]"
        else:
            table, path = table[part], f"{path}.{part}" if path else part
    return table, path


CASES = [(section, key) for section in sorted(KEYS) for key in sorted(KEYS[section])]


def test_full_spec_is_valid_and_has_every_table(tmp_path):
    for full in (FULL, FULL_V2):
        file = tmp_path / "full.json"
        file.write_text(json.dumps(full), encoding="utf-8")
        load_spec(file)
        assert set(full) <= KEYS[""]
    for section in KEYS:
        table, _ = table_at(full_for(section), section)
        assert isinstance(table, dict), section


@pytest.mark.parametrize(("section", "key"), CASES, ids=[f"{s or 'top'}:{k}" for s, k in CASES])
def test_typo_in_every_table_is_refused_with_path_and_hint(tmp_path, section, key):
    data = copy.deepcopy(full_for(section))
    table, where = table_at(data, section)
    typo = key + key[-1]
    assert typo not in KEYS[section]
    if key in table:
        table[typo] = table.pop(key)  # the value moves to the misspelt key
    else:
        table[typo] = 1
    file = tmp_path / "typo.json"
    file.write_text(json.dumps(data), encoding="utf-8")
    path = f"{where}.{typo}" if where else typo
    with pytest.raises(SpecError) as info:
        load_spec(file)
    err = info.value
    assert (err.file, err.path) == (str(file), path), str(err)
    assert str(err).startswith(f"{file}: {path}: is not a known key (did you mean {key!r}?)"), str(err)


def test_free_tables_take_any_name():
    data = copy.deepcopy(FULL)
    for section in FREE_TABLES:
        table, _ = table_at(data, section)
        table["thresholdz"] = 1
    from spikecert.spec import load_spec_data

    load_spec_data(data)


@pytest.mark.parametrize(("toml_edit", "path", "hint"), [
    (("[analysis]\nthresholds = [0.01, 0.1, 1]", "[analysis]\nthreshold = [0.5, 1.0]"),
     "analysis.threshold", "thresholds"),
    (("amplitude_ratio = 1 ", "amplitude_ration = 2 "), "encoder.amplitude_ration", "amplitude_ratio"),
    (("initial_potential = 0 ", "initial_potental = 0 "), "encoder.initial_potental", "initial_potential"),
])
def test_issue_8_defect_3_typos_exit_2_naming_the_key(tmp_path, capsys, toml_edit, path, hint):
    old, new = toml_edit
    text = REFERENCE_SPEC.read_text(encoding="utf-8")
    assert old in text
    file = tmp_path / "typo.toml"
    file.write_text(text.replace(old, new), encoding="utf-8")
    capsys.readouterr()
    code = main(["certify", str(file), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert f"{file}: {path}: is not a known key (did you mean {hint!r}?)" in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("spec", [REFERENCE_SPEC, CART_SPEC, *FAILING_SPECS],
                         ids=lambda p: Path(p).stem)
def test_bundled_examples_still_load(spec):
    study = load_spec(spec)
    assert study.loops


@pytest.mark.parametrize("spec", BROKEN_SPECS, ids=lambda p: Path(p).stem)
def test_broken_examples_fail_for_their_reason_not_for_keys(spec):
    with pytest.raises(SpecError) as info:
        load_spec(spec)
    assert "is not a known key" not in str(info.value)


def test_the_encoder_tables_keys_are_the_registered_kinds_keys():
    """An encoder table takes ``kind`` and the keys of every kind of ENCODERS (issue 25)."""
    from spikecert.model.encoders import ENCODERS
    from spikecert.spec.schema import ENCODER_KEYS, KEYS

    assert ENCODER_KEYS == frozenset({"kind"}).union(*(e.spec_keys for e in ENCODERS.values()))
    assert KEYS["encoder"] == KEYS["links.sensor.encoder"] == KEYS["links.actuator.encoder"] == ENCODER_KEYS
