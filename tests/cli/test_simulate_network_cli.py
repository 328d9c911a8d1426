"""``spikecert simulate`` of a network spec (spikecert/cli/_network.py): the run's text and
JSON, its exit codes (0 sound, 1 a bound beaten or no bounds, 2 a refused option)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

import spikecert.certify.network as network

ROOT = Path(__file__).resolve().parents[2]
RING = ROOT / "examples" / "ring_6.toml"
FAILING = ROOT / "examples" / "failing" / "ring_6_rho_ge_1.toml"


def test_the_ring_simulates_sound(cli):
    r = cli("simulate", RING, "--horizon", "5")
    assert r.code == 0, r.err
    assert "SOUND" in r.out and "UNSOUND" not in r.out and "compositional and monolithic)" in r.out
    assert "disagreement |x_p,k - x_p,mean| measured" in r.out and "monolithic bound 0.3539" in r.out
    assert "over [0, 5] s and the late window [4.5, 5] s" in r.out
    assert "0.3314" in r.out and "0.2876" in r.out  # the compositional and monolithic bounds beside
    assert "compositional dwell time from t = 0: 0.1509 s" in r.out
    assert "the loop certificate's dwell time from t = 0: 0.1738 s" in r.out


def test_the_json_document(cli, tmp_path):
    out = tmp_path / "run.json"
    r = cli("simulate", RING, "--horizon", "5", "--json", out, "--quiet")
    assert r.code == 0 and r.out == ""
    doc = json.loads(out.read_text(encoding="utf-8"))
    assert doc["format"] == "spikecert.network-simulation" and doc["verdict"] == "sound"
    assert len(doc["agents"]) == 6 and len(doc["links"]) == 6 and doc["violations"] == []
    a = doc["agents"][0]
    assert 0 < a["sup"][0] < a["monolithic_bound"][0] < a["bound"][0]
    assert doc["links"][0]["dwell_time"][0][0] == pytest.approx(0.1509, abs=1e-4)


def test_a_beaten_bound_exits_1_naming_it(cli, monkeypatch):
    real = network.certify_network

    def too_tight(net, **kw):
        cert = real(net, **kw)
        return dataclasses.replace(cert, state_bound=tuple(0.01 * b for b in cert.state_bound))

    monkeypatch.setattr(network, "certify_network", too_tight)
    r = cli("simulate", RING, "--horizon", "2")
    assert r.code == 1 and "UNSOUND" in r.out
    assert "spikecert simulate: compositional state bound beaten: agent 0 state 0: measured" in r.err


def test_an_uncertified_network_exits_1_with_no_verdict_word(cli):
    r = cli("simulate", FAILING, "--horizon", "1")
    assert r.code == 1 and "NO BOUNDS" in r.out and "SOUND" not in r.out.replace("NO BOUNDS", "")
    assert "certified by neither route" in r.err


@pytest.mark.parametrize("option", [("--delta", "0.1"), ("--max-ics", "2"), ("--no-continuous",),
                                    ("--mat", "x.mat")])
def test_single_loop_options_are_refused(cli, option, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = cli("simulate", RING, *option)
    assert r.code == 2 and f"{option[0]}: is not supported for networks yet" in r.err
    assert not list(tmp_path.iterdir())


def test_a_large_network_is_validated_against_the_compositional_route_only(cli, tmp_path):
    """ring_100: 200 stacked states, above the monolithic route's limit: the verdict names
    the one route it was held to."""
    r = cli("simulate", ROOT / "examples" / "ring_100.toml", "--horizon", "1")
    assert r.code == 0 and "SOUND" in r.out and "t = 0; compositional)" in r.out and "monolithic" not in r.out
