"""spikecert.verify on real certificates: what it verifies, and the tamper tests of issue
29 (a lowered gain, a nudged P, a changed decay rate, a changed spec, a dropped witness,
an old version): each refused, naming the claim or the place."""

from __future__ import annotations

import copy
import json
import subprocess
import sys

import numpy as np
import pytest
from memo import certified

from spikecert.errors import SpecError
from spikecert.verify import ClaimCheck, Verification, verify

VERIFIED_CHECKS = {"equilibrium", "decoder_hurwitz", "plant_stabilizable", "plant_detectable",
                   "augmented_stabilizable", "augmented_detectable", "amplitude_threshold", "decoder_input_rank",
                   "iss_lmi"}


@pytest.fixture(scope="module")
def pendulum(small_pendulum_spec):
    """A small nonlinear loop (its ISS LMI has a witness): its spec path and certificate JSON."""
    return small_pendulum_spec, certified(small_pendulum_spec).to_dict()


def _status(v: Verification) -> dict[str, str]:
    return {c.claim: c.status for c in v.claims}


def test_the_reference_example_verifies_its_lmi_and_decoder_claims_and_no_more(reference_spec):
    cert = certified(reference_spec)
    v = verify(reference_spec, cert.to_dict())
    status = _status(v)
    assert {k for k, s in status.items() if s == "verified"} == VERIFIED_CHECKS
    assert "failed" not in status.values()
    assert not v.passed  # the other checks and every bound have no checker yet, and say so
    assert status["bounds[Delta = 0.01].ultimate_bound_xp"] == "unchecked"
    lines = {c.claim: c.detail for c in v.claims}
    assert lines["amplitude_threshold"] == "alpha = Delta exactly for each of the 8 neurons"
    assert lines["small_gain"] == "not verified: no checker for small_gain yet"
    iss = next(c for c in v.claims if c.claim == "iss_lmi")
    assert iss.verified == cert.check("iss_lmi").data["decay_rate"] and "gamma_w <= 12.1692" in iss.detail
    assert v.to_dict()["counts"] == {"verified": 9, "failed": 0, "unchecked": len(v.claims) - 9}


def test_passed_needs_every_claim_verified():
    ok = ClaimCheck("a", "verified", "")
    assert Verification("x", None, (ok, ok), 0.0).passed
    assert not Verification("x", None, (ok, ClaimCheck("b", "unchecked", "")), 0.0).passed
    assert not Verification("x", None, (ok, ClaimCheck("b", "failed", "")), 0.0).passed
    assert not Verification("x", None, (), 0.0).passed  # nothing checked is not verified


def _iss(doc: dict) -> dict:
    return next(c for c in doc["checks"] if c["id"] == "iss_lmi")


def test_the_untampered_pendulum_lmi_verifies(pendulum):
    path, doc = pendulum
    assert _status(verify(path, doc))["iss_lmi"] == "verified"


@pytest.mark.parametrize("tamper, says", [
    ("gain", "gains are below what the witness proves"),
    ("P", "could not be proven"),
    ("decay_rate", "is not the witness's"),
    ("multiplier", "could not be proven"),
    ("scale", "is not a power of two"),
    ("huge scale", "does not map the loop's matrices exactly"),
])
def test_a_tampered_claim_or_witness_fails_naming_the_claim(pendulum, tamper, says):
    path, doc = pendulum
    doc = copy.deepcopy(doc)
    iss, w = _iss(doc), doc["witnesses"]["iss_lmi"]
    if tamper == "gain":  # a certified bound lowered by one part in 1e6
        name = w["groups"][0]
        iss["data"]["gains"][name] *= 1 - 1e-6
    elif tamper == "P":  # one entry nudged, symmetrically (an asymmetric P is refused outright)
        P = np.array(w["P"])
        k = int(np.argmax(np.abs(P[0, 1:]))) + 1
        for i, j in ((0, k), (k, 0)):
            P[i, j] *= 1 + 1e-2
        w["P"] = P.tolist()
    elif tamper == "decay_rate":
        iss["data"]["decay_rate"] *= 1 + 1e-6
        iss["margin"] = iss["data"]["decay_rate"]
    elif tamper == "multiplier":  # the S-procedure multiplier of the sector term cut to a tenth
        w["tau"] = [t / 10 for t in w["tau"]]
    elif tamper == "scale":  # not an exact scaling
        w["scale"] = [3.0 * x for x in w["scale"]]
    else:  # exact, but D P D overflows: the LMI would be proven for another matrix
        w["scale"] = [2.0 ** 600 * x for x in w["scale"]]
    v = verify(path, doc)
    bad = [c for c in v.claims if c.status == "failed"]
    assert [c.claim for c in bad] == ["iss_lmi"] and says in bad[0].detail
    assert not v.passed


def test_a_dropped_or_malformed_witness_is_bad_input_naming_it(pendulum):
    path, doc = pendulum
    dropped = copy.deepcopy(doc)
    del dropped["witnesses"]["iss_lmi"]
    with pytest.raises(SpecError, match=r"witnesses\.iss_lmi: is missing"):
        verify(path, dropped, name="cert.json")
    short = copy.deepcopy(doc)
    short["witnesses"]["iss_lmi"]["P"] = short["witnesses"]["iss_lmi"]["P"][:-1]
    with pytest.raises(SpecError, match=r"witnesses\.iss_lmi: does not fit the loop"):
        verify(path, short)
    words = copy.deepcopy(doc)
    words["witnesses"]["iss_lmi"]["mu"] = ["a"]
    with pytest.raises(SpecError, match=r"witnesses\.iss_lmi\.mu: is not an array of numbers"):
        verify(path, words)


def test_another_spec_an_old_version_or_a_missing_check_is_bad_input(pendulum, tmp_path):
    path, doc = pendulum
    changed = tmp_path / "changed.toml"  # one number of the spec changed
    changed.write_text(path.read_text(encoding="utf-8").replace("[[0, 1], [-1, -1]]", "[[0, 1], [-1, -1.0001]]"),
                       encoding="utf-8")
    assert changed.read_text(encoding="utf-8") != path.read_text(encoding="utf-8")
    with pytest.raises(SpecError, match="cert.json: spec_sha256: was written for another spec"):
        verify(changed, doc, name="cert.json")
    old = {k: v for k, v in doc.items() if k != "witnesses"} | {"version": 2}
    with pytest.raises(SpecError, match="version 2 .it has no witnesses: certify again"):
        verify(path, old)
    fewer = copy.deepcopy(doc)
    fewer["checks"] = [c for c in fewer["checks"] if c["id"] != "plant_detectable"]
    with pytest.raises(SpecError, match=r"checks: does not have the loop's checks \(missing \['plant_detectable'\]"):
        verify(path, fewer)


def test_verify_imports_no_solver(pendulum, tmp_path):
    path, doc = pendulum
    cert = tmp_path / "cert.json"
    cert.write_text(json.dumps(doc), encoding="utf-8")
    code = ("import sys, spikecert.verify as v; r = v.verify(sys.argv[1], sys.argv[2]); "
            "print(sorted(c.claim for c in r.claims if c.status == 'verified')); "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('cvxpy', 'clarabel', 'scs')))")
    out = subprocess.run([sys.executable, "-c", code, str(path), str(cert)], capture_output=True, text=True,
                         check=True).stdout.splitlines()
    assert out == [repr(sorted(VERIFIED_CHECKS)), "[]"]


def test_a_lowered_bound_is_never_called_verified(pendulum):
    """A certified bound lowered by one part in 1e6: the bounds have no checker yet, so it is
    reported as not verified (the certificate is refused, exit 1), never as verified."""
    path, doc = pendulum
    doc = copy.deepcopy(doc)
    entry = next(b for b in doc["bounds"] if b["case"] == "Delta = 0.01")
    entry["ultimate_bound_xp"] *= 1 - 1e-6
    v = verify(path, doc)
    claim = next(c for c in v.claims if c.claim == "bounds[Delta = 0.01].ultimate_bound_xp")
    assert claim.status == "unchecked" and "no checker for bounds[Delta = 0.01].ultimate_bound_xp yet" in claim.detail
    assert not v.passed


def test_an_lti_loops_iss_lmi_is_proven_hurwitz_but_its_gains_are_unchecked():
    from pathlib import Path

    spec = Path(__file__).resolve().parents[1] / "certify" / "specs" / "resonant_weak_feedback.toml"
    v = verify(spec, certified(spec).to_dict())
    iss = next(c for c in v.claims if c.claim == "iss_lmi")
    assert iss.status == "unchecked" and "closed loop Hurwitz proven" in iss.detail
    assert "no checker for the LTI loop's peak-to-peak gains yet" in iss.detail
    assert 0 < iss.verified <= iss.certified  # the proven rate, below the printed spectral abscissa
    assert {c.claim for c in v.claims if c.status == "verified"} == VERIFIED_CHECKS - {"iss_lmi"}


def test_alpha_equal_to_delta_within_the_tolerance_but_not_exactly_is_not_verified(small_pendulum_spec, tmp_path):
    """certify passes amplitude_threshold within ratio_rel (1e-12); the checker verifies
    only exact equality and says why it does not verify the rest."""
    from spikecert.certify.result import CheckResult
    from spikecert.spec import load_spec
    from spikecert.verify.claims import check_amplitude_threshold

    res = CheckResult("amplitude_threshold", "t", "pass", 1e-12, "", "")
    low = load_spec(small_pendulum_spec).loops[0].lower()
    assert check_amplitude_threshold(low, res, {}, "sensor").status == "verified"
    near = tmp_path / "near.toml"
    near.write_text(small_pendulum_spec.read_text(encoding="utf-8").replace(
        "amplitude_ratio = 1", "amplitude_ratio = 1.0000000000001"), encoding="utf-8")
    low = load_spec(near).loops[0].lower()
    out = check_amplitude_threshold(low, res, {}, "sensor")
    assert out.status == "unchecked" and "not exactly" in out.detail
