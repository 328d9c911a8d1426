"""The bound_quality check (issue 24, defect 7b; THEORY 4.4): a sound bound far beyond
anything usable is marked vacuous, with its cause and what to try; the bundled examples
are not; a bound that was not computed is never called vacuous."""

from __future__ import annotations

import dataclasses
import io
from pathlib import Path

import numpy as np
import pytest
from memo import certified

from spikecert.cases import Envelope, Threshold
from spikecert.certify.context import CheckContext
from spikecert.certify.core import check_context
from spikecert.certify.quality import case_figures, check_bound_quality, conditioning
from spikecert.certify.result import BoundEntry
from spikecert.spec import load_spec
from spikecert.tolerances import DEFAULT_TOLERANCES as TOL

HIGH_GAIN = Path(__file__).parent / "specs" / "high_gain_observer.toml"


@pytest.fixture(scope="module")
def high_gain():
    """The high-gain observer loop of issue 24 (tests/certify/specs): its study and certificate."""
    study = load_spec(HIGH_GAIN)
    return study, certified(study)


def _context(study, bounds) -> CheckContext:
    return check_context(study, TOL).with_bounds(tuple(bounds))


def test_the_high_gain_observer_loop_is_certified_but_vacuous(high_gain):
    _, cert = high_gain
    assert cert.passed and cert.verdict == "certified"  # sound: still a certificate
    q = cert.check("bound_quality")
    assert q.status == "warn" and q.data["vacuous"] is True
    assert q.detail.startswith("VACUOUS")
    cases = {c["case"]: c for c in q.data["cases"]}
    assert set(cases["Delta = 0.01"]["vacuous"]) == {"envelope_gain", "ultimate", "max_spike_rate"}
    assert cases["Delta = 0.01"]["figures"]["envelope_gain"] > TOL.vacuous_envelope_gain
    assert q.margin < 0  # orders of magnitude beyond the worst criterion
    # the cause, from computed numbers: the conditioning of the loop and the measured peak
    cond = q.data["conditioning"]
    assert 4.2e5 < cond["measured_peak"] < 4.4e5 and cond["eigenvector_condition"] > 1e8
    assert "eigenvector condition number" in q.detail and "measured on a grid" in q.detail
    assert "Try: balance the realization" in q.detail and "smaller thresholds" in q.detail
    assert q.data["criteria"]["vacuous_envelope_gain"] == TOL.vacuous_envelope_gain


def test_certify_prints_the_verdict_with_the_vacuous_line(high_gain):
    from spikecert.cli.certify import render

    buf = io.StringIO()
    render(high_gain[1], file=buf)
    lines = buf.getvalue().splitlines()
    verdict = next(k for k, line in enumerate(lines) if line.startswith("CERTIFIED"))
    assert lines[verdict + 1].startswith("VACUOUS BOUNDS  sound, but far beyond anything usable (bound_quality): "
                                         "continuous: envelope constant min_k c_k = 5.86e+06 > 1e+06")


def test_the_report_banner_says_vacuous(high_gain):
    from spikecert.reports import ReportData, render_report

    study, cert = high_gain
    html = render_report(ReportData.from_results(cert, None, study=study))
    banner = html[html.index('id="verdict"'):html.index("</header>")]
    assert "CERTIFIED, BUT VACUOUS" in banner and "envelope constant min_k c_k = 5.86e+06 &gt; 1e+06" in banner
    assert "<code>bound_quality</code>" in html


def test_the_criteria_are_tolerances(high_gain):
    """Raising the criteria above this loop's figures makes its bounds acceptable."""
    study, cert = high_gain
    tol = dataclasses.replace(TOL, vacuous_envelope_gain=1e8, vacuous_ultimate_ratio=1e7, vacuous_spike_rate=1e7)
    res = check_bound_quality(dataclasses.replace(_context(study, cert.bounds), tol=tol))
    assert res.status == "pass" and res.data["vacuous"] is False and res.margin > 0


def test_bounds_that_were_not_computed_are_never_called_vacuous(high_gain):
    study, cert = high_gain
    empty = [dataclasses.replace(b, ultimate_bound_xp=None, envelope=None, min_interspike_time=None,
                                 max_spike_rate=None, dwell_time_from_t0=None) for b in cert.bounds]
    res = check_bound_quality(_context(study, empty))
    assert res.status == "skip" and "vacuous" not in res.detail.lower().replace("not judged", "")
    assert res.data["vacuous"] is False


def test_a_dwell_time_below_a_nanosecond_is_vacuous(high_gain):
    """The dwell time from t = 0 of 1.2e-40 s that the loop had before the semigroup fix."""
    study, cert = high_gain
    b = cert.bounds[1]
    tiny = dataclasses.replace(b, dwell_time_from_t0=[[1.2e-40, 1.2e-40]],
                               envelope=Envelope(2.4e39, 3.3e-5, b.envelope.b))
    res = check_bound_quality(_context(study, [tiny]))
    assert res.status == "warn"
    assert "dwell time from t = 0 1.2e-40 s < 1e-09 s" in res.detail
    assert "envelope constant min_k c_k = 2.4e+39 > 1e+06" in res.detail


def test_case_figures_read_the_family_and_ignore_what_is_missing():
    env = Envelope(3660.0, 0.5, 0.1, terms=((14.0, 0.1, 0.2), (20.0, 1.0, 0.3)))
    b = BoundEntry(threshold=Threshold.of(0.01, 1), ultimate_bound_xp=0.1, envelope=env,
                   max_spike_rate=[[10.0, float("inf")]], dwell_time_from_t0=[[0.5, float("inf")]])
    fig = case_figures(b, 0.2)
    assert fig == dict(envelope_gain=14.0, ultimate=0.1, ultimate_ratio=pytest.approx(0.5), max_spike_rate=10.0,
                       dwell_time_from_t0=0.5)
    assert case_figures(b, None)["ultimate_ratio"] is None  # no initial conditions: no scale for the ultimate bound


def test_conditioning_of_a_normal_loop(make_loop):
    """x' = -x + u, u = -y_hat: a normal closed loop whose |C_xp exp(At)| peaks at 1 (t = 0)."""
    low = make_loop([[-1.0]], [[1.0]], [[1.0]], [[-10.0]], [[10.0]], [[1.0]], D_c=[[-1.0]]).lower()
    cond = conditioning(low, TOL)
    assert cond.peak == pytest.approx(1.0, rel=1e-12)
    assert 1.0 <= cond.eigvec_cond < 10.0


@pytest.mark.parametrize("spec", ["cart_pendulum.toml", "cart_pendulum_actuator.toml", "cart_pendulum_both.toml"])
def test_the_bundled_lti_examples_are_not_vacuous(examples_dir, spec):
    q = certified(examples_dir / spec).check("bound_quality")
    assert q.status == "pass" and q.data["vacuous"] is False and q.margin > 0.5  # within the criteria, 3x at least


@pytest.mark.slow
@pytest.mark.parametrize("spec", ["single_link_manipulator.toml", "single_link_manipulator_actuator.toml"])
def test_the_bundled_nonlinear_examples_are_not_vacuous(examples_dir, spec):
    q = certified(examples_dir / spec).check("bound_quality")
    assert q.status == "pass" and q.data["vacuous"] is False and np.isfinite(q.margin)
