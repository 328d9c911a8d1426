"""run_study: validation of simulations against the certificate (envelope, dwell time)."""

from __future__ import annotations

import dataclasses
import re
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from memo import certified

from spikecert.cases import Threshold
from spikecert.errors import SpecError
from spikecert.simulate import MissingBoundError, SimulationOptions, run_study, simulate_batch
from spikecert.spec import load_spec

CART = Path(__file__).resolve().parents[2] / "examples" / "cart_pendulum.toml"


@pytest.fixture(scope="module")
def cart():
    study = load_spec(CART)
    return study, certified(study)


def test_cart_short_run_is_sound_and_dwell_time_holds(cart):
    study, cert = cart
    run = run_study(study, cert, max_ics=3, horizon=2.0, workers=1)
    assert run.sound
    spiking = [r for r in run.runs if r.delta is not None]
    assert len(spiking) == 3 and run.runs[0].delta is None
    for r in spiking:
        measured = r.min_interspike_measured
        bound = np.asarray(r.bound.dwell_time_from_t0)
        assert measured.shape == bound.shape == (2, 2)
        assert np.all(measured >= bound)
        assert r.dwell_violations == []
    d = run.to_dict()
    assert d["validation"]["sound"] is True
    assert d["runs"][1]["min_interspike_measured"] is not None


def test_a_dwell_bound_above_the_measured_gaps_is_flagged_unsound(cart):
    study, cert = cart
    # Tamper with the certificate: claim a dwell time far above what the loop does.
    bounds = []
    for b in cert.bounds:
        if b.delta is not None:
            b = dataclasses.replace(b, dwell_time_from_t0=[[1.0, 1.0], [1.0, 1.0]])
        bounds.append(b)
    bad = dataclasses.replace(cert, bounds=tuple(bounds))
    run = run_study(study, bad, deltas=[1e-3], continuous=False, max_ics=2, horizon=1.0, workers=1)
    assert not run.sound
    v = run.runs[0].dwell_violations
    assert v and all(x["measured"] < x["bound"] == 1.0 for x in v)


def test_a_threshold_without_a_bound_is_an_error_not_sound(cart):
    study, cert = cart
    with pytest.raises(MissingBoundError, match=r"Delta = 0\.05 has no bound in the certificate \(it has: "
                                                r"continuous, Delta = 0\.0001, Delta = 0\.001, Delta = 0\.01\)"):
        run_study(study, cert, deltas=[0.05], max_ics=1, horizon=0.1, workers=1)


def test_bounds_are_found_by_the_exact_thresholds_of_the_case(cart):
    study, cert = cart
    # A per-neuron threshold with equal entries is the same case as the number; one ulp
    # away is another case, which the certificate does not cover.
    th = Threshold.of([[1e-3, 1e-3], [1e-3, 1e-3]])
    assert cert.bound(th) is cert.bounds[2] and cert.bound(Threshold.of(1e-3, 2)) is cert.bounds[2]
    off = Threshold.of(np.nextafter(1e-3, 1.0), 2)
    with pytest.raises(MissingBoundError, match=r"Delta = 0\.0010000000000000002 has no bound"):
        cert.bound(off)
    run = run_study(study, cert, deltas=[1e-3, 1e-2], continuous=False, max_ics=1, horizon=0.2, workers=1)
    assert [r.bound for r in run.runs] == [cert.bounds[2], cert.bounds[3]]
    assert run.status == "sound"
    # A certificate whose entry was computed for other thresholds is not used for this case.
    moved = dataclasses.replace(cert, bounds=tuple(dataclasses.replace(b, threshold=off) if b.delta == 1e-3 else b
                                                  for b in cert.bounds))
    with pytest.raises(MissingBoundError, match=r"Delta = 0\.001 has no bound"):
        run_study(study, moved, deltas=[1e-3], continuous=False, max_ics=1, horizon=0.2, workers=1)


def test_a_case_without_envelope_is_unvalidated_with_its_reason(cart):
    study, cert = cart
    reason = "bounds LMI: Clarabel failed"
    bounds = tuple(b if b.delta != 1e-3 else dataclasses.replace(b, envelope=None, details=dataclasses.replace(
                       b.details, reason=reason))
                   for b in cert.bounds)
    run = run_study(study, dataclasses.replace(cert, bounds=bounds), deltas=[1e-3, 1e-2], max_ics=2, horizon=0.2,
                    workers=1)
    assert [r.status for r in run.runs] == ["sound", "unvalidated", "sound"]
    assert run.runs[1].reason == f"no certified envelope ({reason})"
    assert run.runs[1].batch.envelope is None and run.runs[1].batch.worst_margin is None
    assert run.status == "unvalidated" and run.sound is False
    d = run.to_dict()["validation"]
    assert d["status"] == "unvalidated" and d["sound"] is False
    assert d["unvalidated"] == [dict(case="Delta = 0.001", reason=f"no certified envelope ({reason})")]


def test_a_spiking_case_without_dwell_time_is_unvalidated(cart):
    study, cert = cart
    bounds = tuple(b if b.delta is None else dataclasses.replace(
        b, dwell_time_from_t0=None) for b in cert.bounds)
    run = run_study(study, dataclasses.replace(cert, bounds=bounds), deltas=[1e-2], continuous=False, max_ics=1,
                    horizon=0.2, workers=1)
    assert run.status == "unvalidated"
    assert run.runs[0].reason.startswith("no certified dwell time")


def test_study_memory_does_not_grow_with_the_records_of_each_initial_condition(cart):
    study, cert = cart
    sim = dataclasses.replace(study.simulation, initial_conditions=np.tile(study.simulation.initial_conditions,
                                                                             (34, 1))[:300])
    many = dataclasses.replace(study, simulation=sim)
    run_study(many, cert, deltas=[1e-2], continuous=False, max_ics=2, horizon=0.05, workers=1)  # warm caches
    tracemalloc.start()
    try:
        run = run_study(many, cert, deltas=[1e-2], continuous=False, horizon=0.05, workers=2)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    batch = run.runs[0].batch
    assert batch.n_initial_conditions == 300 and batch.kept == ()
    # 0.1.0 kept 300 full trajectories (>= 96 kB each: 2000-point records): ~29 MB.
    assert peak < 4e6, peak
    assert batch.window_max_norms.shape == (300,) and batch.min_interspike.shape == (300, 2, 2)


def test_summaries_equal_the_full_trajectories():
    study = load_spec(CART)
    loop = study.loops[1]
    ics = study.simulation.initial_conditions[:4]
    full = simulate_batch(loop, ics, horizon=0.3, window=(0.2, 0.3), envelope=(10.0, 1.0, 0.1), workers=2)
    lean = simulate_batch(loop, ics, horizon=0.3, window=(0.2, 0.3), envelope=(10.0, 1.0, 0.1), workers=1,
                          keep=[2])
    assert len(full.trajectories) == 4 and lean.kept_indices == (2,)
    with pytest.raises(ValueError, match="only 1 of 4 trajectories were kept"):
        _ = lean.trajectories
    for k, tr in enumerate(full.trajectories):
        assert lean.window_max_norms[k] == tr.window_max_norm
        assert np.array_equal(lean.spike_counts[k], tr.spike_counts)
        assert np.array_equal(lean.min_interspike[k], tr.min_interspike)
        assert lean.envelope_margins[k] == tr.envelope.min_margin
        assert np.array_equal(lean.final_states[k], tr.state_final)
    assert np.array_equal(lean.kept[0].spike_times[0][0], full.trajectories[2].spike_times[0][0])
    assert lean.mean_spike_rate == full.mean_spike_rate > 0


def test_keeping_every_trajectory_of_a_huge_grid_is_refused_before_starting():
    study = load_spec(CART)
    ics = np.zeros((90_000, 4))
    with pytest.raises(SpecError, match=r"90000 initial conditions need about [0-9.]+ MB of results, above the "
                                        r"limit of [0-9.]+ MB.*at most \d+ initial conditions with every "
                                        r"trajectory kept"):
        simulate_batch(study.loops[0], ics, horizon=0.1, window=(0.0, 0.1), keep="all")


def test_a_summary_batch_does_not_store_spike_times(tmp_path):
    # Delta = 1e-7 from x_p(0) = (-0.2, 0, 0.1, 0): ~1e6-3e6 spikes/s per neuron.
    text = re.sub(r"(?m)^thresholds = .*$", "thresholds = [1e-7]", CART.read_text(encoding="utf-8"))
    spec = tmp_path / "fast.toml"
    spec.write_text(text, encoding="utf-8")
    loop = load_spec(spec).loops[0]
    ic = [[-0.2, 0.0, 0.1, 0.0]]
    opts = SimulationOptions(max_spike_rate=1e8)
    simulate_batch(loop, ic, horizon=1e-4, window=(0.0, 1e-4), workers=1, options=opts, keep=None)  # compiled
    peaks = {}
    lean = None  # the summary-only batch, compared with the one that keeps every trajectory
    for keep in (None, "all"):
        tracemalloc.start()
        try:
            res = simulate_batch(loop, ic, horizon=0.05, window=(0.04, 0.05), workers=1, options=opts, keep=keep)
            _, peaks[keep] = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
        assert res.spike_counts.sum() > 1e5
        if keep == "all":
            assert lean is not None
            tr = res.trajectories[0]
            assert np.array_equal(tr.min_interspike, lean.min_interspike[0])
            assert np.array_equal(tr.spike_counts, lean.spike_counts[0])
        lean = res
    assert peaks["all"] > 4e6 > 1e6 > peaks[None], peaks
