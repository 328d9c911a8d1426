"""``spikecert certify`` of a network spec (spikecert/cli/_network.py): the certificate's
text and JSON, its exit codes, and the refusals (the single-loop options, and every other
command on a network spec: exit 2, one line)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
RING = ROOT / "examples" / "ring_6.toml"
FAILING = ROOT / "examples" / "failing" / "ring_6_rho_ge_1.toml"


def test_the_ring_certifies(cli):
    r = cli("certify", RING)
    assert r.code == 0
    assert "network_small_gain" in r.out and "rho(Gamma) in [0.428571, 0.428571]" in r.out
    assert "0.3314" in r.out and "0.3116" in r.out and "CERTIFIED (compositional)" in r.out
    assert "0.1509 s from t = 0" in r.out
    assert "monolithic route (the network as one loop, THEORY 10.1): A Hurwitz, margin 1.847" in r.out
    assert "0.2876" in r.out and "0.2552" in r.out  # the monolithic bounds beside (THEORY 10.4)
    assert "of which spikes 0.1376; the links' shares: link 4 0.1036, link 3 0.02279" in r.out  # THEORY 10.11
    assert "single-loop certificate (every check and bound route): CERTIFIED" in r.out


def test_the_json_document(cli, tmp_path):
    out = tmp_path / "cert.json"
    r = cli("certify", RING, "--json", out, "--quiet")
    assert r.code == 0 and r.out == ""
    doc = json.loads(out.read_text(encoding="utf-8"))
    assert doc["format"] == "spikecert.network-certificate" and doc["verdict"] == "certified"
    assert doc["bounds"]["state"][0][0] == pytest.approx(0.3314, abs=1e-4)


def test_the_json_to_stdout_is_the_only_output(cli):
    r = cli("certify", RING, "--json", "-")
    assert r.code == 0 and json.loads(r.out)["network"]["agents"] == 6


def test_the_failing_twin_exits_1_with_its_margin_and_no_bounds(cli):
    r = cli("certify", FAILING)
    assert r.code == 1
    assert "NOT CERTIFIED" in r.out and "network_small_gain" in r.out and "-0.01" in r.out
    assert "A not Hurwitz (margin -0.02975): no monolithic bound" in r.out  # THEORY 10.7: eigenvalue +0.0297
    assert "Bounds" not in r.out


@pytest.mark.parametrize("option", [("--delta", "0.1"), ("--verify",), ("--mat", "x.mat")])
def test_single_loop_options_are_refused(cli, option, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = cli("certify", RING, *option)
    assert r.code == 2 and f"{option[0]}: is not supported for networks yet" in r.err
    assert not (tmp_path / "x.mat").exists()


@pytest.mark.parametrize("command", ["falsify", "report", "check", "design", "sweep"])
def test_the_other_commands_refuse_a_network_spec(cli, command, tmp_path):
    extra = {"report": ["--out", tmp_path / "r.html"], "design": ["--out", tmp_path / "d.toml"]}
    r = cli(command, RING, *extra.get(command, []))
    assert r.code == 2
    said = r.out if command == "check" else r.err  # check reports each spec's error in its table
    assert "network: is a network spec: only `spikecert certify` and `spikecert simulate` support networks yet" in said
    if command != "check":
        assert len(r.err.strip().splitlines()) == 1
    assert not list(tmp_path.iterdir())  # nothing half-written


def test_a_bad_network_spec_exits_2_naming_file_and_place(cli, tmp_path):
    spec = tmp_path / "bad.toml"
    spec.write_text(RING.read_text(encoding="utf-8").replace('topology = "ring"', 'topology = "edges"\n'
                                                             "edges = [[0, 7]]"), encoding="utf-8")
    r = cli("certify", spec)
    assert r.code == 2
    assert "bad.toml: network.links[0].edges[0]: names agent 7, which does not exist" in r.err
