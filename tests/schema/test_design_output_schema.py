"""docs/schema/design.schema.json against live output.

Every document is made by today's producer (``spikecert design`` through the CLI, which
writes ``Design.to_dict`` as strict JSON) on the small first-order design problem of
tests/synthesis: without simulation (every ``measured`` null), with ``--simulate`` (every
``measured`` filled), and with the thresholds' lower limit raised and the structure fixed,
so that the front's smallest target is out of reach. A field deleted, renamed or added
anywhere outside the free-form dicts makes validation fail.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import tomllib

import pytest
from schema_support import ROOT, errors, fields, load_schema, mutants, optional_deletion, shrunk

from spikecert import __version__

DESIGN_SPEC = ROOT / "tests" / "synthesis" / "specs" / "first_order_design.toml"
# Dicts whose keys are free-form (the schema checks their type only).
FREE_FORM = frozenset({"timings"})


@pytest.fixture(scope="module")
def designs(tmp_path_factory):
    """``spikecert design --budget 2`` on the small spec, plain and with ``--simulate``, and
    on a JSON copy whose thresholds must be >= 0.015 and whose decoder and controller are
    fixed (the front's target / 10 is then out of reach): {"plain", "simulated",
    "unreachable"} -> document. Each exits 0."""
    from spikecert.cli import main

    out = tmp_path_factory.mktemp("design")
    data = tomllib.loads(DESIGN_SPEC.read_text(encoding="utf-8"))
    data["design"]["thresholds"]["min"] = 0.015
    del data["design"]["decoder"], data["design"]["controller"]
    fixed = out / "fixed_structure.json"
    fixed.write_text(json.dumps(data), encoding="utf-8")
    runs = {"plain": (DESIGN_SPEC, []), "simulated": (DESIGN_SPEC, ["--simulate"]), "unreachable": (fixed, [])}
    docs = {}
    for name, (spec, extra) in runs.items():
        doc = out / f"{name}.json"
        assert main(["design", str(spec), "--out", str(out / f"{name}.toml"), "--json", str(doc),
                     "--budget", "2", "--quiet", *extra]) == 0, name
        docs[name] = json.loads(doc.read_text(encoding="utf-8"))
    return docs


def _measured(doc) -> list:
    points = [*doc["spec_points"], doc["reference"], doc["start_allocated"], doc["chosen"], *doc["front"]]
    return [p["measured"] for p in points if p is not None]


def test_live_designs_validate(designs, validators):
    for name, doc in designs.items():
        assert doc["format"] == "spikecert.design" and doc["spikecert"] == __version__, name
        assert errors(validators["design"], doc) == [], name


def test_the_designs_cover_the_schemas_branches(designs):
    """Measured and unmeasured points, fronts in and out of reach, structure freedom given
    and not, saving measured and not: the validation above saw each."""
    plain, simulated, unreachable = designs["plain"], designs["simulated"], designs["unreachable"]
    assert all(m is None for m in _measured(plain)) and plain["saving"]["measured"] is None
    assert all(m is not None for m in _measured(simulated)) and simulated["saving"]["measured"] is not None
    assert "simulation" in simulated["timings"] and "simulation" not in plain["timings"]
    assert all(doc["ok"] and doc["reference"] and doc["start_allocated"] for doc in designs.values())
    assert plain["search"]["structure_free"] and not unreachable["search"]["structure_free"]
    assert plain["freedom"]["decoder_poles"] == [[2.0, 50.0]] and unreachable["freedom"]["decoder_poles"] is None
    reach = [p["reachable"] for p in unreachable["front"]]
    assert reach == [False, True, True]
    out = unreachable["front"][0]
    assert out["reason"] and out["measured"] is None and "thresholds" not in out
    assert all(p["reason"] is None and "thresholds" in p for p in plain["front"])


# --------------------------------------------------------------------------- mutations


def _missed(validator, doc, minimum):
    assert errors(validator, doc) == []
    assert len(list(fields(doc, FREE_FORM))) >= minimum
    return [what for what, mutant in mutants(doc, FREE_FORM, ("delete", "rename", "add"))
            if validator.is_valid(mutant) != optional_deletion(what)]


def test_deleting_renaming_or_adding_any_field_fails_validation(designs, validators):
    """The simulated document has every measured field, the unreachable one a front with
    both kinds of point (its first point out of reach, the others in it)."""
    validator = validators["design"]
    assert _missed(validator, shrunk(designs["simulated"]), minimum=120) == []
    assert _missed(validator, shrunk(designs["unreachable"]), minimum=90) == []


def test_free_form_timings_take_any_keys(designs, validators):
    doc = copy.deepcopy(designs["plain"])
    doc["timings"]["a new stage"] = 0.5
    del doc["timings"]["Pareto front"]
    assert errors(validators["design"], doc) == []
    doc["timings"]["a new stage"] = "half a second"
    assert not validators["design"].is_valid(doc)


def test_complex_poles_and_a_designed_structure_validate(designs, validators):
    """What the small runs do not write: complex observer poles ({re, im}), front points of
    the designed structure, a controller without poles, a target by components only."""
    doc = copy.deepcopy(designs["plain"])
    doc["chosen"]["structure"]["observer_poles"] = [{"re": -3.0, "im": 1.0}, {"re": -3.0, "im": -1.0}]
    doc["front"] += [dict(p, structure="designed") for p in doc["front"]]
    assert errors(validators["design"], doc) == []
    doc["chosen"]["structure"].update(state_poles=None, observer_poles=None)
    doc["target"].update(ultimate_bound=None, components=[0.05, "inf"])
    assert errors(validators["design"], doc) == []
    doc["tradeoff"] = None  # the spec's own loop has no design meeting the target
    doc["chosen"]["structure"]["decoder_poles"] = [{"re": -3.0, "im": 1.0}, {"re": -3.0, "im": -1.0}]
    assert errors(validators["design"], doc) == []


def _front(index, **edit):
    return lambda d: d["front"][index].update(edit)


@pytest.mark.parametrize("edit, where", [
    (lambda d: d.update(format="spikecert.certificate"), "format"),
    (lambda d: d.update(version=2), "version"),
    (lambda d: d.update(objective="fewest_spikes"), "an unknown objective"),
    (lambda d: d["freedom"]["thresholds"].update(share="all"), "an unknown sharing"),
    (lambda d: d.update(budget=0), "budget 0"),
    (lambda d: d.update(seed=-1), "a negative seed"),
    (lambda d: d["target"].update(ultimate_bound=None), "a target bounding nothing"),
    (lambda d: d["target"].update(transient={"time": 1.0}), "a transient without its bound"),
    (lambda d: d["freedom"].update(state_pole_scale=[0.5]), "a range of one number"),
    (lambda d: d["chosen"].update(thresholds=[[0.02, -0.02]]), "a negative threshold"),
    (lambda d: d["chosen"].update(thresholds=[[0.02]]), "a neuron row of one threshold"),
    (lambda d: d["chosen"].update(ultimate_bound="Infinity"), "a non-finite float spelled otherwise"),
    (lambda d: d["chosen"]["structure"].update(observer_poles=[{"re": -3.0}]), "a complex pole without im"),
    (lambda d: d["certificate"]["failed"].append("iss_lmi_v2"), "an unknown check id"),
    (lambda d: d["certificate"].update(certified=False), "ok with an uncertified design"),
    (lambda d: d["chosen"].update(meets_target=False), "ok with the target missed"),
    (lambda d: d.update(start_reason="out of reach"), "a start_reason beside start_allocated"),
    (lambda d: d.update(start_allocated=None), "no start_allocated and no start_reason"),
    (_front(0, structure="other"), "an unknown front structure"),
    (_front(0, reachable=False, reason="why"), "an unreachable point with an optimum"),
    (_front(0, reason="why"), "a reason for a reachable point"),
    (lambda d: d.update(front=d["front"][:1]), "a front of one point"),
    (lambda d: d["tradeoff"]["rows"][0].update(better="spec's design"), "an unknown better"),
    (lambda d: d["tradeoff"].update(rows=d["tradeoff"]["rows"][:2]), "a trade-off missing quantities"),
    (lambda d: d["tradeoff"].update(against="the spec"), "an unknown design compared"),
])
def test_invalid_values_fail_validation(designs, validators, edit, where):
    doc = copy.deepcopy(designs["plain"])
    edit(doc)
    assert not validators["design"].is_valid(doc), where


@pytest.mark.parametrize("edit, where", [
    (lambda d: d["chosen"]["measured"].update(envelope_violations=1), "ok with an envelope violated"),
    (lambda d: d["chosen"]["measured"].update(initial_conditions=0), "no initial condition"),
    (lambda d: d["front"][0].update(reachable=True), "a reachable point without an optimum"),
    (lambda d: d["front"][0].update(reason=None), "an unreachable point without its reason"),
])
def test_invalid_measured_and_unreachable_values_fail_validation(designs, validators, edit, where):
    doc = copy.deepcopy(designs["simulated"])
    doc["front"][0] = copy.deepcopy(designs["unreachable"]["front"][0])
    assert errors(validators["design"], doc) == []
    edit(doc)
    assert not validators["design"].is_valid(doc), where


def test_an_uncertified_design_validates(designs, validators):
    """ok false with a failed certificate (what design writes, exiting 1, when certify
    refuses the written spec)."""
    doc = copy.deepcopy(designs["plain"])
    doc["certificate"].update(certified=False, bounds_certified=False, ultimate_bound=None, failed=["small_gain"])
    doc["ok"] = False
    assert errors(validators["design"], doc) == []


# --------------------------------------------------------------------------- one declaration each


def _declaring(node, path=()):
    """(path, property, schema) of every property of every object the schema declares (the
    branches that only constrain a declared property's value are not declarations)."""
    if isinstance(node, dict):
        if node.get("type") == "object" and isinstance(node.get("properties"), dict):
            for key, sub in node["properties"].items():
                yield path, key, sub
        for key, sub in node.items():
            yield from _declaring(sub, path + (key,))
    elif isinstance(node, list):
        for i, sub in enumerate(node):
            yield from _declaring(sub, path + (i,))


def test_every_field_is_described():
    schema = load_schema("design")
    declared = list(_declaring(schema))
    top = [(p, k) for p, k, s in declared if p == () and k != "format"]  # format: pinned to {"const": ...}
    assert len(declared) > 80 and len(top) == len(schema["properties"]) - 1
    assert [f"{'/'.join(map(str, p))}/{k}" for p, k, s in declared if k != "format" and "description" not in s] == []


def test_the_enums_are_those_of_the_producer():
    from spikecert.certify.registry import ALL_CHECK_IDS
    from spikecert.synthesis.problem import OBJECTIVES, SHARES

    schema = load_schema("design")
    top = schema["properties"]
    assert top["objective"]["enum"] == list(OBJECTIVES)
    assert top["freedom"]["properties"]["thresholds"]["properties"]["share"]["enum"] == list(SHARES)
    assert top["certificate"]["properties"]["failed"]["items"]["enum"] == list(ALL_CHECK_IDS)


def test_the_written_fields_are_those_of_the_producer(designs):
    """The point's and the measurement's fields are exactly what Point.to_dict and
    Measured.to_dict write, and the search summary's what design writes today."""
    from spikecert.synthesis.measure import Measured

    defs = load_schema("design")["$defs"]
    doc = designs["simulated"]
    assert defs["measured"]["required"] == list(defs["measured"]["properties"]) == \
        [f.name for f in dataclasses.fields(Measured)] == list(doc["chosen"]["measured"])
    point = [k for k in doc["start_allocated"] if k != "measured"]
    assert defs["point"]["required"] == list(defs["point"]["properties"]) == point
    search = load_schema("design")["properties"]["search"]
    assert search["required"] == list(search["properties"]) == list(doc["search"])
    row = defs["tradeoffRow"]
    assert row["required"] == list(row["properties"]) == list(doc["tradeoff"]["rows"][0])
    from spikecert.synthesis.core import TRADEOFF_QUANTITIES

    assert row["properties"]["quantity"]["enum"] == [q for q, _name, _higher in TRADEOFF_QUANTITIES] == \
        [r["quantity"] for r in doc["tradeoff"]["rows"]]
    assert defs["structure"]["required"] == list(defs["structure"]["properties"]) == list(doc["chosen"]["structure"])
