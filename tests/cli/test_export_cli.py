"""``certify --mat`` and ``simulate --mat``: the .mat file is the JSON document for MATLAB
(read back with scipy.io.loadmat), '-' writes it to stdout, bad targets exit 2 early.  Output
files of every command: a FIFO, a device and a symbolic link's target written in place, an
unwritable path refused in one line before any work (issue 24)."""

from __future__ import annotations

import io
import json
import os
import stat
from pathlib import Path

import numpy as np
import pytest
from scipy.io import loadmat

from spikecert.cli import EXIT_INPUT, EXIT_OK, main

# The commands' certify computed once per session and key (tests/conftest.py, memo_certify): these
# tests are about what the command does around the certificate.
pytestmark = pytest.mark.usefixtures("memo_certify")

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


# --------------------------------------------------------------------------- output files (issue 24.1, 24.2)

SMALL = Path(__file__).resolve().parents[1] / "sweep" / "data" / "small_loop.toml"
DESIGN_SPEC = Path(__file__).resolve().parents[2] / "examples" / "single_link_manipulator_design.toml"
SIM_SHORT = ["--max-ics", "1", "--no-continuous", "--workers", "1", "--quiet"]


@pytest.mark.parametrize("command", ["certify", "simulate"])
def test_json_into_a_fifo_is_read_by_its_reader_and_the_fifo_stays(cli, tmp_path, fifo_reader, command):
    reader = fifo_reader(tmp_path / "doc.fifo")
    res = cli(command, SMALL, "--json", reader.path, *(SIM_SHORT if command == "simulate" else ["--quiet"]))
    data = reader.result()
    assert res.code == EXIT_OK, res.err
    kind = "certificate" if command == "certify" else "simulation"
    assert data is not None and json.loads(data)["format"] == f"spikecert.{kind}"
    assert stat.S_ISFIFO(os.lstat(reader.path).st_mode) and os.listdir(tmp_path) == ["doc.fifo"]


@pytest.mark.parametrize("command", ["certify", "simulate"])
def test_json_into_a_character_device_leaves_the_device(cli, char_device, command):
    null = char_device("null")
    before = os.lstat(null)
    res = cli(command, SMALL, "--json", null, *(SIM_SHORT if command == "simulate" else ["--quiet"]))
    assert res.code == EXIT_OK, res.err
    after = os.lstat(null)
    assert stat.S_ISCHR(after.st_mode) and (after.st_ino, after.st_rdev) == (before.st_ino, before.st_rdev)


def test_json_through_a_symbolic_link_writes_its_target(cli, tmp_path):
    (tmp_path / "out").mkdir()
    target = tmp_path / "out" / "cert.json"
    target.write_text("old")
    link = tmp_path / "cert.json"
    link.symlink_to(target)
    assert cli("certify", SMALL, "--json", link, "--quiet").code == EXIT_OK
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert json.loads(target.read_text())["format"] == "spikecert.certificate"


def _no_work(*_args, **_kwargs):
    raise AssertionError("the work started before the outputs were checked")


# Every output option of every command, and the function its work starts with.
OUTPUTS = [
    (["certify", str(SMALL)], "--json", "spikecert.spec.load_spec"),
    (["certify", str(SMALL)], "--mat", "spikecert.spec.load_spec"),
    (["simulate", str(SMALL)], "--json", "spikecert.spec.load_spec"),
    (["simulate", str(SMALL)], "--mat", "spikecert.spec.load_spec"),
    (["simulate", str(SMALL), "--replay", str(SMALL)], "--json", "spikecert.spec.load_spec"),
    (["falsify", str(SMALL)], "--json", "spikecert.spec.load_spec"),
    (["design", str(DESIGN_SPEC), "--out", "{tmp}/d.toml"], "--json", "spikecert.synthesis.design"),
    (["design", str(DESIGN_SPEC), "--out", "{tmp}/d.toml"], "--report", "spikecert.synthesis.design"),
    (["design", str(DESIGN_SPEC)], "--out", "spikecert.synthesis.design"),
    (["report", str(SMALL)], "--output", "spikecert.spec.load_spec"),
    (["report", "--from-sweep", str(SMALL)], "--output", "spikecert.reports.sweep.read_sweep_table"),
    (["check", str(SMALL)], "--junit", "spikecert.ci.runner.discover_specs"),
    (["check", str(SMALL)], "--json", "spikecert.ci.runner.discover_specs"),
    (["check", str(SMALL)], "--write-baseline", "spikecert.ci.runner.discover_specs"),
    (["sweep", str(SMALL), "--grid", "wf=10"], "--out", "spikecert.sweep.run.plan"),
]


@pytest.mark.skipif(not Path("/proc/version").is_file(), reason="no /proc (not Linux)")
@pytest.mark.parametrize(("argv", "option", "work"), OUTPUTS, ids=[f"{a[0]} {o}" for a, o, _w in OUTPUTS])
def test_an_unwritable_output_is_exit_2_in_one_line_before_the_work(cli, tmp_path, monkeypatch, argv, option, work):
    """/proc/version: a file that even root cannot replace (nor make a file beside)."""
    monkeypatch.setattr(work, _no_work)
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    target = "/proc/spikecert-baseline" if option == "--write-baseline" else "/proc/version"
    res = cli(*argv, option, target, "--quiet")
    assert res.code == EXIT_INPUT, res.err
    assert res.err.startswith(f"spikecert {argv[0]}: error: {option}: cannot be written: no file can be made in /proc")
    assert res.err.count("\n") == 1 and res.out == "" and not list(tmp_path.iterdir())


@pytest.mark.parametrize(("target", "message"), [
    ("{tmp}/file.txt/c.json", "cannot be written: Not a directory"),
    ("{tmp}", "is a directory"),
])
def test_a_path_that_is_no_file_is_exit_2_in_one_line(cli, tmp_path, target, message):
    (tmp_path / "file.txt").write_text("a file")
    res = cli("simulate", SMALL, "--json", target.replace("{tmp}", str(tmp_path)), *SIM_SHORT)
    assert res.code == EXIT_INPUT and res.err.startswith(f"spikecert simulate: error: --json: {message}")
    assert res.err.count("\n") == 1 and sorted(os.listdir(tmp_path)) == ["file.txt"]
