"""docs/schema/network-certificate.schema.json against the live documents of
``spikecert certify NETWORK.toml --json`` (spikecert.certify.network)."""

from __future__ import annotations

import pytest
from schema_support import ROOT, errors, load_schema, mutants, optional_deletion, strict_json, validator_for

from spikecert.certify.network import NETWORK_CERTIFICATE_FORMAT, NETWORK_CERTIFICATE_VERSION, certify_network
from spikecert.spec.network import load_network_spec

SPECS = [ROOT / "examples" / "ring_6.toml", ROOT / "examples" / "failing" / "ring_6_rho_ge_1.toml"]


@pytest.fixture(scope="module")
def validator():
    return validator_for("network-certificate")


@pytest.fixture(scope="module", params=SPECS, ids=[p.stem for p in SPECS])
def document(request):
    return strict_json(certify_network(load_network_spec(request.param)).to_dict())


def test_the_schema_pins_the_producers_format_and_version():
    schema = load_schema("network-certificate")
    assert schema["properties"]["format"] == {"const": NETWORK_CERTIFICATE_FORMAT}
    assert schema["properties"]["version"]["const"] == NETWORK_CERTIFICATE_VERSION


def test_live_documents_validate(validator, document):
    assert errors(validator, document) == []


def test_the_embedded_loop_certificate_is_held_to_the_certificate_schema(validator):
    doc = strict_json(certify_network(load_network_spec(SPECS[0])).to_dict())
    assert doc["monolithic"]["certificate"]["format"] == "spikecert.certificate"
    doc["monolithic"]["certificate"]["verdict"] = "stable_no_bounds"  # inconsistent with certified = true
    assert errors(validator, doc)


def test_every_missing_renamed_or_unknown_field_is_refused(validator, document):
    # the embedded single-loop certificate is validated whole (its schema file's $ref), and its
    # fields mutated by test_output_schemas.py
    for what, mutant in mutants(document, frozenset({"certificate"}), hows=("delete", "rename", "add")):
        if optional_deletion(what):  # the version of spikecert: optional, as in every output document
            continue
        assert errors(validator, mutant), f"{what} validates"
