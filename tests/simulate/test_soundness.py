"""Soundness of the certified bounds against the exact hybrid simulator.

A certificate (``spikecert.certify.certify``) claims, per threshold (THEORY sections
2-4 and check 3.9):

* ``envelope`` {c, sigma, b, terms}: |x_p(t)| <= min_k c_k exp(-sigma_k t)|X0| + b_k for
  every t >= 0 (the primary term and the further terms of the family, each certified
  on its own), X0 = LoweredLoop.deviation(x_p0, x_f0, x_c0);
* ``ultimate_bound_xp``: a bound on limsup |x_p(t)|;
* ``details['min_interspike_time_from_t0']``: a lower bound on every gap between two
  consecutive spikes of a neuron, valid from t = 0 for the spec's initial conditions;
  ``min_interspike_time`` the same once the transient has decayed;
* ``tight['y_hat_e_bound']``: sup_t |C_f x_fe(t)| componentwise.

Every test below simulates loops that were certified and checks that no simulated
trajectory beats a bound.  A violation would be a soundness bug.

Comparing a *limsup* with a finite window needs a transient allowance.  For LTI loops it
is rigorous (THEORY section 4: x_p = C exp(At)(X0 - x_ss(0)) + steady sinusoid response
+ spike part, and the spike part is bounded by the E-box for every t):

    |x_p(t)| <= ultimate_bound_xp + min_k c_k exp(-sigma_k t) (|X0| + |x_ss(0)|)

with x_ss(0) the initial value of the steady-state response to the sinusoidal noise and
disturbance (every (c_k, sigma_k) of an LTI family bounds ||C_xp exp(At)||; the terms
share b, so the minimum is Envelope.at(t, .) - b).  Horizons are chosen so that it is
negligible (its relative size is recorded).
The inter-spike bound on the late window uses the same allowance on sup|y|:
gap >= Delta / (Delta / isi + |C_p,i| allowance).

SIM_REL is the simulator's accuracy (Dormand-Prince rtol 1e-9, spike times located to
rounding): measured values are compared with bound * (1 + SIM_REL).

The worst measured/bound ratio of each kind is collected and printed at the end of the
module (closest to 1 = tightest).
"""

from __future__ import annotations

import numpy as np
import pytest
from tiers import seeds
from worst_ratios import WorstRatios

from spikecert.cases import Envelope, Threshold
from spikecert.certify import certify
from spikecert.certify.bounds import spike_error_bound
from spikecert.certify.kernels import l1_parts
from spikecert.design import design_observer_controller
from spikecert.errors import DesignError
from spikecert.expr import parse_expr
from spikecert.linalg import spectral_abscissa
from spikecert.model import (
    ClosedLoop,
    Decoder,
    Encoder,
    LTIController,
    ObserverController,
    Plant,
    Signal,
    SimulationSettings,
    Study,
)
from spikecert.simulate import simulate_batch, simulate_one
from spikecert.spec import load_spec

SIM_REL = 1e-7
N_RANDOM = 30

# kind -> (worst measured / bound, case label); printed by the module fixture below.
RATIOS = WorstRatios("soundness: worst measured / certified bound (1 = tight, > 1 = violation)")
_note = RATIOS.note


@pytest.fixture(scope="module", autouse=True)
def _print_worst_ratios(request):
    yield
    RATIOS.print_to(request)


# --------------------------------------------------------------------------- loops


def _signal(*exprs: str | None) -> Signal:
    return Signal(expressions=tuple(None if e is None else parse_expr(e) for e in exprs),
                  bounds=(None,) * len(exprs))


def _static(D: float) -> LTIController:
    return LTIController(A=np.zeros((0, 0)), B=np.zeros((0, 1)), C=np.zeros((1, 0)), D=[[D]])


def _at_equilibrium(loop: ClosedLoop) -> ClosedLoop:
    """The same loop with u0 chosen so that x_p = 0 is an equilibrium (needed with a
    sensor offset y0: the decoder then rests at x_f_eq != 0)."""
    low = loop.lower()
    c = loop.controller
    if isinstance(c, LTIController):
        u0 = c.u0 - (c.C @ low.x_c_eq + c.D @ (low.link("sensor").filter[2] @ low.link("sensor").x_eq))
        ctrl = LTIController(A=c.A, B=c.B, C=c.C, D=c.D, u0=u0)
    else:
        ctrl = ObserverController(K=c.K, L=c.L, u0=c.u0 - c.K @ low.x_c_eq,
                                  copy_nonlinearity=c.copy_nonlinearity, design=c.design)
    return ClosedLoop(plant=loop.plant, encoder=loop.encoder, decoder=loop.decoder, controller=ctrl,
                      noise=loop.noise, disturbance=loop.disturbance, name=loop.name)


def _hurwitz_margin(loop: ClosedLoop) -> float:
    return -spectral_abscissa(loop.lower().linear_blocks()["A"])


def _random_case(case: int):
    """A random LTI loop: 1-2 plant states, one output, first-order decoder, static /
    first-order / observer controller, closed loop Hurwitz with margin > 0.3 (plant and
    controller are redrawn until it is).  Returns (loop, initial plant states, x_f0, x_c0,
    description)."""
    rng = np.random.default_rng([20261214, case])
    n_p = int(rng.integers(1, 3))
    y0 = [0.0] if rng.random() < 0.7 else [float(rng.uniform(-0.5, 0.5))]
    a_f = -float(rng.uniform(1, 20))
    b_f = -a_f if rng.random() < 0.5 else float(rng.choice([-1, 1]) * rng.uniform(0.2, 5))
    decoder = Decoder(A=[[a_f]], B=[[b_f]], C=[[1.0]])
    delta = float(np.exp(rng.uniform(np.log(1e-3), np.log(1e-1))))
    encoder = Encoder(thresholds=[[delta, delta]], initial_potential=rng.uniform(0, 1, size=(1, 2)) * delta)
    r = rng.random()
    if r < 0.3:
        noise, noise_txt = Signal.zero(1), "0"
    else:
        noise_txt = f"{rng.uniform(0.01, 0.1):.4f}*sin({rng.uniform(0.5, 10):.4f}*t)"
        if r > 0.8:
            noise_txt += f" + {rng.uniform(0.0, 0.03):.4f}*cos({rng.uniform(5, 30):.4f}*t + 1)"
        noise = _signal(noise_txt)
    kind = ("static", "first-order", "observer")[int(rng.integers(3))]
    for attempt in range(10_000):
        if attempt % 50 == 0:
            plant = Plant(A=rng.normal(size=(n_p, n_p)), B=rng.normal(size=(n_p, 1)), C=rng.normal(size=(1, n_p)),
                          y0=y0)
        if kind == "observer":
            try:
                ctrl = design_observer_controller(plant, decoder, list(-rng.uniform(0.5, 4, size=n_p)),
                                                  list(-rng.uniform(0.5, 6, size=n_p + 1)))
            except DesignError:  # a nearly uncontrollable random pair: draw again
                continue
            if np.linalg.norm(ctrl.L) > 1e3 or np.linalg.norm(ctrl.K) > 1e2:
                # keep away from badly conditioned designs (their certified spike rates, up to
                # 1e9/s, are genuine and trip the simulator's Zeno guard at 1e6/s)
                continue
        elif kind == "static":
            ctrl = _static(float(rng.normal() * 3))
        else:
            ctrl = LTIController(A=[[-rng.uniform(0.5, 10)]], B=rng.normal(size=(1, 1)),
                                 C=rng.normal(size=(1, 1)) * 3, D=rng.normal(size=(1, 1)) * 3)
        loop = ClosedLoop(plant=plant, encoder=encoder, decoder=decoder, controller=ctrl, noise=noise,
                          disturbance=Signal.zero(0), name=f"random #{case}")
        if _hurwitz_margin(loop) > 0.3:
            break
    else:  # pragma: no cover - the generator is deterministic; this would be a test bug
        raise AssertionError(f"case {case}: no Hurwitz loop drawn")
    loop = _at_equilibrium(loop)
    n_c = loop.lower().dims["n_c"]
    ics = np.vstack([np.zeros(n_p), 0.05 * rng.normal(size=n_p), rng.normal(size=n_p)])
    x_f0 = 0.1 * rng.normal(size=1)
    x_c0 = 0.1 * rng.normal(size=n_c)
    desc = (f"random #{case}: n_p={n_p} {kind} a_f={a_f:.3g} b_f={b_f:.3g} Delta={delta:.3g} "
            f"y0={y0[0]:.3g} noise={noise_txt}")
    return loop, ics, x_f0, x_c0, desc


def _reference_plant() -> Plant:
    """A lightly damped oscillator: x1' = x2, x2' = -2 x1 - 0.5 x2 + u, y = x1."""
    return Plant(A=[[0.0, 1.0], [-2.0, -0.5]], B=[[0.0], [1.0]], C=[[1.0, 0.0]])


def _hand_loop(encoder: Encoder, *, noise: Signal | None = None, y0: float = 0.0, b_f: float = 5.0,
               disturbance: tuple[list, str] | None = None, observer: bool = True) -> ClosedLoop:
    """The hand-picked edge cases share this loop: oscillator plant, decoder
    x_f' = -5 x_f + b_f y_s, observer-based controller (poles -1.5 +- 1j / -2, -3, -4) or a
    first-order LTI controller (closed-loop poles -6.08, -1.21 +- 1.35j, -1).  The
    observer is designed for the gain kappa of the encoder."""
    F = None if disturbance is None else disturbance[0]
    p = _reference_plant()
    plant = Plant(A=p.A, B=p.B, C=p.C, y0=[y0], F=F)
    decoder = Decoder(A=[[-5.0]], B=[[b_f]], C=[[1.0]])
    kappa = encoder.ratios.mean(axis=1)
    if observer:
        ctrl = design_observer_controller(plant, decoder, [-1.5 + 1j, -1.5 - 1j], [-2.0, -3.0, -4.0], kappa=kappa)
    else:
        ctrl = LTIController(A=[[-4.0]], B=[[2.0 * np.sign(b_f)]], C=[[6.0]], D=[[-2.0 * np.sign(b_f)]])
    loop = ClosedLoop(plant=plant, encoder=encoder, decoder=decoder, controller=ctrl,
                      noise=noise if noise is not None else Signal.zero(1),
                      disturbance=Signal.zero(0) if disturbance is None else _signal(disturbance[1]),
                      name="hand-picked")
    return _at_equilibrium(loop)


# --------------------------------------------------------------------------- validation


def _steady_state_x0(loop: ClosedLoop) -> float:
    """|x_ss(0)|: the steady-state response to the sinusoidal noise and disturbance at t = 0."""
    blk = loop.lower().linear_blocks()
    A = blk["A"]
    x0 = np.zeros(A.shape[0])
    for sig, B in ((loop.noise, blk["B_w"]), (loop.disturbance, blk["B_d"])):
        for j, expr in enumerate(sig.expressions):
            if expr is None:
                continue
            waves = expr.sinusoids("t")
            assert waves is not None, "the tests only use sums of sinusoids"
            for a, w, ph in waves:
                x0 += (np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, B[:, j]) * a * np.exp(1j * ph)).real
    return float(np.linalg.norm(x0))


def _gaps(spike_times: np.ndarray, t_from: float = 0.0) -> np.ndarray:
    st = np.asarray(spike_times)
    if st.size < 2:
        return np.zeros(0)
    return np.diff(st)[st[:-1] >= t_from]


def _validate(loop: ClosedLoop, ics, x_f0, x_c0, label: str, *, horizon: float | None = None,
              baseline: bool = True) -> None:
    """Certify ``loop`` for the initial conditions ``ics`` and check every bound against
    simulations (spiking loop and, with ``baseline``, the continuous baseline)."""
    ics = np.atleast_2d(np.asarray(ics, float))
    low = loop.lower()
    x_f0 = np.broadcast_to(np.asarray(x_f0, float), (low.dims["n_f"],)).copy()
    x_c0 = np.broadcast_to(np.asarray(x_c0, float), (low.dims["n_c"],)).copy()
    alpha = _hurwitz_margin(loop)
    T = horizon if horizon is not None else float(np.clip(40.0 / alpha, 10.0, 80.0))
    t_late = 0.75 * T
    window = (t_late, T)
    th = loop.encoder.thresholds
    study = Study(name=loop.name, loops=(loop,),
                  simulation=SimulationSettings(horizon=T, window=window, initial_conditions=ics, x_f0=x_f0,
                                                x_c0=x_c0))
    cert = certify(study)
    assert cert.certified, f"{label}: not certified: {[c.id for c in cert.failed()]}"
    assert cert.info["route"] == "LTI (E-box)"
    X0 = np.array([np.linalg.norm(low.deviation(x, x_f0, x_c0)) for x in ics])
    x_ss0 = _steady_state_x0(loop)
    runs = [(False, cert.bounds[1])] + ([(True, cert.bounds[0])] if baseline else [])
    assert cert.bounds[0].continuous and cert.bounds[1].threshold == Threshold.of(th)
    for continuous, bound in runs:
        what = "baseline" if continuous else "spiking"
        env = bound.envelope
        batch = simulate_batch(loop, ics, x_f0, x_c0, T, window, continuous=continuous,
                               envelope=env, n_record=4001)
        # (a) the envelope holds at every recorded instant of every trajectory (in the kernel):
        # no violation as the library counts them (excess > the simulator's atol), and not
        # even an excess above round-off (a noise-free baseline has b = 0, and its envelope
        # decays below the ~1e-17 at which x_p sits at a nonzero equilibrium; see
        # test_noise_free_baseline_with_offset_is_sound).
        assert batch.envelope_violations == 0, (
            f"{label} ({what}): envelope {env} violated, worst margin {batch.worst_margin:.3g}")
        round_off = 1e-14 * (1 + X0.max() + np.linalg.norm(low.link("sensor").x_eq) + np.linalg.norm(low.x_c_eq))
        assert batch.worst_margin >= -round_off, (
            f"{label} ({what}): envelope {env} exceeded by {-batch.worst_margin:.3g}")
        # The family (the kernel checks all its terms): an LTI family shares b, every term
        # decays, and it is never looser than its primary term alone.
        assert {bk for _, _, bk in env.family} == {env.b} and all(s > 0 for _, s, _ in env.family)
        primary = Envelope(*env.as_tuple())
        for tr, x0 in zip(batch.trajectories, X0):
            allowed = env.at(tr.times, x0)
            assert np.all(allowed <= primary.at(tr.times, x0))
            resolved = allowed > 1e-9 * allowed[0]  # not where only round-off is left (b = 0)
            _note(f"envelope ({what})", float(np.max(tr.x_p_norm[resolved] / allowed[resolved])), label)
            only = primary.at(tr.times, x0)
            _note(f"envelope, primary term alone ({what})", float(np.max(tr.x_p_norm[resolved] / only[resolved])),
                  label)
        # (b) the late window max against the ultimate bound plus the transient allowance.
        allowance = float(env.at(t_late, X0.max() + x_ss0)) - env.b
        ult = bound.ultimate_bound_xp
        late = batch.worst_window_max_norm
        assert late <= (ult + allowance) * (1 + SIM_REL), (
            f"{label} ({what}): max |x_p| on [{t_late:.4g}, {T:.4g}] = {late:.6g} > ultimate bound {ult:.6g} "
            f"+ transient allowance {allowance:.3g}")
        if ult > 0:
            _note(f"ultimate bound ({what})", late / (ult + allowance), label)
            _note("transient allowance / ultimate bound", allowance / ult, label)
        if continuous:
            continue
        # (c) inter-spike gaps: from t = 0, and on the late window.
        isi0 = np.asarray(bound.dwell_time_from_t0, float)
        isi = np.asarray(bound.min_interspike_time, float)
        rows = np.linalg.norm(low.C_p, axis=1)
        for tr in batch.trajectories:
            for i in range(th.shape[0]):
                for l in range(2):
                    gaps = _gaps(tr.spike_times[i][l])
                    if gaps.size:
                        assert gaps.min() >= isi0[i, l] * (1 - SIM_REL), (
                            f"{label}: neuron ({i + 1},{l + 1}) gap {gaps.min():.6g} < certified "
                            f"min inter-spike time from t = 0 {isi0[i, l]:.6g}")
                        _note("inter-spike time from t = 0", isi0[i, l] / gaps.min(), label)
                    gaps = _gaps(tr.spike_times[i][l], t_late)
                    if gaps.size and np.isfinite(isi[i, l]):
                        late_bound = th[i, l] / (th[i, l] / isi[i, l] + rows[i] * allowance)
                        assert gaps.min() >= late_bound * (1 - SIM_REL), (
                            f"{label}: neuron ({i + 1},{l + 1}) late gap {gaps.min():.6g} < certified "
                            f"asymptotic min inter-spike time {isi[i, l]:.6g} (with allowance {late_bound:.6g})")
                        _note("inter-spike time (asymptotic)", late_bound / gaps.min(), label)


# --------------------------------------------------------------------------- 1. random LTI loops


@pytest.mark.parametrize("case", seeds(range(N_RANDOM), fast=(0, 1)))
def test_random_lti_loop_never_beats_its_certificate(case):
    loop, ics, x_f0, x_c0, desc = _random_case(case)
    _validate(loop, ics, x_f0, x_c0, desc)


# --------------------------------------------------------------------------- hand-picked edge cases

D = 0.01
EDGE_CASES = {
    # xi_{1,1}(0) = Delta: the positive neuron fires at t = 0 (E jumps to -Delta at once).
    "positive neuron at threshold at t = 0": dict(
        encoder=Encoder(thresholds=[[D, D]], initial_potential=[[D, 0.3 * D]])),
    # both potentials at threshold: both neurons fire at t = 0 (Gamma = alpha_1 - alpha_2).
    "both neurons at threshold at t = 0": dict(
        encoder=Encoder(thresholds=[[D, 3 * D]], initial_potential=[[D, 3 * D]])),
    # asymmetric thresholds and partly charged potentials: E box [-xi_1(0) - (D2 - xi_2(0)), ...].
    "asymmetric thresholds": dict(
        encoder=Encoder(thresholds=[[0.004, 0.02]], initial_potential=[[0.001, 0.015]]),
        noise=_signal("0.03*sin(2*t)")),
    # alpha = kappa Delta with kappa = 2.5 on both neurons (gain absorbed into B_f).
    "amplitude ratio kappa = 2.5": dict(
        encoder=Encoder(thresholds=[[D, D]], amplitudes=[[2.5 * D, 2.5 * D]], initial_potential=[[0.5 * D, 0]]),
        noise=_signal("0.05*sin(3*t)")),
    # kappa = 0.4, asymmetric thresholds, and B_f = A_f (negative decoder gain).
    "kappa = 0.4, B_f = A_f, asymmetric": dict(
        encoder=Encoder(thresholds=[[0.02, 0.005]], amplitudes=[[0.008, 0.002]], initial_potential=[[0.02, 0]]),
        b_f=-5.0, noise=_signal("0.05*sin(3*t)")),
    # a sensor offset: the positive neuron fires steadily; the dwell bound Delta / (y0 + ...)
    # is nearly exact.
    "sensor offset y0 = 0.3": dict(
        encoder=Encoder(thresholds=[[D, D]]), y0=0.3, observer=False),
    # noise with a constant term and two frequencies; first-order LTI controller.
    "constant + two sinusoids noise": dict(
        encoder=Encoder(thresholds=[[0.003, 0.003]], initial_potential=[[0.001, 0.002]]),
        noise=_signal("0.02 + 0.04*sin(3*t) + 0.01*cos(17*t + 0.5)"), observer=False),
    # a sinusoidal plant disturbance with an offset.
    "sinusoidal disturbance": dict(
        encoder=Encoder(thresholds=[[D, D]]), disturbance=([[0.0], [1.0]], "0.05 + 0.2*cos(1.3*t)")),
    # tiny threshold, noise-dominated: the exact frequency-response part makes the bound tight.
    "noise-dominated, Delta = 1e-3": dict(
        encoder=Encoder(thresholds=[[1e-3, 1e-3]]), noise=_signal("0.05*sin(3*t)")),
    # the largest threshold of the brief, zero noise.
    "Delta = 0.1, zero noise": dict(encoder=Encoder(thresholds=[[0.1, 0.1]], initial_potential=[[0.07, 0.02]])),
}


@pytest.mark.parametrize("name", list(EDGE_CASES))
def test_edge_case_never_beats_its_certificate(name):
    loop = _hand_loop(**EDGE_CASES[name])
    ics = [[0.0, 0.0], [0.02, -0.01], [1.0, -0.5], [-0.7, 1.2]]
    assert _hurwitz_margin(loop) >= 1.0
    _validate(loop, ics, [0.05], 0.0, name, horizon=40.0)


def test_edge_case_spikes_at_t0_really_happen():
    """The xi(0) = Delta cases above do exercise a spike at t = 0 (else they prove nothing)."""
    for name in ("positive neuron at threshold at t = 0", "both neurons at threshold at t = 0"):
        loop = _hand_loop(**EDGE_CASES[name])
        tr = simulate_one(loop, [0.0, 0.0], [0.05], 0.0, horizon=1.0, window=(0.0, 1.0), n_record=2)
        fired = [len(tr.spike_times[0][l]) and tr.spike_times[0][l][0] == 0.0 for l in range(2)]
        assert fired[0] and (fired[1] or name.startswith("positive"))


def test_high_gain_observer_never_beats_its_certificate():
    """A strongly non-normal loop (observer gain ||L|| ~ 7e3 from design_observer_controller,
    spectral abscissa -0.51): certify used to crash on it with 'kernel integral did not
    converge' (see test_l1_parts_non_normal_kernel_converges); its bounds must be sound too."""
    plant = Plant(A=[[1.3051062290160764, -0.47320343767125167], [0.20884167879142426, -0.12157855863681985]],
                  B=[[0.46768852636339536], [0.38907080162161517]], C=[[-1.3730172320613987, 0.480061265047871]])
    decoder = Decoder(A=[[-9.535185979152438]], B=[[1.183607796348421]], C=[[1.0]])
    ctrl = design_observer_controller(plant, decoder, [-1.3457757773392232, -1.7328778697027671],
                                      [-1.4551371887913827, -0.5103185517070015, -1.668552655969672])
    assert np.linalg.norm(ctrl.L) > 7e3
    loop = ClosedLoop(plant=plant, encoder=Encoder(thresholds=[[0.05, 0.05]], initial_potential=[[0.0147, 0.0343]]),
                      decoder=decoder, controller=ctrl, noise=_signal("0.03*sin(2*t)"), disturbance=Signal.zero(0),
                      name="high-gain observer")
    _validate(loop, [[0.0, 0.0], [0.05, -0.02], [0.5, 0.3]], 0.0, 0.0, "high-gain observer")


# --------------------------------------------------------------------------- y_hat_e = C_f x_fe


def _open_loop(encoder: Encoder, a_f: float, b_f: float, y0: float, noise: str, lam: float) -> ClosedLoop:
    """No feedback: y(t) = y0 + exp(lam t) x_p0 + w(t) is known in closed form, so the
    nominal filter x_fn (continuous input y) is exact and y_hat_e = x_fn - x_f."""
    plant = Plant(A=[[lam]], B=[[1.0]], C=[[1.0]], y0=[y0])
    return ClosedLoop(plant=plant, encoder=encoder, decoder=Decoder(A=[[a_f]], B=[[b_f]], C=[[1.0]]),
                      controller=_static(0.0), noise=_signal(noise), disturbance=Signal.zero(0), name="open loop")


def _nominal_filter(t: np.ndarray, a: float, b: float, y0: float, x_p0: float, lam: float, waves) -> np.ndarray:
    """x' = a x + b y(t), x(0) = 0, for y = y0 + x_p0 exp(lam t) + sum A cos(w t + ph)."""
    x = b * y0 * (np.exp(a * t) - 1) / a + b * x_p0 * (np.exp(lam * t) - np.exp(a * t)) / (lam - a)
    for amp, w, ph in waves:
        x = x + b * np.real(amp * np.exp(1j * ph) * (np.exp(1j * w * t) - np.exp(a * t)) / (1j * w - a))
    return x


Y_HAT_CASES = {
    "symmetric, xi(0) = 0": (Encoder(thresholds=[[0.01, 0.01]]), -1.0, 1.0, 0.0, "0.05*sin(10*t)", 0.0),
    "symmetric, B_f = -A_f = 5": (Encoder(thresholds=[[0.01, 0.01]]), -5.0, 5.0, 0.0, "0.05*sin(10*t)", 0.0),
    "asymmetric, kappa = 2, B_f < 0": (
        Encoder(thresholds=[[0.01, 0.03]], amplitudes=[[0.02, 0.06]], initial_potential=[[0.005, 0.03]]),
        -2.0, -3.0, 0.1, "0.2*sin(7*t)", 0.3),
    "offset and decaying plant output": (
        Encoder(thresholds=[[0.005, 0.005]], initial_potential=[[0.005, 0.001]]),
        -5.0, 5.0, -0.05, "0.05*sin(3*t)", 1.0),
}


@pytest.mark.parametrize("name", list(Y_HAT_CASES))
def test_spike_error_filter_output_within_tight_bound(name):
    """|C_f x_fe(t)| <= tight['y_hat_e_bound'] (THEORY section 2), measured exactly: the
    spikes come from the simulator, x_f is rebuilt from them, x_fn in closed form."""
    encoder, a_f, b_f, y0, noise, x_p0 = Y_HAT_CASES[name]
    lam = -0.5
    loop = _open_loop(encoder, a_f, b_f, y0, noise, lam)
    low = loop.lower()
    bound = float(spike_error_bound(low, encoder)[0])
    T = 20.0
    tr = simulate_one(loop, [x_p0], 0.0, 0.0, T, (0.0, T), n_record=2, record_events=False)
    spikes = sorted([(t, encoder.amplitudes[0, 0]) for t in tr.spike_times[0][0]]
                    + [(t, -encoder.amplitudes[0, 1]) for t in tr.spike_times[0][1]])
    assert len(spikes) > 20
    ts = np.array([s[0] for s in spikes])
    gamma = np.array([s[1] for s in spikes])
    grid = np.unique(np.concatenate([np.linspace(0.0, T, 20001), ts]))
    b_f_kappa = float(low.link("sensor").filter[1][0, 0])  # the lowered B_f: the gain kappa absorbed
    x_fn = _nominal_filter(grid, a_f, b_f_kappa, y0, x_p0, lam, loop.noise.expressions[0].sinusoids("t"))
    worst = 0.0
    for include_jump in (False, True):  # just before and just after each spike
        fired = (ts[None, :] <= grid[:, None]) if include_jump else (ts[None, :] < grid[:, None])
        x_f = np.sum(np.where(fired, np.exp(a_f * np.maximum(grid[:, None] - ts[None, :], 0)) * b_f * gamma, 0), axis=1)
        worst = max(worst, float(np.max(np.abs(x_fn - x_f))))
    assert worst <= bound * (1 + SIM_REL), f"{name}: sup |y_hat_e| = {worst:.6g} > tight bound {bound:.6g}"
    _note("y_hat_e (tight bound)", worst / bound, name)


def test_certificate_reports_the_tight_y_hat_e_bound():
    """The certificate's tight y_hat_e bound is the bound tested above."""
    loop = _hand_loop(**EDGE_CASES["amplitude ratio kappa = 2.5"])
    cert = certify(loop)
    np.testing.assert_array_equal(cert.bounds[1].tight.spike_error("y_hat_e").bound,
                                  spike_error_bound(loop.lower(), loop.encoder))


# --------------------------------------------------------------------------- 2. reference example


@pytest.mark.slow
def test_reference_example_long_horizon(reference_spec):
    """THEORY section 6 (nonlinear, ISS LMI envelope, E-box ultimate bound with small-gain
    closure): a few of the spec's initial conditions and the figure one, 40 s, window
    [39, 40], every threshold and the continuous baseline.  The LMI decay gives no
    rigorous finite-time allowance here, so the window max is compared with the ultimate
    bound itself (the transient decays like exp(-t): negligible at t = 39)."""
    study = load_spec(reference_spec)
    cert = certify(study)
    assert cert.certified
    sim = study.simulation
    ics = np.vstack([sim.initial_conditions[[0, 37, 99]], sim.figure_initial_condition])
    T, window = 40.0, (39.0, 40.0)
    X0 = [np.linalg.norm(study.loops[0].lower().deviation(x, sim.x_f0, sim.x_c0)) for x in ics]
    assert max(X0) <= cert.info["initial_deviation_max"]  # the from-t0 dwell bound covers them
    for case in study.cases:
        b, loop = cert.bound(case), case.loop
        what = case.label
        env = b.envelope
        batch = simulate_batch(loop, ics, sim.x_f0, sim.x_c0, T, window, continuous=case.continuous,
                               envelope=env, n_record=4001)
        assert batch.envelope_violations == 0, f"{what}: worst envelope margin {batch.worst_margin:.3g}"
        for tr, x0 in zip(batch.trajectories, X0):
            allowed = env.at(tr.times, x0)
            _note("envelope (reference example)", float(np.max(tr.x_p_norm / allowed)), what)
        late = batch.worst_window_max_norm
        assert late <= b.ultimate_bound_xp * (1 + SIM_REL), (
            f"{what}: max |x_p| on [39, 40] = {late:.6g} > ultimate bound {b.ultimate_bound_xp:.6g}")
        _note("ultimate bound (reference example)", late / b.ultimate_bound_xp, what)
        if case.continuous:
            continue
        isi0 = np.asarray(b.dwell_time_from_t0, float)
        isi = np.asarray(b.min_interspike_time, float)
        for tr in batch.trajectories:
            for i in range(4):
                for l in range(2):
                    gaps = _gaps(tr.spike_times[i][l])
                    if gaps.size:
                        assert gaps.min() >= isi0[i, l] * (1 - SIM_REL), f"{what}: neuron ({i + 1},{l + 1})"
                        _note("inter-spike from t = 0 (reference)", isi0[i, l] / gaps.min(), what)
                    gaps = _gaps(tr.spike_times[i][l], window[0])
                    if gaps.size and np.isfinite(isi[i, l]):
                        assert gaps.min() >= isi[i, l] * (1 - SIM_REL), f"{what}: neuron ({i + 1},{l + 1}) late"
                        _note("inter-spike asymptotic (reference)", isi[i, l] / gaps.min(), what)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["cart_pendulum", "single_link_manipulator"])
def test_bundled_example_never_leaves_its_envelope_family(name, examples_dir):
    """Both bundled examples, every case, the spec's initial conditions and figure run over
    the spec's horizon: no trajectory leaves the certified envelope family (checked at
    every step end, spike and grid point in the kernel) and no neuron fires faster than
    the dwell time from t = 0, which the family sets (THEORY 4.1)."""
    from spikecert.simulate import run_study

    study = load_spec(examples_dir / f"{name}.toml")
    cert = certify(study)
    assert cert.passed
    run = run_study(study, cert, workers=2)
    assert run.sound, (run.status, [(r.label, r.violations, r.dwell_violations) for r in run.runs])
    assert run.figure_violations == []
    for r in run.runs:
        env = r.bound.envelope
        assert r.batch.envelope_violations == 0 and r.batch.worst_margin >= 0, r.label
        assert all(bk >= env.b for _, _, bk in env.family)  # b is the family's offset (falsify reads it so)
        assert r.batch.n_initial_conditions == len(study.simulation.initial_conditions)
        if name == "cart_pendulum":  # the LTI family has further terms, and they are what is tested
            assert env.terms and r.batch.envelope.terms == env.terms
        if not r.case.continuous:
            measured = np.asarray(r.min_interspike_measured, float)
            bound = np.asarray(r.bound.dwell_time_from_t0, float)
            fired = np.isfinite(measured)
            assert np.all(measured[fired] >= bound[fired] * (1 - SIM_REL))
            _note(f"inter-spike time from t = 0 ({name})", float(np.max(bound[fired] / measured[fired])), r.label)


# ------------------------------------------------------------------ regressions (bugs found by this file, fixed)


def test_certify_closed_loop_with_unequal_thresholds_keeps_its_label():
    loop = _hand_loop(Encoder(thresholds=[[0.004, 0.02]]))
    cert = certify(loop)
    assert [b.delta for b in cert.bounds].count(None) == 1  # only the continuous baseline
    assert cert.check("zeno_dwell_time").status == "pass"


def test_certify_loop_without_feedback_terminates(time_limit):
    loop = ClosedLoop(plant=Plant(A=[[-1.0]], B=[[1.0]], C=[[1.0]]), encoder=Encoder(thresholds=[[0.01, 0.01]]),
                      decoder=Decoder(A=[[-3.0]], B=[[3.0]], C=[[1.0]]), controller=_static(0.0),
                      noise=Signal.zero(1), disturbance=Signal.zero(0))
    with time_limit(5):  # it takes ~0.1 s when it does not hang
        cert = certify(loop)
    assert cert.certified
    assert cert.bounds[1].ultimate_bound_xp == pytest.approx(0.0, abs=1e-12)


@pytest.mark.slow
def test_l1_parts_non_normal_kernel_converges():
    M = 3e4
    A = np.array([[-0.5, M], [0.0, -1.0]])  # K(s) = C exp(As) B = 2 M (exp(-s/2) - exp(-s)) >= 0
    pos, neg = l1_parts(A, np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]]))
    assert pos[0, 0] == pytest.approx(2 * M, rel=1e-6)
    assert neg[0, 0] <= 1e-6 * M


def test_noise_free_baseline_with_offset_is_sound():
    from spikecert.simulate import run_study

    loop = _at_equilibrium(ClosedLoop(
        plant=Plant(A=[[-1.0]], B=[[1.0]], C=[[1.0]], y0=[0.5]), encoder=Encoder(thresholds=[[0.01, 0.01]]),
        decoder=Decoder(A=[[-5.0]], B=[[5.0]], C=[[1.0]]), controller=_static(-1.0),
        noise=Signal.zero(1), disturbance=Signal.zero(0)))
    study = Study(name="offset, no noise", loops=(loop,),
                  simulation=SimulationSettings(horizon=40.0, window=(39.0, 40.0),
                                                initial_conditions=np.array([[0.0], [1.0]]),
                                                x_f0=np.zeros(1), x_c0=np.zeros(0)))
    cert = certify(study)
    # b is the equilibrium residual's proven rounding limit alone (no noise): tiny, not 0
    assert cert.certified and 0.0 < cert.bounds[0].envelope.b < 1e-12
    run = run_study(study, cert, workers=1)
    assert run.sound, [r.violations for r in run.runs]


# --------------------------------------------------------------------------- issue 8, defects 6 and 11


def _spec_corners(study) -> np.ndarray:
    """The corners of the spec's initial-condition box: the largest |X0| of its set."""
    ics = np.asarray(study.simulation.initial_conditions, float)
    lo, hi = ics.min(axis=0), ics.max(axis=0)
    n = ics.shape[1]
    return np.array([[hi[k] if (m >> k) & 1 else lo[k] for k in range(n)] for m in range(2 ** n)])


def test_non_normal_observer_spec_never_beats_its_certificate():
    """Defect 6: certify used to raise ArithmeticError; now certified (c ~ 1.6e6), and no
    trajectory from the worst corner of the spec's set leaves the envelope."""
    from pathlib import Path

    study = load_spec(Path(__file__).parents[1] / "certify" / "specs" / "nonnormal_observer.toml")
    loop = study.loops[0]
    _validate(loop, _spec_corners(study), 0.0, 0.0, "non-normal observer (defect 6)", horizon=12.0)


def test_near_marginal_loop_never_beats_its_certificate():
    """Defect 11: a closed-loop pole at -1e-3 used to crash certify; the split kernels
    must still give bounds that hold from the worst initial condition."""
    plant = Plant(A=[[0.0, 1.0], [0.0, 0.0]], B=[[0.0], [1.0]], C=[[1.0, 0.0]])
    decoder = Decoder(A=[[-10.0]], B=[[10.0]], C=[[1.0]])
    ctrl = design_observer_controller(plant, decoder, [-1e-3, -2.0, -3.0], [-4.0, -5.0, -6.0])
    loop = ClosedLoop(plant=plant, encoder=Encoder(thresholds=[[0.01, 0.01]], initial_potential=[[0.0, 0.0]]),
                      decoder=decoder, controller=ctrl, noise=_signal("0.01*sin(3*t)"),
                      disturbance=Signal.zero(0), name="near-marginal")
    ics = [[0.0, 0.0]] + [[s1 * 0.1, s2 * 0.1] for s1 in (-1, 1) for s2 in (-1, 1)]  # X0 = 0 tests b
    _validate(loop, ics, 0.0, 0.0, "near-marginal (defect 11)", horizon=30.0)


@pytest.mark.slow
def test_high_gain_observer_spec_never_beats_its_tighter_certificate():
    """Issue 24, defect 7a: the semigroup bound of this loop went from 2.4e39 to 5.9e6
    (the peak of |C_xp exp(At)| is 4.3e5): the tighter envelope and dwell time still hold
    from the spec's initial condition and from the opposite one."""
    from pathlib import Path

    study = load_spec(Path(__file__).parents[1] / "certify" / "specs" / "high_gain_observer.toml")
    _validate(study.loops[0], [[0.1, 0.0], [-0.1, 0.0]], 0.0, 0.0, "high-gain observer (issue 24, 7a)",
              horizon=6.0)
