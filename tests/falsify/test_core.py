"""``falsify`` and ``replay`` end to end on small runs: deterministic, sound on the bundled
example, witnesses reproduced by the compiled simulator and by the independent scipy
reference, and a certificate attached with what was attained."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from memo import certified

from spikecert.cases import MissingBoundError
from spikecert.errors import SpecError
from spikecert.falsify import Falsification, attach, falsify, replay
from spikecert.falsify.space import SearchSpace
from spikecert.simulate import simulate_one
from spikecert.simulate.reference import reference_simulate

SMALL = dict(budget=8, horizon=3.0, workers=2)


@pytest.fixture(scope="module")
def cart_falsified(cart):
    study, cert = cart
    return falsify(study, cert, seed=1, **SMALL)


def _stable(doc: dict) -> dict:
    doc = dict(doc, wall_time_s=0, command="")
    doc["cases"] = [dict(c, wall_time_s=0) for c in doc["cases"]]
    return doc


def test_same_seed_same_document(cart, cart_falsified):
    study, cert = cart
    again = falsify(study, cert, seed=1, **SMALL)
    assert _stable(again.to_dict()) == _stable(cart_falsified.to_dict())


def test_every_claim_is_bracketed_by_the_certificate(cart, cart_falsified):
    _, cert = cart
    doc = cart_falsified
    assert doc.status == "no_counterexample" and doc.beaten == []
    spiking = doc.cases[1]
    bound = cert.bound(spiking.threshold)
    ult, env, dwell = spiking.claims
    assert ult.certified == bound.ultimate_bound_xp and 0 < ult.attained <= ult.certified
    assert env.attained <= env.certified and env.witness.t >= doc.t_after
    assert env.certified == pytest.approx(bound.envelope.at(env.witness.t, env.details.x0_norm), rel=1e-12)
    assert dwell.certified <= dwell.attained and dwell.gap >= 1
    assert ult.witness.horizon == doc.long_horizon == 3 * doc.horizon
    assert spiking.evaluations >= 3  # every claim searched


def test_the_document_round_trips(cart_falsified):
    d = cart_falsified.to_dict()
    back = Falsification.from_dict(d)
    assert back.to_dict() == d


def test_replay_reproduces_every_witness_bit_for_bit(cart, cart_falsified):
    study, cert = cart
    out = replay(study, cert, cart_falsified)
    assert len(out) == 5  # baseline: ultimate, envelope; the threshold: all three
    assert all(r.reproduced and r.stored == r.replayed and not r.result.beaten for r in out)


def test_the_dwell_witness_agrees_with_the_scipy_reference(cart, cart_falsified):
    """The witness's spikes are found again by the independent reference simulator: same
    counts, same times, same final state."""
    study, _ = cart
    case = study.spiking_cases[0]
    w = cart_falsified.cases[1].claim("dwell_time").witness
    horizon = 1.0  # the reference is slow; the start of the witness has the fastest spikes
    tr = simulate_one(case.loop, w.x_p0, w.x_f0, w.x_c0, horizon, (0.0, horizon))
    ref = reference_simulate(case.loop, w.x_p0, w.x_f0, w.x_c0, horizon)
    for i in range(len(tr.spike_times)):
        for l in range(2):
            ours, theirs = np.asarray(tr.spike_times[i][l]), np.asarray(ref.spike_times[i][l])
            assert ours.shape == theirs.shape
            assert np.allclose(ours, theirs, atol=1e-7, rtol=0)
    assert np.allclose(tr.state_final, ref.state_final, atol=1e-6)


@pytest.mark.slow  # tests/schema/conftest.py, falsified_bounded: the same briefly, in the fast tier
def test_bounded_channels_get_worst_case_signals(bounded):
    """On a loop whose noise and disturbance are known only by bounds, the baseline's
    ultimate bound (the peak-to-peak gain times the bounds) is nearly attained by the
    time-reversed kernel-sign witness."""
    study, cert = bounded
    doc = falsify(study, cert, budget=5, horizon=6.0, workers=2, seed=0)
    base = doc.cases[0].claim("ultimate_bound")
    assert not doc.beaten
    assert base.gap <= 1.25
    assert {c for c, _ in base.witness.signals} == {"noise[0]", "disturbance[0]"}
    out = replay(study, cert, doc)
    assert all(r.reproduced for r in out)


def test_bad_settings_are_refused(cart):
    study, cert = cart
    with pytest.raises(SpecError, match="--budget"):
        falsify(study, cert, budget=0)
    with pytest.raises(SpecError, match="long_factor"):
        falsify(study, cert, long_factor=0.5)
    with pytest.raises(SpecError, match="--horizon"):
        falsify(study, cert, horizon=float("nan"))
    no_sim = replace(study, simulation=None)
    with pytest.raises(SpecError, match="simulation"):
        falsify(no_sim, cert)


def test_an_absurd_search_is_refused_before_it_starts(cart, monkeypatch):
    """Issue 24.4: budget x claims trajectories over the horizon, the long reruns over 3 times it."""
    import spikecert.simulate.simulator as simulator

    study, cert = cart
    monkeypatch.setattr(simulator.K, "run_kernel", lambda *a: pytest.fail("the kernel ran"))
    with pytest.raises(SpecError, match=r"^--max-work: the run is too long to start: about [0-9.]+e1[0-9] integrator "
                                        r"steps and [0-9.]+e1[0-9] spikes \(300 searched trajectories over 1e12 s and "
                                        r"16 long reruns over 3e12 s, 2 cases; .*\(--horizon, --budget\)"):
        falsify(study, cert, horizon=1e12)


def test_a_case_the_certificate_lacks_is_an_error(cart):
    study, cert = cart
    with pytest.raises(MissingBoundError):
        falsify(study.with_thresholds([0.5]), cert, budget=1)


def test_attach_matches_cases_and_refuses_another_certificate(cart, cart_falsified):
    study, cert = cart
    attached = attach(cert, cart_falsified, "f.json")
    for b, case in zip(attached.bounds, cart_falsified.cases):
        assert b.attained is not None and b.attained.source == "f.json"
        assert b.attained.ultimate_bound == case.claim("ultimate_bound").attained
    assert type(attached).from_dict(attached.to_dict()).to_dict() == attached.to_dict()
    other = replace(cert, spec_sha256="0" * 64)
    with pytest.raises(SpecError, match="another spec"):
        attach(other, cart_falsified, "f.json")
    tampered = replace(cert, bounds=tuple(replace(b, ultimate_bound_xp=2 * b.ultimate_bound_xp) for b in cert.bounds))
    with pytest.raises(SpecError, match="another certificate"):
        attach(tampered, cart_falsified, "f.json")


def test_the_search_space_is_what_the_document_says(cart, cart_falsified):
    space = SearchSpace.of(cart[0])
    d = cart_falsified.space
    assert d["mode"] == "full_state" and d["radius"] == space.radius and d["x_p0_lo"] is None
    assert d["blocks"] == dict(x_p=4, x_g=0, x_f=2, x_c=6) and "[0, Delta]" in d["initial_potentials"]
    boxed = falsify(cart[0], cart[1], budget=1, horizon=1.0, workers=1, box=np.array([[-0.1, 0.1]] + [[0, 0]] * 3))
    assert boxed.space["mode"] == "box" and boxed.space["x_p0_lo"] == [-0.1, 0, 0, 0]


def test_only_the_certified_initial_set_is_compared_on_a_local_certificate():
    """The pendulum's bounds hold on {X0' P X0 < level} only; searched over a box reaching
    far outside it, falsify must neither attain nor beat anything from outside (from
    x_p1(0) = 3 the loop leaves the region where phi is Lipschitz)."""
    from pathlib import Path

    from spikecert.certify import certify
    from spikecert.falsify.search import Evaluator
    from spikecert.falsify.space import Candidate
    from spikecert.simulate import SimulationOptions
    from spikecert.spec import load_spec

    study = load_spec(Path(__file__).parent / "data" / "local_region.toml")
    cert = certify(study)
    assert cert.passed
    box = np.array([[-3.0, 3.0], [-3.0, 3.0]])
    doc = falsify(study, cert, budget=10, horizon=3.0, workers=2, box=box, seed=0)
    assert not doc.beaten
    case = study.spiking_cases[0]
    bound = cert.bound(case)
    ev = Evaluator(case, bound, SearchSpace.of(study, box), horizon=3.0, window=(2.0, 3.0),
                   options=SimulationOptions(), workers=1, t_after=1.0)
    inside, outside = Candidate(x_p0=np.array([0.1, 0.0])), Candidate(x_p0=np.array([3.0, 3.0]))
    assert ev.covered(inside) and not ev.covered(outside)
    for claim in doc.cases[1].claims:
        if claim.witness is not None:
            assert ev.covered(Candidate(x_p0=claim.witness.x_p0))


def test_an_envelope_window_past_the_horizon_is_refused(cart):
    study, cert = cart
    with pytest.raises(SpecError, match="--envelope-after"):
        falsify(study, cert, budget=1, horizon=0.5, t_after=1.0)


def test_a_window_inside_the_envelope_transient_is_marked_not_settled(cart):
    """Issue 24.9: on a run too short for the envelope's transient to decay, the baseline's
    window max (0.08 from the spec's states) is far above its limsup bound (3.5e-6), which
    it cannot test: the claim is marked not settled and compared with what the window is
    certified against, the envelope over the window."""
    study, cert = cart
    doc = falsify(study, cert, budget=2, horizon=1.5, t_after=0.5, workers=2, seed=0)
    assert not doc.beaten
    ult = doc.cases[0].claim("ultimate_bound")
    bound = cert.bound(doc.cases[0].threshold)
    assert ult.certified == bound.ultimate_bound_xp and ult.attained > 100 * ult.certified
    assert ult.settled is False
    t0, t1 = ult.witness.window
    x0 = ult.details.x0_norm
    assert ult.window_envelope == pytest.approx(float(bound.envelope.at(t0, x0)), rel=1e-12)
    assert ult.details.transient > 0.1 * ult.certified
    assert ult.reference == ult.window_envelope and ult.interval == (ult.attained, ult.window_envelope)
    assert ult.attained <= ult.window_envelope and ult.gap >= 1
    stored = Falsification.from_dict(doc.to_dict()).cases[0].claim("ultimate_bound")
    assert stored.settled is False and stored.window_envelope == ult.window_envelope
    # ...and the same run three times longer settles, compared with the limsup bound again.
    settled = falsify(study, cert, budget=2, horizon=6.0, t_after=0.5, workers=2, seed=0, continuous=False)
    ult = settled.cases[0].claim("ultimate_bound")
    assert ult.settled is True and ult.reference == ult.certified and ult.details.transient <= 0.1 * ult.certified


def _driven_by_its_decoder():
    """x_p' = -x_p + u, u = -20 x_f, x_f' = -10 x_f + 10 y_s: a decoder state moves x_p far
    more than a plant state of the same norm, and the spec's initial conditions vary x_p only."""
    from spikecert.model import ClosedLoop, Decoder, Encoder, LTIController, Plant, Signal, SimulationSettings, Study

    loop = ClosedLoop(plant=Plant(A=[[-1.0]], B=[[1.0]], C=[[1.0]]), encoder=Encoder(thresholds=[[0.01, 0.01]]),
                      decoder=Decoder(A=[[-10.0]], B=[[10.0]], C=[[1.0]]),
                      controller=LTIController(A=np.zeros((0, 0)), B=np.zeros((0, 1)), C=np.zeros((1, 0)),
                                               D=[[-20.0]]),
                      noise=Signal.zero(1), disturbance=Signal.zero(0), name="driven by its decoder")
    sim = SimulationSettings(horizon=4.0, window=(3.0, 4.0), initial_conditions=np.array([[-1.0], [1.0]]),
                             x_f0=np.zeros(1), x_c0=np.zeros(0))
    return Study.from_loop(loop, sim)


def test_the_worst_envelope_case_needs_a_decoder_state_and_its_witness_replays_bit_for_bit():
    """Issue 24.10: the envelope covers every full state; searching x_p(0) alone reaches
    half of it on this loop, the full state (x_f(0) included) 0.8, and the full-state
    witness replays exactly, from the JSON too."""
    from spikecert.certify import certify

    study = _driven_by_its_decoder()
    cert = certify(study)
    kw = dict(budget=6, horizon=4.0, workers=2, seed=0, continuous=False, t_after=0.1)
    full = falsify(study, cert, **kw)
    x_p_only = falsify(study, cert, box=np.array([[-1.0, 1.0]]), **kw)
    env_full, env_xp = full.cases[0].claim("envelope"), x_p_only.cases[0].claim("envelope")
    assert env_xp.gap > 1.8 and env_full.gap < 1.4 and not full.beaten
    w = env_full.witness
    assert abs(w.x_f0[0]) > 0.5 and w.xi0.shape == (1, 2)  # the decoder state, not the spec's 0
    assert full.space["mode"] == "full_state" and x_p_only.space["mode"] == "box"
    again = Falsification.from_dict(json.loads(json.dumps(full.to_dict())))
    out = replay(study, cert, again)
    assert len(out) == 3 and all(r.stored == r.replayed and not r.result.beaten for r in out)


def test_a_limsup_above_its_bound_in_a_finite_window_is_a_warning_not_a_bug():
    """fix24.5 (tests/falsify/data/slow_sinusoid.toml): the continuous baseline's ultimate
    bound is exactly the steady-state amplitude |T(j)| = 0.0962 of w = sin t; over the long
    run's late window [10, 30] the noise response's own transient lifts the window max to
    0.0971, within the envelope over the window (0.333).  It was "SOUNDNESS BUG" (exit 1)."""
    from pathlib import Path

    from spikecert.spec import load_spec

    study = load_spec(Path(__file__).parent / "data" / "slow_sinusoid.toml")
    cert = certified(study)  # the session's memo (tests/memo.py): two tests certify it
    doc = falsify(study, cert, budget=5, workers=2, seed=0)
    assert not doc.beaten and doc.status == "no_counterexample"
    ult = doc.cases[0].claim("ultimate_bound")
    assert ult.certified == pytest.approx(0.0962072, rel=1e-6) and ult.settled
    assert ult.certified < ult.attained <= ult.window_envelope and ult.above_limsup
    assert (doc.cases[0], ult) in doc.above_limsup


def test_a_limsup_beaten_beyond_its_window_envelope_is_called_beaten_everywhere():
    """Review of fix24.5: a certificate made wrong on purpose (the baseline's limsup 0.03
    and envelope offset 0.05, both below the true steady state 0.0962) is beaten beyond
    the envelope over the window; the report and the ``certify --attained`` table said
    "within the envelope over the window ... a warning, not a counterexample" (they
    checked the limsup bound only), and certify's message named the limsup (0.03) as what
    was beaten instead of the envelope over the window."""
    import io
    from pathlib import Path

    from spikecert.cases import Envelope
    from spikecert.cli.certify import render
    from spikecert.reports.html import _two_sided
    from spikecert.spec import load_spec

    study = load_spec(Path(__file__).parent / "data" / "slow_sinusoid.toml")
    cert = certified(study)  # the session's memo (tests/memo.py): two tests certify it
    base = cert.bounds[0]
    wrong = replace(base, ultimate_bound_xp=0.03, envelope=Envelope(base.envelope.c, base.envelope.sigma, 0.05))
    cert = replace(cert, bounds=(wrong,) + cert.bounds[1:])
    doc = falsify(study, cert, budget=5, workers=1, seed=0, continuous=True)
    ult = doc.cases[0].claim("ultimate_bound")
    assert ult.settled and ult.beaten and ult.refuted_against == pytest.approx(0.05, rel=1e-6)
    attached = attach(cert, doc, "f.json")
    row = _two_sided(attached)[0]
    assert row["beaten_ultimate"] and "a counterexample (a soundness bug)" in row["ultimate"]
    assert "not a counterexample" not in row["ultimate"]
    assert str(row["ultimate"]).startswith("0.09707 &gt; 0.03")  # brackets nothing: not shown as an interval
    out = io.StringIO()
    render(attached, file=out)
    assert "beyond the envelope over the window 0.05: beaten" in " ".join(out.getvalue().replace("│", " ").split())
