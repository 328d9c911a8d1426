"""The [network] spec form (spikecert/spec/network.py): the bundled ring, templates with
per-agent parameters, topologies, and every class of error naming file, place and what
was expected."""

from __future__ import annotations

import copy
import random
import tomllib
from pathlib import Path

import numpy as np
import pytest

from spikecert.errors import SpecError
from spikecert.spec import load_spec
from spikecert.spec.network import is_network_spec, load_network_data, load_network_spec
from spikecert.spec.writer import dumps

ROOT = Path(__file__).resolve().parents[2]
RING = ROOT / "examples" / "ring_6.toml"


def ring() -> dict:
    return tomllib.loads(RING.read_text(encoding="utf-8"))


def test_the_ring_of_theory_10_4_loads():
    net = load_network_spec(RING)
    assert net.n_agents == 6 and len(net.links) == 6
    assert [(lk.sender, lk.receiver) for lk in net.links] == [(0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (5, 0)]
    b = net.block(3)
    np.testing.assert_array_equal(b.A, [[-3.5, 1.5], [0.0, -20.0]])
    np.testing.assert_array_equal(net.links[0].encoder.thresholds, [[0.05, 0.05]])
    # k is the agent's index in its template: agent 4's disturbance is 0.3 sin(2 t + 4)
    assert net.agents[4].disturbance.expressions[0].evaluate({"t": 0.0}) == pytest.approx(0.3 * np.sin(4.0))


def test_per_agent_parameters_and_two_templates():
    data = ring()
    data["network"]["agents"][0]["count"] = 3
    data["network"]["agents"][0]["per_agent"] = {"g": [1.0, 2.0, 3.0]}
    data["network"]["agents"][0]["controller"] = {"D": [["g"]]}
    leader = {"name": "leader", "A": [[-1.0]], "B": [[1.0]], "C": [[1.0]], "controller": {"D": [[0.5]]}}
    data["network"]["agents"].append(leader)
    data["network"]["links"][0]["topology"] = "star"
    data["network"]["links"][0]["center"] = 3
    net = load_network_data(data)
    assert net.n_agents == 4
    assert [net.block(k).A[0, 1] for k in range(3)] == [1.0, 2.0, 3.0]
    assert [(lk.sender, lk.receiver) for lk in net.links] == [(3, 0), (3, 1), (3, 2)]
    assert net.incoming(3) == ()


def test_a_network_spec_is_refused_by_the_single_loop_loader():
    assert is_network_spec(ring())
    with pytest.raises(SpecError, match=r"ring_6.toml: network: is a network spec: only `spikecert certify`"):
        load_spec(RING)


def _edit(path, value):
    data = ring()
    node = data
    for key in path[:-1]:
        node = node[key]
    if value is None:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


AGENT = ("network", "agents", 0)
LINK = ("network", "links", 0)


@pytest.mark.parametrize("path, value, message", [
    # an edge to a missing agent
    ((*LINK, "topology"), "edges", r"network.links\[0\].edges: is missing; expected a list of \[sender, receiver\]"),
    ((*LINK, "agents"), [0, 1, 9], r"network.links\[0\].agents: names agent 9, which does not exist; "
                                   r"expected an agent index in \[0, 5\]"),
    # a signal that does not exist
    ((*LINK, "signal"), [1], r"network.links\[0\] \(0 -> 1\).signal: encodes row 1 of agent 0 .*expected row "
                             r"indices of its C in \[0, 0\]"),
    ((*LINK, "signal"), "x", r"network.links\[0\].signal: is not a non-empty list of row indices"),
    # dimension mismatches
    ((*AGENT, "B"), [[1.0], [1.0]], r"network.agents\[0\] \(agent 0 of the template\).B: is 2x1; expected shape 1x\*"),
    ((*LINK, "decoder", "C"), [[1.0], [1.0]], r"decoder.C: has 2 outputs; expected 1 rows: the controller input"),
    ((*LINK, "decoder", "B"), [[1.0, 2.0]], r"network.links\[0\].*decoder.B: is 1x2; expected shape 1x1"),
    ((*AGENT, "per_agent"), {"g": [1.0]}, r"per_agent.g: has 1 values; expected a list of 6 values"),
    ((*AGENT, "x0"), [0.0, 1.0], r"x0: has length 2; expected length 1"),
    # keys, kinds and values
    ((*AGENT, "Aa"), [[1.0]], r"network.agents\[0\].Aa: is not a known key \(did you mean 'A'\?\)"),
    ((*LINK, "encoder", "amplitude_ratio"), 2.0, r"encoder.amplitude_ratio: is not a known key"),
    ((*LINK, "encoder", "initial_potential"), 1.5, r"initial_potential: is outside \[0, 1\]"),
    ((*LINK, "encoder", "threshold"), -0.05, r"threshold <= 0"),
    ((*LINK, "topology"), "tree", r"network.links\[0\].topology: is not a known topology"),
    ((*LINK, "topology"), "star", r"network.links\[0\].topology: has no center among its agents"),
    ((*LINK, "center"), 0, r'network.links\[0\].center: is given for topology = "ring"'),
    ((*AGENT, "count"), 0, r"network.agents\[0\].count: is not a whole number in \[1, 100000\]"),
    ((*AGENT, "controller"), None, r"controller: is missing"),
    (("version",), 1, r"version: is not 2 \(found 1\); expected version = 2 for a \[network\] spec"),
    (("parameters", "k"), 1.0, r"parameters.k: is reserved in a network spec"),
    (("plant",), {"A": [[1.0]]}, r"plant: is a single-loop table"),
    (("network", "links"), [], r"network.links: is not a non-empty array of tables"),
])
def test_every_error_names_the_place_and_what_was_expected(path, value, message, tmp_path):
    data = _edit(path, value)
    with pytest.raises(SpecError, match=message):
        load_network_data(data)
    # from a file, the message names the file too (the CLI prints it on one line, exit 2)
    spec = tmp_path / "net.toml"
    spec.write_text(dumps(data), encoding="utf-8")
    with pytest.raises(SpecError, match=r"net.toml: "):
        load_network_spec(spec)


def test_random_edits_give_a_network_or_a_spec_error():
    """A small fuzz: values replaced at random places never raise anything but SpecError."""
    rnd = random.Random(27)
    base = ring()
    places = [(*AGENT, k) for k in ("A", "B", "C", "F", "count", "controller", "disturbance")] + \
        [(*LINK, k) for k in ("topology", "signal", "encoder", "decoder")] + [("version",), ("network", "agents")]
    values = [None, 0, -1, 1.5, "x", "eye(2)", [], [[1.0, 2.0]], {"D": [[1.0]]}, True, [0, 1], {"A": 1}]
    for _ in range(200):
        data = copy.deepcopy(base)
        path = rnd.choice(places)
        node = data
        for key in path[:-1]:
            node = node[key]
        value = rnd.choice(values)
        if value is None:
            del node[path[-1]]
        else:
            node[path[-1]] = value
        try:
            load_network_data(data)
        except SpecError as exc:
            assert str(exc) and "\n" not in str(exc)
