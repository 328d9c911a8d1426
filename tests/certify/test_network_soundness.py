"""Soundness of the compositional certificate (THEORY 10.2) on random small networks:
each is certified and then simulated by the independent event-driven judge of
theory/sec10/sim.py (exact between events, its own crossing location), from the
certificate's initial state and potentials, with the worst noise for the positive
kernels (constant +W) and random sign patterns of amplitude W; no simulated state
beats its all-time bound and no neuron fires faster than its certified dwell time.
The monolithic bounds (THEORY 10.1) are held to the same runs, and to Theorem 10.4 (b).
A random network built just above rho(Gamma) = 1 never certifies."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from tiers import seeds

from spikecert.certify.network import certify_network
from spikecert.model import Signal
from spikecert.model.encoders import IntegrateAndFire
from spikecert.model.network import Agent, Network, NetworkLink

SEC10 = Path(__file__).resolve().parents[2] / "theory" / "sec10"
W = 0.1


def random_network(seed: int, coupling: float = 1.0, *, x0_scale: float = 1.0) -> Network:
    """2-4 agents, 1-2 plant states each, one scalar signal, 1-2 incoming links from
    random other agents, decoders of bandwidth 5-30, disturbance |d| <= W on the first
    state, random thresholds, potentials and initial states."""
    rng = np.random.default_rng(seed)
    N = int(rng.integers(2, 5))
    edges = []
    for k in range(N):
        others = [j for j in range(N) if j != k]
        for j in rng.choice(others, size=int(rng.integers(1, min(2, len(others)) + 1)), replace=False):
            edges.append((int(j), k))
    agents = []
    for k in range(N):
        n = int(rng.integers(1, 3))
        M = rng.normal(size=(n, n))
        M -= (max(np.linalg.eigvals(M).real) + rng.uniform(0.5, 3.0)) * np.eye(n)
        m = sum(1 for _, r in edges if r == k)
        D = coupling * rng.normal(size=(n, m))
        c = rng.normal(size=(1, n))
        F = np.zeros((n, 1))
        F[0, 0] = 1.0
        agents.append(Agent(name=f"a{k}", A=M, B=np.eye(n), C=c / np.linalg.norm(c), F=F,
                            controller=(np.zeros((0, 0)), np.zeros((0, m)), np.zeros((n, 0)), D),
                            disturbance=Signal(expressions=(None,), bounds=(W,)), noise_bounds=[0.0],
                            x0=rng.uniform(-1, 1, n) * x0_scale))
    links, port = [], {k: 0 for k in range(N)}
    for j, k in edges:
        m = agents[k].n_v
        Cd = np.zeros((m, 1))
        Cd[port[k], 0] = 1.0
        port[k] += 1
        af = float(rng.uniform(5, 30))
        th = rng.uniform(0.02, 0.08, (1, 2))
        links.append(NetworkLink(sender=j, receiver=k, rows=(0,),
                                 encoder=IntegrateAndFire(th, initial_potential=th * rng.uniform(0, 1, (1, 2))),
                                 decoder=([[-af]], [[af]], Cd)))
    return Network(name=f"random {seed}", agents=tuple(agents), links=tuple(links))


def scaled(seed: int, rho: float, **kw) -> Network:
    """The network of ``seed`` with its coupling scaled so that rho(Gamma) is about ``rho``
    (Gamma is linear in the coupling)."""
    first = certify_network(random_network(seed, **kw), monolithic=False)
    return random_network(seed, coupling=rho / first.rho_bracket[1], **kw)


def judge_network(net: Network, judge):
    """The same network in the judge's terms (theory/sec10/net.py): each agent's local
    block, its in-ports and signal rows, its plant states as performance rows."""
    agents = []
    for k in range(net.n_agents):
        b = net.block(k)
        agents.append(judge.Agent(A=b.A, ports=list(b.J.T), signals=list(b.S), Bw=b.F, perf=b.P))
    links = []
    for k in range(net.n_agents):
        for port, i in enumerate(net.incoming(k)):
            lk = net.links[i]
            links.append((i, judge.Link(src=lk.sender, sig=lk.rows[0], dst=k, port=port,
                                        th=tuple(lk.encoder.thresholds[0]))))
    links.sort(key=lambda x: x[0])
    return judge.Network(agents, [lk for _, lk in links], W=np.full(net.n_agents, W), sins=None)


@pytest.mark.parametrize("seed", seeds(range(8), fast=(1,)))
def test_no_simulated_state_beats_the_compositional_bound(seed, monkeypatch):
    monkeypatch.syspath_prepend(str(SEC10))
    import net as judge_net
    import sim as judge_sim

    net = scaled(seed, 0.7)
    cert = certify_network(net)
    assert cert.passed
    bound = np.concatenate(cert.state_bound)
    mono = np.concatenate(cert.monolithic.state_bound)  # THEORY 10.1, the network as one loop
    dwell = np.concatenate(cert.dwell_time)
    jn = judge_network(net, judge_net)
    x0 = np.concatenate([net.initial_state(k) for k in range(net.n_agents)])
    xi0 = np.array([lk.encoder.initial_potential[0] for lk in net.links])
    rng = np.random.default_rng(100 + seed)
    T = 8.0
    worst, worst_mono, worst_dwell = 0.0, 0.0, 0.0
    for trial in range(3):
        if trial == 0:  # constant +W: the worst noise for positive kernels
            switch = [([0.0], [1.0]) for _ in range(net.n_agents)]
        else:
            switch = []
            for _ in range(net.n_agents):
                ts = np.sort(rng.uniform(0, T, int(rng.integers(3, 20))))
                switch.append((np.concatenate([[0.0], ts]), rng.choice([-1.0, 1.0], ts.size + 1)))
        run = judge_sim.Sim(jn, noise="bang", switch=switch, h=2e-3).run(x0, T, xi0=xi0)
        worst = max(worst, float(np.max(run["peak_all"] / bound)))
        worst_mono = max(worst_mono, float(np.max(run["peak_all"] / mono)))
        fired = np.isfinite(run["isi"])
        if fired.any():
            worst_dwell = max(worst_dwell, float(np.max(dwell[fired] / run["isi"][fired])))
    assert 0 < worst <= 1, f"seed {seed}: a simulated state reached {worst:.4f} of its bound"
    assert 0 < worst_mono <= 1, f"seed {seed}: a simulated state reached {worst_mono:.4f} of its monolithic bound"
    assert worst_dwell <= 1, f"seed {seed}: a neuron fired at {worst_dwell:.4f} of its certified dwell time"
    for name in ("net", "sim"):  # the judge's module names are generic: do not leave them to other tests
        monkeypatch.delitem(sys.modules, name, raising=False)


@pytest.mark.parametrize("seed", seeds(range(8), fast=(0, 1, 2)))
def test_a_random_network_just_above_rho_1_does_not_certify(seed):
    net = scaled(seed, 1.0 + 1e-9)
    cert = certify_network(net, monolithic=False)
    assert not cert.passed and cert.state_bound is None
    assert cert.rho_bracket[1] >= 1


@pytest.mark.parametrize("seed", seeds(range(8), fast=(1,)))
def test_the_monolithic_bound_is_never_above_the_compositional_one(seed):
    """THEORY Theorem 10.4 (b): with the same information (E in its boxes, the noise through
    L1 norms), the monolithic bound is at most the compositional one, in the limsup and for
    the forced part (X(0) = 0) from t = 0."""
    cert = certify_network(scaled(seed, 0.7, x0_scale=0.0))
    assert cert.passed and cert.monolithic is not None
    for form in ("state_bound", "state_limsup"):
        comp = np.concatenate(getattr(cert, form))
        mono = np.concatenate(getattr(cert.monolithic, form))
        assert np.all(mono <= comp * (1 + 1e-9)), (form, mono / comp)
