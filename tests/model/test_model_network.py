"""The network model (spikecert/model/network.py, THEORY 10.1): topologies, validation,
the per-agent blocks and the stacked network."""

from __future__ import annotations

import numpy as np
import pytest

from spikecert.errors import SpecError
from spikecert.model import Signal
from spikecert.model.encoders import IntegrateAndFire
from spikecert.model.network import Agent, Network, NetworkLink, topology_edges


def agent(k: int = 0, *, n_v: int = 1, gain: float = 1.5) -> Agent:
    return Agent(name=f"a{k}", A=[[-3.5]], B=[[1.0]], C=[[1.0]], F=[[1.0]],
                 controller=(np.zeros((0, 0)), np.zeros((0, n_v)), np.zeros((1, 0)), [[gain] * n_v]),
                 disturbance=Signal.zero(1), noise_bounds=[0.0], x0=[0.0])


def link(j: int, k: int, rows=(0,), C=((1.0,),)) -> NetworkLink:
    return NetworkLink(sender=j, receiver=k, rows=tuple(rows), encoder=IntegrateAndFire(0.05),
                       decoder=([[-20.0]], [[20.0] * len(rows)], [list(r) for r in C]), path="network.links[0]")


@pytest.mark.parametrize("kind, expected", [
    ("ring", [(0, 1), (1, 2), (2, 3), (3, 0)]),
    ("path", [(0, 1), (1, 2), (2, 3)]),
    ("star", [(2, 0), (2, 1), (2, 3)]),
])
def test_topology_shorthands(kind, expected):
    assert topology_edges(kind, range(4), center=2) == expected


def test_all_to_all_and_bidirectional_and_edges():
    assert len(topology_edges("all-to-all", range(5))) == 20
    assert topology_edges("path", range(3), bidirectional=True) == [(0, 1), (1, 2), (1, 0), (2, 1)]
    assert topology_edges("edges", range(3), edges=[(2, 0)]) == [(2, 0)]


def test_unknown_topology_and_star_without_center_are_refused():
    with pytest.raises(SpecError, match="not a known topology"):
        topology_edges("tree", range(3))
    with pytest.raises(SpecError, match="no center"):
        topology_edges("star", range(3))


def test_an_edge_to_a_missing_agent_is_refused():
    with pytest.raises(SpecError, match=r"names agent 5, which does not exist.*\[0, 1\]"):
        Network(name="n", agents=(agent(0), agent(1)), links=(link(0, 5),))


def test_an_unknown_signal_row_is_refused():
    with pytest.raises(SpecError, match=r"encodes row 3 of agent 0.*row indices of its C in \[0, 0\]"):
        Network(name="n", agents=(agent(0), agent(1)), links=(link(0, 1, rows=(3,)),))


def test_a_decoder_output_of_the_wrong_size_is_refused():
    with pytest.raises(SpecError, match=r"decoder.C: has 2 outputs; expected 1 rows"):
        Network(name="n", agents=(agent(0), agent(1)), links=(link(0, 1, C=((1.0,), (1.0,))),))


def test_a_self_link_is_refused():
    with pytest.raises(SpecError, match="to itself"):
        Network(name="n", agents=(agent(0), agent(1)), links=(link(0, 0),))


def test_a_controller_of_the_wrong_size_is_refused():
    with pytest.raises(SpecError, match=r"a0.controller.D: is 1x1; expected shape 2x\*"):
        Agent(name="a0", A=[[-1.0]], B=[[1.0, 1.0]], C=[[1.0]], F=np.zeros((1, 0)),
              controller=(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((2, 0)), [[1.0]]),
              disturbance=Signal.zero(0), noise_bounds=[0.0], x0=[0.0])


def test_block_and_stacked_match_the_ring_of_theory_10_4():
    N = 4
    net = Network(name="ring", agents=tuple(agent(k) for k in range(N)),
                  links=tuple(link(j, k) for j, k in topology_edges("ring", range(N))))
    b = net.block(1)
    # x' = -3.5 x + 1.5 z, z' = -20 z + 20 (s - e): J = (0, 20), S = (1, 0)
    np.testing.assert_array_equal(b.A, [[-3.5, 1.5], [0.0, -20.0]])
    np.testing.assert_array_equal(b.J, [[0.0], [20.0]])
    np.testing.assert_array_equal(b.S, [[1.0, 0.0]])
    assert b.key() == net.block(2).key()
    A, J, S = net.stacked()
    assert A.shape == (2 * N, 2 * N)
    assert A[2 * 1 + 1, 2 * 0] == 20.0  # agent 1's decoder reads agent 0's x
    # the ring is stable: rho(Gamma) = 3/7 < 1 (THEORY 10.4), A Hurwitz (Theorem 10.4 (a))
    assert np.max(np.linalg.eigvals(A).real) < 0


def dynamic_agent(k: int, n_v: int) -> Agent:
    """A 2-state agent with a 1-state controller reading n_v inputs, two signal rows."""
    return Agent(name=f"d{k}", A=[[-2.0, 1.0], [0.0, -3.0]], B=[[0.0], [1.0]], C=[[1.0, 0.0], [0.5, 1.0]],
                 F=[[1.0], [0.0]], controller=([[-1.0]], [[1.0 + k] * n_v], [[0.7]], [[0.2 * (k + 1)] * n_v]),
                 disturbance=Signal.zero(1), noise_bounds=[0.01, 0.02], x0=[0.1 * (k + 1), -0.2])


def mixed_network() -> Network:
    """Static and dynamic controllers, a two-row link, agent 0 receiving two links."""
    agents = (agent(0, n_v=1), dynamic_agent(1, 1), dynamic_agent(2, 2))
    links = (NetworkLink(sender=1, receiver=0, rows=(0, 1), encoder=IntegrateAndFire(0.05),
                         decoder=([[-20.0, 0.0], [0.0, -10.0]], [[20.0, 0.0], [0.0, 10.0]], [[1.0, 0.5]])),
             link(0, 2, C=((1.0,), (0.0,))), link(1, 2, rows=(1,), C=((0.0,), (1.0,))), link(2, 1))
    return Network(name="mixed", agents=agents, links=links)


@pytest.mark.parametrize("make", [lambda: Network(name="ring", agents=tuple(agent(k) for k in range(4)),
                                                  links=tuple(link(j, k) for j, k in topology_edges("ring", range(4)))),
                                  mixed_network], ids=["ring", "mixed"])
def test_the_network_as_one_closed_loop_lowers_to_the_stacked_matrix(make):
    """as_closed_loop (THEORY 10.1): the lowered loop's A, spike entry and encoded rows
    are the stacked network's, up to the state permutation it reports."""
    net = make()
    nl = net.as_closed_loop()
    A, J, S = net.stacked()
    P = nl.states
    assert sorted(P) == list(range(A.shape[0]))
    low = nl.loop.lower()
    blocks = low.linear_blocks()
    np.testing.assert_allclose(blocks["A"], A[np.ix_(P, P)], atol=1e-14)
    np.testing.assert_allclose(blocks["B_e"], J[P], atol=1e-14)  # X' = ... - B_e e, the network's -J e
    n_p = sum(a.n_p for a in net.agents)
    np.testing.assert_array_equal(nl.loop.plant.C, S[:, P][:, :n_p])


def test_the_closed_loop_keeps_where_each_agent_and_link_sits():
    net = mixed_network()
    nl = net.as_closed_loop()
    assert [nl.channels[i].stop - nl.channels[i].start for i in range(len(net.links))] == [2, 1, 1, 1]
    # the block structure: agent k's plant states, link i's neurons
    assert nl.loop.plant.A[nl.plant[1], nl.plant[1]].tolist() == net.agents[1].A.tolist()
    np.testing.assert_array_equal(nl.loop.spike_encoder.thresholds[nl.channels[0]], [[0.05, 0.05]] * 2)
    np.testing.assert_array_equal(nl.loop.noise.bounds, [0.01, 0.02, 0.0, 0.02, 0.01])
