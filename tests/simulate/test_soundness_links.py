"""Soundness of the certified bounds with a spiking actuator link, alone or with a
spiking sensor link (THEORY section 7), against the exact hybrid simulator; and the
simulator against the independent scipy reference on these configurations.

Random LTI loops: 1-2 plant states, one input, one output, a first-order actuator
filter x_g' = -a_g x_g + b_g u_s, u = x_g, and either a direct sensor (the controller
reads y) or a spiking sensor link with a first-order decoder; the controller is the
observer-based design of section 5 on the series pair, or a first-order LTI controller.
Each loop is certified for its initial conditions and simulated from them (spiking and
baseline): no trajectory may leave the certified envelope family at any recorded
instant, the late window may not exceed the ultimate bound plus the rigorous LTI
transient allowance (as in test_soundness.py), and no inter-spike gap of any neuron of
either link may be below the certified dwell time valid from t = 0.  The worst
measured/bound ratios are printed at the end of the module.  The suite runs 24 loops per
configuration (4 initial conditions each, spiking and baseline: 384 trajectories); set
SPIKECERT_SOUNDNESS_LINKS for more.
"""

from __future__ import annotations

import os

import numpy as np
import pytest
from scipy.linalg import expm
from tiers import seeds
from worst_ratios import WorstRatios

from spikecert.certify import certify
from spikecert.design import design_observer_controller
from spikecert.errors import DesignError
from spikecert.expr import parse_expr
from spikecert.linalg import spectral_abscissa
from spikecert.model import (
    ActuatorLink,
    ClosedLoop,
    Decoder,
    Encoder,
    LTIController,
    Plant,
    Signal,
    SimulationSettings,
    Study,
)
from spikecert.simulate import simulate_batch, simulate_one
from spikecert.simulate.reference import reference_simulate
from spikecert.simulate.simulator import SimulationOptions
from spikecert.spec import load_spec

SIM_REL = 1e-7
#: Random loops per configuration; more offline: SPIKECERT_SOUNDNESS_LINKS=200 pytest this file.
N_RANDOM = int(os.environ.get("SPIKECERT_SOUNDNESS_LINKS", "24"))
#: Largest transient growth max_t ||exp(A t)|| of a random closed loop (see random_loop).
GROWTH_MAX = 150.0
# kind -> (worst measured / bound, case label); printed by the module fixture below.
RATIOS = WorstRatios("soundness (actuator / both links): worst measured / certified bound (1 = tight)")
_note = RATIOS.note


@pytest.fixture(scope="module", autouse=True)
def _print_worst_ratios(request):
    yield
    RATIOS.print_to(request)


def _sinusoid(rng: np.random.Generator) -> tuple[Signal, str]:
    if rng.random() < 0.3:
        return Signal.zero(1), "0"
    text = f"{rng.uniform(0.005, 0.05):.4f}*sin({rng.uniform(0.5, 10):.4f}*t)"
    return Signal(expressions=(parse_expr(text),), bounds=(None,)), text


def random_loop(case: int, *, both: bool) -> tuple[ClosedLoop, np.ndarray, str]:
    """A random certified-looking LTI loop with a spiking actuator link (and, with
    ``both``, a spiking sensor link), closed loop Hurwitz with margin > 0.3."""
    rng = np.random.default_rng([20261217, case, int(both)])
    n_p = int(rng.integers(1, 3))
    a_g = float(rng.uniform(2, 30))
    g = Decoder(A=[[-a_g]], B=[[a_g * float(rng.uniform(0.5, 2))]], C=[[1.0]])
    d_u = float(np.exp(rng.uniform(np.log(1e-3), np.log(1e-1))))
    act_enc = Encoder(thresholds=[[d_u, d_u]], initial_potential=rng.uniform(0, 1, size=(1, 2)) * d_u)
    sensor_enc = sensor_dec = None
    if both:
        a_f = float(rng.uniform(1, 20))
        sensor_dec = Decoder(A=[[-a_f]], B=[[a_f]], C=[[1.0]])
        d_y = float(np.exp(rng.uniform(np.log(1e-3), np.log(1e-1))))
        sensor_enc = Encoder(thresholds=[[d_y, d_y]], initial_potential=rng.uniform(0, 1, size=(1, 2)) * d_y)
    noise, noise_txt = _sinusoid(rng)
    kind = "observer" if rng.random() < 0.6 else "first-order"
    for attempt in range(20_000):
        if attempt and attempt % 2000 == 0:  # this kind rarely closes a tame loop on these plants: switch
            kind = "observer" if kind == "first-order" else "first-order"
        if attempt % 50 == 0:
            plant = Plant(A=rng.normal(size=(n_p, n_p)), B=rng.normal(size=(n_p, 1)), C=rng.normal(size=(1, n_p)))
        n_aug = n_p + 1 + (1 if both else 0)
        if kind == "observer":
            try:
                ctrl = design_observer_controller(plant, sensor_dec, list(-rng.uniform(0.5, 4, size=n_aug)),
                                                  list(-rng.uniform(0.5, 6, size=n_aug)), actuator=g)
            except DesignError:
                continue
            if np.linalg.norm(ctrl.L) > 1e3 or np.linalg.norm(ctrl.K) > 1e2:
                continue
        else:
            ctrl = LTIController(A=[[-rng.uniform(0.5, 10)]], B=rng.normal(size=(1, 1)),
                                 C=rng.normal(size=(1, 1)) * 3, D=rng.normal(size=(1, 1)) * 3)
        loop = ClosedLoop(plant=plant, encoder=sensor_enc, decoder=sensor_dec, controller=ctrl, noise=noise,
                          disturbance=Signal.zero(0), actuator=ActuatorLink(encoder=act_enc, decoder=g),
                          name=f"random {'both' if both else 'actuator'} #{case}")
        A = loop.lower().linear_blocks()["A"]
        # Hurwitz with a margin, and not so non-normal that the spike rates (genuine: with a
        # transient growth of 600 they reach 1e7/s, as certified) trip the simulator's Zeno guard.
        alpha = -spectral_abscissa(A)
        if alpha > 0.3 and max(np.linalg.norm(expm(A * t), 2) for t in np.linspace(0, 5 / alpha, 25)) < GROWTH_MAX:
            break
    else:  # pragma: no cover - deterministic generator
        raise AssertionError(f"case {case}: no Hurwitz loop drawn")
    ics = np.vstack([np.zeros(n_p), 0.05 * rng.normal(size=n_p), rng.normal(size=n_p),
                     0.3 * rng.normal(size=n_p)])
    desc = (f"{loop.name}: n_p={n_p} {kind} a_g={a_g:.3g} Delta_u={d_u:.3g}"
            + (f" Delta_y={sensor_enc.thresholds[0, 0]:.3g}" if sensor_enc is not None else "") + f" noise={noise_txt}")
    return loop, ics, desc


def _steady_state_x0(loop: ClosedLoop) -> float:
    blk = loop.lower().linear_blocks()
    A, B = blk["A"], blk["B_w"]
    x0 = np.zeros(A.shape[0])
    for j, expr in enumerate(loop.noise.expressions):
        if expr is None:
            continue
        for a, w, ph in expr.sinusoids("t"):
            x0 += (np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, B[:, j]) * a * np.exp(1j * ph)).real
    return float(np.linalg.norm(x0))


def validate(loop: ClosedLoop, ics: np.ndarray, label: str) -> None:
    """Certify ``loop`` for ``ics`` and check every bound against the simulations."""
    low = loop.lower()
    x_f0, x_c0 = np.zeros(low.dims["n_f"]), np.zeros(low.dims["n_c"])
    alpha = -spectral_abscissa(low.linear_blocks()["A"])
    T = float(np.clip(40.0 / alpha, 10.0, 60.0))
    t_late = 0.75 * T
    study = Study(name=loop.name, loops=(loop,),
                  simulation=SimulationSettings(horizon=T, window=(t_late, T), initial_conditions=ics,
                                                x_f0=x_f0, x_c0=x_c0))
    cert = certify(study)
    assert cert.certified and cert.bounds_certified, f"{label}: {[c.id for c in cert.failed()]}"
    ids = [c.id for c in cert.checks]
    assert "actuator.decoder_hurwitz" in ids and "actuator.amplitude_threshold" in ids
    X0 = np.array([np.linalg.norm(low.deviation(x, x_f0, x_c0)) for x in ics])
    x_ss0 = _steady_state_x0(loop)
    th = loop.spike_encoder.thresholds
    for continuous, bound in ((False, cert.bounds[1]), (True, cert.bounds[0])):
        what = "baseline" if continuous else "spiking"
        env = bound.envelope
        batch = simulate_batch(loop, ics, x_f0, x_c0, T, (t_late, T), continuous=continuous, envelope=env,
                               n_record=2001)
        assert batch.envelope_violations == 0, f"{label} ({what}): worst margin {batch.worst_margin:.3g}"
        round_off = 1e-14 * (1 + X0.max() + np.linalg.norm(low.x_eq))
        assert batch.worst_margin >= -round_off, f"{label} ({what}): envelope exceeded by {-batch.worst_margin:.3g}"
        for tr, x0 in zip(batch.trajectories, X0):
            allowed = env.at(tr.times, x0)
            resolved = allowed > 1e-9 * allowed[0]
            if resolved.any():  # (a start at the target with b = 0 leaves nothing to compare)
                _note(f"envelope ({what})", float(np.max(tr.x_p_norm[resolved] / allowed[resolved])), label)
        allowance = float(env.at(t_late, X0.max() + x_ss0)) - env.b
        ult = bound.ultimate_bound_xp
        late = batch.worst_window_max_norm
        assert late <= (ult + allowance) * (1 + SIM_REL), (
            f"{label} ({what}): late max {late:.6g} > ultimate {ult:.6g} + allowance {allowance:.3g}")
        if ult > 0:
            _note(f"ultimate bound ({what})", late / (ult + allowance), label)
        if continuous:
            continue
        isi0 = np.asarray(bound.dwell_time_from_t0, float)
        assert isi0.shape == th.shape
        for tr in batch.trajectories:
            for i in range(th.shape[0]):
                for lo in range(2):
                    st = np.asarray(tr.spike_times[i][lo])
                    if st.size >= 2:
                        gap = float(np.diff(st).min())
                        assert gap >= isi0[i, lo] * (1 - SIM_REL), (
                            f"{label}: neuron ({i + 1},{lo + 1}) gap {gap:.6g} < certified {isi0[i, lo]:.6g}")
                        _note("inter-spike time from t = 0", isi0[i, lo] / gap, label)


@pytest.mark.parametrize("case", seeds(range(N_RANDOM), fast=(0, 1)))
def test_random_actuator_loop_never_beats_its_certificate(case):
    loop, ics, desc = random_loop(case, both=False)
    validate(loop, ics, desc)


@pytest.mark.parametrize("case", seeds(range(N_RANDOM), fast=(0, 2)))
def test_random_loop_with_both_links_never_beats_its_certificate(case):
    loop, ics, desc = random_loop(case, both=True)
    validate(loop, ics, desc)


# --------------------------------------------------------------------------- against the scipy reference


def _agree(loop: ClosedLoop, x_p0: np.ndarray, horizon: float) -> int:
    """The compiled simulator and the scipy reference agree on every neuron's spike count
    and times; returns the number of spikes compared."""
    low = loop.lower()
    x_f0, x_c0 = np.zeros(low.dims["n_f"]), np.zeros(low.dims["n_c"])
    tr = simulate_one(loop, x_p0, x_f0, x_c0, horizon=horizon, window=(0.9 * horizon, horizon),
                      options=SimulationOptions(rtol=1e-12, atol=1e-12))
    ref = reference_simulate(loop, x_p0, x_f0, x_c0, horizon)
    total = 0
    for i, (mine, theirs) in enumerate(zip(tr.spike_times, ref.spike_times)):
        for lo in range(2):
            assert len(mine[lo]) == len(theirs[lo]), f"neuron ({i + 1},{lo + 1}): {len(mine[lo])} vs {len(theirs[lo])}"
            if len(mine[lo]):
                assert np.max(np.abs(np.asarray(mine[lo]) - theirs[lo])) < 1e-6, f"neuron ({i + 1},{lo + 1})"
            total += len(mine[lo])
    # The states: a spike located 1e-7 s apart moves a fast filter state (A_g = -20, jumps
    # of 0.2) by about 1e-6 at the end, so the states get ten times the times' tolerance.
    np.testing.assert_allclose(tr.state_final, ref.state_final, rtol=0, atol=1e-5)
    return total


@pytest.mark.parametrize("both", [False, True], ids=["actuator", "both"])
@pytest.mark.parametrize("case", seeds(range(3), fast=(0, 2)))  # case 1 with both links: 24 s of scipy
def test_simulator_agrees_with_the_scipy_reference(case, both):
    loop, ics, _ = random_loop(case, both=both)
    assert _agree(loop, ics[2], 1.5) > 0


@pytest.mark.parametrize("name", ["cart_pendulum_actuator", "cart_pendulum_both"])
def test_bundled_example_agrees_with_the_scipy_reference(name, examples_dir):
    study = load_spec(examples_dir / f"{name}.toml")
    loop = study.loops[1]
    n = _agree(loop, study.simulation.figure_initial_condition, 2.0)
    assert n > 10


def test_interleaved_spikes_of_both_links_fire_as_one_jump_when_simultaneous():
    """A crossing of a sensor neuron and an actuator neuron at one instant is one jump:
    both potentials at threshold at t = 0 fire together, and the reference agrees."""
    loop, ics, _ = random_loop(0, both=True)
    enc_y, act = loop.encoder, loop.actuator
    assert enc_y is not None and act is not None and act.encoder is not None
    full_y = Encoder(thresholds=enc_y.thresholds, initial_potential=np.array([[1.0, 0.0]]) * enc_y.thresholds)
    full_u = Encoder(thresholds=act.encoder.thresholds,
                     initial_potential=np.array([[1.0, 0.0]]) * act.encoder.thresholds)
    loop = ClosedLoop(plant=loop.plant, encoder=full_y, decoder=loop.decoder, controller=loop.controller,
                      noise=loop.noise, disturbance=loop.disturbance, actuator=ActuatorLink(full_u, act.decoder))
    low = loop.lower()
    tr = simulate_one(loop, ics[1], np.zeros(low.dims["n_f"]), np.zeros(low.dims["n_c"]), horizon=1.0,
                      window=(0.5, 1.0))
    assert tr.spike_times[0][0][0] == 0.0 and tr.spike_times[1][0][0] == 0.0
    _agree(loop, ics[1], 1.0)


# --------------------------------------------------------------------------- the edges of the actuator checks


def _edge_loop(a_g: float, ratio: tuple[float, float] = (1.0, 1.0)) -> ClosedLoop:
    """A lightly damped oscillator driven through the actuator filter x_g' = a_g x_g + u_s
    (DC gain -1/a_g), by an observer on the series pair (poles placed for this a_g)."""
    plant = Plant(A=[[0.0, 1.0], [-2.0, -0.5]], B=[[0.0], [1.0]], C=[[1.0, 0.0]])
    g = Decoder(A=[[a_g]], B=[[1.0]], C=[[1.0]])
    ctrl = design_observer_controller(plant, None, [-1.0, -1.5, -2.0], [-3.0, -4.0, -5.0], actuator=g)
    d = 0.01
    enc = Encoder(thresholds=[[d, d]], amplitudes=[[d * ratio[0], d * ratio[1]]])
    return ClosedLoop(plant=plant, encoder=None, decoder=None, controller=ctrl, noise=Signal.zero(1),
                      disturbance=Signal.zero(0), actuator=ActuatorLink(enc, g), name=f"edge a_g = {a_g:g}")


def _status(loop: ClosedLoop, check_id: str) -> str:
    cert = certify(loop)
    return next(c.status for c in cert.checks if c.id == check_id)


def test_actuator_filter_at_the_hurwitz_edge():
    """A_g = 0 (an integrator) and A_g = -eig_real/2 are not Hurwitz; -10 eig_real is."""
    assert _status(_edge_loop(0.0), "actuator.decoder_hurwitz") == "fail"
    assert _status(_edge_loop(-0.5e-9), "actuator.decoder_hurwitz") == "fail"
    assert _status(_edge_loop(-1e-8), "actuator.decoder_hurwitz") == "pass"


def test_actuator_amplitudes_at_the_ratio_edge():
    """Ratios 1 and 1 + 1e-9 are unequal (a design error); equal ratios 2 are a gain (warn)."""
    assert _status(_edge_loop(-5.0, (1.0, 1.0 + 1e-9)), "actuator.amplitude_threshold") == "fail"
    assert _status(_edge_loop(-5.0, (2.0, 2.0)), "actuator.amplitude_threshold") == "warn"


@pytest.mark.parametrize("a_g", [-0.2, -5.0])
def test_a_slow_actuator_filter_never_beats_its_certificate(a_g):
    """A slow actuator filter (its pole near the imaginary axis, the spike error forgotten
    slowly) and a fast one, from the edges of a box of initial states."""
    loop = _edge_loop(a_g)
    ics = np.array([[1.0, 1.0], [-1.0, 1.0], [1.0, -1.0], [0.0, 0.0]])
    validate(loop, ics, loop.name)
