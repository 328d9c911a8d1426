"""Verdicts say what was computed (issue 24, defect 6): a threshold whose bounds overflow
floating point is named as such; it never reads as Zeno behaviour (alpha = Delta excludes
Zeno whatever the numbers), and no dwell time or rate is made up from an infinite bound."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spikecert.certify import certify
from spikecert.cli.certify import render
from spikecert.spec import load_spec

LOOP = """
version = 1
name = "unstable plant, observer controller"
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
thresholds = [{thresholds}]
[simulation]
horizon = 10
window = [9, 10]
initial_conditions = [[0.1, 0]]
"""


@pytest.fixture(scope="module")
def overflowing(tmp_path_factory):
    path = tmp_path_factory.mktemp("verdicts") / "overflow.toml"
    path.write_text(LOOP.format(thresholds="0.01, 1e308"))
    return certify(load_spec(path))


def test_an_overflowing_threshold_is_named_and_not_called_zeno(overflowing):
    cert = overflowing
    assert cert.certified and cert.verdict == "stable_no_bounds"  # ISS holds; no bound is representable
    zeno = cert.check("zeno_dwell_time")
    assert zeno.status == "warn" and "no Zeno behaviour" in zeno.detail
    assert "Zeno behaviour is not excluded" not in zeno.detail
    assert "Delta = 1e+308: dwell time not computed (the bound on y overflows floating point" in zeno.detail
    assert "Delta = 0.01: min inter-spike time" in zeno.detail  # the other case keeps its figures
    bounds = cert.check("bounds")
    assert bounds.status == "fail"
    assert ("the thresholds overflow floating point: the spike-error part of the bound on |x_p| is 45.43 x Delta, "
            "beyond the largest float (1.798e+308) at Delta = 1e+308") in bounds.detail
    assert [c.id for c in cert.failed()] == ["bounds"]


def test_no_dwell_time_or_rate_is_made_up_from_an_overflowed_bound(overflowing):
    b = overflowing.bound(1e308)
    assert b.ultimate_bound_xp is None and b.envelope is None
    assert b.min_interspike_time is None and b.max_spike_rate is None and b.dwell_time_from_t0 is None
    assert b.details.overflow and "the thresholds overflow floating point" in b.details.overflow
    ok = overflowing.bound(0.01)
    assert all(math.isfinite(v) and v > 0 for row in ok.min_interspike_time for v in row)


def test_the_table_prints_no_number_for_what_overflowed(overflowing, capsys):
    render(overflowing)
    out = capsys.readouterr().out
    rows = [[c.strip() for c in line.split("│")[1:-1]] for line in out.splitlines() if line.startswith("│")]
    cells = next(r for r in rows if r[0] == "1e+308")  # the bounds table's row of the case
    row = " ".join(cells)
    assert cells[1:8] == ["-"] * 7  # ultimate, c, sigma, b, the dwell times and the rate: not computed
    assert cells[8:] == ["overflow", "overflow"]  # |y_hat_e| tight and seed
    assert "nan" not in row and "inf" not in row
    quality = overflowing.check("bound_quality")
    assert "not judged (not computed): envelope constant of Delta = 1e+308" in quality.detail


ESCAPE = """
version = 1
name = "psi = z^2, Lipschitz only on [-1, 1]"
[plant]
A = [[0, 1], [-1, -1]]
B = [[0], [1]]
C = "eye(2)"
[plant.nonlinearity]
G = [[0], [1]]
H = [[1, 0]]
phi = ["z**2"]
lipschitz = [2]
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
[analysis]
thresholds = [0.01, 5]
[simulation]
horizon = 6
window = [5, 6]
initial_conditions = [[0.1, 0]]
"""


def test_no_zeno_behaviour_is_said_only_where_iss_is_proven(tmp_path):
    """fix24.4: psi = z^2 is Lipschitz only on [-1, 1] and iss_lmi fails; solutions from
    outside escape in finite time and their spikes accumulate (int |y| / Delta diverges:
    Zeno).  zeno_dwell_time said "alpha = Delta holds: no Zeno behaviour"; it must say
    what is not established."""
    path = tmp_path / "escape.toml"
    path.write_text(ESCAPE)
    cert = certify(load_spec(path))
    assert cert.check("iss_lmi").status == "fail"
    zeno = cert.check("zeno_dwell_time")
    assert zeno.status == "warn"  # not a pass: iss_lmi's failure already fails the certificate
    assert "no Zeno behaviour" not in zeno.detail
    assert zeno.detail.startswith("alpha = Delta holds, but Zeno-freeness is not established: iss_lmi fails")


SCALAR = """
version = 1
name = "slow scalar loop, a threshold of 1e308"
[plant]
A = [[-0.2]]
B = [[1]]
C = [[1]]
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
[noise]
signals = ["sin(t)"]
[analysis]
thresholds = [1e308]
[simulation]
horizon = 10
window = [9, 10]
initial_conditions = [[0.1]]
"""


def test_a_finite_componentwise_bound_keeps_a_finite_norm(tmp_path):
    """fix24.4: n_p = 1 and Delta = 1e308: the componentwise bound is a finite 1.81e307,
    but np.linalg.norm squares it and overflowed, so the certificate said "the ultimate
    bound is not finite (inf)".  The scaled norm keeps it (and the bound is vacuous)."""
    path = tmp_path / "scalar.toml"
    path.write_text(SCALAR)
    cert = certify(load_spec(path))
    b = cert.bound(1e308)
    assert b.ultimate_bound_xp == pytest.approx(b.tight.ebox.x_p_componentwise_limsup[0], rel=1e-15)
    assert 1.8e307 < b.ultimate_bound_xp < 1.82e307 and math.isfinite(b.envelope.b)
    assert cert.check("bounds").status == "pass"
    assert cert.check("bound_quality").status == "warn"  # sound, but vacuous
    assert "not finite" not in " ".join(c.detail for c in cert.checks)


def test_the_overflow_message_names_a_norm_that_overflows_alone():
    """A norm can overflow while every component is finite (two components of 1e308):
    the overflow message says so."""
    from spikecert.certify.routes import _threshold_overflow

    class _Loop:  # the part of a ClosedLoop _threshold_overflow reads
        class spike_encoder:
            thresholds = np.full((1, 2), 1e308)

            @staticmethod
            def error_box():
                return np.array([-1e308]), np.array([1e308])

            @staticmethod
            def error_functional():  # the ideal encoder's: its E-box
                from spikecert.model.encoders import ErrorFunctional

                return ErrorFunctional(np.array([-1e308]), np.array([1e308]))

    class _Peak:
        n_p = 2
        pos = np.array([[0.7], [0.7]])
        neg = np.array([[0.7], [0.7]])

    class _An:
        peak = _Peak

    why = _threshold_overflow(_An, _Loop)  # type: ignore[arg-type]
    assert why is not None and "each component is finite, up to 1.4e+308: only their norm overflows" in why
