"""``spikecert.simulate`` and ``spikecert.report`` from Python (issue 14): a spec path, a
Study and a loop built with python-control take one path; the certificate must be of the
loop and made for the initial conditions simulated; the report is the CLI's page."""

from __future__ import annotations

import numpy as np
import pytest
from memo import certified

import spikecert
from spikecert.cases import MissingBoundError
from spikecert.certify.core import as_study
from spikecert.errors import SpecError


def test_a_loop_certifies_simulates_and_reports_in_a_few_lines(pendulum_results, tmp_path):
    loop, cert, run = pendulum_results
    assert cert.passed and run.status == "sound" and run.sound
    assert [r.label for r in run.runs] == ["continuous", "Delta = 0.01", "Delta = 0.03"]
    assert run.horizon == 5.0 and run.window == (4.5, 5.0)
    assert all(r.batch.envelope_violations == 0 for r in run.runs)
    path = spikecert.report(cert, run, tmp_path / "report.html")
    page = path.read_text()
    assert page.lower().startswith("<!doctype html>") and "angle_meas +" in page  # the output's name in the raster
    text = spikecert.report(cert)
    assert text.lower().startswith("<!doctype html>") and "pendulum" in text


def test_defaults_are_those_of_a_spec_without_a_simulation_table(pendulum):
    build, _ics = pendulum
    study = as_study(build()).with_simulation(horizon=4.0)
    sim = study.simulation
    assert sim.horizon == 4.0 and sim.window == (0.9 * 4.0, 4.0)
    np.testing.assert_array_equal(sim.initial_conditions, [[0.0, 0.0]])
    np.testing.assert_array_equal(sim.x_f0, [0.0]) and np.testing.assert_array_equal(sim.x_c0, [0.0])
    with pytest.raises(SpecError, match=r"^initial_conditions: .*2"):
        study.with_simulation(initial_conditions=[[1.0, 2.0, 3.0]])
    with pytest.raises(SpecError, match=r"^window: is not inside \[0, horizon\]"):
        study.with_simulation(window=(3.0, 5.0))
    with pytest.raises(SpecError, match=r"^horizon: must be finite and positive"):
        study.with_simulation(horizon=-1.0)
    assert study.with_simulation() is study


def test_a_certificate_of_another_loop_or_smaller_initial_conditions_is_refused(pendulum_results, pendulum):
    loop, cert, _run = pendulum_results
    build, ics = pendulum
    other = build(0.02)
    with pytest.raises(SpecError, match="certificate: was made from another spec or loop"):
        spikecert.simulate(other, cert, initial_conditions=ics)
    far = np.asarray(ics) * 3.0
    with pytest.raises(SpecError, match=r"certificate: was made for initial deviations up to \|X\(0\)\| = "):
        spikecert.simulate(loop, cert, deltas=[0.01, 0.03], initial_conditions=far, horizon=5.0)
    bare = spikecert.certify(loop)  # no initial conditions: no dwell time from t = 0 was certified for any
    with pytest.raises(SpecError, match="certificate: was made for no initial conditions"):
        spikecert.simulate(loop, bare, initial_conditions=ics)
    with pytest.raises(MissingBoundError):
        spikecert.simulate(loop, cert, deltas=[0.05], initial_conditions=ics, horizon=5.0)
    with pytest.raises(SpecError, match="spec: is of type int"):
        spikecert.simulate(3)


def test_a_spec_file_goes_through_the_same_path(examples_dir):
    spec = examples_dir / "cart_pendulum.toml"
    cert = spikecert.certify(spec, deltas=[0.1])
    run = spikecert.simulate(spec, cert, deltas=[0.1], horizon=2.0, max_ics=2, continuous=False)
    assert run.certificate is cert and [r.label for r in run.runs] == ["Delta = 0.1"]
    assert run.runs[0].batch.n_initial_conditions == 2 and run.study.source == str(spec)


def test_a_report_refuses_a_simulation_of_another_certificate(pendulum_results, cart_spec):
    _loop, cert, run = pendulum_results
    other = certified(cart_spec)  # another spec's certificate, made once per session (tests/memo.py)
    with pytest.raises(SpecError, match="simulation: was validated against another certificate"):
        spikecert.report(other, run)
