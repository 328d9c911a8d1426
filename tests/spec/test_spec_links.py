"""Version-2 specs: the [links] table (THEORY section 7), and version-1 specs reading
exactly as before."""

from __future__ import annotations

import copy
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from spikecert.cases import Threshold
from spikecert.errors import SpecError
from spikecert.spec import load_spec

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
V1_EXAMPLES = sorted(p for p in list(EXAMPLES.glob("*.toml")) + list(EXAMPLES.glob("failing/*.toml"))
                     if tomllib.loads(p.read_text(encoding="utf-8"))["version"] == 1)


def as_version_2(data: dict) -> dict:
    """A version-1 spec written as version 2: [encoder] and [decoder] become the spiking
    sensor link."""
    out = copy.deepcopy(data)
    out["version"] = 2
    out["links"] = {"sensor": {"kind": "spiking", "encoder": out.pop("encoder"), "decoder": out.pop("decoder")}}
    return out


def _load(tmp_path: Path, data: dict, name: str = "spec.json"):
    file = tmp_path / name
    file.write_text(json.dumps(data), encoding="utf-8")
    return load_spec(file)


def _arrays(low) -> dict[str, np.ndarray]:
    names = ("A_p", "B_p", "C_p", "y0", "A_c", "B_c", "C_c", "D_c", "u0", "c0", "x_c_eq", "u_eq")
    out = {k: np.asarray(getattr(low, k)) for k in names}
    sensor = low.link("sensor")
    out.update(A_f=sensor.filter[0], B_f=sensor.filter[1], C_f=sensor.filter[2], kappa=sensor.kappa,
               x_f_eq=sensor.x_eq)
    out.update({f"block_{k}": v for k, v in low.linear_blocks().items()})
    return out


def test_every_version_1_example_is_a_spec_of_the_old_structure():
    assert len(V1_EXAMPLES) >= 12
    for path in V1_EXAMPLES:
        study = load_spec(path)
        for loop in study.loops:
            assert loop.encoder is not None and loop.decoder is not None and loop.actuator is None
            assert loop.lower().seed_structure and loop.link_sizes == (("sensor", loop.plant.n_y),)


@pytest.mark.parametrize("path", V1_EXAMPLES, ids=[p.stem for p in V1_EXAMPLES])
def test_version_1_example_reads_identically_as_version_2(path, tmp_path):
    """Every existing example, written with a [links] table, gives bit-identical lowered
    loops, thresholds and simulation settings."""
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    data.pop("design", None)
    try:
        old = load_spec(path)
    except SpecError:  # a failing example may be refused by the loader: then both are
        with pytest.raises(SpecError):
            _load(tmp_path, as_version_2(data))
        return
    new = _load(tmp_path, as_version_2(data))
    assert new.thresholds == old.thresholds and [c.label for c in new.cases] == [c.label for c in old.cases]
    for a, b in zip(old.loops, new.loops):
        la, lb = _arrays(a.lower()), _arrays(b.lower())
        for k in la:
            assert la[k].shape == lb[k].shape and np.array_equal(la[k], lb[k]), k
        assert np.array_equal(a.encoder.thresholds, b.encoder.thresholds)
        assert np.array_equal(a.encoder.amplitudes, b.encoder.amplitudes)
    if old.simulation is not None:
        for k in ("initial_conditions", "x_f0", "x_c0"):
            assert np.array_equal(getattr(old.simulation, k), getattr(new.simulation, k))


def test_actuator_example_loads_with_its_links():
    study = load_spec(EXAMPLES / "cart_pendulum_actuator.toml")
    loop = study.loops[0]
    assert loop.encoder is None and loop.decoder is None and loop.actuator is not None
    assert loop.link_sizes == (("actuator", 1),)
    low = loop.lower()
    assert low.dims["n_g"] == 1 and low.dims["n_f"] == 0 and low.dims["n_c"] == 5
    assert [c.label for c in study.cases] == ["continuous", "Delta = 0.01", "Delta = 0.1", "Delta = 1"]


def test_both_links_example_names_each_links_threshold():
    study = load_spec(EXAMPLES / "cart_pendulum_both.toml")
    assert study.loops[0].link_sizes == (("sensor", 2), ("actuator", 1))
    assert study.cases[1].label == "Delta = sensor 0.0001, actuator 0.01"
    th = study.cases[1].threshold
    assert th is not None and th.per_link()["actuator"].tolist() == [[0.01, 0.01]]
    assert th == Threshold.of([[1e-4, 1e-4], [1e-4, 1e-4], [0.01, 0.01]])


def _v2(**links) -> dict:
    data = tomllib.loads((EXAMPLES / "cart_pendulum_actuator.toml").read_text(encoding="utf-8"))
    data["links"] = links
    return data


ACT = {"kind": "spiking", "encoder": {}, "decoder": {"A": -20, "B": 20, "C": 1}}


@pytest.mark.parametrize(("edit", "path", "message"), [
    (lambda d: d.update(links={"sensor": {"kind": "continuous"}}), "links", "has no spiking link"),
    (lambda d: d.update(links={}), "links", "has no spiking link"),
    (lambda d: d["links"]["actuator"].update(kind="spikes"), "links.actuator.kind", "is not a known link kind"),
    (lambda d: d["links"]["actuator"].pop("decoder"), "links.actuator.decoder", "is missing"),
    (lambda d: d["links"]["sensor"].update(encoder={}), "links.sensor.encoder", "is given for a continuous link"),
    (lambda d: d["links"]["actuator"]["decoder"].update(B=[[20, 1]]), "links.actuator.decoder.B", "is 1x2"),
    (lambda d: d["links"]["actuator"]["decoder"].update(C=[[1], [1]]), "links.actuator.decoder.C", "is 2x1"),
    (lambda d: d.update(encoder={}), "encoder", "is a version-1 table"),
    (lambda d: d.update(version=1), "links", "is a version-2 table"),
    (lambda d: d["analysis"].update(thresholds=[{"sensor": 0.1}]), "analysis.thresholds[0]", "names ['sensor']"),
    (lambda d: d["analysis"].update(thresholds=[-1]), "analysis.thresholds[0]", "has a threshold <= 0"),
    (lambda d: d["links"]["actuator"]["encoder"].update(amplitude_ratio=0), "links.actuator.encoder.amplitude_ratio",
     "has an entry <= 0"),
    (lambda d: d["analysis"].pop("thresholds"), "analysis.thresholds", "no threshold given"),
])
def test_a_bad_links_table_is_refused_with_its_place(tmp_path, edit, path, message):
    data = _v2(sensor={"kind": "continuous"}, actuator=copy.deepcopy(ACT))
    edit(data)
    with pytest.raises(SpecError) as info:
        _load(tmp_path, data)
    assert info.value.path == path and message in str(info.value), str(info.value)


def test_two_spiking_links_take_a_number_or_a_table_per_case(tmp_path):
    data = tomllib.loads((EXAMPLES / "cart_pendulum_both.toml").read_text(encoding="utf-8"))
    data["analysis"]["thresholds"] = [0.01, {"sensor": [[1e-3, 2e-3], [1e-3, 1e-3]], "actuator": 0.5}]
    study = _load(tmp_path, data)
    assert study.cases[1].label == "Delta = 0.01"
    assert study.cases[2].label == "Delta = sensor [[0.001, 0.002], [0.001, 0.001]], actuator 0.5"
    data["analysis"]["thresholds"] = [[[0.1, 0.1], [0.1, 0.1]]]
    with pytest.raises(SpecError, match="is a list but two links spike"):
        _load(tmp_path, data, "b.json")


def test_links_default_threshold_from_each_encoder(tmp_path):
    data = tomllib.loads((EXAMPLES / "cart_pendulum_both.toml").read_text(encoding="utf-8"))
    del data["analysis"]
    data["links"]["sensor"]["encoder"]["threshold"] = 1e-3
    data["links"]["actuator"]["encoder"]["threshold"] = 0.2
    study = _load(tmp_path, data)
    assert study.cases[1].label == "Delta = sensor 0.001, actuator 0.2"


def test_a_continuous_sensor_link_may_keep_its_filter(tmp_path):
    """links.sensor continuous with a decoder: the filter is fed y continuously and the
    observer estimates it too (n_c = n_p + n_g + n_f)."""
    data = tomllib.loads((EXAMPLES / "cart_pendulum_actuator.toml").read_text(encoding="utf-8"))
    data["links"]["sensor"] = {"kind": "continuous", "decoder": {"A": "-diag(10, 12)", "B": "diag(10, 12)"}}
    data["controller"]["state_poles"] = [-2, -3, -4, -5, -6, -7, -7.5]
    data["controller"]["observer_poles"] = [-8, -9, -10, -11, -12, -13, -14]
    data["simulation"]["x_f0"] = 0
    study = _load(tmp_path, data)
    low = study.loops[0].lower()
    assert low.dims["n_f"] == 2 and low.dims["n_c"] == 7 and not low.link("sensor").spiking
