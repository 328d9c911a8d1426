"""The schema files themselves: valid draft 2020-12, versioned, and wired to editors."""

from __future__ import annotations

import tomllib

import pytest
from jsonschema import Draft202012Validator
from schema_support import OPTIONAL_TOP, OUTPUT_SCHEMAS, ROOT, SCHEMA_FILES, load_schema


@pytest.mark.parametrize("name", sorted(SCHEMA_FILES))
def test_schema_is_a_valid_draft_2020_12_schema(name):
    schema = load_schema(name)
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    Draft202012Validator.check_schema(schema)


def _producers():
    from spikecert.certify.result import CERTIFICATE_FORMAT, CERTIFICATE_VERSION
    from spikecert.falsify import FALSIFY_FORMAT, FALSIFY_VERSION
    from spikecert.simulate.study import SIMULATION_FORMAT, SIMULATION_VERSION
    from spikecert.synthesis.core import DESIGN_FORMAT, DESIGN_VERSION

    # The replay document's format and version are literals of its producer
    # (spikecert.cli.simulate.replay_witnesses): test_falsify_output_schemas.py pins the
    # schema to a live document instead.
    return {"certificate": (CERTIFICATE_FORMAT, CERTIFICATE_VERSION),
            "simulation": (SIMULATION_FORMAT, SIMULATION_VERSION),
            "falsification": (FALSIFY_FORMAT, FALSIFY_VERSION),
            "design": (DESIGN_FORMAT, DESIGN_VERSION)}


@pytest.mark.parametrize("name", ["certificate", "simulation", "falsification", "design"])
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
    assert SUPPORTED_VERSIONS == {1, 2} and version["enum"] == [1, 2]


@pytest.mark.parametrize("name", OUTPUT_SCHEMAS)
def test_number_admits_the_strings_written_for_non_finite_floats(name):
    number = Draft202012Validator({"$ref": "#/$defs/number", "$defs": load_schema(name)["$defs"]})
    for ok in (0, -1.5, 1e300, "inf", "-inf", "nan"):
        assert number.is_valid(ok), ok
    for bad in ("Infinity", "NaN", "1e400", None, True, [1.0]):
        assert not number.is_valid(bad), bad


@pytest.mark.parametrize("name", OUTPUT_SCHEMAS)
def test_every_output_schema_is_closed_at_the_top_and_titled_with_its_version(name):
    schema = load_schema(name)
    assert schema["title"] == f"spikecert {name} (version {schema['properties']['version']['const']})"
    assert schema["additionalProperties"] is False
    assert set(schema["required"]) == set(schema["properties"]) - OPTIONAL_TOP
    # the version of spikecert that wrote it: the certificate's is in versions (required)
    assert ("spikecert" in schema["properties"]) == (name != "certificate")


@pytest.mark.parametrize("name", ["falsification", "replay", "design"])
def test_the_shared_defs_are_the_certificates(name):
    """The falsification, replay and design schemas repeat the certificate's $defs they use
    (a schema file stands alone): the copies must not drift."""
    certificate, schema = load_schema("certificate")["$defs"], load_schema(name)["$defs"]
    shared = {"number", "numbers", "perNeuron", "delta", "sha256", "thresholds"} & set(schema)
    assert "number" in shared
    assert {k: schema[k] for k in shared} == {k: certificate[k] for k in shared}


def test_falsification_claims_are_those_of_falsify():
    from spikecert.falsify import CLAIM_TEXT, CLAIMS

    falsification, replay = load_schema("falsification"), load_schema("replay")
    assert falsification["$defs"]["claim"]["properties"]["claim"]["enum"] == list(CLAIMS)
    assert replay["$defs"]["replayed"]["properties"]["claim"]["enum"] == list(CLAIMS)
    ordered = falsification["$defs"]["case"]["properties"]["claims"]["prefixItems"]
    assert [c["allOf"][1]["properties"]["claim"]["const"] for c in ordered] == list(CLAIMS)
    measured = falsification["properties"]["claims_measured"]
    assert measured["required"] == list(CLAIM_TEXT) == list(CLAIMS)


def test_attained_is_that_of_the_certificate():
    """The bound entry's optional ``attained`` has exactly the keys Attained.to_dict writes."""
    from spikecert.certify.result import Attained

    bound = load_schema("certificate")["$defs"]["bound"]
    attained = bound["properties"]["attained"]
    written = list(Attained(None, None, None, None, source="f.json").to_dict())
    assert list(attained["properties"]) == attained["required"] == written
    assert attained["additionalProperties"] is False and "attained" not in bound["required"]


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
