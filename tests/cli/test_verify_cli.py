"""``spikecert verify SPEC CERT.json``: one line per claim, the JSON document, and the exit
codes (0 only when every claim was verified; 1 a failed or unchecked claim; 2 bad input)."""

from __future__ import annotations

import json
import re

import pytest
from memo import certified

from spikecert.verify import ClaimCheck, Verification


@pytest.fixture(scope="module")
def pendulum(small_pendulum_spec, tmp_path_factory):
    spec = small_pendulum_spec
    doc = certified(spec).to_dict()
    cert = tmp_path_factory.mktemp("verify_cli") / "cert.json"
    cert.write_text(json.dumps(doc), encoding="utf-8")
    return spec, cert, doc


def test_a_certificate_with_unchecked_claims_is_exit_1_and_says_which(cli, pendulum, tmp_path):
    spec, cert, _ = pendulum
    out = tmp_path / "v.json"
    res = cli("verify", spec, cert, "--json", out)
    assert res.code == 1
    lines = res.out.splitlines()
    assert lines[0] == f"spikecert 0.3.0 verify {spec} {cert}"
    assert any(line.startswith("verified") and " iss_lmi " in line for line in lines)
    assert any(line.startswith("unchecked") and "not verified: no checker for small_gain yet" in line
               for line in lines)
    assert lines[-1].startswith("NOT VERIFIED   (9 verified, 0 failed, ")
    doc = json.loads(out.read_text(encoding="utf-8"))
    assert (doc["format"], doc["version"], doc["passed"]) == ("spikecert.verification", 1, False)
    assert {c["claim"]: c["status"] for c in doc["claims"]}["iss_lmi"] == "verified"


def test_json_to_stdout_carries_the_document_alone(cli, pendulum):
    spec, cert, _ = pendulum
    res = cli("verify", spec, cert, "--json", "-")
    assert res.code == 1 and json.loads(res.out)["counts"]["verified"] == 9
    assert "NOT VERIFIED" in res.err


def test_a_tampered_gain_fails_naming_the_claim(cli, pendulum, tmp_path):
    spec, _, doc = pendulum
    doc = json.loads(json.dumps(doc))
    iss = next(c for c in doc["checks"] if c["id"] == "iss_lmi")
    name = next(iter(iss["data"]["gains"]))
    iss["data"]["gains"][name] *= 1 - 1e-6
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc), encoding="utf-8")
    res = cli("verify", spec, bad)
    assert res.code == 1
    assert any(line.startswith("FAILED") and " iss_lmi " in line for line in res.out.splitlines())
    assert "1 failed" in res.out.splitlines()[-1]


def test_bad_input_is_exit_2_with_one_line(cli, pendulum, tmp_path, reference_spec):
    spec, cert, doc = pendulum
    res = cli("verify", reference_spec, cert)
    assert res.code == 2 and res.out == "" and res.err.count("\n") == 1
    assert f"{cert}: spec_sha256: was written for another spec" in res.err
    old = tmp_path / "old.json"
    old.write_text(json.dumps({k: v for k, v in doc.items() if k != "witnesses"} | {"version": 2}), encoding="utf-8")
    res = cli("verify", spec, old)
    assert res.code == 2 and "version 2 (it has no witnesses: certify again)" in res.err
    dropped = tmp_path / "dropped.json"
    dropped.write_text(json.dumps(doc | {"witnesses": {}}), encoding="utf-8")
    res = cli("verify", spec, dropped)
    assert res.code == 2 and f"{dropped}: witnesses.iss_lmi: is missing" in res.err
    not_json = tmp_path / "x.json"
    not_json.write_text("{", encoding="utf-8")
    assert cli("verify", spec, not_json).code == 2


def test_exit_0_only_when_every_claim_is_verified(cli, pendulum, monkeypatch):
    """The CLI's side of the rule (no real certificate has a checker for every claim yet)."""
    spec, cert, _ = pendulum
    done = Verification("x", None, (ClaimCheck("iss_lmi", "verified", "proven"),), 0.01)
    monkeypatch.setattr("spikecert.verify.verify", lambda *a, **k: done)
    res = cli("verify", spec, cert)
    assert res.code == 0 and res.out.splitlines()[-1].startswith("VERIFIED   (1 verified, 0 failed")


# ---------------------------------------------------------------- certify --verify


def test_certify_verify_counts_the_rigorously_verified_claims_after_the_verdict(cli, small_pendulum_spec):
    res = cli("certify", small_pendulum_spec, "--verify", "--no-cache")
    assert res.code == 0
    lines = res.out.splitlines()
    verdict = next(k for k, line in enumerate(lines) if line.startswith("CERTIFIED"))
    said = [line for line in lines if line.startswith("rigorously verified")]
    assert len(said) == 1 and lines.index(said[0]) > verdict
    assert re.match(r"rigorously verified: 9 of \d+ claims \(", said[0])
    assert "REFUTED" not in res.out


def test_certify_without_verify_never_says_rigorously_verified(cli, small_pendulum_spec):
    res = cli("certify", small_pendulum_spec, "--no-cache")
    assert res.code == 0 and "rigorously" not in res.out


def test_certify_verify_with_json_to_stdout_prints_the_line_on_stderr(cli, small_pendulum_spec):
    res = cli("certify", small_pendulum_spec, "--verify", "--no-cache", "--json", "-")
    assert json.loads(res.out)["format"] == "spikecert.certificate"
    assert re.search(r"^rigorously verified: 9 of \d+ claims", res.err, re.M)


def test_certify_verify_exits_1_and_names_a_claim_the_checker_refutes(cli, small_pendulum_spec, monkeypatch):
    import spikecert.verify.claims as claims

    refute = lambda low, res, tol, link: ClaimCheck(res.id, "failed", "B'B could not be proven positive definite")  # noqa: E731
    monkeypatch.setitem(claims.CHECKERS, "decoder_input_rank", refute)
    res = cli("certify", small_pendulum_spec, "--verify", "--no-cache")
    assert res.code == 1
    assert "REFUTED by the checker: decoder_input_rank: B'B could not be proven positive definite" in res.out
    assert re.search(r"^rigorously verified: 8 of \d+ claims", res.out, re.M)


def test_verification_texts_never_call_an_unproven_claim_verified():
    ok, no = ClaimCheck("a", "verified", ""), ClaimCheck("b", "unchecked", "")
    bad = ClaimCheck("c", "failed", "")
    assert Verification("x", None, (ok, ok), 0.0).verdict_text() == "rigorously verified"
    partial = Verification("x", None, (ok, no, bad), 0.0)
    assert partial.summary_line() == "rigorously verified: 1 of 3 claims"
    assert partial.verdict_text() == "1 of 3 claims rigorously verified; not verified: b, c"
    assert Verification("x", None, (), 0.0).verdict_text().startswith("0 of 0 claims")
