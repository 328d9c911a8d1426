"""The bound_quality check (issue 24, defect 7b; THEORY 4.4): a sound bound far beyond
anything usable is marked vacuous, with its cause and what to try; the bundled examples
are not; a bound that was not computed is never called vacuous."""

from __future__ import annotations

import dataclasses
import io
import math
from pathlib import Path

import numpy as np
import pytest
from memo import certified

from spikecert.cases import Envelope, Threshold
from spikecert.certify import certify
from spikecert.certify.context import CheckContext
from spikecert.certify.core import check_context
from spikecert.certify.quality import case_figures, check_bound_quality, conditioning
from spikecert.certify.records import Tight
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
    env = Envelope(3660.0, 0.5, 0.1, terms=((14.0, 0.1, 0.2), (20.0, 1.0, 0.3), (1.0, 1.0, 5.0)))
    b = BoundEntry(threshold=Threshold.of(0.01, 1), ultimate_bound_xp=0.1, envelope=env,
                   max_spike_rate=[[10.0, 0.0]], dwell_time_from_t0=[[0.5, float("inf")]])
    fig = case_figures(b, 0.2)
    # (1, 1, 5): a term whose offset is 50 x the family's does not make the transient usable
    assert fig == dict(envelope_gain=14.0, ultimate=0.1, ultimate_scale=0.2, ultimate_ratio=pytest.approx(0.5),
                       max_spike_rate=10.0, dwell_time_from_t0=0.5)
    assert case_figures(b, None)["ultimate_ratio"] is None  # no initial conditions: no scale for the ultimate bound
    assert case_figures(b, None, 0.05)["ultimate_ratio"] == pytest.approx(2.0)  # the noise's own scale
    assert case_figures(b, 0.2, 0.5)["ultimate_scale"] == 0.5


def test_a_dwell_time_that_underflowed_to_zero_is_judged_vacuous(high_gain):
    """fix24.3: a dwell time of 0 (rate inf) was dropped as not finite and escaped judgement."""
    study, cert = high_gain
    b = dataclasses.replace(cert.bounds[1], dwell_time_from_t0=[[0.0, 0.0]], max_spike_rate=[[math.inf, math.inf]])
    fig = case_figures(b, 1.0)
    assert fig["dwell_time_from_t0"] == 0.0 and fig["max_spike_rate"] == math.inf
    res = check_bound_quality(_context(study, [b]))
    assert res.status == "warn"
    found = res.data["cases"][0]["vacuous"]
    assert "dwell_time_from_t0" in found and "max_spike_rate" in found
    assert "dwell time from t = 0 0 s < 1e-09 s" in res.detail and "max spike rate inf/s" in res.detail


OFFSET = """
version = 1
name = "well-conditioned loop with a large output offset"
[plant]
A = [[-0.2]]
B = [[1]]
C = [[1]]
y0 = [1e8]
[encoder]
amplitude_ratio = 1
initial_potential = 0
[decoder]
A = [[-10]]
B = [[10]]
C = [[1]]
[controller]
type = "lti"
D = [[-0.1]]
u0 = [1e7]
[analysis]
thresholds = [0.01]
[simulation]
horizon = 10
window = [9, 10]
initial_conditions = [[0.1]]
x_f0 = 1e8
"""


def test_a_fast_rate_set_by_the_output_offset_names_the_offset(tmp_path):
    """fix24.3: a scalar, well-conditioned loop with y0 = 1e8 and Delta = 0.01 fires at
    1e10/s because of its offset (the bound is tight): the cause was "the conditioning of
    the loop (eigenvector condition number 2.5)" and the advice "slower observer poles"."""
    path = tmp_path / "offset.toml"
    path.write_text(OFFSET)
    q = certify(load_spec(path)).check("bound_quality")
    assert q.status == "warn" and set(q.data["cases"][-1]["vacuous"]) == {"max_spike_rate", "dwell_time_from_t0"}
    assert "of which the output offset y_0 pushes 1e+08" in q.detail
    assert "the figure is the loop's own, not a loss of the bound" in q.detail
    assert "conditioning" not in q.detail and "eigenvector condition number" not in q.detail
    assert "slower observer poles" not in q.detail and "balance the realization" not in q.detail
    assert "larger thresholds on the neurons of that channel" in q.detail


SLOW = (Path(__file__).parent.parent / "falsify" / "data" / "slow_sinusoid.toml")


def test_an_exact_noise_limited_bound_is_not_vacuous_however_small_x0():
    """fix24.3: |X0|max = 1e-9 (w = sin t): the exact noise-limited ultimate bound 0.0962
    was "far beyond anything usable" (> 1e3 |X0|max) and check failed it.  It is compared
    with what the noise alone makes the loop attain (0.0962) instead."""
    study = load_spec(SLOW)
    cert = certify(study)
    q = cert.check("bound_quality")
    assert q.status == "pass" and q.data["vacuous"] is False
    assert q.data["noise_scale"] == pytest.approx(cert.bounds[0].ultimate_bound_xp, rel=1e-6)
    assert q.data["initial_deviation_max"] == pytest.approx(1e-9)
    assert "1000 x max(|X0|max, noise scale) = 1000 x 0.0962" in q.detail
    # the same bound against |X0|max alone would be vacuous
    res = check_bound_quality(dataclasses.replace(_context(study, cert.bounds), bounds=tuple(
        dataclasses.replace(b, tight=Tight()) for b in cert.bounds)))
    assert res.status == "warn" and "ultimate bound 0.0962 > 1000 x 1e-09" in res.detail


OVERFLOW = """
version = 1
name = "unstable plant, observer controller (tests/certify/test_verdicts.py)"
[plant]
A = [[0, 1], [2, 0]]
B = [[0], [1]]
C = [[1, 0]]
[encoder]
amplitude_ratio = 1
initial_potential = 0
[decoder]
A = [[-1]]
B = [[1]]
C = [[1]]
[controller]
type = "observer"
state_poles = [-1, -2, -3]
observer_poles = [-10, -11, -12]
[analysis]
thresholds = [0.01, 1e308]
[simulation]
horizon = 10
window = [9, 10]
initial_conditions = [[0.1, 0]]
"""


def test_the_pass_text_says_what_was_judged_and_what_was_not(tmp_path):
    """fix24.3: a case whose bounds overflowed (Delta = 1e308 on a two-state loop: no
    ultimate bound, no envelope, no dwell time) is not judged, and the pass text says so
    instead of "every envelope constant <= ...", which claimed it for every case."""
    path = tmp_path / "overflow.toml"
    path.write_text(OVERFLOW)
    q = certify(load_spec(path)).check("bound_quality")
    assert q.status == "pass"
    assert "every envelope constant" not in q.detail
    assert "envelope constant <= 1e+06 (continuous, Delta = 0.01)" in q.detail
    assert ("not judged (not computed): envelope constant of Delta = 1e+308, ultimate bound of Delta = 1e+308, "
            "spike rate of Delta = 1e+308, dwell time from t = 0 of Delta = 1e+308") in q.detail
    assert q.data["not_judged"]["envelope_gain"] == ["Delta = 1e+308"]


def test_no_cause_reads_nan_without_a_baseline(high_gain):
    """fix24.3: "noise and disturbance: the continuous baseline's ultimate bound is already
    nan" when the study had no baseline case."""
    study, cert = high_gain
    spiking = [b for b in cert.bounds if not b.continuous]
    res = check_bound_quality(_context(study, spiking))
    assert res.status == "warn" and "ultimate" in res.data["cases"][0]["vacuous"]
    assert "nan" not in res.detail
    assert "no continuous baseline was computed to tell them apart" in res.detail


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
    # every case judged: said once, not case by case
    assert q.detail.startswith("no vacuous bound: envelope constant <= 1e+06 (every case); ultimate bound <= ")
    assert "spike rate <= 1e+06/s (every threshold)" in q.detail and "Delta =" not in q.detail


@pytest.mark.slow
@pytest.mark.parametrize("spec", ["single_link_manipulator.toml", "single_link_manipulator_actuator.toml"])
def test_the_bundled_nonlinear_examples_are_not_vacuous(examples_dir, spec):
    q = certified(examples_dir / spec).check("bound_quality")
    assert q.status == "pass" and q.data["vacuous"] is False and np.isfinite(q.margin)


def test_an_ultimate_bound_without_a_scale_is_not_called_not_computed(tmp_path):
    """Review: with no noise, no disturbance and no initial conditions the ultimate bounds
    are computed but have nothing to be judged against; the text said "not judged (not
    computed)" of them."""
    spec = (Path(__file__).parents[1] / "ci" / "data" / "first_order.toml").read_text()
    noise = '[noise]\nsignals = ["noise_amp*sin(2*pi*5*t)"]\n'
    assert noise in spec and "\n[simulation]" in spec
    path = tmp_path / "no_scale.toml"
    path.write_text(spec.replace(noise, "").split("\n[simulation]")[0])
    cert = certify(load_spec(path))
    q = cert.check("bound_quality")
    assert all(b.ultimate_bound_xp is not None for b in cert.bounds)
    assert q.status == "pass" and "among those judged" in q.detail
    assert "ultimate bound of continuous" not in q.detail.split("not judged (not computed)")[-1].split(";")[0]
    assert ("ultimate bound of continuous, Delta = 0.01, Delta = 0.1 not judged (computed, but no initial "
            "conditions and no noise or disturbance give it a scale)") in q.detail
    assert q.data["not_judged_no_scale"] == {"ultimate": ["continuous", "Delta = 0.01", "Delta = 0.1"]}
