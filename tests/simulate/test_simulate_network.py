"""Simulating a network as one loop (spikecert/simulate/network.py, THEORY 10.1): the
ring of THEORY 10.4 measured per agent and per link against both certificates, and the
verdict's every way to fail."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from spikecert.certify.network import certify_network
from spikecert.errors import SpecError
from spikecert.simulate.network import network_window, simulate_network
from spikecert.spec.network import load_network_spec

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def ring():
    net = load_network_spec(ROOT / "examples" / "ring_6.toml")
    cert = certify_network(net)
    return net, cert, simulate_network(net, cert, horizon=10.0)


def test_the_ring_runs_sound_below_both_bounds(ring):
    net, cert, run = ring
    assert run.sound and run.violations == () and run.stopped is None
    assert run.window == network_window(10.0) == (9.0, 10.0)
    for k in range(6):
        sup = float(run.state_sup[k][0])
        # X(0) = 0 and a disturbance of amplitude 0.3: the agents move, well inside 0.2876 (monolithic)
        assert 0.05 < sup < float(cert.monolithic.state_bound[k][0]) < float(cert.state_bound[k][0])
        assert float(run.state_late[k][0]) <= sup
    spikes = [int(s.sum()) for s in run.spikes]
    assert len(spikes) == 6 and all(s > 0 for s in spikes)
    for i in range(6):
        assert np.all(run.min_interspike[i] >= cert.monolithic.loop_dwell_time[i])
        assert np.all(run.min_interspike[i] >= cert.dwell_time[i])


def test_the_agents_figures_are_the_stacked_loops_own(ring):
    """Agent k's sup is the sup of the k-th plant state of the one simulated loop: the same
    run through simulate_one by hand gives the same record maximum."""
    from spikecert.simulate import simulate_one

    net, _cert, run = ring
    traj = simulate_one(net.as_closed_loop().loop, np.zeros(6), horizon=10.0, window=(9.0, 10.0), n_record=20001)
    rec = np.abs(traj.x_p).max(axis=0)
    for k in range(6):
        assert rec[k] <= run.state_sup[k][0] <= rec[k] + 1e-3  # the event states can only add to the record's sup
    assert int(traj.spike_counts.sum()) == sum(int(s.sum()) for s in run.spikes)


def test_a_bound_below_the_measured_state_is_unsound(ring):
    net, cert, run = ring
    low = tuple(0.5 * s for s in run.state_sup)
    bad = dataclasses.replace(cert, state_bound=low)
    r = simulate_network(net, bad, horizon=10.0)
    assert not r.sound and {(v.what, v.route) for v in r.violations} == {("state", "compositional")}
    assert len(r.violations) == 6 and r.violations[0].bound == pytest.approx(0.5 * r.violations[0].measured)
    mono = dataclasses.replace(cert.monolithic, state_bound=low)
    r = simulate_network(net, dataclasses.replace(cert, monolithic=mono), horizon=10.0)
    assert {(v.what, v.route) for v in r.violations} == {("state", "monolithic")}
    assert r.to_dict()["verdict"] == "unsound"


def test_a_dwell_time_above_the_measured_gap_is_unsound(ring):
    net, cert, run = ring
    long = tuple(np.full_like(d, 10.0) for d in cert.dwell_time)  # no neuron fires twice within 10 s: beaten
    r = simulate_network(net, dataclasses.replace(cert, dwell_time=long), horizon=10.0)
    assert not r.sound and {v.what for v in r.violations} == {"dwell_time"}
    assert all(v.measured < 10.0 for v in r.violations)
    mono = dataclasses.replace(cert.monolithic, loop_dwell_time=long)
    r = simulate_network(net, dataclasses.replace(cert, monolithic=mono), horizon=10.0)
    assert {v.route for v in r.violations} == {"loop certificate"}


def test_without_bounds_nothing_is_called_sound():
    net = load_network_spec(ROOT / "examples" / "failing" / "ring_6_rho_ge_1.toml")
    run = simulate_network(net, certify_network(net), horizon=1.0)
    assert not run.bounded and not run.sound and run.violations == ()
    assert run.to_dict()["verdict"] == "no_bounds"


@pytest.mark.parametrize("horizon", [0.0, -1.0, float("inf"), float("nan")])
def test_a_bad_horizon_is_refused(ring, horizon):
    net, cert, _run = ring
    with pytest.raises(SpecError, match="--horizon: is not a positive number of seconds"):
        simulate_network(net, cert, horizon=horizon)


def test_the_zeno_guard_sits_above_every_certified_rate(ring, monkeypatch):
    """A run the certificates hold never trips the guard: its rate is raised to
    ZENO_GUARD_SAFETY / the least dwell time when that is higher than the options' rate."""
    import spikecert.simulate.network as module
    from spikecert.simulate import SimulationOptions
    from spikecert.simulate.cases import ZENO_GUARD_SAFETY

    net, cert, _run = ring
    seen = []
    real = module.simulate_one
    monkeypatch.setattr(module, "simulate_one", lambda *a, **kw: seen.append(kw["options"]) or real(*a, **kw))
    simulate_network(net, cert, horizon=0.5, options=SimulationOptions(max_spike_rate=1.0))
    least = min(float(d.min()) for d in cert.dwell_time + cert.monolithic.loop_dwell_time)
    assert seen[0].max_spike_rate == pytest.approx(ZENO_GUARD_SAFETY / least)  # 4 / 0.1509
    simulate_network(net, cert, horizon=0.5)
    assert seen[1].max_spike_rate == SimulationOptions().max_spike_rate  # 1e6 is above it already


def test_the_disagreement_is_measured_and_held_to_both_bounds(ring):
    """|x_k - x_mean| measured on the run (THEORY 10.6): below the monolithic 0.3539 and the
    compositional 0.552; a disagreement bound below it is caught."""
    net, cert, run = ring
    for k in range(6):
        d = float(run.disagreement[k][0])
        assert 0 < d < float(cert.monolithic.disagreement[k][0]) < float(cert.disagreement[k][0])
    low = tuple(0.5 * d for d in run.disagreement)
    r = simulate_network(net, dataclasses.replace(cert, disagreement=low), horizon=10.0)
    assert {(v.what, v.route) for v in r.violations} == {("disagreement", "compositional")} and not r.sound
