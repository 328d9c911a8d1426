"""docs/schema/network-simulation.schema.json against the live documents of
``spikecert simulate NETWORK.toml --json`` (spikecert.simulate.network): sound, unsound
(a bound made too tight) and without bounds."""

from __future__ import annotations

import dataclasses

import pytest
from schema_support import ROOT, errors, load_schema, mutants, optional_deletion, strict_json, validator_for

from spikecert.certify.network import certify_network
from spikecert.simulate.network import NETWORK_SIMULATION_FORMAT, NETWORK_SIMULATION_VERSION, simulate_network
from spikecert.spec.network import load_network_spec

RING = ROOT / "examples" / "ring_6.toml"
FAILING = ROOT / "examples" / "failing" / "ring_6_rho_ge_1.toml"


def _run(kind: str) -> dict:
    net = load_network_spec(FAILING if kind == "no_bounds" else RING)
    cert = certify_network(net)
    if kind == "unsound":
        cert = dataclasses.replace(cert, state_bound=tuple(0.0 * b for b in cert.state_bound))
    return strict_json(simulate_network(net, cert, horizon=2.0).to_dict())


@pytest.fixture(scope="module")
def validator():
    return validator_for("network-simulation")


@pytest.fixture(scope="module", params=["sound", "unsound", "no_bounds"])
def document(request):
    doc = _run(request.param)
    assert doc["verdict"] == request.param
    return doc


def test_the_schema_pins_the_producers_format_and_version():
    schema = load_schema("network-simulation")
    assert schema["properties"]["format"] == {"const": NETWORK_SIMULATION_FORMAT}
    assert schema["properties"]["version"]["const"] == NETWORK_SIMULATION_VERSION


def test_live_documents_validate(validator, document):
    assert errors(validator, document) == []


def test_every_missing_renamed_or_unknown_field_is_refused(validator, document):
    for what, mutant in mutants(document, frozenset(), hows=("delete", "rename", "add")):
        if optional_deletion(what):
            continue
        assert errors(validator, mutant), f"{what} validates"
