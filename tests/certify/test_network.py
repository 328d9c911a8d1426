"""The compositional certificate of a network (spikecert/certify/network.py, THEORY 10.2):
the ring's figures of THEORY 10.4 against the independent scripts of theory/sec10, the
failing rings (rho(Gamma) >= 1, THEORY 10.7), Lemma 10.3's verified fixed point, and the
reuse of a repeated template."""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

import spikecert.certify.network as network
from spikecert.certify.network import certify_network, collatz_wielandt, perron_vector, verified_fixed_point
from spikecert.model.encoders import IntegrateAndFire
from spikecert.model.network import Agent, Network, NetworkLink, topology_edges
from spikecert.spec.network import load_network_data, load_network_spec

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
SEC10 = ROOT / "theory" / "sec10"


def ring_spec(N: int = 6, coupling: float = 1.5) -> Network:
    data = tomllib.loads((EXAMPLES / "ring_6.toml").read_text(encoding="utf-8"))
    data["network"]["agents"][0]["count"] = N
    data["parameters"]["coupling"] = coupling
    return load_network_data(data)


@pytest.fixture(scope="module")
def ring6():
    return certify_network(load_network_spec(EXAMPLES / "ring_6.toml"))


def test_the_ring_of_theory_10_4(ring6):
    """THEORY 10.4: rho = 3/7; compositional 0.3314 (L1 noise, from t = 0), 0.3116 (limsup,
    exact local amplitude); the dwell time Delta / Y = 0.151 s."""
    c = ring6
    assert c.passed and [ch.id for ch in c.checks] == ["agent_hurwitz", "network_small_gain"]
    lo, hi = c.rho_bracket  # brackets rho of the verified upper bound Gamma^ >= Gamma
    assert 3 / 7 <= lo <= hi <= 3 / 7 * (1 + 1e-8)
    assert c.checks[1].margin == pytest.approx(4 / 7, rel=1e-6)
    assert c.n_templates == 1 and c.gamma_nnz == 6
    for k in range(6):
        assert c.state_bound[k][0] == pytest.approx(0.3314, abs=1e-4)
        assert c.state_limsup[k][0] == pytest.approx(0.3116, abs=1e-4)
    np.testing.assert_allclose(c.signal_bound, 0.3313684, rtol=1e-6)
    assert min(float(d.min()) for d in c.dwell_time) == pytest.approx(0.151, abs=5e-4)


def test_the_ring_gains_are_the_rigorous_ones_of_theory_10_4():
    """gamma = 3/7, eta = 2 max g = 2.0727817 (spikecert's l1_parts, THEORY 10.4)."""
    net = ring_spec()
    g = network.agent_gains(net.block(0), np.array([0]))
    assert g.gamma[0, 0] == pytest.approx(0.42857143, rel=1e-7)
    assert g.eta_pos[0, 0] + g.eta_neg[0, 0] == pytest.approx(2.0727817, rel=1e-6)


def test_the_ring_against_the_independent_scripts_of_theory_sec10(monkeypatch):
    """theory/sec10/net.py's compositional bound (its own kernels: modal grids) on the same
    ring, with the noise as a sup bound (the L1 route): the same Y to 4 digits."""
    monkeypatch.syspath_prepend(str(SEC10))
    import net as judge

    ag = judge.Agent(A=np.array([[-3.5, 1.5], [0.0, -20.0]]), ports=[np.array([0.0, 20.0])],
                     signals=[np.array([1.0, 0.0])], Bw=np.array([[1.0], [0.0]]), perf=np.array([[1.0, 0.0]]))
    links = [judge.Link(src=j, sig=0, dst=k, port=0) for j, k in topology_edges("ring", range(6))]
    ref = judge.compositional(judge.Network([ag] * 6, links, W=np.full(6, 0.3)), npts=40001)
    ours = certify_network(ring_spec())
    assert ref["rho"] == pytest.approx(3 / 7, rel=1e-4)
    np.testing.assert_allclose(np.concatenate(ours.state_bound), ref["perf"], rtol=2e-4)
    monkeypatch.delitem(sys.modules, "net", raising=False)


def test_a_hundred_agents_cost_one_template(monkeypatch):
    """The ring's bound does not depend on N (Gamma = (3/7) P, THEORY 10.4), and the agents'
    kernels are computed once for a repeated template."""
    calls = []
    real = network.agent_gains
    monkeypatch.setattr(network, "agent_gains", lambda *a, **k: calls.append(1) or real(*a, **k))
    c = certify_network(ring_spec(100))
    assert len(calls) == 1 and c.n_templates == 1 and c.gamma_nnz == 100
    assert max(float(b.max()) for b in c.state_bound) == pytest.approx(0.3314, abs=1e-4)


@pytest.mark.parametrize("coupling", [3.535, 3.5, 3.5 * (1 + 1e-12)])
def test_a_ring_at_or_above_rho_1_does_not_certify(coupling):
    """THEORY 10.7: coupling 3.535 gives rho = 1.01 (A unstable); at exactly 3.5, rho = 1:
    neither certifies, the margin is <= 0, and no bound is printed."""
    c = certify_network(ring_spec(coupling=coupling))
    check = {ch.id: ch for ch in c.checks}["network_small_gain"]
    assert check.status == "fail" and check.margin <= 0
    assert c.rho_bracket[1] >= 1
    assert c.state_bound is None and c.dwell_time is None and not c.passed
    assert c.to_dict()["verdict"] == "not_certified" and c.to_dict()["bounds"] is None


def test_the_failing_example_fails_exactly_network_small_gain():
    spec = EXAMPLES / "failing" / "ring_6_rho_ge_1.toml"
    assert spec.read_text(encoding="utf-8").startswith("# fails: network_small_gain\n")
    c = certify_network(load_network_spec(spec))
    assert [ch.id for ch in c.checks if ch.status == "fail"] == ["network_small_gain"]
    assert c.checks[1].margin == pytest.approx(-0.01, abs=1e-6)
    assert "rho >= 1.01" in c.checks[1].detail


def test_an_unstable_agent_fails_agent_hurwitz_and_nothing_is_bounded():
    net = ring_spec()
    bad = net.agents[2]
    agents = list(net.agents)
    agents[2] = Agent(name=bad.name, A=[[0.1]], B=bad.B, C=bad.C, F=bad.F, controller=bad.controller,
                      disturbance=bad.disturbance, noise_bounds=bad.noise_bounds, x0=bad.x0)
    c = certify_network(Network(name="n", agents=tuple(agents), links=net.links))
    checks = {ch.id: ch for ch in c.checks}
    assert checks["agent_hurwitz"].status == "fail" and checks["agent_hurwitz"].margin == pytest.approx(-0.1)
    assert checks["network_small_gain"].status == "fail" and "not computed" in checks["network_small_gain"].detail
    assert c.state_bound is None


def test_lemma_10_3_verifies_a_super_solution_and_refuses_rho_1():
    G = sp.csr_matrix(np.array([[0.0, 0.5], [0.4, 0.0]]))
    beta = np.array([1.0, 2.0])
    fp = verified_fixed_point(G, beta)
    exact = np.linalg.solve(np.eye(2) - G.toarray(), beta)
    assert fp.verified and np.all(fp.y >= exact) and np.allclose(fp.y, exact, rtol=1e-8)
    assert fp.ratio < 1
    # a cyclic Gamma at rho = 1: I - Gamma is singular, nothing is verified
    assert not verified_fixed_point(sp.csr_matrix(np.array([[0.0, 1.0], [1.0, 0.0]])), beta).verified
    # a nilpotent Gamma (a platoon): no Perron vector needed, y still verified
    assert verified_fixed_point(sp.csr_matrix(np.array([[0.0, 0.0], [7.0, 0.0]])), beta).verified


def test_the_collatz_wielandt_bracket_holds_rho():
    rng = np.random.default_rng(27)
    for _ in range(20):
        M = rng.uniform(0, 1, (6, 6)) * (rng.uniform(size=(6, 6)) < 0.4)
        G = sp.csr_matrix(M)
        lo, hi = collatz_wielandt(G, perron_vector(G))
        rho = float(np.max(np.abs(np.linalg.eigvals(M))))
        assert lo <= rho * (1 + 1e-12) and rho <= hi * (1 + 1e-12)


def test_a_path_is_certified_with_a_nilpotent_gamma():
    """A chain (a platoon): Gamma nilpotent, rho = 0; the leader receives nothing."""
    net = ring_spec()
    links = tuple(NetworkLink(sender=j, receiver=k, rows=(0,), encoder=IntegrateAndFire(0.05),
                              decoder=([[-20.0]], [[20.0]], [[1.0]])) for j, k in topology_edges("path", range(6)))
    c = certify_network(Network(name="path", agents=net.agents, links=links))
    assert c.passed and c.rho_bracket[0] <= 1e-12
    # the leader's bound is its own noise response alone: 0.3 / 3.5 (no link reaches it)
    assert c.state_bound[0][0] == pytest.approx(0.3 / 3.5, rel=1e-3)
    assert c.state_bound[5][0] > c.state_bound[1][0] > c.state_bound[0][0]


def test_the_document_is_json_and_carries_every_bound(ring6):
    import json

    doc = json.loads(json.dumps(ring6.to_dict(), allow_nan=False))
    assert doc["format"] == "spikecert.network-certificate" and doc["verdict"] == "certified"
    assert len(doc["bounds"]["state"]) == 6 and doc["network"]["signals"][0] == [0, 0]


def test_a_neuron_that_never_fires_has_an_infinite_dwell_time_written_as_inf():
    lk = NetworkLink(sender=0, receiver=1, rows=(0,), encoder=IntegrateAndFire(0.05),
                     decoder=([[-20.0]], [[20.0]], [[1.0]]))
    d = network._dwell(lk, np.array([0.0]), {(0, 0): 0})
    assert np.isinf(d).all()
    assert network.jsonable([d]) == [[["inf", "inf"]]]


def test_the_monolithic_bounds_of_the_ring_of_theory_10_4(ring6):
    """THEORY 10.4: monolithic 0.2876 from t = 0 (L1 noise), 0.2553 in the limsup with the
    per-channel amplitude sum (spikecert's response_bounds); A's decay margin 1.8473."""
    m = ring6.monolithic
    assert m.hurwitz_margin == pytest.approx(1.8473, abs=1e-4)
    for k in range(6):
        assert m.state_bound[k][0] == pytest.approx(0.2876, abs=1e-4)
        assert m.state_limsup[k][0] == pytest.approx(0.2553, abs=1e-4)
        assert m.state_limsup[k][0] <= ring6.state_limsup[k][0]


def test_the_signed_ring_of_theory_10_7_is_monolithic_only():
    """THEORY 10.7: a ring of 3 with the coupling -4.2 has rho(Gamma) = 1.2 (the compositional
    certificate refuses) but A is Hurwitz (margin 0.750): monolithic limsup 1.583, its spike
    part 1.153."""
    data = tomllib.loads((EXAMPLES / "ring_6.toml").read_text(encoding="utf-8"))
    data["network"]["agents"][0]["count"] = 3
    data["parameters"]["coupling"] = -4.2
    c = certify_network(load_network_data(data))
    assert not c.passed and c.state_bound is None
    assert c.checks[1].margin == pytest.approx(-0.2, abs=1e-6)
    m = c.monolithic
    assert m.hurwitz_margin == pytest.approx(0.750, abs=1e-3)
    assert m.state_bound[0][0] == pytest.approx(1.583, abs=1e-3)
    del data["network"]["agents"][0]["disturbance"]
    assert certify_network(load_network_data(data)).monolithic.state_limsup[0][0] == pytest.approx(1.153, abs=1e-3)


def test_the_monolithic_route_stays_out_of_large_networks():
    assert certify_network(ring_spec(100)).monolithic is None  # 200 stacked states > MONOLITHIC_MAX_STATES
    assert certify_network(ring_spec(6), monolithic=False).monolithic is None


def test_the_ring_as_one_closed_loop_certifies_with_every_check(ring6):
    """The stacked loop (Network.as_closed_loop) through spikecert.certify: every check of a
    loop passes, its componentwise ultimate bound is THEORY 10.4's monolithic 0.2553 (the same
    E-box; no limsup refinement applies: no output offset, no sign-changing kernel), and its
    dwell time from t = 0 (0.1738 s) is longer than the compositional 0.1509 s."""
    m = ring6.monolithic
    assert m.certificate.certified and m.certificate.verdict == "certified"
    assert {c.status for c in m.certificate.checks} <= {"pass", "skip"}
    for k in range(6):
        assert m.loop_limsup[k][0] == pytest.approx(m.state_limsup[k][0], rel=1e-9)
        assert m.loop_limsup[k][0] == pytest.approx(0.2553, abs=1e-4)
        np.testing.assert_allclose(m.loop_dwell_time[k], [[0.17383, 0.17383]], atol=1e-5)
        assert m.loop_dwell_time[k].min() > ring6.dwell_time[k].max()
    cmp = ring6.comparison()
    assert cmp["tighter"] == ["monolithic"] * 6
    np.testing.assert_allclose(cmp["limsup_ratio"], 0.31160487 / 0.25524831, rtol=1e-6)
    np.testing.assert_allclose(cmp["state_ratio"], 0.33136840 / 0.28763120, rtol=1e-6)
    doc = ring6.to_dict()
    assert doc["monolithic"]["certificate"]["verdict"] == "certified"
    assert doc["comparison"]["tighter"][0] == "monolithic"


def test_the_loop_certificate_of_the_signed_ring_certifies_where_the_compositional_refuses():
    """THEORY 10.7's signed ring (rho(Gamma) = 1.2): the single-loop certificate of the stacked
    loop certifies it (limsup 1.3355 per agent, the monolithic E-box's), no comparison is made."""
    data = tomllib.loads((EXAMPLES / "ring_6.toml").read_text(encoding="utf-8"))
    data["network"]["agents"][0]["count"] = 3
    data["parameters"]["coupling"] = -4.2
    c = certify_network(load_network_data(data))
    assert not c.passed and c.comparison() is None
    m = c.monolithic
    assert m.certificate.certified
    assert [float(x[0]) for x in m.loop_limsup] == pytest.approx([1.3355] * 3, abs=1e-4)
    assert float(m.loop_dwell_time[0].min()) == pytest.approx(0.03159, abs=1e-5)


def test_the_loop_certificate_of_an_unstable_stacked_ring_fails_and_bounds_nothing():
    c = certify_network(load_network_spec(EXAMPLES / "failing" / "ring_6_rho_ge_1.toml"))
    m = c.monolithic
    assert not m.certificate.certified and [x.id for x in m.certificate.failed()] == ["iss_lmi"]
    assert m.loop_limsup is None and m.loop_dwell_time is None and m.limsup is None
    assert c.to_dict()["monolithic"]["certificate"]["verdict"] == "not_certified"


def test_each_links_share_of_the_ring_bound(ring6):
    """THEORY 10.11: per agent, the links' shares of the monolithic limsup's spike part sum to
    it (0.1376 of 0.2553; the rest is the disturbance's 0.1176); on the ring agent k's largest
    share is its own incoming link (k-1 -> k), the others decay by the loop gain upstream."""
    m = ring6.monolithic
    for k in range(6):
        share = m.link_share[k][0]
        assert share.shape == (6,)
        assert share.sum() == pytest.approx(0.13763, abs=1e-5)
        assert share.sum() + 0.11762 == pytest.approx(float(m.state_limsup[k][0]), abs=1e-5)
        own = (k - 1) % 6  # the ring's link l is l -> l + 1
        assert int(np.argmax(share)) == own and share[own] == pytest.approx(0.1036, abs=1e-4)
        assert share[(own - 1) % 6] == pytest.approx(0.0228, abs=1e-4)


def test_the_disagreement_bounds_of_the_ring_of_theory_10_6(ring6):
    """THEORY 10.6: the disagreement |x_k - x_mean| on the ring of 6. (a) monolithic: the
    E-box on the rows (Pi_N (x) I): 0.3539 with the L1 noise, spike part 0.1881 (below);
    (b) compositional, from the state bounds: (1 - 1/N) X + (5/6) X = 0.552 (1.67 X)."""
    for k in range(6):
        assert ring6.disagreement[k][0] == pytest.approx(0.552, abs=1e-3)
        assert ring6.disagreement[k][0] >= 5 / 3 * ring6.state_bound[k][0]  # rounded up, never down
        assert ring6.monolithic.disagreement[k][0] == pytest.approx(0.3539, abs=1e-4)
        assert ring6.monolithic.disagreement_limsup[k][0] <= ring6.disagreement_limsup[k][0]
    data = tomllib.loads((EXAMPLES / "ring_6.toml").read_text(encoding="utf-8"))
    del data["network"]["agents"][0]["disturbance"]
    m = network.monolithic_bounds(load_network_data(data))
    assert m.disagreement_limsup[0][0] == pytest.approx(0.1881, abs=1e-4)  # the spike part alone


def test_no_disagreement_bound_between_agents_of_different_sizes():
    from spikecert.model import Signal

    def agent(n):
        return Agent(name=f"a{n}", A=-np.eye(n) * 3, B=np.eye(n)[:, :1], C=np.eye(n)[:1], F=np.zeros((n, 0)),
                     controller=(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[0.5]]),
                     disturbance=Signal.zero(0), noise_bounds=[0.0], x0=np.zeros(n))

    link = dict(encoder=IntegrateAndFire(0.05), decoder=([[-20.0]], [[20.0]], [[1.0]]), rows=(0,))
    net = Network(name="mixed", agents=(agent(1), agent(2)),
                  links=(NetworkLink(sender=0, receiver=1, **link), NetworkLink(sender=1, receiver=0, **link)))
    c = certify_network(net)
    assert c.passed and c.disagreement is None and c.monolithic.disagreement is None
    assert c.to_dict()["bounds"]["disagreement"] is None
