"""The postpone refractory encoder simulated exactly (THEORY 9.1.1, 9.1.2, 9.9): the
compiled pair of spikecert.simulate._refractory, on THEORY 9's loop T.

Where the check refractory_never_binds passes, the window never binds (Theorem 9.1.2), so
the run is the ideal encoder's: the same spikes and the same states (the step control
stops at the window ends as well, so the states agree to the integrator's tolerance, not
bit for bit).  Where it fails (tau_r = 0.1 s, ten times the largest tau_r that passes),
from the worst initial states the check allows the window binds: spikes postponed to a
window's end, exactly tau_r after the last; the independent judge of theory/sec9 (which
shares no code with spikecert) counts the same spikes.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from spikecert.certify import certify
from spikecert.simulate import simulate_one
from spikecert.spec import load_spec

ROOT = Path(__file__).resolve().parents[2]
LOOP_T = ROOT / "tests" / "certify" / "specs" / "refractory_loop_t.toml"
KEYS = 'refractory = 0.01\nrefractory_mode = "postpone"\n'
HORIZON = 3.0


def _loop(tmp_path: Path, tau: float | None):
    text = LOOP_T.read_text(encoding="utf-8")
    text = text.replace(KEYS, "" if tau is None else f'refractory = {tau!r}\nrefractory_mode = "postpone"\n', 1)
    path = tmp_path / f"t_{tau}.toml"
    path.write_text(text, encoding="utf-8")
    return load_spec(path)


def _run(study, x0):
    return simulate_one(study.loops[0], [x0], horizon=HORIZON, window=(HORIZON - 1, HORIZON))


def _binding(run, tau):
    """The inter-spike times equal to tau_r (a spike sent at a window's end), and the least."""
    gaps = np.concatenate([np.diff(run.spike_times[0][l]) for l in range(2)])
    return int(np.sum(np.abs(gaps - tau) <= 1e-12)), float(gaps.min())


@pytest.mark.slow  # compiles the kernel once more, specialized on the postpone pair (tens of seconds)
@pytest.mark.parametrize("x0", [1.0, -1.0, 0.5])
def test_where_the_check_passes_the_run_is_the_ideal_one(tmp_path, x0):
    tau = 0.01
    study = _loop(tmp_path, tau)
    check = next(c for c in certify(study).checks if c.id == "refractory_never_binds")
    assert check.status == "pass"
    ideal, mine = _run(_loop(tmp_path, None), x0), _run(study, x0)
    np.testing.assert_array_equal(mine.spike_counts, ideal.spike_counts)
    assert mine.n_spikes > 0
    np.testing.assert_allclose(mine.x_p, ideal.x_p, rtol=1e-9, atol=1e-9 * np.abs(ideal.x_p).max())
    for a, b in zip(mine.spike_times[0], ideal.spike_times[0]):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)
    assert _binding(mine, tau)[1] > tau  # no spike waited for a window's end


@pytest.mark.slow  # the same compiled kernel, and the judge's expm-per-event run (seconds)
@pytest.mark.parametrize("x0", [1.0, -1.0])
def test_where_the_check_fails_the_window_binds_and_the_judge_agrees(tmp_path, monkeypatch, x0):
    tau = 0.1
    study = _loop(tmp_path, tau)
    check = next(c for c in certify(study).checks if c.id == "refractory_never_binds")
    assert check.status == "fail"
    run = _run(study, x0)
    bound, least = _binding(run, tau)
    assert bound > 0 and least == pytest.approx(tau, rel=0, abs=1e-12)  # postponed to the window's end
    ideal = _run(_loop(tmp_path, None), x0)
    assert not np.array_equal(run.spike_counts, ideal.spike_counts)

    monkeypatch.syspath_prepend(str(ROOT / "theory" / "sec9"))
    monkeypatch.delitem(sys.modules, "judge", raising=False)
    from judge import Link, Sim

    A = np.array([[1.0, -4.0], [0.0, -20.0]])
    link = Link(S=np.array([[1.0, 0.0]]), s0=np.zeros(1), J=np.array([[0.0], [20.0]]), th=np.full((1, 2), 0.05),
                refractory=tau, mode="postpone")
    judged = Sim(A, [link], dist=[(np.array([1.0, 0.0]), 0.5, 3.0, -math.pi / 2)], n_p=1).run(
        np.array([x0, 0.0]), HORIZON)
    np.testing.assert_array_equal(run.spike_counts, judged["counts"][0])
    np.testing.assert_allclose(run.x_p[-1], judged["Z"][:1], rtol=1e-6, atol=1e-9)


def test_the_reference_simulator_refuses_a_refractory_encoder_rather_than_simulate_it_as_ideal(tmp_path):
    from spikecert.errors import SimulationError
    from spikecert.simulate.reference import reference_simulate

    with pytest.raises(SimulationError, match="no refractory windows"):
        reference_simulate(_loop(tmp_path, 0.01).loops[0], [1.0], [0.0], [], 0.1)
    ideal = reference_simulate(_loop(tmp_path, 0.0).loops[0], [1.0], [0.0], [], 0.1)  # tau_r = 0 is the ideal one
    assert ideal is not None
