"""``spikecert report --verify``: the page says "rigorously verified" only when the checker
verified every claim of the certificate it shows, else "k of n claims rigorously verified;
not verified: ..."; without --verify it says nothing about a rigorous re-check (issue 29)."""

from __future__ import annotations

import json
import re

import spikecert.verify.claims as claims
import spikecert.verify.core as core
from spikecert.verify import ClaimCheck

RIGOR = re.compile(r'<p class="rigor (ok|bad)" id="rigor">([^<]*)</p>')


def _rigor(path) -> tuple[str, str] | None:
    found = RIGOR.findall(path.read_text(encoding="utf-8"))
    assert len(found) <= 1
    return found[0] if found else None


def test_a_partly_verified_certificate_is_never_called_rigorously_verified(cli, small_pendulum_spec, tmp_path):
    out = tmp_path / "r.html"
    res = cli("report", small_pendulum_spec, "-o", out, "--no-simulate", "--verify", "--no-cache")
    assert res.code == 0, res.err
    kind, text = _rigor(out)
    n = int(re.match(r"9 of (\d+) claims rigorously verified; not verified: ", text).group(1))
    assert kind == "bad" and "small_gain" in text.split("not verified: ")[1]
    assert not text.startswith("rigorously verified")
    assert f"rigorously verified: 9 of {n} claims" in res.out


def test_without_verify_the_page_says_nothing_of_a_rigorous_check(cli, small_pendulum_spec, tmp_path):
    out = tmp_path / "r.html"
    assert cli("report", small_pendulum_spec, "-o", out, "--no-simulate", "--no-cache").code == 0
    assert _rigor(out) is None and "rigorously" not in out.read_text(encoding="utf-8")


def test_every_claim_verified_is_rigorously_verified(cli, small_pendulum_spec, tmp_path, monkeypatch):
    monkeypatch.setattr(core, "unchecked", lambda claim: ClaimCheck(claim, "verified", "proven (test)"))
    out = tmp_path / "r.html"
    assert cli("report", small_pendulum_spec, "-o", out, "--no-simulate", "--verify", "--no-cache").code == 0
    kind, text = _rigor(out)
    assert kind == "ok" and text.startswith("rigorously verified (spikecert verify")


def test_a_refuted_claim_is_named_and_exits_1(cli, small_pendulum_spec, tmp_path, monkeypatch):
    monkeypatch.setitem(claims.CHECKERS, "decoder_input_rank",
                        lambda low, res, tol, link: ClaimCheck(res.id, "failed", "refuted (test)"))
    out = tmp_path / "r.html"
    assert cli("report", small_pendulum_spec, "-o", out, "--no-simulate", "--verify", "--no-cache").code == 1
    kind, text = _rigor(out)
    assert kind == "bad" and text.startswith("8 of ") and "decoder_input_rank" in text


def test_from_json_verifies_the_saved_certificate(cli, small_pendulum_spec, tmp_path):
    cert, out = tmp_path / "c.json", tmp_path / "r.html"
    assert cli("certify", small_pendulum_spec, "--json", cert, "--quiet", "--no-cache").code == 0
    doc = json.loads(cert.read_text(encoding="utf-8"))
    del doc["witnesses"]["iss_lmi"]
    cert.write_text(json.dumps(doc), encoding="utf-8")
    res = cli("report", small_pendulum_spec, "-o", out, "--from-json", cert, "--verify")
    assert res.code == 2 and "witnesses.iss_lmi" in res.err and not out.exists()
