"""The typed records of a bound entry (spikecert.certify.records, issue 25): built by the
routes, read by attribute, written as the certificate document's ``tight`` and
``details`` tables with the keys and key order of the free-form dicts they replace, and
read back from documents (the goldens stored before the records are such documents)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from memo import certified

from spikecert.certify.records import (
    BoundDetails,
    EboxDetails,
    EboxTight,
    LimsupRefinement,
    LmiDetails,
    LmiTight,
    RegionInvariance,
    RouteSummary,
    SpikeError,
    Tight,
)
from spikecert.certify.result import Certificate

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = ROOT / "tests" / "data" / "golden" / "certificates"

#: Specs of every shape of record the fast tier can certify in seconds: an LTI loop with
#: both links spiking (E-box route, two spike errors), a nonlinear loop (both routes, an
#: LMI solution), one whose Lipschitz constant holds on a region (region invariance
#: proven, with P), and one whose assumptions fail (no route runs).
SPECS = ("examples/cart_pendulum_both.toml", "tests/fuzz/corpus/nonlinear_one_state.toml",
         "tests/falsify/data/local_region.toml", "examples/failing/iss_lmi.toml")


def _cert(spec: str) -> Certificate:
    return certified(str(ROOT / spec))


@pytest.mark.parametrize("spec", SPECS)
def test_a_certificate_document_reads_back_byte_for_byte(spec):
    cert = _cert(spec)
    text = json.dumps(cert.to_dict())
    back = Certificate.from_dict(json.loads(text))
    assert json.dumps(back.to_dict()) == text  # the same keys, in the same order, the same numbers
    for b, b2 in zip(cert.bounds, back.bounds):
        assert isinstance(b2.tight, Tight) and isinstance(b2.details, BoundDetails)
        for error in ("y_hat_e", "u_hat_e"):
            assert b2.tight.spike_norm(error) == b.tight.spike_norm(error)
        assert b2.details.reason == b.details.reason


def test_an_lti_loop_with_two_spiking_links_has_the_ebox_records_and_both_spike_errors():
    b = _cert("examples/cart_pendulum_both.toml").bounds[1]
    assert isinstance(b.tight.ebox, EboxTight) and b.tight.lmi is None
    assert [e.error for e in b.tight.spike_errors] == ["y_hat_e", "u_hat_e"]
    for e in b.tight.spike_errors:
        assert e.norm == pytest.approx(float(np.linalg.norm(e.bound)), rel=1e-15) and e.norm > 0
    assert isinstance(b.details.ebox, EboxDetails) and b.details.lmi is None
    assert [r.route for r in b.details.routes] == ["ebox"] and b.details.routes[0].has_envelope
    assert b.details.routes[0].ultimate_bound_xp == b.ultimate_bound_xp
    assert b.details.envelope_family.terms == len(b.envelope.family)
    doc = b.to_dict()
    assert list(doc["tight"]) == [
        "x_p_spike_part", "x_p_noise_limsup", "x_p_noise_sup", "x_p_disturbance_limsup", "x_p_disturbance_sup",
        "x_p_equilibrium_offset_sup", "x_p_componentwise_limsup", "y_reach_all", "y_hat_e_bound", "y_hat_e_norm",
        "u_hat_e_bound", "u_hat_e_norm"]
    assert list(doc["details"]) == ["limsup_refinement", "peak_route", "routes", "envelope_family"]
    assert doc["tight"]["u_hat_e_norm"] == b.tight.spike_norm("u_hat_e")


def test_a_nonlinear_loop_has_both_routes_records_in_the_documents_order():
    cert = _cert("tests/fuzz/corpus/nonlinear_one_state.toml")
    b = cert.bounds[1]
    assert isinstance(b.tight.lmi, LmiTight) and isinstance(b.tight.ebox, EboxTight)
    assert b.tight.lmi.controller_input.error == "y_hat_e"
    np.testing.assert_array_equal(b.tight.lmi.controller_input.bound, b.tight.spike_error("y_hat_e").bound)
    lmi = b.details.lmi
    assert isinstance(lmi, LmiDetails) and lmi.decay_rate > 0 and lmi.solves >= 1
    assert lmi.lmi_ultimate_bound == b.details.routes[1].ultimate_bound_xp
    assert b.ultimate_bound_xp == min(r.ultimate_bound_xp for r in b.details.routes)
    doc = b.to_dict()
    assert list(doc["tight"]) == [
        "y_hat_e_bound", "y_hat_e_norm", "filtered_noise_limsup", "filtered_noise_sup", "y_reach_all",
        "x_p_spike_part", "x_p_noise_limsup", "x_p_noise_sup", "x_p_disturbance_limsup", "x_p_disturbance_sup",
        "x_p_equilibrium_offset_sup", "x_p_componentwise_limsup", "sector_terms_limsup"]
    assert list(doc["details"]) == [
        "limsup_refinement", "peak_route", "decay_rate", "mu", "output_gain", "p_max", "lmi", "solves",
        "region_invariance", "lmi_ultimate_bound", "transient_solutions", "routes", "envelope_family"]
    assert doc["details"]["region_invariance"] is None  # written as null where every constant is global


def test_a_proven_region_invariance_is_a_record_with_its_ellipsoid():
    cert = _cert("tests/falsify/data/local_region.toml")
    for b in cert.bounds:
        inv = b.details.region_invariance
        assert isinstance(inv, RegionInvariance) and inv.proven
        assert inv.P.shape[0] == inv.P.shape[1] and inv.ultimate_level < inv.level
        assert list(b.to_dict()["details"]["region_invariance"]) == [
            "level", "ultimate_level", "initial_level_max", "limiting", "initial_ball_radius", "decay_rate", "P",
            "regions", "proven", "detail"]
    check = cert.check("region_invariance")
    assert check.status == "pass"
    assert [list(c) for c in check.data["cases"]] == [[k for k in RegionInvariance._FOUND if k != "P"]
                                                      + ["proven", "detail"]] * len(cert.bounds)


def test_a_case_no_route_ran_for_has_empty_tight_and_only_the_reason():
    cert = _cert("examples/failing/iss_lmi.toml")
    for b in cert.bounds:
        assert b.tight == Tight() and b.details.routes is None and b.details.reason.startswith("not computed")
        assert b.to_dict()["tight"] == {} and list(b.to_dict()["details"]) == ["reason"]


@pytest.mark.parametrize("record, table", [
    (LmiDetails(), {}),  # no verified solution, no region: nothing
    (LmiDetails(region_invariance=RegionInvariance(proven=False, detail="no LMI")),
     {"region_invariance": {"proven": False, "detail": "no LMI"}}),
    (EboxDetails(peak_route="small-gain closure fails"), {"peak_route": "small-gain closure fails"}),
    (EboxDetails(peak_route="r", limsup_refinement=LimsupRefinement(applied=False, reason="not proven")),
     {"limsup_refinement": {"applied": False, "reason": "not proven"}, "peak_route": "r"}),
    (RegionInvariance(proven=False, detail="d", advice="a", level=2.0, ultimate_level=3.0, initial_level_max=0.0,
                      limiting="z_1", initial_ball_radius=0.5, decay_rate=0.1, P=np.eye(1), regions="z in [-1, 1]"),
     {"level": 2.0, "ultimate_level": 3.0, "initial_level_max": 0.0, "limiting": "z_1", "initial_ball_radius": 0.5,
      "decay_rate": 0.1, "P": [[1.0]], "regions": "z in [-1, 1]", "proven": False, "detail": "d", "advice": "a"}),
])
def test_each_shape_of_a_route_record_writes_the_keys_of_its_dict(record, table):
    assert record.to_dict() == table and list(record.to_dict()) == list(table)


def test_the_details_of_an_overflowed_case_keep_the_reason_then_the_overflow():
    details = BoundDetails(ebox=EboxDetails(peak_route="exact LTI E-box bound"),
                           routes=(RouteSummary("ebox", float("inf"), True, None),), reason="too large",
                           overflow="the thresholds overflow floating point")
    table = details.to_dict()
    assert list(table) == ["peak_route", "routes", "reason", "overflow"]
    assert table["routes"] == [{"route": "ebox", "ultimate_bound_xp": "inf", "has_envelope": True, "failure": None}]
    back = BoundDetails.from_dict(json.loads(json.dumps(table)))
    assert back == details and back.routes[0].ultimate_bound_xp == float("inf")


def test_a_tight_table_sorted_by_key_still_finds_the_controller_inputs_spike_error():
    """A stored document may have its keys sorted (the goldens are): u_hat_e then sorts
    before y_hat_e, and the controller input's is still the sensor link's."""
    table = {"filtered_noise_limsup": [0.1], "filtered_noise_sup": [0.2], "u_hat_e_bound": [3.0],
             "u_hat_e_norm": 3.0, "x_p_spike_part": [1.0], "x_p_noise_limsup": [0.0], "x_p_noise_sup": [0.0],
             "x_p_disturbance_limsup": [0.0], "x_p_disturbance_sup": [0.0], "y_hat_e_bound": ["inf"],
             "y_hat_e_norm": "inf", "y_reach_all": [4.0]}
    tight = Tight.from_dict(table)
    assert tight.lmi.controller_input == SpikeError("y_hat_e", tight.lmi.controller_input.bound, float("inf"))
    assert [e.error for e in tight.lmi.others] == ["u_hat_e"] and tight.spike_norm("u_hat_e") == 3.0
    np.testing.assert_array_equal(tight.lmi.controller_input.bound, [np.inf])
    assert tight.ebox.y_reach_all is None and tight.y_reach_all.tolist() == [4.0]  # the LMI's, written once
    assert tight.to_dict() == table


def _golden_certificates() -> list[Path]:
    """The stored goldens that are certificates (not the error of a spec that does not load)."""
    docs = {p: json.loads(p.read_text(encoding="utf-8")) for p in sorted(GOLDEN.glob("*.json"))}
    # a network's document is another format (spikecert.network-certificate), read by its own tests
    return [p for p, doc in docs.items() if "error" not in doc and doc.get("format") == "spikecert.certificate"]


def test_the_goldens_hold_certificates_of_every_shape():
    assert len(_golden_certificates()) >= 40


@pytest.mark.parametrize("path", _golden_certificates(), ids=lambda p: p.name)
def test_every_golden_document_stored_before_the_records_reads_back_unchanged(path):
    stored = json.loads(path.read_text(encoding="utf-8"))
    back = Certificate.from_dict(stored).to_dict()
    assert [b["tight"] for b in back["bounds"]] == [b["tight"] for b in stored["bounds"]]
    assert [b["details"] for b in back["bounds"]] == [b["details"] for b in stored["bounds"]]
    assert [c["data"] for c in back["checks"]] == [c["data"] for c in stored["checks"]]
