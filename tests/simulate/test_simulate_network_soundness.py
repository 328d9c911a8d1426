"""Soundness of both network certificates against the project's own simulator: random
networks of 2-6 agents (random graphs, 1-3 plant states each) certified compositionally
(THEORY 10.2) and as one loop (10.1: monolithic_bounds and the stacked loop's single-loop
certificate), then simulated as one loop (spikecert.simulate.network, the exact
event-driven kernel) from the certificates' own X(0) and potentials, with a constant
disturbance +W (the worst for positive kernels) or a sinusoid of amplitude W: no measured
sup beats an all-time bound of either route, no neuron fires faster than either dwell time."""

from __future__ import annotations

import numpy as np
import pytest

from spikecert.certify.network import certify_network
from spikecert.model import Signal
from spikecert.model.encoders import IntegrateAndFire
from spikecert.model.network import Agent, Network, NetworkLink
from spikecert.simulate.network import simulate_network

W = 0.1


def random_network(seed: int, *, sinusoid: bool) -> Network:
    """2-6 agents of 1-3 states, each receiving 1-2 links of its first signal row from
    random others, couplings scaled for rho(Gamma) about 0.6, random thresholds, potentials
    and initial states; disturbance W (constant) or W sin(w t + p) on each first state."""
    rng = np.random.default_rng(seed)

    def build(coupling: float) -> Network:
        r = np.random.default_rng(seed)
        N = int(r.integers(2, 7))
        edges = []
        for k in range(N):
            others = [j for j in range(N) if j != k]
            for j in r.choice(others, size=int(r.integers(1, min(2, len(others)) + 1)), replace=False):
                edges.append((int(j), k))
        agents = []
        for k in range(N):
            n = int(r.integers(1, 4))
            M = r.normal(size=(n, n))
            M -= (max(np.linalg.eigvals(M).real) + r.uniform(0.5, 3.0)) * np.eye(n)
            m = sum(1 for _, dst in edges if dst == k)
            c = r.normal(size=(1, n))
            F = np.zeros((n, 1))
            F[0, 0] = 1.0
            d = Signal.of([f"{W}*sin({r.uniform(0.5, 5):.4f}*t + {r.uniform(0, 6):.4f})" if sinusoid else f"{W}"])
            agents.append(Agent(name=f"a{k}", A=M, B=np.eye(n), C=c / np.linalg.norm(c), F=F,
                                controller=(np.zeros((0, 0)), np.zeros((0, m)), np.zeros((n, 0)),
                                            coupling * r.normal(size=(n, m))),
                                disturbance=d, noise_bounds=[0.0], x0=r.uniform(-1, 1, n)))
        links, port = [], {k: 0 for k in range(N)}
        for j, k in edges:
            Cd = np.zeros((agents[k].n_v, 1))
            Cd[port[k], 0] = 1.0
            port[k] += 1
            af = float(r.uniform(5, 30))
            th = r.uniform(0.02, 0.08, (1, 2))
            links.append(NetworkLink(sender=j, receiver=k, rows=(0,),
                                     encoder=IntegrateAndFire(th, initial_potential=th * r.uniform(0, 1, (1, 2))),
                                     decoder=([[-af]], [[af]], Cd)))
        return Network(name=f"random {seed}", agents=tuple(agents), links=tuple(links))

    rng.random()
    first = certify_network(build(1.0), monolithic=False)
    return build(0.6 / first.rho_bracket[1])


def worst_ratios(seed: int, sinusoid: bool, horizon: float = 6.0) -> dict[str, float]:
    """max measured / bound over every agent state (all time) and max dwell / measured gap
    over every neuron, per route; and max compositional / monolithic limsup."""
    net = random_network(seed, sinusoid=sinusoid)
    cert = certify_network(net, monolithic=True)
    assert cert.passed and cert.monolithic is not None and cert.monolithic.state_bound is not None
    assert cert.monolithic.certificate.certified
    run = simulate_network(net, cert, horizon=horizon)
    assert run.stopped is None
    sup = np.concatenate(run.state_sup)
    gaps = np.concatenate(run.min_interspike)
    out = dict(comp=float(np.max(sup / np.concatenate(cert.state_bound))),
               mono=float(np.max(sup / np.concatenate(cert.monolithic.state_bound))),
               limsup_ratio=float(np.max(np.concatenate(cert.state_limsup) / np.concatenate(cert.monolithic.limsup))))
    fired = np.isfinite(gaps)
    for key, dwell in (("comp_dwell", cert.dwell_time), ("loop_dwell", cert.monolithic.loop_dwell_time)):
        d = np.concatenate(dwell)
        out[key] = float(np.max(d[fired] / gaps[fired])) if fired.any() else 0.0
    out["violations"] = len(run.violations)
    return out


@pytest.mark.parametrize("seed, sinusoid", [
    pytest.param(seed, sinusoid, id=f"{seed}-{'sinusoid' if sinusoid else 'constant'}",
                 marks=[] if (seed, sinusoid) == (1, False) else [pytest.mark.campaign])
    for sinusoid in (False, True) for seed in range(12)])  # the fast tier: one network, constant disturbance
def test_neither_bound_is_beaten_by_the_compiled_simulator(seed, sinusoid):
    r = worst_ratios(seed, sinusoid)
    assert r["violations"] == 0
    assert 0 < r["comp"] <= 1 and 0 < r["mono"] <= 1, r
    assert r["comp_dwell"] <= 1 and r["loop_dwell"] <= 1, r
    # THEORY Theorem 10.4 (b): the monolithic limsup is never above the compositional one
    assert r["limsup_ratio"] >= 1 - 1e-9, r
