"""The leaky integrate-and-fire encoder simulated exactly (THEORY 9.2, 9.9): the compiled
pair of spikecert.simulate._leaky on THEORY 9's loop T at a = 2, 10, 40.

The potentials follow xi' = -a xi + y^+- on each sign-constant piece (the kernel's
_advance_channel with EncoderModel.leak), and the first root of xi - Delta, no longer
monotone, is isolated by interval bisection.  Judged against the independent simulator of
theory/sec9 (exact matrix-exponential flows; shares no code with spikecert): the same
spike counts and final states; and against the certificate: from the worst states the spec
allows (xi(0) = 0.99 Delta on either neuron, x(0) = +-0.5) no bound is beaten.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from spikecert.certify import certify
from spikecert.errors import SimulationError
from spikecert.simulate import simulate_one
from spikecert.spec import load_spec

ROOT = Path(__file__).resolve().parents[2]
LOOP_T = ROOT / "tests" / "certify" / "specs" / "leaky_loop_t.toml"
DELTA = 0.05
HORIZON = 3.0


def _study(tmp_path: Path, leak: float, xi0: str = "[[0.9, 0]]"):
    text = LOOP_T.read_text(encoding="utf-8").replace("leak = 2.0", f"leak = {leak!r}", 1)
    text = text.replace("initial_potential = [[0.9, 0]]", f"initial_potential = {xi0}", 1)
    path = tmp_path / f"t_{leak}.toml"
    path.write_text(text, encoding="utf-8")
    return load_spec(path)


def _judge(monkeypatch, leak: float, xi0, x0: float, horizon: float):
    monkeypatch.syspath_prepend(str(ROOT / "theory" / "sec9"))
    monkeypatch.delitem(sys.modules, "judge", raising=False)
    from judge import Link, Sim

    A = np.array([[1.0, -4.0], [0.0, -20.0]])  # the judge's x_f jumps at spikes (J)
    link = Link(S=np.array([[1.0, 0.0]]), s0=np.zeros(1), J=np.array([[0.0], [20.0]]), th=np.full((1, 2), DELTA),
                leak=leak, xi0=DELTA * np.asarray(xi0, dtype=float))
    # hsub 2e-4: at the judge's default 2e-3 its bracketing misses a crossing's exact time on
    # a = 40 (its final x differs from its own finer run by 1.6e-5; spikecert's by 3e-10)
    return Sim(A, [link], dist=[(np.array([1.0, 0.0]), 0.5, 3.0, -math.pi / 2)], n_p=1, hsub=2e-4).run(
        np.array([x0, 0.0]), horizon)


@pytest.mark.slow  # compiles the kernel once more, specialized on the leaky pair (tens of seconds)
@pytest.mark.parametrize("leak", [2.0, 10.0, 40.0])
def test_the_spike_counts_and_states_are_the_judges(tmp_path, monkeypatch, leak):
    for xi0 in ([[0.99, 0]], [[0, 0.99]]):
        study = _study(tmp_path, leak, str(xi0))
        for x0 in (0.5, -0.5):
            run = simulate_one(study.loops[0], [x0], horizon=HORIZON, window=(HORIZON - 1, HORIZON))
            judged = _judge(monkeypatch, leak, xi0, x0, HORIZON)
            np.testing.assert_array_equal(run.spike_counts, judged["counts"][0])
            np.testing.assert_allclose(run.x_p[-1], judged["Z"][:1], rtol=1e-7, atol=1e-9)
            assert run.spike_counts.sum() > 0


@pytest.mark.slow  # the leaky pair's kernel, as above
@pytest.mark.parametrize("leak", [2.0, 10.0, 40.0])
def test_no_certified_bound_is_beaten_from_the_worst_states(tmp_path, leak):
    """xi(0) = 0.99 Delta (the sup|K| |Xi(0)| term at nearly its largest), x(0) = +-0.5 (the
    spec's initial set), 10 s: |x| within the all-time bound, late |x| within the limsup
    bound, no inter-spike time below the dwell time from t = 0; the simulator's own check of
    the envelope passes."""
    horizon = 10.0
    for xi0 in ("[[0.99, 0]]", "[[0, 0.99]]"):
        study = _study(tmp_path, leak, xi0)
        cert = certify(study)
        assert cert.certified
        (entry,) = [b for b in cert.bounds if not b.continuous]
        reach = float(entry.tight.ebox.y_reach_all[0])
        dwell = float(np.min(entry.dwell_time_from_t0))
        for x0 in (0.5, -0.5):
            whole = simulate_one(study.loops[0], [x0], horizon=horizon, window=(0.0, horizon),
                                 envelope=entry.envelope)
            late = simulate_one(study.loops[0], [x0], horizon=horizon, window=(6.0, horizon))
            assert 0.5 <= whole.window_max_norm <= reach
            assert late.window_max_norm <= entry.ultimate_bound_xp
            gaps = np.concatenate([np.diff(whole.spike_times[0][lo]) for lo in range(2)])
            assert gaps.size and float(gaps.min()) >= dwell
            assert whole.envelope is not None and whole.envelope.min_margin >= 0


def test_generic_noise_on_a_leaky_channel_is_refused(tmp_path):
    text = LOOP_T.read_text(encoding="utf-8") + '\n[noise]\nsignals = ["0.01*tanh(t)"]\n'
    path = tmp_path / "noisy.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(SimulationError, match="leaky encoder"):
        simulate_one(load_spec(path).loops[0], [0.5], horizon=0.1, window=(0.0, 0.1))


def test_the_reference_simulator_refuses_a_leaky_encoder_rather_than_simulate_it_as_ideal(tmp_path):
    from spikecert.simulate.reference import reference_simulate

    with pytest.raises(SimulationError, match="leaky"):
        reference_simulate(_study(tmp_path, 2.0).loops[0], [0.5], [0.0], [], horizon=0.1)
