"""The case types every stage shares: Threshold, Case, Envelope (spikecert/cases.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from memo import certified

from spikecert.cases import (
    CONTINUOUS,
    Case,
    Envelope,
    MissingBoundError,
    Threshold,
    by_case,
    case_key,
    case_label,
    cases_text,
)
from spikecert.certify.result import Certificate
from spikecert.errors import SpecError
from spikecert.spec import load_spec


def test_a_number_broadcasts_and_equals_its_per_neuron_form():
    a = Threshold.of(0.01, 2)
    b = Threshold.of([[0.01, 0.01], [0.01, 0.01]])
    assert a == b and hash(a) == hash(b) and a.key == ((0.01, 0.01), (0.01, 0.01))
    assert a.uniform == 0.01 and a.text() == "0.01" and a.to_json() == 0.01
    assert a.array.shape == (2, 2) and not a.array.flags.writeable


def test_thresholds_one_ulp_apart_are_different_cases_with_different_labels():
    a = Threshold.of(0.01, 1)
    b = Threshold.of(np.nextafter(0.01, 1.0), 1)
    assert a != b and a.key != b.key
    assert case_label(a) != case_label(b)  # exact digits: a label never merges two cases
    assert b.text() == repr(float(np.nextafter(0.01, 1.0)))


def test_per_neuron_text_and_json_round_trip():
    th = Threshold.of([[0.001, 0.002], [1.0, 1e-05]])
    assert th.uniform is None
    assert th.text() == "[[0.001, 0.002], [1, 1e-05]]"
    assert case_label(th) == "Delta = [[0.001, 0.002], [1, 1e-05]]"
    assert Threshold.of(json.loads(json.dumps(th.to_json()))) == th


@pytest.mark.parametrize("bad, n_y, match", [
    (0.0, 1, "not a positive number"), (-1.0, 2, "not a positive number"), (float("nan"), 1, "not a positive"),
    (float("inf"), 1, "not a positive"), ([[0.1, 0.1]], 2, "shape"), ([0.1, 0.2, 0.3], None, "shape"),
    ("abc", 1, "not a number"), (0.1, None, "number of channels is not known"),
])
def test_bad_thresholds_are_spec_errors(bad, n_y, match):
    with pytest.raises(SpecError, match=match):
        Threshold.of(bad, n_y)


def test_case_keys_and_labels():
    assert case_key(None) == CONTINUOUS and case_label(None) == "continuous"
    th = Threshold.of(0.1, 1)
    case = Case(th, loop=None)  # type: ignore[arg-type]  # the loop does not enter keys or labels
    assert case.key == th.key == case_key(th) == case_key(case)
    assert case.label == "Delta = 0.1" and case.text() == "0.1" and not case.continuous
    assert Case(None, loop=None).continuous  # type: ignore[arg-type]


@pytest.mark.parametrize("c, sigma, b", [(float("inf"), 1.0, 0.0), (1.0, float("nan"), 0.0), (-1.0, 1.0, 0.0),
                                         (1.0, 1.0, -0.5), ("1", 1.0, 0.0)])
def test_an_envelope_is_finite_with_nonnegative_c_and_b(c, sigma, b):
    with pytest.raises(ValueError):
        Envelope(c, sigma, b)


def test_envelope_value_and_round_trip():
    env = Envelope(2.0, 0.5, 0.1)
    assert env.at(0.0, 3.0) == pytest.approx(6.1)
    assert env.at(2.0, 1.0) == pytest.approx(2.0 * np.exp(-1.0) + 0.1)
    assert Envelope.from_dict(env.to_dict()) == env and env.as_tuple() == (2.0, 0.5, 0.1)


def test_single_term_envelope_json_is_unchanged():
    """A one-term envelope writes exactly the three numbers of before (no "terms" key)."""
    assert Envelope(2.0, 0.5, 0.1).to_dict() == {"c": 2.0, "sigma": 0.5, "b": 0.1}
    assert Envelope(2.0, 0.5, 0.1).family == ((2.0, 0.5, 0.1),)


def test_envelope_family_is_the_minimum_of_its_terms():
    env = Envelope(100.0, 1.8, 0.5, terms=((15.0, 0.1, 0.5), (40.0, 1.0, 0.2)))
    t = np.array([0.0, 1.0, 3.0, 9.0, 40.0])
    x0 = 0.25
    each = np.array([c * np.exp(-s * t) * x0 + b for c, s, b in env.family])
    np.testing.assert_array_equal(env.at(t, x0), each.min(axis=0))
    assert env.at(0.0, x0) == pytest.approx(15.0 * x0 + 0.5)  # the small-c term at t = 0
    assert env.at(40.0, x0) == pytest.approx(0.2 + 40.0 * np.exp(-40.0) * x0)  # the small-b term late
    assert env.as_tuple() == (100.0, 1.8, 0.5)  # the primary term
    single = Envelope(*env.as_tuple())
    assert np.all(env.at(t, x0) <= single.at(t, x0))  # only tighter than the primary alone


@pytest.mark.parametrize("terms", [
    ((1.0, 0.5, 0.1), (2.0, 1.0, 0.0)),
    (),
])
def test_envelope_round_trips_through_json(terms):
    env = Envelope(3.0, 0.25, 0.5, terms=terms)
    data = json.loads(json.dumps(env.to_dict()))
    assert ("terms" in data) == bool(terms)
    back = Envelope.from_dict(data)
    assert back == env and back.terms == tuple(terms)


@pytest.mark.parametrize("terms", [((float("inf"), 1.0, 0.0),), ((1.0, 1.0, -1e-3),), ((1.0, 1.0),),
                                   ((-2.0, 1.0, 0.0),)])
def test_every_envelope_term_is_checked(terms):
    with pytest.raises(ValueError, match="terms"):
        Envelope(1.0, 1.0, 0.0, terms=terms)


def test_envelope_reader_names_a_malformed_terms_list():
    with pytest.raises(ValueError, match="terms"):
        Envelope.from_dict({"c": 1.0, "sigma": 1.0, "b": 0.0, "terms": [1.0, 2.0]})
    with pytest.raises(ValueError, match="'b'"):
        Envelope.from_dict({"c": 1.0, "sigma": 1.0, "b": 0.0, "terms": [{"c": 1.0, "sigma": 1.0}]})


def test_study_cases_are_built_once_baseline_first(cart_spec):
    study = load_spec(cart_spec)
    assert study.cases[0].continuous and [c.threshold for c in study.cases[1:]] == list(study.thresholds)
    assert [c.label for c in study.cases] == ["continuous", "Delta = 0.0001", "Delta = 0.001", "Delta = 0.01"]
    assert all(c.loop is loop for c, loop in zip(study.cases[1:], study.loops))
    other = study.with_thresholds([0.5])
    assert [c.label for c in other.cases] == ["continuous", "Delta = 0.5"]
    assert study.with_thresholds(None) is study


def test_a_threshold_listed_twice_is_refused(tmp_path, cart_spec):
    text = cart_spec.read_text().replace("thresholds = [1e-4, 1e-3, 1e-2]", "thresholds = [1e-3, 0.001]")
    assert text != cart_spec.read_text()
    path = tmp_path / "twice.toml"
    path.write_text(text)
    with pytest.raises(SpecError, match=r"analysis\.thresholds.*Delta = 0\.001 twice"):
        load_spec(path)


def test_certificate_bounds_are_keyed_by_case_and_survive_json(cart_spec):
    study = load_spec(cart_spec)
    cert = certified(study)  # the session's memo (tests/memo.py)
    assert [b.key for b in cert.bounds] == [c.key for c in study.cases]
    for case in study.cases:
        assert cert.bound(case).label == case.label
    back = Certificate.from_dict(json.loads(json.dumps(cert.to_dict())))
    typed = ("key", "ultimate_bound_xp", "envelope", "min_interspike_time", "max_spike_rate", "dwell_time_from_t0",
             "method")
    for x, y in zip(back.bounds, cert.bounds, strict=True):
        assert [getattr(x, f) for f in typed] == [getattr(y, f) for f in typed]
    assert back.verdict == cert.verdict and [c.status for c in back.checks] == [c.status for c in cert.checks]
    with pytest.raises(MissingBoundError, match=r"Delta = 0\.5 has no bound in the certificate"):
        cert.bound(Threshold.of(0.5, 2))
    assert cert.bound(0.001) is cert.bound(study.cases[2]) is cert.bound([[0.001, 0.001], [0.001, 0.001]])
    with pytest.raises(SpecError, match="shape"):
        cert.bound([[0.001, 0.001]])  # one channel of two
    with pytest.raises(ValueError, match="not 'spikecert.certificate'"):
        Certificate.from_dict(dict(cert.to_dict(), format="spikecert.simulation"))
    with pytest.raises(ValueError, match="version"):
        Certificate.from_dict(dict(cert.to_dict(), version=1))


def test_what_is_said_of_several_cases_is_said_once_naming_them():
    """A reason or an advice that holds for several cases is one entry with every case
    named (in first-seen order); different texts stay apart."""
    said = [("continuous", "no envelope (solver failed)"), ("Delta = 0.1", "no envelope (solver failed)"),
            ("Delta = 1", "the ultimate set leaves the region"), ("Delta = 10", "no envelope (solver failed)"),
            ("Delta = 0.1", "no envelope (solver failed)")]
    assert by_case(said) == [(("continuous", "Delta = 0.1", "Delta = 10"), "no envelope (solver failed)"),
                             (("Delta = 1",), "the ultimate set leaves the region")]
    text = cases_text(said)
    assert text == ("continuous, Delta = 0.1, Delta = 10: no envelope (solver failed); "
                    "Delta = 1: the ultimate set leaves the region")
    assert text.count("solver failed") == 1 and cases_text([]) == ""
