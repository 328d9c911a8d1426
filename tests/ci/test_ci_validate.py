"""``--validate``: short simulations inside the certified envelopes, failures on violations."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest
from ci_support import PASSING
from memo import certified

from spikecert.certify import certify
from spikecert.ci.validation import validate
from spikecert.errors import SpecError
from spikecert.spec import load_spec

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def study_and_cert():
    study = load_spec(PASSING)
    return study, certified(study)


def _shrunk(cert, factor):
    """The certificate with every envelope scaled down by ``factor`` (a wrong certificate)."""
    bounds = tuple(dataclasses.replace(b, envelope=dataclasses.replace(b.envelope, c=b.envelope.c * factor,
                                                                      b=b.envelope.b * factor))
                   for b in cert.bounds)
    return dataclasses.replace(cert, bounds=bounds)


@pytest.mark.slow
def test_certified_envelopes_hold_in_simulation(study_and_cert):
    study, cert = study_and_cert
    v = validate(study, cert, n_initial=2, horizon=1.0)
    assert v.status == "pass"
    assert [e.delta for e in v.entries] == ["continuous", "Delta = 0.01", "Delta = 0.1"]
    assert all(e.status == "pass" and e.n_initial == 2 and e.violations == 0 and e.worst_margin > 0
               for e in v.entries)
    assert v.horizon == 1.0


@pytest.mark.slow
def test_violated_envelope_fails(study_and_cert):
    study, cert = study_and_cert
    v = validate(study, _shrunk(cert, 1e-3), n_initial=3, horizon=1.0)
    assert v.status == "fail"
    assert all(e.status == "fail" and e.violations == 3 and e.worst_margin < 0 for e in v.entries)
    assert "3 of 3 trajectories leave the envelope" in v.entries[1].detail


@pytest.mark.slow
def test_horizon_is_capped_by_the_spec(study_and_cert):
    study, cert = study_and_cert
    assert validate(study, cert, n_initial=1, horizon=60.0).horizon == study.simulation.horizon


def test_a_validation_above_the_work_limit_is_refused_before_it_starts(study_and_cert):
    study, cert = study_and_cert
    with pytest.raises(SpecError, match=r"^--max-work: the run is too long to start: about [0-9.e]+ integrator steps "
                                        r"and [0-9.e]+ spikes \(--validate: horizon 2 s x 9 trajectories: 3 initial "
                                        r"conditions x 3 cases; .*shorten the run \(--validate-horizon, "
                                        r"--validate-initial\)"):
        validate(study, cert, max_work=10)


def test_missing_envelope_is_skipped(study_and_cert):
    study, cert = study_and_cert
    bounds = tuple(dataclasses.replace(b, envelope=None) for b in cert.bounds)
    v = validate(study, dataclasses.replace(cert, bounds=bounds))
    assert v.status == "skip" and all(e.detail == "no finite envelope certified" for e in v.entries)


@pytest.mark.slow
def test_cli_validate_pass_and_fail(cli, passing_spec, monkeypatch, study_and_cert):
    r = cli("check", passing_spec, "--validate", "--validate-horizon", "1", "--validate-initial", "2")
    assert r.code == 0
    assert "validation pass (1 s" in r.out
    assert r.out.count("trajectories inside the envelope") == 3

    import spikecert.ci.runner as runner

    real = runner.certify
    monkeypatch.setattr(runner, "certify", lambda study, **kw: _shrunk(real(study, **kw), 1e-3))
    r = cli("check", passing_spec, "--validate", "--validate-horizon", "1")
    assert r.code == 1
    line = next(ln for ln in r.out.splitlines() if ln.startswith("FAIL"))
    assert "validation failed: continuous, Delta = 0.01, Delta = 0.1" in line


def test_a_certified_rate_above_the_default_zeno_guard_validates(tmp_path):
    # Cart-pendulum at Delta = 1e-7 from x_p(0) = (-0.2, 0, 0.1, 0): one neuron fires above
    # 1e6 spikes/s (the default guard), which its certified dwell time (~1e-10 s) allows.
    text = (ROOT / "examples" / "cart_pendulum.toml").read_text(encoding="utf-8")
    text = re.sub(r"(?m)^thresholds = .*$", "thresholds = [1e-7]", text)
    text = re.sub(r"(?ms)^grid = .*?\]\n", "grid = [-0.2, 0, 0.1, 0]\n", text)
    spec = tmp_path / "fast.toml"
    spec.write_text(text, encoding="utf-8")
    study = load_spec(spec)
    v = validate(study, certify(study), n_initial=1, horizon=1e-4)
    assert [(e.delta, e.status) for e in v.entries] == [("continuous", "pass"), ("Delta = 1e-07", "pass")], v.detail


@pytest.mark.slow
def test_a_dwell_time_beaten_in_simulation_fails_validation(study_and_cert):
    """validate judges a case as simulate does: a measured inter-spike time below the
    certified dwell time fails it, even inside the envelope (it used to pass)."""
    study, cert = study_and_cert
    bounds = tuple(b if b.continuous else dataclasses.replace(b, dwell_time_from_t0=[[10.0, 10.0]] * b.threshold.n_y)
                   for b in cert.bounds)
    v = validate(study, dataclasses.replace(cert, bounds=bounds), n_initial=2, horizon=1.0)
    assert v.status == "fail"
    assert v.entries[0].status == "pass"  # the baseline has no dwell time
    for e in v.entries[1:]:
        assert e.status == "fail" and e.violations == 0, e.detail  # inside the envelope, yet beaten
        assert "below the certified dwell time 10 s" in e.detail


def test_a_spiking_case_without_dwell_time_is_not_validated(study_and_cert):
    study, cert = study_and_cert
    bounds = tuple(dataclasses.replace(b, dwell_time_from_t0=None) for b in cert.bounds)
    v = validate(study, dataclasses.replace(cert, bounds=bounds), n_initial=1, horizon=0.2)
    assert v.status == "skip"
    assert [e.status for e in v.entries] == ["pass", "skip", "skip"]
    assert v.entries[1].detail.startswith("no certified dwell time")
