"""run_study: validation of simulations against the certificate (envelope, dwell time)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from spikecert.certify import certify
from spikecert.simulate import run_study
from spikecert.spec import load_spec

CART = Path(__file__).resolve().parents[2] / "examples" / "cart_pendulum.toml"


@pytest.fixture(scope="module")
def cart():
    study = load_spec(CART)
    return study, certify(study)


def test_cart_short_run_is_sound_and_dwell_time_holds(cart):
    study, cert = cart
    run = run_study(study, cert, max_ics=3, horizon=2.0, workers=1)
    assert run.sound
    spiking = [r for r in run.runs if r.delta is not None]
    assert len(spiking) == 3 and run.runs[0].delta is None
    for r in spiking:
        measured = r.min_interspike_measured
        bound = np.asarray(r.bound.details["min_interspike_time_from_t0"])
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
            details = dict(b.details, min_interspike_time_from_t0=[[1.0, 1.0], [1.0, 1.0]])
            b = dataclasses.replace(b, details=details)
        bounds.append(b)
    bad = dataclasses.replace(cert, bounds=tuple(bounds))
    run = run_study(study, bad, deltas=[1e-3], continuous=False, max_ics=2, horizon=1.0, workers=1)
    assert not run.sound
    v = run.runs[0].dwell_violations
    assert v and all(x["measured"] < x["bound"] == 1.0 for x in v)
