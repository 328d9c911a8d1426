"""The check refractory_never_binds (THEORY 9.1.2): a postpone refractory window never
binds when tau_r Y_il <= Delta_il for every neuron, Y the certificate's all-time bound of
the neuron's input; it is the dwell time from t = 0, Delta_il / Y_il, that the margin is
read against, so the largest tau_r that passes is the least dwell time from t = 0."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from spikecert.certify import certify
from spikecert.certify.registry import checks_for
from spikecert.spec import load_spec

LOOP_T = Path(__file__).resolve().parent / "specs" / "refractory_loop_t.toml"


def _spec(tmp_path: Path, tau: str, *, extra: str = "", drop_ics: bool = False) -> Path:
    text = LOOP_T.read_text(encoding="utf-8").replace("refractory = 0.01", f"refractory = {tau}", 1)
    if drop_ics:  # no [simulation] table: no initial set, so no bound from t = 0
        text = text[:text.index("[simulation]")]
    path = tmp_path / "loop.toml"
    path.write_text(text + extra, encoding="utf-8")
    return path


def _check(cert, check_id="refractory_never_binds"):
    (res,) = [c for c in cert.checks if c.id == check_id]
    return res


def test_the_margin_is_the_least_dwell_time_from_t0_over_tau_r(tmp_path):
    cert = certify(load_spec(_spec(tmp_path, "0.01")))
    res = _check(cert)
    (entry,) = [b for b in cert.bounds if not b.continuous]
    dwell = np.asarray(entry.dwell_time_from_t0, dtype=float)  # Delta / Y per neuron
    assert res.status == "pass" and cert.certified
    assert res.margin == pytest.approx(dwell.min() / 0.01 - 1, rel=1e-12)
    assert res.data["largest_tau_r"] == pytest.approx(dwell.min(), rel=1e-12)
    # THEORY 9.1.2's loop T at |x(0)| <= 1: the judge's ideal Y_all 1.505 never binds up to
    # 33.2 ms; the certificate's Y is an upper bound of it, so its largest tau_r is below.
    assert 0.030 < res.data["largest_tau_r"] < 0.0332
    assert "neuron (1,1)" in res.detail and f"{dwell.min():.4g} s" in res.detail


def test_the_check_passes_at_the_largest_tau_r_and_fails_just_above(tmp_path):
    largest = _check(certify(load_spec(_spec(tmp_path, "0.01")))).data["largest_tau_r"]
    at = certify(load_spec(_spec(tmp_path, repr(largest))))
    assert _check(at).status == "pass" and at.certified  # the non-strict inequality of 9.1.2
    above = certify(load_spec(_spec(tmp_path, repr(largest * (1 + 1e-9)))))
    res = _check(above)
    assert res.status == "fail" and res.margin < 0
    assert not above.certified and not above.bounds_certified
    assert "may bind" in res.detail and "not implemented" in res.detail
    # one ulp above fails (the check compares dwell >= tau_r; it does not round a ratio)
    ulp = certify(load_spec(_spec(tmp_path, repr(float(np.nextafter(largest, np.inf))))))
    assert _check(ulp).status == "fail" and not ulp.certified


def test_a_long_window_fails_and_the_loop_is_not_certified(tmp_path):
    cert = certify(load_spec(_spec(tmp_path, "0.1")))
    res = _check(cert)
    assert res.status == "fail" and res.margin == pytest.approx(res.data["largest_tau_r"] / 0.1 - 1, rel=1e-12)
    assert not cert.certified
    assert [c.id for c in cert.checks if c.status == "fail"] == ["refractory_never_binds"]
    # the dwell times are the ideal trajectory's: not claimed when the window may bind
    zeno = _check(cert, "zeno_dwell_time")
    assert zeno.status == "warn" and "refractory_never_binds fails" in zeno.detail and "not proven" in zeno.detail
    assert _check(certify(load_spec(_spec(tmp_path, "0.01"))), "zeno_dwell_time").status == "pass"


def test_without_a_simulation_table_there_is_no_all_time_bound_and_the_check_fails(tmp_path):
    cert = certify(load_spec(_spec(tmp_path, "0.001", drop_ics=True)))
    res = _check(cert)
    assert res.status == "fail" and res.margin is None
    assert "no all-time bound" in res.detail and not cert.certified


def test_a_refractory_period_of_zero_skips(tmp_path):
    cert = certify(load_spec(_spec(tmp_path, "0")))
    assert _check(cert).status == "skip" and cert.certified


def test_an_ideal_encoder_has_no_refractory_check():
    study = load_spec(LOOP_T.parent.parents[1] / "sweep" / "data" / "small_loop.toml")
    assert "refractory_never_binds" not in [c.id for c in checks_for(study.loops[0].lower())]


def test_the_check_runs_after_the_bounds_and_before_what_reads_them(tmp_path):
    ids = [c.id for c in checks_for(load_spec(_spec(tmp_path, "0.01")).loops[0].lower())]
    assert ids.index("region_invariance") + 1 == ids.index("refractory_never_binds") == ids.index("zeno_dwell_time") - 1


ACTUATOR_T = """version = 2
name = "loop T with refractory neurons on the plant's input"

[plant]
A = [[1]]
B = [[1]]
C = [[1]]
F = [[1]]

[links.actuator]
kind = "spiking"
encoder = { refractory = TAU, refractory_mode = "postpone" }
decoder = { A = [[-30]], B = [[30]] }

[controller]
type = "lti"
D = [[-4]]

[disturbance]
signals = ["0.5*sin(3*t)"]

[analysis]
thresholds = [0.2]

[simulation]
horizon = 5
window = [4, 5]
initial_conditions = [[1], [-1]]
"""


@pytest.mark.parametrize("tau, status", [("0.01", "pass"), ("0.2", "fail")])
def test_a_link_other_than_the_sensor_has_its_prefixed_check(tmp_path, tau, status):
    path = tmp_path / "act.toml"
    path.write_text(ACTUATOR_T.replace("TAU", tau), encoding="utf-8")
    cert = certify(load_spec(path))
    res = _check(cert, "actuator.refractory_never_binds")
    assert "refractory_never_binds" not in [c.id for c in cert.checks]
    assert res.status == status and cert.certified is (status == "pass")
    (entry,) = [b for b in cert.bounds if not b.continuous]
    assert res.margin == pytest.approx(min(np.asarray(entry.dwell_time_from_t0).ravel()) / float(tau) - 1, rel=1e-12)
