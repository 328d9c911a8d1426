"""The [design] table: every mistake is refused with its place and what was expected."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from spikecert.errors import SpecError
from spikecert.spec import load_spec, load_spec_data
from spikecert.spec.loader import read_spec_data
from spikecert.synthesis.problem import DEFAULT_BUDGET, read_problem

ROOT = Path(__file__).resolve().parents[2]
SMALL = Path(__file__).parent / "specs" / "first_order_design.toml"
EXAMPLES = [ROOT / "examples" / "cart_pendulum_design.toml", ROOT / "examples" / "single_link_manipulator_design.toml"]


def _with(design: dict | None, base: Path = SMALL, **top) -> tuple[dict, object]:
    data, _ = read_spec_data(base)
    data = copy.deepcopy(dict(data))
    if design is None:
        data.pop("design", None)
    else:
        data["design"] = design
    data.update(top)
    return data, load_spec_data({k: v for k, v in data.items() if k != "design"})


def test_the_small_spec_reads():
    data, _ = read_spec_data(SMALL)
    p = read_problem(data, load_spec(SMALL))
    assert p.target.ultimate_bound == 0.05
    assert p.objective == "certified_rate" and p.budget == 6 and p.front == 3
    assert p.thresholds.share == "neuron" and p.thresholds.lo == 1e-5 and p.thresholds.hi == 1
    assert p.structure.decoder_poles.tolist() == [[2, 50]]
    assert p.structure.state_scale == (0.5, 2) and p.structure.observer_scale == (0.5, 2)
    assert p.structure.bounds().shape == (3, 2)


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_the_bundled_design_examples_read_and_their_loop_is_the_bundled_one(path):
    """A design example is its bundled spec plus a [design] table: the loop is identical."""
    data, _ = read_spec_data(path)
    study = load_spec(path)
    read_problem(data, study)
    plain, _ = read_spec_data(path.with_name(path.name.replace("_design", "")))
    assert {k: v for k, v in data.items() if k != "design"} == dict(plain)


def test_a_free_component_is_inf_in_toml_and_the_string_inf_in_json():
    for free in (float("inf"), "inf"):
        data, study = _with({"target": {"components": [0.1, free, free, free]}},
                            base=ROOT / "examples" / "cart_pendulum.toml")
        assert read_problem(data, study).target.components.tolist() == [0.1] + [float("inf")] * 3


def test_defaults():
    data, study = _with({"target": {"ultimate_bound": 1}})
    p = read_problem(data, study)
    assert p.objective == "certified_rate" and p.budget == DEFAULT_BUDGET
    assert not p.structure.free
    assert np.all(p.weights == 1)


def test_expressions_of_the_parameters_are_read_never_evaluated_as_python():
    data, study = _with({"target": {"ultimate_bound": "2*k"}}, parameters={"k": 0.25})
    assert read_problem(data, study).target.ultimate_bound == 0.5
    data, study = _with({"target": {"ultimate_bound": "__import__('os')"}})
    with pytest.raises(SpecError, match=r"design.target.ultimate_bound"):
        read_problem(data, study)


@pytest.mark.parametrize("design, path, words", [
    (None, "design", "is missing"),
    ({}, "design.target", "missing or empty"),
    ({"target": {"transient": {"time": 1, "bound": 1}}}, "design.target", "no ultimate-bound target"),
    ({"target": {"ultimate_bound": -1}}, "design.target.ultimate_bound", "must be positive"),
    ({"target": {"ultimate_bound": 0}}, "design.target.ultimate_bound", "must be positive"),
    ({"target": {"components": [1, 2]}}, "design.target.components", "list of 1 bounds"),
    ({"target": {"components": [float("inf")]}}, "design.target.components", "every entry is inf"),
    ({"target": {"outputs": "x"}}, "design.target.outputs", "list of 1 bounds"),
    ({"target": {"ultimate_bound": 1, "transient": {"time": 1}}}, "design.target.transient", "{time, bound}"),
    ({"target": {"ultimate_bound": 1}, "objective": "fast"}, "design.objective", "not a known objective"),
    ({"target": {"ultimate_bound": 1}, "weights": [-1]}, "design.weights", ">= 0"),
    ({"target": {"ultimate_bound": 1}, "weights": [1, 2]}, "design.weights", "length 1"),
    ({"target": {"ultimate_bound": 1}, "budget": 0}, "design.budget", "integer >= 1"),
    ({"target": {"ultimate_bound": 1}, "budget": 2.5}, "design.budget", "integer >= 1"),
    ({"target": {"ultimate_bound": 1}, "front": 1}, "design.front", "integer >= 2"),
    ({"target": {"ultimate_bound": 1}, "front": 100000}, "design.front", "<= 50"),
    ({"target": {"ultimate_bound": 1}, "thresholds": {"share": "all"}}, "design.thresholds.share", "sharing"),
    ({"target": {"ultimate_bound": 1}, "thresholds": {"min": 1, "max": 0.5}}, "design.thresholds.max", "not above"),
    ({"target": {"ultimate_bound": 1}, "thresholds": 3}, "design.thresholds", "not a table"),
    ({"target": {"ultimate_bound": 1}, "decoder": {"poles": [[1, 2], [1, 2]]}}, "design.decoder.poles", "1 ranges"),
    ({"target": {"ultimate_bound": 1}, "decoder": {"poles": [[3, 2]]}}, "design.decoder.poles[0]", "min > max"),
    ({"target": {"ultimate_bound": 1}, "decoder": {"poles": [[0, 2]]}}, "design.decoder.poles[0][0]", "positive"),
    ({"target": {"ultimate_bound": 1}, "controller": {"state_pole_scale": [1]}},
     "design.controller.state_pole_scale", "[min, max]"),
])
def test_a_bad_design_table_names_its_place(design, path, words):
    data, study = _with(design)
    with pytest.raises(SpecError) as info:
        read_problem(data, study)
    assert info.value.path == path, str(info.value)
    assert words in str(info.value)


def test_an_unknown_key_is_refused_by_the_loader_with_a_hint():
    data, _ = _with({"target": {"ultimate": 1}})
    with pytest.raises(SpecError, match=r"design.target.ultimate: is not a known key \(did you mean 'ultimate_bound'"):
        load_spec_data(data)


def test_structure_freedom_needs_a_structure_it_applies_to():
    lti = {"type": "lti", "D": [[-1]]}
    data, study = _with({"target": {"ultimate_bound": 1}, "controller": {"observer_pole_scale": [1, 2]}},
                        controller=lti)
    with pytest.raises(SpecError, match="observer controller only") as info:
        read_problem(data, study)
    assert info.value.path == "design.controller.observer_pole_scale"
    full = {"A": [[-10]], "B": [[5]], "C": [[1]]}  # B_f != -A_f: not the diagonal family
    data, study = _with({"target": {"ultimate_bound": 1}, "decoder": {"poles": [[1, 2]]}}, decoder=full)
    with pytest.raises(SpecError, match="diagonal decoder only"):
        read_problem(data, study)


def test_what_needs_initial_conditions_says_so():
    for design, path in (({"target": {"ultimate_bound": 1}, "objective": "measured_rate"}, "design.objective"),
                         ({"target": {"ultimate_bound": 1, "transient": {"time": 1, "bound": 2}}},
                          "design.target.transient")):
        data, _ = _with(design)
        data.pop("simulation")
        with pytest.raises(SpecError, match=r"\[simulation\]") as info:
            read_problem(data, load_spec_data({k: v for k, v in data.items() if k != "design"}))
        assert info.value.path == path


def test_a_design_spec_is_a_spec_whose_design_table_the_loader_checks_too():
    """certify reads a design spec's loop; a bad [design] value is refused on loading, as
    any other value of a spec."""
    assert load_spec(SMALL).name == "first-order loop, design problem"
    data, _ = _with({"target": {"ultimate_bound": -1}})
    with pytest.raises(SpecError, match="design.target.ultimate_bound"):
        load_spec_data(data)
