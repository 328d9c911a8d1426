"""``spikecert falsify``, ``simulate --replay``, ``certify --attained`` and ``report --attained``:
exit codes, the falsification JSON, the intervals shown, and a certificate made wrong on
purpose, which falsify must catch (exit 1, "SOUNDNESS BUG")."""

from __future__ import annotations

import contextlib
import io
import json
from dataclasses import replace
from pathlib import Path

import pytest

import spikecert.certify
import spikecert.falsify
from spikecert import __version__
from spikecert.cli import falsify as falsify_cli
from spikecert.cli import main

# The commands' certify computed once per session and key (tests/conftest.py, memo_certify): these
# tests are about what the command does around the certificate.
pytestmark = pytest.mark.usefixtures("memo_certify")

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
CART = EXAMPLES / "cart_pendulum.toml"
FAILING = EXAMPLES / "failing" / "decoder_hurwitz.toml"
QUICK = ["--delta", "0.01", "--budget", "6", "--horizon", "3", "--workers", "2"]


def run(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(argv))
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def falsified(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("falsify") / "falsify.json"
    code, out, err = run("falsify", str(CART), *QUICK, "--json", str(path))
    assert code == 0, err
    assert "NO COUNTEREXAMPLE" in out
    assert out.splitlines()[0] == f"spikecert {__version__} falsify {CART}"
    return path


def test_the_cli_defaults_are_the_library_defaults():
    assert falsify_cli.DEFAULT_BUDGET == spikecert.falsify.DEFAULT_BUDGET
    assert falsify_cli.ENVELOPE_AFTER == spikecert.falsify.ENVELOPE_AFTER
    assert falsify_cli.LONG_HORIZON_FACTOR == spikecert.falsify.LONG_HORIZON_FACTOR
    assert falsify_cli.SETTLED_TRANSIENT == spikecert.falsify.SETTLED_TRANSIENT


def test_falsify_writes_every_claim_of_every_case(falsified):
    doc = json.loads(falsified.read_text())
    assert doc["format"] == "spikecert.falsification" and doc["version"] == 2
    assert doc["status"] == "no_counterexample"
    assert [c["case"] for c in doc["cases"]] == ["continuous", "Delta = 0.01"]
    spiking = doc["cases"][1]
    assert [c["claim"] for c in spiking["claims"]] == ["ultimate_bound", "envelope", "dwell_time"]
    for claim in spiking["claims"]:
        assert 0 < claim["attained"] and 0 < claim["certified"]
        assert claim["gap"] >= 1 and claim["beaten"] is False
        assert claim["witness"]["case"] == "Delta = 0.01"
    # The baseline does not spike: no dwell claim, and the reason says so.
    dwell = doc["cases"][0]["claims"][2]
    assert dwell["attained"] is None and "does not spike" in dwell["details"]["reason"]


def test_replay_reproduces_every_witness(falsified):
    code, out, err = run("simulate", str(CART), "--replay", str(falsified), "--json", "-")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["format"] == "spikecert.replay" and len(doc["claims"]) == 5
    assert all(c["reproduced"] and not c["beaten"] for c in doc["claims"])
    assert all(c["stored"] == c["replayed"] for c in doc["claims"])  # same machine: bit for bit


def test_certify_attained_shows_the_intervals(falsified, tmp_path):
    cert_path = tmp_path / "cert.json"
    code, out, err = run("certify", str(CART), "--delta", "0.01", "--attained", str(falsified),
                         "--json", str(cert_path))
    assert code == 0, err
    assert "attained" in out and "envelope" in out
    cert = json.loads(cert_path.read_text())
    doc = json.loads(falsified.read_text())
    for bound, case in zip(cert["bounds"], doc["cases"]):
        assert bound["attained"]["ultimate_bound"] == case["claims"][0]["attained"]
        # A short run: the baseline's window may lie inside the envelope's transient; then it is
        # compared with the envelope over the window, never beyond the allowance.
        attained = bound["attained"]
        ref = bound["ultimate_bound_xp"] if attained["ultimate_settled"] else attained["ultimate_window_envelope"]
        assert attained["ultimate_settled"] == case["claims"][0]["settled"]
        assert attained["ultimate_bound"] <= ref + attained["ultimate_allowance"]
    code, out, err = run("report", str(CART), "-o", str(tmp_path / "r.html"), "--from-json", str(cert_path))
    assert code == 0, err
    html = (tmp_path / "r.html").read_text()
    assert "Two-sided certificate" in html
    code, _, err = run("report", str(CART), "--delta", "0.01", "-o", str(tmp_path / "r2.html"), "--attained",
                       str(falsified), "--no-simulate")
    assert code == 0, err
    assert "Two-sided certificate" in (tmp_path / "r2.html").read_text()


def test_a_falsification_of_another_spec_is_refused(falsified, tmp_path):
    other = tmp_path / "cart.toml"
    other.write_text(CART.read_text() + "\n# changed\n")
    for argv in (["certify", str(other), "--attained", str(falsified)],
                 ["simulate", str(other), "--replay", str(falsified)]):
        code, _, err = run(*argv)
        assert code == 2 and "another spec" in err


@pytest.mark.parametrize("argv, message", [
    (["--budget", "0"], "--budget"),
    (["--box", "0:1"], "--box"),
    (["--box", "a:b,0:1,0:1,0:1"], "--box"),
    (["--box", "1:0,0:0,0:0,0:0"], "not a box"),
    (["--horizon", "-1"], "--horizon"),
    (["--envelope-after", "-1"], "--envelope-after"),
    (["--workers", "0"], "--workers"),
    (["--max-work", "0"], "--max-work: must be a positive number"),
])
def test_bad_options_exit_2_and_name_the_option(argv, message, tmp_path):
    out = tmp_path / "f.json"
    code, _, err = run("falsify", str(CART), "--delta", "0.01", *argv, "--json", str(out))
    assert code == 2 and message in err
    assert not out.exists()


def test_a_replay_file_that_is_not_a_falsification_exits_2(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "spikecert.certificate", "version": 2}))
    code, _, err = run("simulate", str(CART), "--replay", str(bad))
    assert code == 2 and "not a falsification document" in err
    bad.write_text("{")
    assert run("simulate", str(CART), "--replay", str(bad))[0] == 2


def test_a_spec_that_is_not_certified_has_nothing_to_falsify():
    code, _, err = run("falsify", str(FAILING), "--budget", "2", "--quiet")
    assert code == 1 and "not certified" in err


@pytest.mark.parametrize("claim", ["ultimate_bound", "envelope", "dwell_time"])
def test_a_certificate_made_wrong_on_purpose_is_caught(claim, monkeypatch, tmp_path):
    """The branch that says "no counterexample" must be able to say the opposite: each claim
    of the certificate is tightened far below what the loop does, and falsify must find it,
    exit 1 and call it a soundness bug; the ultimate bound alone (a limsup) is reported as
    above the limsup bound in a finite window, a warning (fix24.5)."""
    real = spikecert.certify.certify

    def wrong(study, *args, **kwargs):
        cert = real(study, *args, **kwargs)
        bounds = []
        for b in cert.bounds:
            if b.threshold is not None:
                if claim == "ultimate_bound":
                    b = replace(b, ultimate_bound_xp=b.ultimate_bound_xp / 1e4)
                elif claim == "envelope":
                    b = replace(b, envelope=replace(b.envelope, c=b.envelope.c / 1e4, b=b.envelope.b / 1e4))
                else:
                    b = replace(b, dwell_time_from_t0=[[1.0, 1.0], [1.0, 1.0]])
            bounds.append(b)
        return replace(cert, bounds=tuple(bounds))

    monkeypatch.setattr(spikecert.certify, "certify", wrong)
    path = tmp_path / "f.json"
    # A limsup is tested only in a settled window: the run is long enough for the envelope's
    # transient to fall below a tenth of the (wrong) ultimate bound.
    longer = ["--horizon", "5"] if claim == "ultimate_bound" else []
    code, out, err = run("falsify", str(CART), *QUICK, *longer, "--no-continuous", "--json", str(path))
    if claim == "ultimate_bound":
        # A limsup cannot be refuted by a finite run (fix24.5): the window max far above the
        # wrong ultimate bound, within the envelope over the window (not tightened), is a
        # warning with its figures and the advice, never a proven bug.
        assert code == 0, err
        assert "SOUNDNESS BUG" not in err and "COUNTEREXAMPLE" not in out.replace("NO COUNTEREXAMPLE", "")
        assert "warning: Delta = 0.01: ultimate_bound: above the limsup bound in a finite window" in err
        assert "confirm with a longer --horizon" in err
        doc = json.loads(path.read_text())
        ult = doc["cases"][0]["claims"][0]
        assert doc["status"] == "no_counterexample" and ult["claim"] == "ultimate_bound"
        assert ult["settled"] and ult["above_limsup"] and not ult["beaten"]
        assert ult["certified"] < ult["attained"] <= ult["window_envelope"]
        assert "above the limsup bound in a finite window" in " ".join(out.split())
        # the pair brackets nothing: shown as 'attained > certified', not as an interval
        flat = " ".join(out.replace("│", " ").split())
        assert f"{ult['attained']:.4g} > {ult['certified']:.4g}" in flat, flat
        assert f"[{ult['attained']:.4g}, {ult['certified']:.4g}]" not in flat
        return
    assert code == 1
    assert "SOUNDNESS BUG" in err and claim in err
    assert "COUNTEREXAMPLE" in out
    doc = json.loads(path.read_text())
    assert doc["status"] == "counterexample"
    beaten = [c for c in doc["cases"][0]["claims"] if c["beaten"]]
    assert claim in [c["claim"] for c in beaten]
    # The witness replays to the same refutation, and certify --attained fails on it.
    code, _, err = run("simulate", str(CART), "--replay", str(path), "--quiet")
    assert code == 1 and "SOUNDNESS BUG" in err


def test_a_window_inside_the_transient_is_shown_not_settled_everywhere(tmp_path):
    """Issue 24.9: a 1.5 s run of the cart-pole leaves the baseline's window inside its
    envelope's transient: falsify's table, certify --attained and report --attained say
    "not settled" and show the window against the envelope over it, not an interval
    [0.08, 3.5e-06] that looks beaten beside "NO COUNTEREXAMPLE"."""
    path = tmp_path / "f.json"
    code, out, err = run("falsify", str(CART), "--delta", "0.01", "--budget", "2", "--horizon", "1.5",
                         "--envelope-after", "0.5", "--workers", "2", "--json", str(path))
    assert code == 0, err
    text = " ".join(out.split())  # the table folds long cells
    assert "not settled: window inside the transient" in text and "NO COUNTEREXAMPLE" in text
    claim = json.loads(path.read_text())["cases"][0]["claims"][0]
    assert claim["claim"] == "ultimate_bound" and claim["settled"] is False
    assert claim["attained"] > claim["certified"] and claim["compared_with"] == claim["window_envelope"]
    assert claim["attained"] <= claim["window_envelope"] and claim["gap"] >= 1
    assert f"[{claim['attained']:.4g}, {claim['certified']:.4g}]" not in text
    assert f"[{claim['attained']:.4g}, {claim['window_envelope']:.4g}]" in text
    cert_path = tmp_path / "c.json"
    code, out, err = run("certify", str(CART), "--delta", "0.01", "--attained", str(path), "--no-cache",
                         "--json", str(cert_path))
    assert code == 0, err
    squeezed = "".join(c for c in out if not c.isspace() and c not in "│┃")  # the table folds long cells
    assert "(notsettled:windowinsidethetransient;" in squeezed
    attained = json.loads(cert_path.read_text())["bounds"][0]["attained"]
    assert attained["ultimate_settled"] is False and attained["ultimate_window_envelope"] == claim["window_envelope"]
    html_path = tmp_path / "r.html"
    code, _, err = run("report", str(CART), "--delta", "0.01", "-o", str(html_path), "--attained", str(path),
                       "--no-simulate")
    assert code == 0, err
    assert "not settled: window inside the transient" in html_path.read_text()
