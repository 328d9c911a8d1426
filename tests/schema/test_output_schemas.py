"""docs/schema/certificate.schema.json and simulation.schema.json against live output.

Every document is made by today's producers (``certify`` / ``run_study`` and the CLI) on
small runs: certified, stable without bounds (with "inf" in it) and not certified. A
field deleted or renamed anywhere outside the free-form dicts makes validation fail
(deleting one of the OPTIONAL fields must not; renaming it must).
"""

from __future__ import annotations

import copy
import dataclasses

import pytest
from schema_support import ROOT, errors, fields, load_schema, mutants, optional_deletion, shrunk, strict_json
from specfiles import single_loop

from spikecert import __version__
from spikecert.certify import CHECK_IDS, certify
from spikecert.certify.registry import ALL_CHECK_IDS
from spikecert.spec import load_spec

FAILING = single_loop((ROOT / "examples" / "failing").glob("*.toml"))

# Dicts whose keys are free-form (the schemas check their type only).
FREE_FORM = frozenset({"data", "details", "controller_design", "seed", "tight"})
# Fields a document may omit (by design: an optional addition to version 2 that a
# reader may ignore soundly): the further terms of an envelope family.
OPTIONAL = frozenset({"terms", "names"})  # names: only when the plant was given names


@pytest.mark.parametrize("fixture", ["cart_run", "no_bounds_run", "not_certified_run", "both_links_run"])
def test_live_outputs_validate(request, validators, fixture):
    cert, sim = request.getfixturevalue(fixture)
    assert cert["format"] == "spikecert.certificate" and sim["format"] == "spikecert.simulation"
    assert cert["versions"]["spikecert"] == sim["spikecert"] == __version__
    assert errors(validators["certificate"], cert) == []
    assert errors(validators["simulation"], sim) == []


def test_two_link_documents_name_their_links_and_read_back(both_links_run):
    from spikecert.certify import Certificate
    from spikecert.simulate.document import SimulationDocument

    cert, sim = both_links_run
    assert cert["bounds"][1]["links"] == [["sensor", 2], ["actuator", 1]]
    assert sim["runs"][1]["links"] == [["sensor", 2], ["actuator", 1]] and "links" not in sim["runs"][0]
    back = Certificate.from_dict(cert)
    assert back.bounds[1].label == cert["bounds"][1]["case"] == "Delta = sensor 0.0001, actuator 0.01"
    doc = SimulationDocument.from_dict(sim)
    assert [r.label for r in doc.runs] == [r["case"] for r in sim["runs"]]


def test_the_outputs_cover_every_verdict_and_validation_status(cart_run, no_bounds_run, not_certified_run):
    runs = (cart_run, no_bounds_run, not_certified_run)
    assert [c["verdict"] for c, _ in runs] == ["certified", "stable_no_bounds", "not_certified"]
    assert [s["validation"]["status"] for _, s in runs] == ["sound", "unvalidated", "unvalidated"]


def _strings(node):
    if isinstance(node, dict):
        for v in node.values():
            yield from _strings(v)
    elif isinstance(node, list):
        for v in node:
            yield from _strings(v)
    elif isinstance(node, str):
        yield node


def test_non_finite_numbers_and_per_neuron_thresholds_validate(no_bounds_run, validators):
    cert, sim = no_bounds_run
    assert "inf" in set(_strings(cert["bounds"])) and "inf" in set(_strings(sim["runs"]))
    per_neuron = [[1e-3, 1e-3], [2e-3, 2e-3]]
    assert [b["delta"] for b in cert["bounds"]] == [None, per_neuron, 1e308]
    assert [r["delta"] for r in sim["runs"]] == [None, per_neuron, 1e308]
    assert errors(validators["certificate"], cert) == [] and errors(validators["simulation"], sim) == []


@pytest.mark.parametrize("path", FAILING, ids=lambda p: p.stem)
def test_not_certified_certificates_validate(path, validators):
    cert = strict_json(certify(load_spec(path)).to_dict())
    assert cert["verdict"] == "not_certified"
    assert errors(validators["certificate"], cert) == []


@pytest.mark.slow
def test_reference_example_certificate_validates(reference_study, validators):
    """The nonlinear loop of THEORY section 6: the ISS LMI route, and "inf" among the
    certified inter-spike times (a neuron that never fires)."""
    cert = strict_json(certify(reference_study).to_dict())
    assert cert["verdict"] == "certified" and cert["info"]["route"] == "ISS LMI (S-procedure)"
    assert "inf" in set(_strings([b["min_interspike_time"] for b in cert["bounds"]]))
    assert errors(validators["certificate"], cert) == []


# --------------------------------------------------------------------------- mutations


@pytest.mark.parametrize("name, index", [("certificate", 0), ("simulation", 1)])
def test_deleting_or_renaming_any_field_fails_validation(cart_run, validators, name, index):
    """The other outputs have the same fields (their differences are values: null, "inf",
    a per-neuron delta), so the certified run stands for all."""
    validator = validators[name]
    doc = shrunk(cart_run[index])
    assert errors(validator, doc) == []
    assert len(list(fields(doc, FREE_FORM))) > 60
    exercised = OPTIONAL if name == "certificate" else OPTIONAL - {"names"}  # names: a certificate's only
    assert exercised <= {key for _, key in fields(doc, FREE_FORM)}  # the optional fields are exercised too
    missed = [what for what, mutant in mutants(doc, FREE_FORM)
              if validator.is_valid(mutant) != (what.startswith("delete ") and what.rsplit("/", 1)[-1] in OPTIONAL
                                                or optional_deletion(what))]
    assert missed == []


def test_inconsistent_verdicts_fail_validation(cart_run, validators):
    cert = cart_run[0]
    for edit in ({"verdict": "stable_no_bounds"}, {"certified": False}, {"bounds_certified": False},
                 {"verdict": "not_certified", "bounds_certified": False}):
        assert not validators["certificate"].is_valid(dict(cert, **edit)), edit


def test_unknown_check_ids_and_missing_checks_fail_validation(cart_run, validators):
    cert = cart_run[0]
    renamed = copy.deepcopy(cert)
    renamed["checks"][0]["id"] = "equilibrium_v2"
    assert not validators["certificate"].is_valid(renamed)
    assert not validators["certificate"].is_valid(dict(cert, checks=cert["checks"][1:]))
    assert not validators["certificate"].is_valid(dict(cert, checks=cert["checks"] + cert["checks"][:1]))


def test_free_form_dicts_take_any_keys(cart_run, validators):
    cert = copy.deepcopy(cart_run[0])
    cert["checks"][0]["data"]["anything"] = {"nested": [1, "two"]}
    cert["bounds"][0]["details"]["new_route_note"] = "text"
    cert["info"]["controller_design"]["note"] = None
    assert errors(validators["certificate"], cert) == []


# --------------------------------------------------------------------------- one declaration each


def test_check_ids_are_those_of_certify():
    schema = load_schema("certificate")
    assert schema["$defs"]["check"]["properties"]["id"]["enum"] == list(ALL_CHECK_IDS)
    required = [c["contains"]["properties"]["id"]["const"] for c in schema["properties"]["checks"]["allOf"]]
    assert required == list(CHECK_IDS)


def test_tolerances_and_options_are_those_of_the_dataclasses():
    from spikecert.simulate.simulator import SimulationOptions
    from spikecert.tolerances import Tolerances

    tolerances = load_schema("certificate")["properties"]["tolerances"]["required"]
    options = load_schema("simulation")["properties"]["options"]["required"]
    assert tolerances == [f.name for f in dataclasses.fields(Tolerances)]
    assert options == [f.name for f in dataclasses.fields(SimulationOptions)]

