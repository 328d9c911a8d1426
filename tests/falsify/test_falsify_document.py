"""The falsification document's types: gaps and verdicts per claim, and readers that name
what is wrong with a file."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spikecert.cases import Threshold
from spikecert.errors import SpecError
from spikecert.falsify.document import (
    FALSIFY_FORMAT,
    FALSIFY_VERSION,
    ClaimResult,
    DwellDetails,
    EnvelopeDetails,
    Falsification,
    NotMeasured,
    UltimateDetails,
    Witness,
)


def _witness() -> Witness:
    return Witness(threshold=Threshold.of(0.01, 2), x_p0=np.array([0.1, 0.0]), x_f0=np.array([0.3, -0.2]),
                   x_c0=np.zeros(3), x_g0=np.zeros(0), xi0=np.array([[0.004, 0.0], [0.01, 0.0025]]),
                   signals=(("noise[0]", "0.1*tanh(40.0*sin(2.0*t + 0.0))"),), horizon=3.0, window=(2.0, 3.0),
                   t=1.5, neuron=(1, 2))


@pytest.mark.parametrize("claim, attained, certified, allowance, gap, beaten", [
    ("envelope", 2.0, 1.0, 1e-11, 0.5, True),
    ("envelope", 1.0, 1.0, 1e-11, 1.0, False),
    ("dwell_time", 2.0, 1.0, 0.0, 2.0, False),  # measured gaps longer than certified: fine
    ("dwell_time", 0.5, 1.0, 0.0, 0.5, True),
    ("ultimate_bound", 0.5, 1.0, 0.0, 2.0, False),
    ("ultimate_bound", 0.0, 1.0, 0.0, math.inf, False),
])
def test_gap_and_beaten(claim, attained, certified, allowance, gap, beaten):
    r = ClaimResult(claim, attained=attained, certified=certified, witness=None, allowance=allowance)
    assert r.gap == pytest.approx(gap) and r.beaten is beaten
    lo, hi = r.interval
    assert (lo, hi) == ((certified, attained) if claim == "dwell_time" else (attained, certified))


@pytest.mark.parametrize("attained, window_envelope, beaten, above", [
    (0.5, 0.333, True, True),  # beyond the envelope over the window: a finite-time statement refuted
    (0.0970734, 0.333, False, True),  # tests/falsify/data/slow_sinusoid.toml: above the limsup bound only
    (0.0962072, 0.333, False, False),  # at the limsup bound (0.0962072 + the allowance)
    (0.05, 0.333, False, False),
    (0.5, None, False, True),  # no envelope: nothing finite-time to refute
])
def test_a_settled_window_refutes_only_the_envelope_over_it(attained, window_envelope, beaten, above):
    """fix24.5: a limsup claim is never refuted by a finite run; the window max is a
    soundness bug only beyond the envelope over the window (plus the accuracy), and
    above the limsup bound it is a warning (above_limsup)."""
    r = ClaimResult("ultimate_bound", attained=attained, certified=0.0962072, witness=None, allowance=1e-9,
                    settled=True, window_envelope=window_envelope)
    assert r.beaten is beaten and r.above_limsup is above
    assert r.refuted_against == window_envelope and r.reference == 0.0962072  # the interval stays [attained, U]
    assert r.interval == (attained, 0.0962072)
    d = r.to_dict()
    assert d["beaten"] is beaten and d["above_limsup"] is above
    back = ClaimResult.from_dict(d, "c")
    assert back.beaten is beaten and back.above_limsup is above


def test_a_real_violation_among_the_reruns_is_never_discarded():
    """fix24.5: the reruns' result preferred any settled window, so an unsettled rerun that
    beats its window envelope (a real violation) was dropped for a settled one."""
    from spikecert.falsify.core import worst_rerun

    settled = ClaimResult("ultimate_bound", attained=0.09, certified=0.1, witness=None, allowance=1e-9, settled=True,
                          window_envelope=0.3)
    violation = ClaimResult("ultimate_bound", attained=2.0, certified=0.1, witness=None, allowance=1e-9,
                            settled=False, window_envelope=1.0)
    quiet = ClaimResult("ultimate_bound", attained=0.5, certified=0.1, witness=None, allowance=1e-9, settled=False,
                        window_envelope=1.0)
    assert worst_rerun([settled, violation, quiet]) is violation and violation.beaten
    assert worst_rerun([quiet, settled]) is settled  # without a violation a settled window tests the limsup


@pytest.mark.parametrize("attained, window_envelope, allowance, gap, beaten", [
    (0.067, 0.5, 0.0, 0.5 / 0.067, False),  # above the limsup bound 0.001, inside the window's envelope
    (0.6, 0.5, 1e-9, 0.5 / 0.6, True),  # beyond the envelope over the window: the certificate is refuted
    (0.067, None, 0.0, None, False),  # no envelope: nothing certified over a finite window
])
def test_an_unsettled_window_is_compared_with_the_envelope_over_it(attained, window_envelope, allowance, gap,
                                                                   beaten):
    r = ClaimResult("ultimate_bound", attained=attained, certified=0.001, witness=None, allowance=allowance,
                    settled=False, window_envelope=window_envelope)
    assert r.reference == window_envelope and r.beaten is beaten
    assert r.gap == (None if gap is None else pytest.approx(gap))
    assert r.interval == (None if window_envelope is None else (attained, window_envelope))
    d = r.to_dict()
    assert d["settled"] is False and d["window_envelope"] == window_envelope and d["compared_with"] == window_envelope
    back = ClaimResult.from_dict(d, "c")
    assert back.settled is False and back.window_envelope == window_envelope and back.beaten is beaten


def test_a_claim_without_values_is_never_beaten():
    r = ClaimResult("dwell_time", attained=None, certified=None, witness=None)
    assert r.gap is None and r.interval is None and not r.beaten


@pytest.mark.parametrize("claim, details, table", [
    ("ultimate_bound", UltimateDetails(x0_norm=0.7, transient=0.01, search_window_max=0.2, reruns=4),
     {"search_window_max": 0.2, "reruns": 4, "x0_norm": 0.7, "transient": 0.01}),
    ("ultimate_bound", UltimateDetails(x0_norm=0.7, transient=float("inf")), {"x0_norm": 0.7, "transient": "inf"}),
    ("envelope", EnvelopeDetails(ratio=0.5, x0_norm=None, envelope={"c": 2.0, "sigma": 1.0, "b": 0.1}),
     {"ratio": 0.5, "x0_norm": None, "envelope": {"c": 2.0, "sigma": 1.0, "b": 0.1}}),
    ("dwell_time", DwellDetails(neuron=(2, 1), x0_norm=0.3), {"neuron": [2, 1], "x0_norm": 0.3}),
    ("dwell_time", NotMeasured("the continuous baseline does not spike"),
     {"reason": "the continuous baseline does not spike"}),
    ("envelope", None, {}),
])
def test_a_claims_details_are_a_record_written_as_its_table_and_read_back(claim, details, table):
    r = ClaimResult(claim, attained=None, certified=None, witness=None, details=details)
    written = r.to_dict()["details"]
    assert written == table and list(written) == list(table)  # the keys in the order of the free-form dict
    back = ClaimResult.from_dict(r.to_dict(), "c")
    assert back.details == details and back.to_dict() == r.to_dict()
    assert back.x0_norm == (None if details is None or isinstance(details, NotMeasured) else details.x0_norm)


def test_witness_round_trips():
    w = _witness()
    back = Witness.from_dict(w.to_dict(), "w")
    assert back.to_dict() == w.to_dict() and back.neuron == (1, 2) and back.label == "Delta = 0.01"
    assert np.array_equal(back.xi0, w.xi0) and np.array_equal(back.x_f0, [0.3, -0.2]) and back.x_g0.shape == (0,)
    baseline = Witness.from_dict(dict(w.to_dict(), xi0=None, thresholds=None), "w")
    assert baseline.xi0 is None


def _doc() -> dict:
    claim = ClaimResult("ultimate_bound", attained=0.5, certified=1.0, witness=_witness()).to_dict()
    return dict(format=FALSIFY_FORMAT, version=FALSIFY_VERSION, name="x", spec_sha256=None, spec_path=None,
                command="", seed=0, budget=1, horizon=3.0, long_horizon=9.0, window=[2.0, 3.0], envelope_after=1.0,
                search_space={}, cases=[dict(case="Delta = 0.01", thresholds=[[0.01, 0.01], [0.01, 0.01]],
                                             claims=[claim], evaluations=1, wall_time_s=0.0)], wall_time_s=0.0)


def test_a_minimal_document_reads():
    doc = Falsification.from_dict(_doc(), "f.json")
    assert doc.cases[0].claim("ultimate_bound").gap == 2.0 and doc.status == "no_counterexample"


@pytest.mark.parametrize("change, message", [
    (lambda d: d.update(format="spikecert.certificate"), "not a falsification document"),
    (lambda d: d.update(version=99), "version 99"),
    (lambda d: d.update(version=1), "version 1 .*full initial state.*run spikecert falsify again"),
    (lambda d: d["cases"][0]["claims"][0]["witness"].pop("xi0"), "not a witness"),
    (lambda d: d.pop("seed"), "not a falsification document"),
    (lambda d: d["cases"][0]["claims"][0].update(claim="speed"), "not a known claim"),
    (lambda d: d["cases"][0]["claims"][0]["witness"].pop("x_p0"), "not a witness"),
])
def test_a_bad_document_is_refused_with_its_place(change, message):
    d = _doc()
    change(d)
    with pytest.raises(SpecError, match=message) as info:
        Falsification.from_dict(d, "f.json")
    assert "f.json" in str(info.value)
