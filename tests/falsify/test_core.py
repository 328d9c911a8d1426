"""``falsify`` and ``replay`` end to end on small runs: deterministic, sound on the bundled
example, witnesses reproduced by the compiled simulator and by the independent scipy
reference, and a certificate attached with what was attained."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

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
    assert env.certified == pytest.approx(bound.envelope.at(env.witness.t, env.details["x0_norm"]), rel=1e-12)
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
    assert cart_falsified.space["x_p0_lo"] == space.lo.tolist()
    assert "spec's" in cart_falsified.space["initial_potentials"]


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
