"""spikecert.sweep.grid: VALUES parsed safely, axes checked against the spec, the points."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spikecert.errors import SpecError
from spikecert.sweep.grid import axes_from_grid, check_axes, parse_axis, parse_values, points
from spikecert.sweep.run import point_data


def test_a_list_is_read_by_the_expression_parser():
    assert parse_values("0.1,0.2, 0.5") == (0.1, 0.2, 0.5)
    assert parse_values("1e-3, pi/4, 2**3") == (1e-3, math.pi / 4, 8.0)


def test_linspace_and_logspace_are_numpys():
    assert parse_values("linspace(5, 20, 4)") == tuple(np.linspace(5, 20, 4))
    assert parse_values("logspace(-4, -2, 3)") == tuple(np.logspace(-4, -2, 3))
    assert parse_values(" linspace( 0 , 1 , 1 ) ") == (0.0,)


@pytest.mark.parametrize(("text", "match"), [
    ("linspace(0, 1, 2.5)", r"--grid: linspace: n = 2.5 is not a positive integer"),
    ("linspace(0, 1, 0)", r"n = 0 is not a positive integer"),
    ("logspace(0, 1)", r"logspace takes 3 arguments \(a, b, n\), got 2"),
    ("1,,2", r"--grid: has an empty value.*'1,,2'"),
    ("", r"has an empty value"),
    ("__import__('os').getcwd()", r"not a number"),
    ("1, x", r"not a number.*'1, x'"),
    ("1e999", r"not a number \(number is too large"),
    ("1/0", r"not a number|non-finite"),
])
def test_bad_values_name_grid_and_the_text(text, match):
    with pytest.raises(SpecError, match=match):
        parse_values(text)


@pytest.mark.parametrize(("text", "match"), [
    ("wf", r"--grid: is not NAME=VALUES"),
    ("=1,2", r"is not NAME=VALUES"),
    ("delta=-1,0.1", r"has a threshold <= 0"),
    ("delta.motor=0.1", r"names the link 'motor'"),
    ("ics=1.5", r"ics: a count of initial conditions is not a positive integer"),
    ("2x=1", r"names '2x'"),
    ("error=1", r"axis 'error' is a column of the sweep table"),
])
def test_bad_axes_are_refused(text, match):
    with pytest.raises(SpecError, match=match):
        parse_axis(text)


def test_axes_from_a_mapping_or_texts_and_their_points():
    axes = axes_from_grid({"wf": [5, 10], "delta": "logspace(-3, -2, 2)"})
    assert [(a.name, a.kind, a.values) for a in axes] == [("wf", "parameter", (5.0, 10.0)),
                                                           ("delta", "delta", (1e-3, 1e-2))]
    assert axes == axes_from_grid(["wf=5,10", "delta=logspace(-3, -2, 2)"])
    assert points(axes) == [dict(wf=5.0, delta=1e-3), dict(wf=5.0, delta=1e-2), dict(wf=10.0, delta=1e-3),
                            dict(wf=10.0, delta=1e-2)]
    assert points([]) == [{}]
    with pytest.raises(SpecError, match="names the axis 'wf' twice"):
        axes_from_grid(["wf=1", "wf=2"])
    with pytest.raises(SpecError, match="both delta and a per-link delta axis"):
        axes_from_grid(["delta=0.1", "delta.sensor=0.2"])
    with pytest.raises(SpecError, match="not numbers"):
        axes_from_grid({"wf": ["a"]})


def test_an_unknown_parameter_lists_the_specs():
    data = {"parameters": {"M": 1, "wf": 10}}
    with pytest.raises(SpecError, match=r"names 'bandwidth', not a parameter of the spec.*one of the spec's "
                                        r"\[parameters\]: M, wf"):
        check_axes(axes_from_grid(["bandwidth=1"]), data, ["sensor"])
    with pytest.raises(SpecError, match="the actuator link, which does not spike"):
        check_axes(axes_from_grid(["delta.actuator=1"]), data, ["sensor"])
    with pytest.raises(SpecError, match="a loop built in Python has no"):
        check_axes(axes_from_grid(["wf=1"]), None, ["sensor"])
    check_axes(axes_from_grid(["wf=1", "delta.sensor=0.1", "ics=2"]), data, ["sensor"])


def test_a_point_replaces_parameters_and_thresholds_in_the_parsed_spec():
    data = {"parameters": {"wf": 10, "g": 9.81}, "analysis": {"thresholds": [1e-4, 1e-3]},
            "links": {"actuator": {"encoder": {"threshold": 0.5}}}}
    axes = axes_from_grid(["wf=20", "delta=0.01"])
    out = point_data(data, axes, {"wf": 20.0, "delta": 0.01}, ["sensor"])
    assert out["parameters"] == {"wf": 20.0, "g": 9.81} and out["analysis"] == {"thresholds": [0.01]}
    assert data["parameters"]["wf"] == 10  # the spec's mapping is left alone
    both = ["sensor", "actuator"]
    sensor = axes_from_grid(["delta.sensor=0.02"])
    # the other link's threshold: from each of the spec's entries (a number: every neuron) ...
    assert point_data(data, sensor, {"delta.sensor": 0.02}, both)["analysis"]["thresholds"] == \
        [{"sensor": 0.02, "actuator": 1e-4}, {"sensor": 0.02, "actuator": 1e-3}]
    tables = dict(data, analysis={"thresholds": [{"sensor": 1e-4, "actuator": 0.1},
                                                 {"sensor": 1e-3, "actuator": 0.1}]})
    assert point_data(tables, sensor, {"delta.sensor": 0.02}, both)["analysis"]["thresholds"] == \
        [{"sensor": 0.02, "actuator": 0.1}]  # one case per distinct entry
    # ... else from its encoder.threshold
    bare = {k: v for k, v in data.items() if k != "analysis"}
    assert point_data(bare, sensor, {"delta.sensor": 0.02}, both)["analysis"]["thresholds"] == \
        [{"sensor": 0.02, "actuator": 0.5}]
    actuator = axes_from_grid(["delta.actuator=0.3"])
    with pytest.raises(SpecError, match="the spec gives the sensor link no threshold"):
        point_data(bare, actuator, {"delta.actuator": 0.3}, both)
    two = axes_from_grid(["delta.sensor=0.02", "delta.actuator=0.3"])
    assert point_data(data, two, {"delta.sensor": 0.02, "delta.actuator": 0.3}, both)["analysis"] == \
        {"thresholds": [{"sensor": 0.02, "actuator": 0.3}]}


def test_a_point_keeps_no_encoder_threshold_beside_its_analysis_thresholds(examples_dir):
    """The loader refuses a threshold in two places (issue 24, defect 6): a point of a spec
    that gives encoder.threshold has its thresholds in analysis.thresholds only, and loads."""
    import tomllib

    from spikecert.spec import load_spec_data

    data = tomllib.loads((examples_dir / "failing" / "small_gain.toml").read_text(encoding="utf-8"))
    assert data["encoder"]["threshold"] == 0.01 and "analysis" not in data
    out = point_data(data, axes_from_grid(["delta=0.02"]), {"delta": 0.02}, ["sensor"])
    assert "threshold" not in out["encoder"] and data["encoder"]["threshold"] == 0.01  # the spec's is left alone
    assert load_spec_data(out).deltas == (0.02,)
    links = {"analysis": {"thresholds": [1e-4]}, "links": {"sensor": {"encoder": {"threshold": 1e-3}},
                                                         "actuator": {"encoder": {"threshold": 0.5}}}}
    out = point_data(links, axes_from_grid(["delta.sensor=0.02"]), {"delta.sensor": 0.02}, ["sensor", "actuator"])
    assert all("threshold" not in lk["encoder"] for lk in out["links"].values())


def test_per_link_axes_of_a_two_link_spec_are_its_cases(examples_dir):
    from spikecert.sweep.run import _load, plan

    spec = examples_dir / "cart_pendulum_both.toml"
    p = plan(spec, ["delta.actuator=0.05"])
    assert [c.label for c in _load(p.tasks[0]).cases] == [
        "continuous", "Delta = sensor 0.0001, actuator 0.05", "Delta = sensor 0.001, actuator 0.05",
        "Delta = sensor 0.01, actuator 0.05"]
    with pytest.raises(SpecError, match=r"names the sensor link, which does not spike.*spiking link: actuator"):
        plan(examples_dir / "cart_pendulum_actuator.toml", ["delta.sensor=0.1"])
