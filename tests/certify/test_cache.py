"""Certificates reused (spikecert/certify/cache.py, issue 13): ``certify`` stores, ``simulate``
and ``report`` reuse instead of certifying again; any change to what a certificate depends
on misses; what is read back is checked; ``--certificate`` is checked against the spec."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import pytest

import spikecert.certify as certify_package
from spikecert.certify import cache
from spikecert.cli import EXIT_INPUT, EXIT_OK, main
from spikecert.spec import load_spec

# The commands' certify computed once per session and key (tests/conftest.py, memo_certify): these
# tests are about what the command does around the certificate.
pytestmark = pytest.mark.usefixtures("memo_certify")

CART = Path(__file__).resolve().parents[2] / "examples" / "cart_pendulum.toml"
RUN = ["--max-ics", "2", "--horizon", "0.5", "--quiet"]


@pytest.fixture
def spec(tmp_path):
    """The cart-pendulum example with one threshold (fast to certify)."""
    text = re.sub(r"(?m)^thresholds = .*$", "thresholds = [0.1]", CART.read_text(encoding="utf-8"))
    path = tmp_path / "cart.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _no_certify(monkeypatch):
    monkeypatch.setattr(certify_package, "certify", lambda *a, **k: pytest.fail("certified again"))


def _without_times(doc: dict) -> dict:
    doc = json.loads(json.dumps(doc))
    doc.pop("wall_time_s", None)
    doc.pop("command", None)
    for r in doc.get("runs", []):
        r.pop("wall_time_s", None)
    return doc


def test_certify_stores_and_simulate_reuses(spec, tmp_path, monkeypatch, capsys):
    fresh = tmp_path / "fresh.json"
    assert main(["simulate", str(spec), *RUN, "--no-cache", "--json", str(fresh)]) == EXIT_OK
    assert not list(cache.cache_dir().glob("*.json"))  # --no-cache stores nothing
    assert main(["certify", str(spec), "--quiet"]) == EXIT_OK
    [stored] = list(cache.cache_dir().glob("*.json"))
    assert stored == cache.cache_path(load_spec(spec))
    _no_certify(monkeypatch)
    reused = tmp_path / "reused.json"
    assert main(["simulate", str(spec), "--max-ics", "2", "--horizon", "0.5", "--json", str(reused)]) == EXIT_OK
    assert "reused from the cache" in capsys.readouterr().err
    assert _without_times(json.loads(reused.read_text())) == _without_times(json.loads(fresh.read_text()))


def test_anything_a_certificate_depends_on_changes_the_key(spec, monkeypatch):
    study = load_spec(spec)
    key = cache.cache_key(study)
    assert key == cache.cache_key(load_spec(spec))
    spec.write_text(spec.read_text() + "\n# a comment\n")
    assert cache.cache_key(load_spec(spec)) != key  # the spec's bytes
    assert cache.cache_key(study.with_thresholds([0.2])) != key
    assert cache.cache_key(study.with_simulation(initial_conditions=[[0.0, 0.0, 0.1, 0.0]])) != key
    assert cache.cache_key(dataclasses.replace(study, sha256=None)) is None
    real = cache._versions
    monkeypatch.setattr(cache, "_versions", lambda: dict(real(), numpy="0.0"))
    assert cache.cache_key(study) != key


def test_what_is_read_back_is_checked_again(spec, monkeypatch):
    study = load_spec(spec)
    cert = certify_package.certify(study)
    path = cache.store(study, cert)
    assert cache.load_cached(study).to_dict() == cert.to_dict()
    path.write_text("{ not json")
    assert cache.load_cached(study) is None
    other = dataclasses.replace(cert, spec_sha256="0" * 64)
    path.write_text(json.dumps(other.to_dict()))
    assert cache.load_cached(study) is None
    fewer = dataclasses.replace(cert, bounds=cert.bounds[:1])
    path.write_text(json.dumps(fewer.to_dict()))
    assert cache.load_cached(study) is None


def test_a_cache_that_cannot_be_written_is_said_not_fatal(spec, tmp_path, monkeypatch, capsys):
    blocked = tmp_path / "file-not-dir"
    blocked.write_text("")
    monkeypatch.setenv(cache.CACHE_ENV, str(blocked / "sub"))
    assert main(["simulate", str(spec), "--max-ics", "1", "--horizon", "0.2"]) == EXIT_OK
    assert "the certificate was not cached" in capsys.readouterr().err


def test_an_explicit_certificate_is_used_and_checked(spec, tmp_path, monkeypatch, capsys):
    cert_path = tmp_path / "cert.json"
    assert main(["certify", str(spec), "--no-cache", "--quiet", "--json", str(cert_path)]) == EXIT_OK
    doc = json.loads(cert_path.read_text())
    with monkeypatch.context() as m:
        _no_certify(m)
        assert main(["simulate", str(spec), *RUN, "--certificate", str(cert_path)]) == EXIT_OK
        page = tmp_path / "r.html"
        assert main(["report", str(spec), "-o", str(page), *RUN, "--certificate", str(cert_path)]) == EXIT_OK
    capsys.readouterr()
    cases = (
        (dict(doc, spec_sha256="0" * 64), "was made from another spec or loop"),
        (dict(doc, info=dict(doc["info"], initial_deviation_max=1e-3)), "was made for initial deviations up to"),
        (dict(doc, versions=dict(doc["versions"], spikecert="0.0.1")), "was made by spikecert 0.0.1"),
    )
    for bad, message in cases:
        cert_path.write_text(json.dumps(bad))
        assert main(["simulate", str(spec), *RUN, "--certificate", str(cert_path)]) == EXIT_INPUT
        err = capsys.readouterr().err
        assert message in err and str(cert_path) in err, err
    assert main(["report", str(spec), "-o", str(tmp_path / "x.html"), "--from-json", str(cert_path),
                 "--certificate", str(cert_path)]) == EXIT_INPUT
    assert "--certificate: cannot be combined with --from-json" in capsys.readouterr().err


def test_horizon_moves_the_window_at_the_end_of_the_run(spec, tmp_path):
    out = tmp_path / "sim.json"
    assert main(["simulate", str(spec), "--max-ics", "1", "--horizon", "20", "--no-continuous", "--quiet",
                 "--json", str(out)]) == EXIT_OK
    assert json.loads(out.read_text())["window"] == [18.0, 20.0]  # the spec's [9, 10] of 10 s


def test_simulate_delta_finds_the_certificate_of_the_same_thresholds(tmp_path, monkeypatch, capsys):
    """The key holds the run's thresholds (issue 28): ``simulate --delta D`` reuses the
    certificate of ``certify --delta D``; the spec's certificate of all its thresholds is
    another document (checks and verdict over every threshold) and is not used for D."""
    spec = tmp_path / "cart.toml"
    spec.write_text(re.sub(r"(?m)^thresholds = .*$", "thresholds = [0.1, 0.2]", CART.read_text(encoding="utf-8")),
                    encoding="utf-8")
    assert main(["certify", str(spec), "--quiet"]) == EXIT_OK
    assert main(["certify", str(spec), "--delta", "0.2", "--quiet"]) == EXIT_OK
    assert len(list(cache.cache_dir().glob("*.json"))) == 2
    assert cache.cache_path(load_spec(spec).with_thresholds([0.2])).is_file()
    _no_certify(monkeypatch)
    capsys.readouterr()
    assert main(["simulate", str(spec), "--delta", "0.2", "--max-ics", "1", "--horizon", "0.5",
                 "--json", str(tmp_path / "run.json")]) == EXIT_OK
    assert "reused from the cache" in capsys.readouterr().err
    with pytest.raises(pytest.fail.Exception, match="certified again"):  # [continuous, 0.1] was never certified
        main(["simulate", str(spec), "--delta", "0.1", *RUN])
