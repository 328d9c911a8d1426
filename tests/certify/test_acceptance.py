"""Acceptance logic of ``certify`` (issue "Soundness holes"): each loop here sits just
outside a condition that once let it through, and must be refused; the loops just
inside are simulated from the worst state of their certified set and must obey it."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest
from memo import certified

from spikecert.certify import certify
from spikecert.simulate.simulator import simulate_one
from spikecert.spec import load_spec

PENDULUM = """
version = 1
name = "damped pendulum, phi = z - sin z proven on [-1, 1] only"

[plant]
A = [[0, 1], [-1, -1]]
B = [[0], [1]]
C = "eye(2)"

[plant.nonlinearity]
G = [[0], [1]]
H = [[1, 0]]
phi = ["z - sin(z)"]
lipschitz = [0.46]
region = [[-1, 1]]

[encoder]
amplitude_ratio = 1

[decoder]
A = "-10*eye(2)"
B = "10*eye(2)"
C = "eye(2)"

[controller]
type = "lti"
D = [[-1, -1]]
{noise}
[analysis]
thresholds = {thresholds}

[simulation]
horizon = 10
window = [9, 10]
grid = [{{ start = {lo}, stop = {hi}, num = 5 }}, 0]
x_f0 = 0
x_c0 = 0
"""

CUBIC = """
version = 1
name = "cubic spring, phi = z^3 with L = 3 proven on [-1, 1] only"

[plant]
A = [[0, 1], [-1, -1]]
B = [[0], [1]]
C = "eye(2)"

[plant.nonlinearity]
G = [[0], [1]]
H = [[1, 0]]
phi = ["z**3"]
lipschitz = [3]
region = [[-1, 1]]

[encoder]
amplitude_ratio = 1

[decoder]
A = "-10*eye(2)"
B = "10*eye(2)"
C = "eye(2)"

[controller]
type = "lti"
D = [[-10, -4]]

[analysis]
thresholds = [0.01]

[simulation]
horizon = 3
window = [2, 3]
grid = [{grid}, 0]
x_f0 = 0
x_c0 = 0
"""


def _write(tmp_path, text: str, name: str = "spec.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def _pendulum(tmp_path, *, thresholds="[0.01]", lo=-0.25, hi=0.25, noise=""):
    return _write(tmp_path, PENDULUM.format(thresholds=thresholds, lo=lo, hi=hi, noise=noise))


# --------------------------------------------------------------------------- defect 5: local Lipschitz


def test_local_lipschitz_with_bounds_outside_the_region_is_refused(tmp_path, cli):
    # Delta = 0.5: the ultimate set leaves [-1, 1] (before: certified with a warning, b = 45.9).
    res = cli("certify", _pendulum(tmp_path, thresholds="[0.01, 0.5]", lo=-0.2, hi=0.2))
    assert res.code == 1
    cert = certify(load_spec(tmp_path / "spec.toml"))
    check = cert.check("region_invariance")
    assert check.status == "fail" and not cert.certified
    assert "Delta = 0.5: the ultimate set of the Lyapunov function" in check.detail
    assert all(b.ultimate_bound_xp is None and b.envelope is None for b in cert.bounds if b.delta == 0.5)


def test_local_lipschitz_with_initial_conditions_outside_the_set_is_refused(tmp_path):
    cert = certify(load_spec(_write(tmp_path, CUBIC.format(grid="[0.2, 3]"))))
    # x_p(0) = (3, 0) escapes to infinity at t ~ 1.5; before, this loop was certified (exit 0).
    check = cert.check("region_invariance")
    assert check.status == "fail" and not cert.certified
    assert "initial condition #1" in check.detail and "outside the certified initial set" in check.detail


def test_cubic_from_its_refused_initial_condition_really_escapes(tmp_path):
    """The refused initial condition is a real counterexample, not conservatism."""
    study = load_spec(_write(tmp_path, CUBIC.format(grid="[0.2, 3]")))
    from spikecert.errors import SimulationError

    with pytest.raises(SimulationError):
        tr = simulate_one(study.loops[0], np.array([3.0, 0.0]), 0.0, 0.0, 3.0, (2.0, 3.0), continuous=True,
                          n_record=200, record_events=False)
        assert not np.all(np.isfinite(tr.x_p_norm)) or tr.x_p_norm.max() > 1e6


@pytest.mark.parametrize("half_width", [0.25, 0.5])  # 0.5 needs the LMI solved for room (LMIProblem.invariance)
def test_local_lipschitz_certified_set_is_stated_and_holds_from_its_worst_state(tmp_path, half_width):
    study = load_spec(_pendulum(tmp_path, lo=-half_width, hi=half_width))
    cert = certify(study)
    assert cert.passed, [c.detail for c in cert.failed()]
    check = cert.check("region_invariance")
    assert check.status == "pass" and 0 < check.margin < 1
    low = study.loops[0].lower()
    for b in cert.bounds:
        inv = b.details.region_invariance
        assert inv.proven and inv.ultimate_level < inv.level and inv.initial_level_max < inv.level
        # Worst state of the certified set for the region: the point of {X'PX = c} where
        # z = x_p1 is largest (just inside it).
        P, c = inv.P, inv.level
        row = np.zeros(P.shape[0])
        row[0] = 1.0
        Pinv_l = np.linalg.solve(P, row)
        X0 = 0.999 * np.sqrt(c / (row @ Pinv_l)) * Pinv_l
        assert X0 @ P @ X0 < c and X0[0] == pytest.approx(0.999, rel=1e-6)  # the region's edge
        n_p, n_f = low.A_p.shape[0], low.link("sensor").n_x
        env = b.envelope
        tr = simulate_one(study.loops[0] if b.delta is None else study.loops[0].with_threshold(b.delta),
                          X0[:n_p], X0[n_p:n_p + n_f] + low.link("sensor").x_eq, X0[n_p + n_f:] + low.x_c_eq, 20.0,
                          (19.0, 20.0), continuous=b.delta is None, envelope=env,
                          n_record=4001, record_events=False)
        assert np.max(np.abs(tr.x_p[:, 0])) <= 1.0  # stays in the region where L holds
        assert not tr.envelope.violated


# --------------------------------------------------------------------------- defect 9: equilibrium


CONSTANT_FORCE = """
version = 1
name = "u0 = 1e8 against psi(0) = -1e8 + {excess}"

[plant]
A = [[-1]]
B = [[1]]
C = [[1]]

[plant.nonlinearity]
offset = ["-1e8 + {excess}"]
G = [[1]]
H = [[1]]
phi = ["0*z"]
lipschitz = [0]

[encoder]
threshold = 0.01

[decoder]
A = [[-10]]
B = [[10]]
C = [[1]]

[controller]
type = "lti"
D = [[-1]]
u0 = [1e8]
"""


def test_constant_force_hidden_by_large_offsets_is_refused(tmp_path, cli):
    path = _write(tmp_path, CONSTANT_FORCE.format(excess=0.05))
    res = cli("certify", path)
    assert res.code == 1
    cert = certify(load_spec(path))
    eq = cert.check("equilibrium")
    assert eq.status == "fail"
    assert eq.data["residuals"]["plant"] == pytest.approx(0.05, rel=1e-6)
    assert eq.data["limits"]["plant"] < 1e-4  # rounding level of terms of size 1e8, not 1e-9 * 1e8
    # The loop really settles away from the target: x' = -2x + 0.05 -> x = 0.025.
    tr = simulate_one(load_spec(path).loops[0], np.zeros(1), 0.0, 0.0, 10.0, (9.0, 10.0), continuous=True,
                      n_record=100, record_events=False)
    assert tr.window_max_norm == pytest.approx(0.025, rel=1e-3)


def test_exact_offsets_pass_at_rounding_level(tmp_path):
    cert = certify(load_spec(_write(tmp_path, CONSTANT_FORCE.format(excess=0))))
    assert cert.check("equilibrium").status == "pass"


# --------------------------------------------------------------------------- defect 10: unbounded signals


@pytest.mark.parametrize("signal", ["0.01/(t - 1)**2", "0.01*t", "exp(t)", "0.01*tan(t)", "sqrt(sin(t))"])
def test_unbounded_or_undefined_noise_fails(tmp_path, cli, signal):
    path = _pendulum(tmp_path, noise=f'\n[noise]\nsignals = ["{signal}", 0]\n')
    res = cli("certify", path)
    assert res.code == 1 and "NOT CERTIFIED" in res.out
    cert = certify(load_spec(path))
    sb = cert.check("signal_bounds")
    assert sb.status == "fail" and "no finite bound" in sb.detail
    assert cert.check("zeno_dwell_time").status != "pass"


def test_bounded_noise_still_passes(tmp_path):
    cert = certify(load_spec(_pendulum(tmp_path, noise='\n[noise]\nsignals = ["0.01*sin(3*t)", 0]\n')))
    assert cert.check("signal_bounds").status == "pass" and cert.passed


def test_overflowing_threshold_is_not_a_pass(cli, cart_spec):
    # The spike-error part of the cart-pole's bound is 468 x Delta: at 1e307 it overflows.
    res = cli("certify", cart_spec, "--delta", "1e307")
    assert res.code == 1
    assert "STABLE, NO QUANTITATIVE BOUND" in res.out
    cert = certify(load_spec(cart_spec), deltas=[1e307])
    assert cert.certified and not cert.bounds_certified and cert.verdict == "stable_no_bounds"
    assert "not finite" in cert.check("bounds").detail
    assert all(b.envelope is None for b in cert.bounds if b.delta is not None)  # never an infinite envelope
    # simulate agrees with certify on what an infinite bound means (it used to exit 2)
    sim = cli("simulate", cart_spec, "--delta", "1e307", "--max-ics", "2", "--horizon", "1")
    assert sim.code == 1 and "UNVALIDATED" in sim.out and "not finite" in sim.err


def test_a_huge_but_finite_threshold_is_certified_vacuous(cart_spec):
    # At 1e300 every figure is finite (the ultimate bound's norm is scaled: a finite
    # componentwise bound keeps a finite norm), so the certificate holds and is vacuous.
    cert = certify(load_spec(cart_spec), deltas=[1e300])
    (bound,) = [b for b in cert.bounds if b.delta is not None]
    assert cert.bounds_certified and 1e302 < bound.ultimate_bound_xp < 1e304
    quality = cert.check("bound_quality")
    assert quality.status == "warn" and "VACUOUS" in quality.detail


# --------------------------------------------------------------------------- defects 4 and 12: bound LMI fails


@pytest.mark.slow
def test_failed_bound_lmi_is_stable_without_bounds_and_keeps_the_ebox_bound(request, reference_study, cli,
                                                                             reference_spec):
    good = certify(reference_study, deltas=[0.1])
    request.getfixturevalue("failing_bound_lmi")  # from here on
    cert = certify(reference_study, deltas=[0.1])
    assert cert.certified and not cert.bounds_certified and not cert.passed
    assert cert.verdict == "stable_no_bounds" and cert.to_dict()["verdict"] == "stable_no_bounds"
    bounds = cert.check("bounds")
    assert bounds.status == "fail" and "no envelope" in bounds.detail and "Clarabel failed" in bounds.detail
    assert "What to try" in bounds.detail
    for b_good, b in zip(good.bounds, cert.bounds):
        assert b.envelope is None
        # The E-box ultimate bound (sound without the bound LMI) is kept, not thrown away.
        assert b.ultimate_bound_xp is not None and b.ultimate_bound_xp >= b_good.ultimate_bound_xp * (1 - 1e-12)
    res = cli("certify", reference_spec, "--delta", "0.1")
    assert res.code == 1
    assert "STABLE, NO QUANTITATIVE BOUND" in res.out and "CERTIFIED " not in res.out.replace("NOT CERTIFIED", "")


def test_report_of_a_certificate_without_envelope_claims_no_agreement(failing_bound_lmi, small_pendulum):
    from spikecert.reports import ReportData, render_report

    study = load_spec(small_pendulum(thresholds="[0.1]"))  # nonlinear, certified in about a second
    cert = certify(study)
    data = ReportData.from_results(cert, None, study=study, command="test")
    html = render_report(data)
    assert "STABLE, NO QUANTITATIVE BOUND" in html
    assert "agrees" not in html and not data.ok


def test_check_validate_without_envelope_is_not_a_pass(failing_bound_lmi, reference_spec):
    """On the reference example: the fast tier's only bounds of the peak-to-peak route without
    an envelope refined by the periodic offsets (of y_1; of y_1 and y_3) are certified here
    (pytest --audit)."""
    from spikecert.ci.runner import check_spec

    outcome = check_spec(reference_spec, run_validation=True, validate_initial=1, validate_horizon=0.2)
    assert outcome.status == "fail"
    assert outcome.validation is not None and outcome.validation.status == "skip"
    assert any("no quantitative bound" in r for r in outcome.reasons)


def test_certificate_json_carries_both_fields(reference_study):
    d = certified(reference_study).to_dict()  # its cases, Delta = 0.01 among them: the session's memo
    assert d["certified"] is True and d["bounds_certified"] is True and d["verdict"] == "certified"


# --------------------------------------------------------------------------- tolerances reach every computation


def test_tolerances_given_to_certify_reach_the_lipschitz_proof_and_the_kernels(tmp_path, monkeypatch):
    """certify(tol=...) prints tol; the Lipschitz proof and the decoder kernels must use it too
    (they used the defaults)."""
    from spikecert.certify import bounds
    from spikecert.tolerances import Tolerances

    # sup |phi'| = 0.96 against a declared 0.92: refuted with the default lipschitz_rel (1e-12),
    # accepted when the caller asks for a 5 % allowance (which the certificate then prints).
    path = _write(tmp_path, PENDULUM.format(thresholds="[0.01]", lo=-0.1, hi=0.1, noise="")
                  .replace('phi = ["z - sin(z)"]', 'phi = ["0.96*sin(z)"]').replace("lipschitz = [0.46]",
                                                                                   "lipschitz = [0.92]")
                  .replace("region = [[-1, 1]]\n", ""))
    study = load_spec(path)
    strict = certify(study).check("nonlinearity_lipschitz")
    assert strict.status == "fail" and "refuted" in strict.detail
    loose_tol = Tolerances(lipschitz_rel=0.05)
    seen = []
    real = bounds.l1_parts
    monkeypatch.setattr(bounds, "l1_parts", lambda *a, tol, **k: (seen.append(tol), real(*a, tol=tol, **k))[1])
    bounds._decoder_kernels.cache_clear()
    cert = certify(study, tol=loose_tol)
    assert cert.check("nonlinearity_lipschitz").status == "pass"
    assert cert.tolerances["lipschitz_rel"] == 0.05
    assert seen and all(t is loose_tol for t in seen)  # the decoder kernels were integrated with it
