"""docs/schema/falsification.schema.json, replay.schema.json and the certificate's
``attained`` against live output.

Every document is made by today's producers on short runs: ``falsify`` by the library
(the cart-pendulum, and a loop with bounded noise and disturbance at a per-neuron
threshold, whose witnesses carry signals) and through the CLI, ``simulate --replay`` on the
CLI's document, and certificates with ``attained`` from ``attach`` and ``certify
--attained``. A field deleted, renamed or added anywhere outside the free-form dicts makes
validation fail.
"""

from __future__ import annotations

import copy

import pytest
from schema_support import errors, fields, load_schema, mutants, optional_deletion, shrunk

from spikecert import __version__

# Dicts whose keys are free-form (the schema checks their type only).
FREE_FORM = frozenset({"details", "search_space"})


def _claims(doc):
    return [(case, claim) for case in doc["cases"] for claim in case["claims"]]


def test_live_falsifications_validate(falsified, falsified_bounded, falsified_cli, validators):
    for doc in (falsified[0], falsified_bounded, falsified_cli[0]):
        assert doc["format"] == "spikecert.falsification" and doc["spikecert"] == __version__
        assert errors(validators["falsification"], doc) == []


def test_the_falsifications_cover_the_schemas_branches(falsified, falsified_bounded):
    """Measured and unmeasured claims, witnesses at a time, at a neuron and with signals, a
    uniform and a per-neuron delta: the validation above saw each."""
    claims = _claims(falsified[0]) + _claims(falsified_bounded)
    assert {doc["status"] for doc in (falsified[0], falsified_bounded)} == {"no_counterexample"}
    assert [c["delta"] for c in falsified[0]["cases"]] == [None, 0.01]
    assert [c["delta"] for c in falsified_bounded["cases"]] == [None, [[0.01, 0.02]]]
    measured = [cl for _, cl in claims if cl["attained"] is not None]
    assert {cl["claim"] for cl in measured} == {"ultimate_bound", "envelope", "dwell_time"}
    assert all(isinstance(cl["gap"], float) and cl["witness"] is not None for cl in measured)
    skipped = [cl for case, cl in claims if case["delta"] is None and cl["claim"] == "dwell_time"]
    assert skipped and all(cl["witness"] is None and cl["gap"] is None and cl["details"]["reason"] for cl in skipped)
    witnesses = [cl["witness"] for cl in measured]
    assert any(w["t"] is not None for w in witnesses) and any(w["neuron"] is not None for w in witnesses)
    assert any(w["signals"] for w in witnesses) and any(not w["signals"] for w in witnesses)
    assert [ch["channel"] for ch in falsified_bounded["search_space"]["bounded_channels"]] == \
        ["noise[0]", "disturbance[0]"]


def test_certificates_with_attained_validate(falsified, falsified_cli, validators):
    for cert in (falsified[1], falsified_cli[2]):
        assert cert["format"] == "spikecert.certificate"
        assert [b["case"] for b in cert["bounds"]] == ["continuous", "Delta = 0.01"]
        assert all("attained" in b for b in cert["bounds"])
        assert cert["bounds"][1]["attained"]["dwell_time"] > 0  # a measured value, not only nulls
        assert errors(validators["certificate"], cert) == []
    assert falsified_cli[2]["bounds"][1]["attained"]["source"].endswith("falsify.json")


def test_live_replay_validates(falsified_cli, validators):
    doc, replay, _cert = falsified_cli
    assert errors(validators["replay"], replay) == []
    assert replay["spikecert"] == __version__
    with_witness = [(case["case"], cl["claim"]) for case, cl in _claims(doc) if cl["witness"] is not None]
    assert [(r["case"], r["claim"]) for r in replay["claims"]] == with_witness
    assert all(r["reproduced"] and not r["beaten"] for r in replay["claims"])


def test_replay_schema_pins_the_live_format_and_version(falsified_cli):
    """The replay document's format and version are its producer's constants
    (spikecert.falsify.document), and the live document carries them."""
    from spikecert.falsify.document import REPLAY_FORMAT, REPLAY_VERSION

    replay = falsified_cli[1]
    schema = load_schema("replay")
    assert schema["properties"]["format"] == {"const": replay["format"]} == {"const": REPLAY_FORMAT}
    assert schema["properties"]["version"]["const"] == replay["version"] == REPLAY_VERSION


# --------------------------------------------------------------------------- mutations


def _missed(validator, doc, free_form=FREE_FORM, minimum=0):
    assert errors(validator, doc) == []
    assert len(list(fields(doc, free_form))) >= minimum
    return [what for what, mutant in mutants(doc, free_form, ("delete", "rename", "add"))
            if validator.is_valid(mutant) != optional_deletion(what)]


def test_deleting_renaming_or_adding_any_falsification_field_fails_validation(falsified_bounded, validators):
    """The bounded-noise document has every field (signals, t, neuron) in its first
    claims; the cart-pendulum's differ from it in values only."""
    assert _missed(validators["falsification"], shrunk(falsified_bounded), minimum=45) == []


def test_deleting_renaming_or_adding_any_replay_field_fails_validation(falsified_cli, validators):
    assert _missed(validators["replay"], falsified_cli[1], minimum=10) == []


def test_deleting_renaming_or_adding_an_attained_field_fails_validation(falsified, validators):
    validator = validators["certificate"]
    cert = shrunk(falsified[1])
    attained = cert["bounds"][1]["attained"]
    missed = []
    for what, mutant in mutants(attained, frozenset(), ("delete", "rename", "add")):
        if validator.is_valid(dict(cert, bounds=[cert["bounds"][0], dict(cert["bounds"][1], attained=mutant)])):
            missed.append(what)
    assert len(list(fields(attained, frozenset()))) == 8 and missed == []
    # ``attained`` itself is optional: a certificate without a falsification has none
    del cert["bounds"][1]["attained"]
    assert errors(validator, cert) == []


def test_free_form_dicts_take_any_keys(falsified_bounded, validators):
    doc = copy.deepcopy(falsified_bounded)
    doc["search_space"]["new_channel_family"] = {"nested": [1, "two"]}
    doc["cases"][1]["claims"][0]["details"]["note"] = None
    assert errors(validators["falsification"], doc) == []


@pytest.mark.parametrize("edit, where", [
    (lambda d: d.update(format="spikecert.certificate"), "format"),
    (lambda d: d.update(version=1), "version"),
    (lambda d: d.update(status="counterexample"), "status: counterexample without a beaten claim"),
    (lambda d: d["cases"][1]["claims"][1].update(beaten=True), "beaten with status no_counterexample"),
    (lambda d: d["cases"][0]["claims"][2].update(beaten=True), "beaten without a gap"),
    (lambda d: d["cases"][1]["claims"][0].update(gap=None), "a measured claim without its gap"),
    (lambda d: d["cases"][1]["claims"].reverse(), "claims out of order"),
    (lambda d: d["cases"][1]["claims"].pop(), "a claim missing"),
    (lambda d: d["cases"][1]["claims"].append(d["cases"][1]["claims"][0]), "a claim twice"),
    (lambda d: d["cases"][1]["claims"][2].update(claim="dwell"), "an unknown claim"),
    (lambda d: d["cases"][1]["claims"][2]["witness"].update(neuron=[1, 3]), "neuron (1, 3)"),
    (lambda d: d["cases"][1]["claims"][0]["witness"]["signals"][0].update(channel="noise"), "a channel"),
    (lambda d: d["cases"][1]["claims"][0]["witness"].update(window=[0.0]), "a window of one number"),
    (lambda d: d["cases"][1]["claims"][0].update(attained="Infinity"), "a non-finite float spelled otherwise"),
    (lambda d: d.update(cases=[]), "no case"),
    (lambda d: d.update(budget=0), "budget 0"),
])
def test_invalid_values_fail_validation(falsified_bounded, validators, edit, where):
    doc = copy.deepcopy(falsified_bounded)
    edit(doc)
    assert not validators["falsification"].is_valid(doc), where


def test_a_counterexample_validates(falsified_bounded, validators):
    """A beaten claim with status counterexample (what falsify writes for a wrong
    certificate: tests/cli/test_falsify_cli.py makes one) is valid."""
    doc = copy.deepcopy(falsified_bounded)
    doc["cases"][1]["claims"][1].update(beaten=True)
    doc["status"] = "counterexample"
    assert errors(validators["falsification"], doc) == []
