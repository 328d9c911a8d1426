"""The schema files themselves: valid draft 2020-12, versioned, and wired to editors."""

from __future__ import annotations

import tomllib

import pytest
from jsonschema import Draft202012Validator
from schema_support import ROOT, SCHEMA_FILES, load_schema


@pytest.mark.parametrize("name", sorted(SCHEMA_FILES))
def test_schema_is_a_valid_draft_2020_12_schema(name):
    schema = load_schema(name)
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    Draft202012Validator.check_schema(schema)


def _producers():
    from spikecert.certify.result import CERTIFICATE_FORMAT, CERTIFICATE_VERSION
    from spikecert.simulate.study import SIMULATION_FORMAT, SIMULATION_VERSION

    return {"certificate": (CERTIFICATE_FORMAT, CERTIFICATE_VERSION),
            "simulation": (SIMULATION_FORMAT, SIMULATION_VERSION)}


@pytest.mark.parametrize("name", ["certificate", "simulation"])
def test_output_schema_pins_the_producers_format_and_version(name):
    fmt, version = _producers()[name]
    schema = load_schema(name)
    assert schema["properties"]["format"] == {"const": fmt}
    assert schema["properties"]["version"]["const"] == version
    assert {"format", "version"} <= set(schema["required"])
    assert schema["additionalProperties"] is False


def test_spec_schema_pins_the_supported_versions():
    from spikecert.spec.schema import SUPPORTED_VERSIONS

    version = load_schema("spec")["properties"]["version"]
    assert SUPPORTED_VERSIONS == {1} and version["const"] == 1  # a second version needs an enum here


@pytest.mark.parametrize("name", ["certificate", "simulation"])
def test_number_admits_the_strings_written_for_non_finite_floats(name):
    number = Draft202012Validator({"$ref": "#/$defs/number", "$defs": load_schema(name)["$defs"]})
    for ok in (0, -1.5, 1e300, "inf", "-inf", "nan"):
        assert number.is_valid(ok), ok
    for bad in ("Infinity", "NaN", "1e400", None, True, [1.0]):
        assert not number.is_valid(bad), bad


def test_taplo_associates_the_examples_with_the_spec_schema():
    config = tomllib.loads((ROOT / ".taplo.toml").read_text(encoding="utf-8"))
    rules = [r for r in config["rule"] if "schema" in r]
    assert len(rules) == 1
    rule = rules[0]
    schema = (ROOT / rule["schema"]["path"]).resolve()
    assert schema == SCHEMA_FILES["spec"].resolve() and schema.is_file()
    matched = {p for pattern in rule["include"] for p in ROOT.glob(pattern)}
    examples = set((ROOT / "examples").rglob("*.toml"))
    assert examples and examples <= matched
    assert ROOT / "pyproject.toml" not in matched and ROOT / ".taplo.toml" not in matched


def test_spec_reference_points_editors_at_the_schema():
    text = (ROOT / "docs" / "spec.md").read_text(encoding="utf-8")
    assert "docs/schema/spec.schema.json" in text and ".taplo.toml" in text
