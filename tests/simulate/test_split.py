"""The closed-form split of exogenous sinusoids (issue 28): the kernel integrates
z = s - s_p(t), s_p the periodic response of the linear part to the sinusoids that enter
the ODE, and every observation of the state sees s = z + s_p(t).

Each test compares the split path against today's (``SPLIT_MAX_COND`` below 1: no
sinusoid is split) on the same loop: the same spike counts, spike times, records and final
states to a fraction of the tolerances, with fewer steps."""

from __future__ import annotations

import math

import numpy as np
import pytest
from simloops import manipulator_ics, manipulator_loop
from test_soundness_links import random_loop

from spikecert.expr import parse_expr
from spikecert.model import ClosedLoop, Decoder, Encoder, LTIController, Plant, Signal
from spikecert.simulate import _assemble, simulate_batch, simulate_one
from spikecert.simulate.simulator import SimulationOptions, _assembled, largest_step
from spikecert.spec import load_spec

#: States of the two paths agree to this, relative to the largest component (both are
#: integrated to rtol 1e-9; the split one of a smoother ODE).
STATE_RTOL = 1e-8


def _unsplit(monkeypatch: pytest.MonkeyPatch) -> None:
    """Today's path: no condition number is below 1, so no sinusoid is split off."""
    monkeypatch.setattr(_assemble, "SPLIT_MAX_COND", 0.5)


def _close(a: np.ndarray, b: np.ndarray, rtol: float = STATE_RTOL) -> float:
    """The largest difference of a and b relative to their largest component (asserted <= rtol)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = max(np.abs(a).max(), np.abs(b).max(), 1e-300)
    worst = float(np.abs(a - b).max() / scale)
    assert worst <= rtol, f"differ by {worst:.3g} relative (> {rtol:g})"
    return worst


def _both_paths(monkeypatch, run):
    split = run()
    with monkeypatch.context() as m:
        _unsplit(m)
        today = run()
    return split, today


def test_the_reference_baselines_noise_no_longer_caps_the_step(monkeypatch):
    """The 500 Hz noise of the reference example capped the baseline's step at 1/(8 f) =
    2.5e-4 s (40 000 steps in 10 s); split off, the step is limited only by what its
    forcing through phi may add to a step (atol / F_q = 1.5e-3 s here, the 20 Hz sinusoid
    resolved at 1/(8 f) = 6.25e-3 s), and the trajectory is today's."""
    loop = manipulator_loop(1.0)
    options = SimulationOptions()
    asm = _assembled(loop.lower(), True, options)
    assert asm.n_split == 3 and asm.n_kept == 0
    assert largest_step(loop, True, options) == pytest.approx(1.5128613990478118e-3, rel=1e-9)
    ics = manipulator_ics(3)[[0, 4, 7]]
    split, today = _both_paths(monkeypatch, lambda: simulate_batch(loop, ics, horizon=2.0, window=(1.8, 2.0),
                                                                    continuous=True, workers=1,
                                                                    envelope=(1.0, 0.5, 0.05)))
    steps = [t.n_steps for t in split.kept]
    assert max(steps) < 0.2 * min(t.n_steps for t in today.kept)
    for a, b in zip(split.final_states, today.final_states):
        _close(a, b)
    for a, b in zip(split.kept, today.kept):  # the records are of s, not of z
        _close(a.x_p, b.x_p)
    # The window max and the envelope margin are sampled at other instants (a grid as
    # dense as today's steps, Assembled.observe_dt): equal to the sampling of the 20 Hz
    # ripple (1.7e-3 in x_4), not to the states' tolerance; a margin or max of z alone,
    # without s_p, would be off by about that ripple.
    assert _assembled(loop.lower(), True, options).observe_dt == pytest.approx(2.5e-4, rel=1e-12)
    np.testing.assert_allclose(split.window_max_norms, today.window_max_norms, rtol=1e-5)
    np.testing.assert_allclose(split.envelope_margins, today.envelope_margins, rtol=0, atol=2e-5)
    assert np.all(split.envelope_margins > 0)


def test_a_sinusoid_that_forces_the_nonlinearity_keeps_its_step_limit():
    """In the actuator variant the 500 Hz noise reaches phi (the controller's copy) at
    1e-5: the step that would let it add more than atol per step is not taken, the
    sinusoid stays resolved at 1/(8 f) although it is split off."""
    study = load_spec("examples/single_link_manipulator_actuator.toml")
    asm = _assembled(study.cases[0].loop.lower(), True, SimulationOptions())
    assert asm.n_split == 3
    assert asm.h_max == pytest.approx(1.0 / (8 * 500), rel=1e-12)


def test_a_resonant_sinusoid_is_not_split_and_keeps_its_step_limit():
    """(i omega I - M) singular: no closed-form periodic response, today's path (the
    sinusoid stays in the ODE with h <= 1/(8 f))."""
    omega = 2.0
    plant = Plant(A=[[0.0, 1.0], [-omega ** 2, 0.0]], B=[[0.0], [1.0]], C=[[1.0, 0.0]], y0=[0.0])
    loop = ClosedLoop(plant=plant, encoder=Encoder(thresholds=[[0.1, 0.1]]),
                      decoder=Decoder(A=[[-1.0]], B=[[1.0]], C=[[1.0]]),
                      controller=LTIController(A=np.zeros((0, 0)), B=np.zeros((0, 1)), C=np.zeros((1, 0)),
                                               D=[[0.0]]),
                      noise=Signal(expressions=(parse_expr(f"0.1*sin({omega}*t)"),), bounds=(None,)),
                      disturbance=Signal.zero(0))
    asm = _assembled(loop.lower(), True, SimulationOptions(max_step=10.0))
    assert asm.n_split == 0 and asm.n_kept == 1
    assert asm.h_max == pytest.approx(1.0 / (8 * omega / (2 * math.pi)), rel=1e-12)


@pytest.mark.parametrize("both", [False, True], ids=["actuator", "both"])
@pytest.mark.parametrize("case", range(4))
def test_the_split_path_is_todays_path_on_random_loops(monkeypatch, case, both):
    """Random spiking loops whose sensor noise (a sinusoid, or none) reaches the smooth
    state.  At the default tolerances: the same spike counts.  At tight ones (rtol 1e-13,
    where both paths are exact to their last digits): spike times to 1e-9 s, the jumps
    (states just before and after each), the records and the final states to
    ``STATE_RTOL``.  At the default tolerances the two paths differ by less than each
    differs from the tight run (up to 4e-6 s in spike times on case 1: a spike sequence
    amplifies the 1e-9 local errors of either path), so only the tight comparison pins
    the split's exactness."""
    loop, ics, desc = random_loop(case, both=both)
    low = loop.lower()
    x_f0, x_c0 = np.zeros(low.dims["n_f"]), np.zeros(low.dims["n_c"])
    asm = _assembled(low, False, SimulationOptions())
    has_noise = any(e is not None for e in loop.noise.expressions)
    assert (asm.n_split > 0) == (has_noise and bool(asm.ode.E_ext.any())), desc

    def run(options):
        return [simulate_one(loop, x0, x_f0, x_c0, horizon=3.0, window=(2.7, 3.0), n_record=301, options=options)
                for x0 in ics]

    split, today = _both_paths(monkeypatch, lambda: run(SimulationOptions()))
    for a, b in zip(split, today):
        np.testing.assert_array_equal(a.spike_counts, b.spike_counts, err_msg=desc)
    tight = SimulationOptions(rtol=1e-13, atol=1e-15)
    split, today = _both_paths(monkeypatch, lambda: run(tight))
    for a, b in zip(split, today):
        np.testing.assert_array_equal(a.spike_counts, b.spike_counts, err_msg=desc)
        for (a0, a1), (b0, b1) in zip(a.spike_times, b.spike_times):
            np.testing.assert_allclose(a0, b0, rtol=0, atol=1e-9, err_msg=desc)
            np.testing.assert_allclose(a1, b1, rtol=0, atol=1e-9, err_msg=desc)
        _close(a.state_final, b.state_final)
        _close(a.x_p, b.x_p)
        if a.events is not None and len(a.events.t):
            _close(a.events.x_minus, b.events.x_minus)
            _close(a.events.x_plus, b.events.x_plus)


def test_the_encoder_sees_the_split_response(monkeypatch):
    """A spiking sensor link whose noise also drives the smooth state (a disturbance
    through the plant, a sum of sinusoids): the encoder reads C_y (z + s_p), so the spikes
    are today's; an encoder that read C_y z alone would fire differently."""
    plant = Plant(A=[[-1.0]], B=[[1.0]], C=[[1.0]], y0=[0.0], F=[[1.0]])
    loop = ClosedLoop(plant=plant, encoder=Encoder(thresholds=[[0.01, 0.01]]),
                      decoder=Decoder(A=[[-5.0]], B=[[5.0]], C=[[1.0]]),
                      controller=LTIController(A=np.zeros((0, 0)), B=np.zeros((0, 1)), C=np.zeros((1, 0)),
                                               D=[[-0.5]]),
                      noise=Signal.zero(1),
                      disturbance=Signal(expressions=(parse_expr("8*sin(60*t) + 3*cos(310*t + 1)"),),
                                         bounds=(None,)))
    asm = _assembled(loop.lower(), False, SimulationOptions())
    assert asm.n_split == 2 and asm.h_max == 0.1
    def run(options):
        return simulate_one(loop, [0.3], horizon=2.0, window=(1.8, 2.0), options=options)

    split_run, today = _both_paths(monkeypatch, lambda: run(SimulationOptions()))
    assert today.n_spikes > 20
    np.testing.assert_array_equal(split_run.spike_counts, today.spike_counts)
    assert split_run.n_steps < today.n_steps / 3
    tight = SimulationOptions(rtol=1e-13, atol=1e-15)  # both exact to their last digits
    split_run, today = _both_paths(monkeypatch, lambda: run(tight))
    np.testing.assert_array_equal(split_run.spike_counts, today.spike_counts)
    _close(split_run.state_final, today.state_final)
    for (a0, a1), (b0, b1) in zip(split_run.spike_times, today.spike_times):
        np.testing.assert_allclose(a0, b0, rtol=0, atol=1e-9)
        np.testing.assert_allclose(a1, b1, rtol=0, atol=1e-9)
