"""``certify --mat`` and ``simulate --mat``: the .mat file is the JSON document for MATLAB
(read back with scipy.io.loadmat), '-' writes it to stdout, bad targets exit 2 early."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.io import loadmat

from spikecert.cli import EXIT_INPUT, EXIT_OK, main

CART_SPEC = Path(__file__).resolve().parents[2] / "examples" / "cart_pendulum.toml"
SHORT = ["--horizon", "0.5", "--max-ics", "2", "--workers", "1", "--quiet"]


def test_certify_mat_is_the_json_document(tmp_path):
    code = main(["certify", str(CART_SPEC), "--json", str(tmp_path / "c.json"), "--mat", str(tmp_path / "c.mat"),
                 "--quiet"])
    assert code == EXIT_OK
    doc = json.loads((tmp_path / "c.json").read_text())
    mat = loadmat(tmp_path / "c.mat", simplify_cells=True)["certificate"]
    assert mat["verdict"] == doc["verdict"] == "certified"
    assert [c["id"] for c in mat["checks"]] == [c["id"] for c in doc["checks"]]
    assert [b["ultimate_bound_xp"] for b in mat["bounds"]] == [b["ultimate_bound_xp"] for b in doc["bounds"]]


def test_certify_mat_to_stdout(capsysbinary):
    assert main(["certify", str(CART_SPEC), "--mat", "-", "--quiet"]) == EXIT_OK
    out = capsysbinary.readouterr().out
    assert out.startswith(b"MATLAB 5.0 MAT-file")
    assert loadmat(io.BytesIO(out), simplify_cells=True)["certificate"]["format"] == "spikecert.certificate"


def test_simulate_mat_has_the_runs_and_the_arcs(tmp_path):
    path = tmp_path / "sim.mat"
    code = main(["simulate", str(CART_SPEC), "--mat", str(path), "--json", str(tmp_path / "sim.json"), *SHORT])
    assert code == EXIT_OK
    doc = json.loads((tmp_path / "sim.json").read_text())
    data = loadmat(path, simplify_cells=True)
    sim = data["simulation"]
    assert data["certificate"]["verdict"] == "certified"
    assert [r["case"] for r in sim["runs"]] == [r["case"] for r in doc["runs"]]
    for mat, run in zip(sim["runs"], doc["runs"]):
        np.testing.assert_array_equal(mat["per_ic"]["window_max_norms"], run["window_max_norms"])
    for fig in sim["figure"]:
        arc = fig["arc"]
        assert arc["x"].shape == (arc["t"].size, len(arc["names"]))
        assert np.all(np.diff(arc["t"]) >= 0) and set(np.diff(arc["j"])) <= {0.0, 1.0}
    assert max(fig["arc"]["j"][-1] for fig in sim["figure"]) > 0


@pytest.mark.parametrize("argv, message", [
    (["certify", str(CART_SPEC), "--mat", "-", "--json", "-"], "--json and --mat"),
    (["simulate", str(CART_SPEC), "--mat", "-", "--json", "-"], "--json and --mat"),
    (["certify", str(CART_SPEC), "--mat", "{tmp}/missing/c.mat"], "does not exist"),
    (["simulate", str(CART_SPEC), "--mat", "{tmp}/missing/s.mat"], "does not exist"),
    (["simulate", str(CART_SPEC), "--mat", "{tmp}/s.mat", "--replay", "{tmp}/f.json"], "--replay"),
])
def test_bad_mat_targets_exit_2_before_any_work(argv, message, tmp_path, capsys):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert main(argv) == EXIT_INPUT
    assert message in capsys.readouterr().err
    assert not list(tmp_path.iterdir())
