"""Verdicts say what was computed (issue 24, defect 6): a threshold whose bounds overflow
floating point is named as such; it never reads as Zeno behaviour (alpha = Delta excludes
Zeno whatever the numbers), and no dwell time or rate is made up from an infinite bound."""

from __future__ import annotations

import math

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
    assert "overflow" in b.details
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
    assert "not judged (no bound computed): Delta = 1e+308" in quality.detail
