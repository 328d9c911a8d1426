"""The clamp refractory encoder simulated exactly (THEORY 9.1.1, 9.1.4, 9.9): the compiled
pair of spikecert.simulate._refractory, on THEORY 9's loop T at tau_r = 5 and 10 ms (the
rows of 9.11), and 50 ms.

After a spike the potential is held at 0 for tau_r and the charge arriving then is lost,
so the run is not the ideal one (from x(0) = +-1 the final states differ by 0.05 or more);
the independent judge of theory/sec9 (which shares no code with spikecert) counts the same
spikes and ends in the same state.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from spikecert.simulate import simulate_one
from spikecert.spec import load_spec

ROOT = Path(__file__).resolve().parents[2]
LOOP_T = ROOT / "tests" / "certify" / "specs" / "refractory_loop_t.toml"
KEYS = 'refractory = 0.01\nrefractory_mode = "postpone"\n'
HORIZON = 3.0


def _loop(tmp_path: Path, tau: float | None, mode: str = "clamp"):
    text = LOOP_T.read_text(encoding="utf-8")
    text = text.replace(KEYS, "" if tau is None else f'refractory = {tau!r}\nrefractory_mode = "{mode}"\n', 1)
    path = tmp_path / f"t_{tau}_{mode}.toml"
    path.write_text(text, encoding="utf-8")
    return load_spec(path).loops[0]


def _run(loop, x0):
    return simulate_one(loop, [x0], horizon=HORIZON, window=(HORIZON - 1, HORIZON))


def _judge(monkeypatch, tau, x0):
    monkeypatch.syspath_prepend(str(ROOT / "theory" / "sec9"))
    monkeypatch.delitem(sys.modules, "judge", raising=False)
    from judge import Link, Sim

    A = np.array([[1.0, -4.0], [0.0, -20.0]])
    link = Link(S=np.array([[1.0, 0.0]]), s0=np.zeros(1), J=np.array([[0.0], [20.0]]), th=np.full((1, 2), 0.05),
                refractory=tau, mode="clamp")
    return Sim(A, [link], dist=[(np.array([1.0, 0.0]), 0.5, 3.0, -math.pi / 2)], n_p=1).run(
        np.array([x0, 0.0]), HORIZON)


def test_a_clamp_spec_is_the_clamp_kind_with_its_pair(tmp_path):
    from spikecert.model.encoders import ClampedIntegrateAndFire
    from spikecert.simulate._refractory import CLAMP_PAIR
    from spikecert.simulate.simulator import KERNEL_ENCODERS

    enc = _loop(tmp_path, 0.005).spike_encoder
    assert type(enc) is ClampedIntegrateAndFire and enc.mode == "clamp"
    assert KERNEL_ENCODERS[enc.kernel_code] is CLAMP_PAIR
    np.testing.assert_allclose(enc.dwell_time(np.array([2.0]), np.array([0.5])), [[0.005 + 0.025, 0.005 + 0.1]])


@pytest.mark.slow  # compiles the kernel once more, specialized on the clamp pair (tens of seconds)
@pytest.mark.parametrize("tau", [0.005, 0.01, 0.05])
@pytest.mark.parametrize("x0", [1.0, -1.0])
def test_the_clamp_run_is_the_judges(tmp_path, monkeypatch, tau, x0):
    run = _run(_loop(tmp_path, tau), x0)
    judged = _judge(monkeypatch, tau, x0)
    np.testing.assert_array_equal(run.spike_counts, judged["counts"][0])
    np.testing.assert_allclose(run.x_p[-1], judged["Z"][:1], rtol=1e-6, atol=1e-9)
    ideal = _run(_loop(tmp_path, None), x0)
    assert abs(run.x_p[-1][0] - ideal.x_p[-1][0]) > 0.005  # the lost charge changed the trajectory
    for l in range(2):  # a neuron's spikes: at least tau_r apart (held at 0, then charged to Delta)
        assert np.all(np.diff(run.spike_times[0][l]) > tau)


def test_the_reference_simulator_refuses_a_clamp_encoder_rather_than_simulate_it_as_ideal(tmp_path):
    from spikecert.errors import SimulationError
    from spikecert.simulate.reference import reference_simulate

    with pytest.raises(SimulationError, match="no refractory windows"):
        reference_simulate(_loop(tmp_path, 0.005), [1.0], [0.0], [], 0.1)


@pytest.mark.slow  # the clamp pair's compiled kernel (tens of seconds when cold), 4 runs of 10 s
@pytest.mark.parametrize("x0", [0.6, -0.6])
@pytest.mark.parametrize("xi_frac", [0.0, 0.99])
def test_a_certified_clamp_loop_from_the_edge_of_its_initial_set_beats_no_bound(tmp_path, x0, xi_frac):
    """Loop T at tau_r = 5 ms, certified for |x(0)| <= 0.6 (its certified radius is 0.63):
    from x(0) on the edge, potentials at 0 or near their thresholds (the spec's, which the
    box accounts for), the run stays below the all-time bound on |x| and the envelope, its
    late maximum below the ultimate bound, its inter-spike times above tau_r + Delta / Y."""
    from spikecert.certify import certify

    text = LOOP_T.read_text(encoding="utf-8").replace(
        KEYS, f'refractory = 0.005\nrefractory_mode = "clamp"\ninitial_potential = {xi_frac!r}\n', 1)
    text = text.replace("initial_conditions = [[1], [-1], [0.5], [-0.5]]", "initial_conditions = [[0.6], [-0.6]]")
    path = tmp_path / "edge.toml"
    path.write_text(text, encoding="utf-8")
    study = load_spec(path)
    cert = certify(study)
    assert cert.certified, [(c.id, c.detail) for c in cert.checks if c.status == "fail"]
    (entry,) = [b for b in cert.bounds if not b.continuous]
    lost = entry.details.ebox.lost_charge
    horizon = 10.0
    run = simulate_one(study.loops[0], [x0], horizon=horizon, window=(8.0, horizon), envelope=entry.envelope)
    assert run.n_spikes > 0
    assert np.abs(run.x_p).max() <= lost.y_all[0]  # S = C_xp = x: the all-time fixed point bounds x itself
    assert run.envelope.min_margin >= 0
    assert run.window_max_norm <= entry.ultimate_bound_xp
    for l in range(2):
        gaps = np.diff(run.spike_times[0][l])
        assert gaps.size == 0 or gaps.min() >= np.asarray(entry.dwell_time_from_t0)[0, l]


@pytest.mark.slow  # the clamp pair's compiled kernel, 2 runs of 10 s
@pytest.mark.parametrize("x0", [0.5, -0.5])
def test_a_certified_offset_clamp_loop_from_the_edge_beats_no_bound(tmp_path, x0):
    """Loop O (y = x + 1: the positive neuron fires steadily and loses 9 % of the charge) at
    5 ms, certified for |x(0)| <= 0.5 with the filter at rest (radius 0.50): the run from the
    edge stays in its envelope and below the ultimate bound late, its spikes tau_r + Delta / Y
    apart at least."""
    from spikecert.certify import certify

    text = LOOP_T.read_text(encoding="utf-8").replace(KEYS, 'refractory = 0.005\nrefractory_mode = "clamp"\n', 1)
    text = text.replace("C = [[1]]\n", "C = [[1]]\ny0 = [1]\n", 1).replace("D = [[-4]]\n", "D = [[-4]]\nu0 = [4]\n", 1)
    text = text.replace("initial_conditions = [[1], [-1], [0.5], [-0.5]]",
                        "initial_conditions = [[0.5], [-0.5]]\nx_f0 = 1")
    path = tmp_path / "offset.toml"
    path.write_text(text, encoding="utf-8")
    study = load_spec(path)
    cert = certify(study)
    assert cert.certified
    (entry,) = [b for b in cert.bounds if not b.continuous]
    run = simulate_one(study.loops[0], [x0], x_f0=[1.0], horizon=10.0, window=(8.0, 10.0), envelope=entry.envelope)
    assert run.n_spikes > 0 and run.envelope.min_margin >= 0
    assert np.abs(run.x_p).max() <= entry.details.ebox.lost_charge.y_all[0]
    assert run.window_max_norm <= entry.ultimate_bound_xp
    gaps = np.diff(run.spike_times[0][0])
    assert gaps.min() >= np.asarray(entry.dwell_time_from_t0)[0, 0]
