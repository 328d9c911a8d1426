"""``spikecert check --verify DIR``: stored certificates re-checked by the checker instead
of certifying again (issue 29).  The pairing (DIR/<spec path>.cert.json), a missing or
unverifiable certificate as an error (exit 2), a claim not verified as a failure, in its
line and in its JUnit test case, and the only way to pass: every claim verified."""

from __future__ import annotations

import copy
import json
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import xmlschema
from memo import certified

import spikecert.verify.core as core
from spikecert.ci.runner import certificate_file
from spikecert.verify import ClaimCheck

XSD = Path(__file__).parent / "data" / "junit-10.xsd"


@pytest.fixture
def stored(small_pendulum_spec, tmp_path, monkeypatch):
    """A designs/pendulum.toml below the working directory and its certificate stored as
    certs/designs/pendulum.cert.json: (spec, certificate path, document)."""
    monkeypatch.chdir(tmp_path)
    spec = tmp_path / "designs" / "pendulum.toml"
    spec.parent.mkdir()
    shutil.copy(small_pendulum_spec, spec)
    doc = certified(small_pendulum_spec).to_dict()
    target = tmp_path / "certs" / "designs" / "pendulum.cert.json"
    target.parent.mkdir(parents=True)
    target.write_text(json.dumps(doc), encoding="utf-8")
    return spec, target, doc


def _cases(xml: str) -> dict[str, str]:
    """JUnit test case name -> 'failure', 'error', 'skipped' or 'pass'."""
    out = {}
    for case in ET.fromstring(xml).iter("testcase"):
        kinds = [child.tag for child in case if child.tag in ("failure", "error", "skipped")]
        out[case.get("name")] = kinds[0] if kinds else "pass"
    return out


def test_the_certificate_of_a_spec_is_its_path_with_cert_json_below_dir(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert certificate_file("certs", "designs/arm.toml").as_posix() == "certs/designs/arm.cert.json"


def test_unchecked_claims_fail_the_spec_and_their_junit_cases(cli, stored, tmp_path):
    spec, _, doc = stored
    junit = tmp_path / "junit.xml"
    res = cli("check", "designs", "--verify", "certs", "--junit", junit)
    assert res.code == 1
    line = next(x for x in res.out.splitlines() if x.startswith("FAIL"))
    n = len(core.verify(spec, doc).claims)
    assert "not verified: " in line and f"(rigorously verified: 9 of {n} claims)" in line
    assert "refuted" not in line
    cases = _cases(junit.read_text(encoding="utf-8"))
    assert cases["verify:iss_lmi"] == "pass" and cases["verify:small_gain"] == "failure"
    assert sum(k.startswith("verify:") for k in cases) == n
    assert "rigorously verified; " not in junit.read_text(encoding="utf-8")
    xmlschema.XMLSchema(str(XSD)).validate(str(junit))  # still the Jenkins schema's JUnit XML


def test_a_tampered_certificate_fails_naming_the_refuted_claim(cli, stored):
    _, target, doc = stored
    doc = copy.deepcopy(doc)
    iss = next(c for c in doc["checks"] if c["id"] == "iss_lmi")
    name = next(iter(iss["data"]["gains"]))
    iss["data"]["gains"][name] *= 1 - 1e-6
    target.write_text(json.dumps(doc), encoding="utf-8")
    res = cli("check", "designs", "--verify", "certs")
    assert res.code == 1 and "refuted by the checker: iss_lmi" in res.out


@pytest.mark.parametrize("problem, says", [
    ("missing", "is missing"),
    ("version 2", "version 2 (it has no witnesses: certify again)"),
    ("no witness", "witnesses.iss_lmi"),
    ("another spec", "was written for another spec"),
])
def test_a_certificate_that_cannot_be_verified_is_an_error(cli, stored, problem, says):
    _, target, doc = stored
    doc = copy.deepcopy(doc)
    if problem == "missing":
        target.unlink()
    else:
        if problem == "version 2":
            doc["version"] = 2
        elif problem == "no witness":
            del doc["witnesses"]["iss_lmi"]
        else:
            doc["spec_sha256"] = "0" * 64
        target.write_text(json.dumps(doc), encoding="utf-8")
    res = cli("check", "designs", "--verify", "certs")
    assert res.code == 2
    line = next(x for x in res.out.splitlines() if x.startswith("ERROR"))
    assert says in line and "certs/designs/pendulum.cert.json" in line


def test_only_every_claim_verified_passes(cli, stored, tmp_path, monkeypatch):
    res = cli("check", "designs", "--verify", "certs")
    assert res.code == 1  # as stored: claims without a checker
    proven = lambda claim: ClaimCheck(claim, "verified", "proven (test)")  # noqa: E731
    monkeypatch.setattr(core, "unchecked", proven)  # every claim without a checker: "proven"
    junit = tmp_path / "junit.xml"
    res = cli("check", "designs", "--verify", "certs", "--junit", junit)
    assert res.code == 0, res.out
    assert res.out.splitlines()[1].startswith("PASS")
    text = junit.read_text(encoding="utf-8")
    assert "failure" not in _cases(text).values() and "certified; every claim rigorously verified" in text


@pytest.mark.parametrize("argv, says", [
    (["designs", "--verify", "nowhere"], "--verify: is not a directory"),
    (["-", "--verify", "certs"], "--verify: takes a directory, and specs as files"),
])
def test_bad_verify_options_are_exit_2(cli, stored, argv, says):
    res = cli("check", *argv)
    assert res.code == 2 and says in res.err
