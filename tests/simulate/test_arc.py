"""hybrid_arc: a trajectory as the hybrid arc (t, j, x) of the MATLAB HyEQ toolbox."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from simloops import open_loop

from spikecert.errors import SpecError
from spikecert.simulate import SimulationOptions, simulate_one
from spikecert.simulate.arc import HybridArc, hybrid_arc
from spikecert.spec import load_spec

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
HORIZON = 0.5


def _run(loop, x_p0, **kw):
    return simulate_one(loop, x_p0, horizon=HORIZON, window=(0.0, HORIZON), n_record=201,
                        record_state=True, record_events=True, **kw)


@pytest.fixture(scope="module", params=["cart_pendulum.toml", "cart_pendulum_both.toml"])
def closed(request):
    """A short spiking run of an example (sensor link only; both links), its loop and arc."""
    study = load_spec(EXAMPLES / request.param)
    sim = study.simulation
    loop = study.loops[0]
    tr = simulate_one(loop, sim.figure_initial_condition, sim.x_f0, sim.x_c0, HORIZON, (0.0, HORIZON),
                      n_record=201, record_state=True, record_events=True)
    return loop, tr, hybrid_arc(tr)


def _spike_instants(tr) -> np.ndarray:
    return np.unique(np.concatenate([st for chan in tr.spike_times for st in chan]))


def _gamma(loop, tr, t: float) -> np.ndarray:
    """Signed amplitudes of the neurons that fired at t (per channel of the stacked encoder)."""
    amp = np.asarray(loop.lower().spike_encoder.amplitudes, float)
    return np.array([amp[i, 0] * np.count_nonzero(chan[0] == t) - amp[i, 1] * np.count_nonzero(chan[1] == t)
                     for i, chan in enumerate(tr.spike_times)])


def _check_domain(arc: HybridArc) -> None:
    dt, dj = np.diff(arc.t), np.diff(arc.j)
    assert arc.j.dtype == np.int64 and arc.j[0] == 0
    assert np.all(dt >= 0), "t decreases"
    assert set(np.unique(dj)) <= {0, 1}, "j steps by other than 0 or 1"
    assert np.all(dt[dj == 1] == 0), "a jump between samples at different times"
    assert np.all(dj[dt == 0] == 1), "two samples at one time without a jump between them"


def test_the_arc_is_on_a_hybrid_time_domain(closed):
    loop, tr, arc = closed
    _check_domain(arc)
    assert arc.x.shape == (arc.t.size, loop.lower().n)
    assert arc.t[0] == 0.0 and arc.t[-1] == HORIZON


def test_one_jump_per_distinct_spike_instant(closed):
    _loop, tr, arc = closed
    instants = _spike_instants(tr)
    assert instants.size > 3  # the run spikes: the test is not vacuous
    assert arc.n_jumps == instants.size == len(tr.events.t)
    np.testing.assert_array_equal(arc.t[arc.jump_indices()], instants)


def test_each_jump_is_the_jump_map_applied_to_the_spikes_at_that_instant(closed):
    loop, tr, arc = closed
    lowered = loop.lower()
    J = np.hstack([lk.raw_entry for lk in lowered.spiking])
    for k in arc.jump_indices():
        step = arc.x[k + 1] - arc.x[k]
        expected = J @ _gamma(loop, tr, arc.t[k])
        assert np.any(expected != 0)
        np.testing.assert_allclose(step, expected, rtol=1e-12, atol=1e-12 * np.max(np.abs(arc.x[k])))


def test_jumps_move_only_the_decoders_of_the_links(closed):
    loop, _tr, arc = closed
    lowered = loop.lower()
    moved = np.zeros(lowered.n, bool)
    for k in arc.jump_indices():
        moved |= arc.x[k + 1] != arc.x[k]
    decoders = np.zeros(lowered.n, bool)
    for name in ("x_g", "x_f"):
        decoders[arc.blocks[name]] = True
    assert moved.any() and not np.any(moved & ~decoders)
    if lowered.link("actuator").spiking:
        assert moved[arc.blocks["x_g"]].any()


def test_flow_samples_are_the_record_and_jump_samples_the_simulators_states(closed):
    _loop, tr, arc = closed
    jumps = arc.jump_indices()
    np.testing.assert_array_equal(arc.x[jumps], tr.events.x_minus)
    np.testing.assert_array_equal(arc.x[jumps + 1], tr.events.x_plus)
    flow = np.ones(arc.t.size, bool)
    flow[jumps] = flow[jumps + 1] = False
    idx = np.searchsorted(tr.times, arc.t[flow])
    np.testing.assert_array_equal(tr.times[idx], arc.t[flow])
    np.testing.assert_array_equal(arc.x[flow], tr.states[idx])
    np.testing.assert_array_equal(tr.states[:, arc.blocks["x_p"]], tr.x_p)
    assert arc.names[0] == "x_p[1]" and len(arc.names) == arc.x.shape[1]


def test_the_state_after_the_last_jump_flows_to_the_final_state(closed):
    _loop, tr, arc = closed
    np.testing.assert_allclose(arc.x[-1], tr.state_final, rtol=1e-9, atol=1e-9)


def test_neurons_firing_together_make_one_jump():
    """Two identical channels, each crossing its threshold at the same instants: every
    firing is two spikes and one jump of both decoder states."""
    loop = open_loop([0.3, 0.3], noise=(None, None), threshold=0.01, A_f=-np.eye(2), B_f=np.eye(2))
    tr = _run(loop, [0.0])
    arc = hybrid_arc(tr)
    _check_domain(arc)
    assert tr.n_spikes == 2 * arc.n_jumps and arc.n_jumps == _spike_instants(tr).size > 10
    for k in arc.jump_indices():
        np.testing.assert_allclose(arc.x[k + 1, arc.blocks["x_f"]] - arc.x[k, arc.blocks["x_f"]], [0.01, 0.01],
                                   rtol=1e-12)


def test_a_jump_at_t0_has_its_two_samples_at_zero():
    loop = open_loop([0.3], noise=(None,), threshold=0.01, initial_potential=[[0.01, 0.0]])
    arc = hybrid_arc(_run(loop, [0.0]))
    _check_domain(arc)
    assert arc.t[0] == arc.t[1] == 0.0 and list(arc.j[:3]) == [0, 1, 1]


def test_a_stopped_trajectory_ends_where_it_stopped():
    loop = open_loop([0.3], noise=(None,), threshold=0.01)
    tr = _run(loop, [0.0], options=SimulationOptions(max_spike_rate=1.0), on_zeno="record")
    assert tr.stopped is not None and tr.t_end < HORIZON
    arc = hybrid_arc(tr)
    _check_domain(arc)
    assert arc.t[-1] == tr.t_end and arc.n_jumps == len(tr.events.t)
    np.testing.assert_array_equal(arc.x[-1], tr.state_final)


def test_the_continuous_baseline_is_an_arc_without_jumps():
    study = load_spec(EXAMPLES / "cart_pendulum.toml")
    tr = simulate_one(study.loops[0], study.simulation.figure_initial_condition, horizon=HORIZON,
                      window=(0.0, HORIZON), n_record=51, continuous=True, record_state=True)
    arc = hybrid_arc(tr)
    assert arc.n_jumps == 0 and np.all(arc.j == 0)
    np.testing.assert_array_equal(arc.t, tr.times)
    np.testing.assert_array_equal(arc.x, tr.states)


def test_a_trajectory_without_the_whole_state_is_refused():
    loop = open_loop([0.3], noise=(None,), threshold=0.01)
    tr = simulate_one(loop, [0.0], horizon=HORIZON, window=(0.0, HORIZON), n_record=11)
    with pytest.raises(SpecError, match="record_state=True"):
        hybrid_arc(tr)
    tr = simulate_one(loop, [0.0], horizon=HORIZON, window=(0.0, HORIZON), n_record=11, record_state=True,
                      record_events=False)
    with pytest.raises(SpecError, match="no jump records"):
        hybrid_arc(tr)
