"""``-`` means standard output for every output option and standard input for the spec
(issue 14): stdout then carries the document alone, no file named ``-`` is written, a spec
piped in certifies exactly as its file does, and two ``-`` in one direction are refused."""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from spikecert.cli import _parser

# The commands' certify computed once per session and key (tests/conftest.py, memo_certify): these
# tests are about what the command does around the certificate.
pytestmark = pytest.mark.usefixtures("memo_certify")

ROOT = Path(__file__).resolve().parents[2]
SPEC = ROOT / "tests" / "ci" / "data" / "first_order.toml"  # the quickest spec to certify
DESIGN_SPEC = ROOT / "tests" / "synthesis" / "specs" / "first_order_design.toml"
QUICK_SIM = ("--max-ics", "1", "--horizon", "1", "--no-continuous", "--workers", "1")

# Every output option that writes a file, and every input that may come from stdin.
OUTPUTS = {"certify": ["--json"], "simulate": ["--json"], "falsify": ["--json"], "check": ["--junit", "--json"],
           "design": ["--out", "--json", "--report"], "report": ["--output"]}
INPUTS = {"certify": ["spec", "--attained"], "simulate": ["spec", "--replay"], "falsify": ["spec"],
          "check": ["specs"], "design": ["spec"], "report": ["spec", "--from-json", "--attained"]}


@pytest.fixture(autouse=True)
def in_tmp(tmp_path, monkeypatch):
    """Run in an empty directory, and check afterwards that no file named ``-`` appeared."""
    monkeypatch.chdir(tmp_path)
    yield tmp_path
    assert not (tmp_path / "-").exists(), "a file named '-' was written"


def pipe(monkeypatch, data: bytes | str) -> None:
    """Make ``data`` the standard input of the next ``main()`` call."""
    raw = data.encode("utf-8") if isinstance(data, str) else data
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(raw), encoding="utf-8"))


def timeless(doc):
    """A certificate without what differs between two runs of one spec: wall times, and
    where the spec was read from."""
    if isinstance(doc, dict):
        return {k: timeless(v) for k, v in doc.items() if k not in ("wall_time_s", "spec_path")}
    if isinstance(doc, list):
        return [timeless(v) for v in doc]
    return doc


def subcommands():
    parser = _parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return sub.choices


# --------------------------------------------------------------------------- help


@pytest.mark.parametrize("command", sorted(OUTPUTS))
def test_every_output_and_input_option_says_what_dash_means(command):
    actions = {a.dest if not a.option_strings else a.option_strings[-1]: a for a in subcommands()[command]._actions}
    for option in OUTPUTS[command]:
        assert "('-' = stdout)" in actions[option].help, f"{command} {option}: {actions[option].help}"
    for option in INPUTS[command]:
        assert "('-' = stdin" in actions[option].help, f"{command} {option}: {actions[option].help}"
    if command == "check":
        for option in ("--baseline", "--write-baseline"):
            assert "'-' is not accepted" in actions[option].help


# --------------------------------------------------------------------------- outputs on stdout


def test_certify_json_to_stdout_is_the_certificate_alone(cli):
    res = cli("certify", SPEC, "--json", "-")
    assert res.code == 0, res.err
    doc = json.loads(res.out)  # nothing but the document: no table
    assert doc["format"] == "spikecert.certificate" and doc["certified"] is True
    assert doc["spec_path"] == str(SPEC)


def test_simulate_json_to_stdout(cli):
    res = cli("simulate", SPEC, *QUICK_SIM, "--json", "-")
    assert res.code == 0, res.err
    doc = json.loads(res.out)
    assert doc["horizon"] == 1 and len(doc["runs"]) == 2  # the spec's two thresholds, no baseline


def test_falsify_json_to_stdout(cli):
    res = cli("falsify", SPEC, "--delta", "0.1", "--budget", "1", "--horizon", "1", "--no-continuous",
              "--workers", "1", "--json", "-")
    assert res.code == 0, res.err
    doc = json.loads(res.out)
    assert doc["spec_sha256"] and [c["thresholds"] for c in doc["cases"]] == [[[0.1, 0.1]]]
    assert all(claim["beaten"] is False for claim in doc["cases"][0]["claims"])


def test_report_to_stdout_is_the_page_alone_and_the_summary_goes_to_stderr(cli):
    res = cli("report", SPEC, "-o", "-", "--no-simulate")
    assert res.code == 0, res.err
    assert res.out.lower().startswith("<!doctype html>") and res.out.rstrip().endswith("</html>")
    assert "spikecert report: certified; wrote standard output" in res.err


def test_check_junit_to_stdout_is_the_xml_alone(cli):
    res = cli("check", SPEC, "--junit", "-")
    assert res.code == 0, res.err
    root = ET.fromstring(res.out)  # would fail on any line printed besides the XML
    assert root.tag == "testsuites" and root.attrib["failures"] == "0"
    assert [s.attrib["name"] for s in root] == ["first-order loop"]
    assert "PASS" in res.err and "1 passed" in res.err and "JUnit XML" not in res.err


def test_check_json_to_stdout_with_the_junit_in_a_file(cli, in_tmp):
    res = cli("check", SPEC, "--json", "-", "--junit", "j.xml")
    assert res.code == 0, res.err
    doc = json.loads(res.out)
    assert doc["format"] == "spikecert-check" and doc["summary"]["passed"] == 1
    assert ET.parse(in_tmp / "j.xml").getroot().tag == "testsuites"
    assert "JUnit XML: j.xml" in res.err


@pytest.mark.parametrize("option", ["--out", "--json", "--report"])
def test_design_output_to_stdout_is_the_document_alone(cli, option):
    files = {"--out": "d.toml", "--json": "d.json", "--report": "d.html"}
    argv = [arg for o, f in files.items() for arg in (o, "-" if o == option else f)]
    res = cli("design", DESIGN_SPEC, "--budget", "1", "--workers", "1", *argv)
    assert res.code == 0, res.err
    # stdout is the one document, whole (the table is left out: it would break each parse)
    if option == "--out":
        assert tomllib.loads(res.out)["name"].endswith("[designed]")
    elif option == "--json":
        assert json.loads(res.out)["format"] == "spikecert.design"
    else:
        assert res.out.lower().startswith("<!doctype html>") and res.out.rstrip().endswith("</html>")
    for o, f in files.items():
        assert Path(f).is_file() == (o != option)


# --------------------------------------------------------------------------- the spec on stdin


def test_a_spec_piped_in_certifies_as_its_file(cli, monkeypatch):
    from_file = cli("certify", SPEC, "--json", "-")
    pipe(monkeypatch, SPEC.read_bytes())
    from_stdin = cli("certify", "-", "--json", "-")
    assert from_file.code == from_stdin.code == 0, from_stdin.err
    a, b = json.loads(from_file.out), json.loads(from_stdin.out)
    assert b["spec_path"] == "<stdin>" and a["spec_sha256"] == b["spec_sha256"]
    assert timeless(a) == timeless(b)


def test_a_json_spec_piped_in_is_read_as_json(cli, monkeypatch):
    pipe(monkeypatch, "\n  " + json.dumps(tomllib.loads(SPEC.read_text(encoding="utf-8"))))
    res = cli("certify", "-", "--json", "-")
    assert res.code == 0, res.err
    doc = json.loads(res.out)
    assert doc["name"] == "first-order loop" and doc["certified"] is True and doc["spec_path"] == "<stdin>"


def test_check_takes_a_spec_from_stdin_among_its_files(cli, monkeypatch):
    pipe(monkeypatch, SPEC.read_bytes())
    res = cli("check", "-", SPEC, "--json", "-")
    assert res.code == 0, res.err
    doc = json.loads(res.out)
    assert [s["spec"] for s in doc["specs"]] == ["-", str(SPEC)]
    assert doc["specs"][0]["certificate"]["spec_path"] == "<stdin>"
    assert timeless(doc["specs"][0]["certificate"]) == timeless(doc["specs"][1]["certificate"])


def test_design_reads_its_design_table_from_stdin(cli, monkeypatch):
    pipe(monkeypatch, DESIGN_SPEC.read_bytes())
    res = cli("design", "-", "--out", "-", "--budget", "1", "--workers", "1", "--quiet")
    assert res.code == 0, res.err
    assert res.out.startswith("# Designed by spikecert design from <stdin> ")
    assert tomllib.loads(res.out)["name"].endswith("[designed]")


def test_report_reads_a_certificate_from_stdin(cli, monkeypatch, in_tmp):
    assert cli("certify", SPEC, "--json", "c.json", "--quiet").code == 0
    pipe(monkeypatch, (in_tmp / "c.json").read_bytes())
    res = cli("report", SPEC, "-o", "-", "--from-json", "-")
    assert res.code == 0, res.err
    assert res.out.lower().startswith("<!doctype html>") and "rebuilt from saved JSON" in res.out


def test_a_spec_piped_to_the_real_program():
    """Through a real pipe (sys.stdin.buffer of the process), not a monkeypatched stream."""
    env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"}
    res = subprocess.run([sys.executable, "-m", "spikecert", "certify", "-", "--json", "-"], input=SPEC.read_bytes(),
                         capture_output=True, env=env, timeout=300, check=False)
    assert res.returncode == 0, res.stderr.decode()
    assert json.loads(res.stdout)["spec_path"] == "<stdin>"


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="no /dev/full (not Linux)")
@pytest.mark.parametrize("option", ["--json", "--mat"])
def test_a_document_to_a_full_stdout_is_exit_2_not_a_bug(option):
    """``--json - > /dev/full``: the user's output fails (issue 24.2); a real process, so
    that the interpreter's last flush is part of what is tested (its exit code too)."""
    env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"}
    with open("/dev/full", "wb") as full:
        res = subprocess.run([sys.executable, "-m", "spikecert", "certify", str(SPEC), option, "-"], stdout=full,
                             stderr=subprocess.PIPE, env=env, timeout=300, check=False)
    assert res.returncode == 2
    assert res.stderr.decode() == "spikecert certify: error: standard output: cannot be written: " \
                                  "No space left on device\n"


@pytest.mark.skipif(not Path("/dev/stdout").exists(), reason="no /dev/stdout")
def test_json_to_dev_stdout_appended_to_a_file_is_written_through_the_descriptor(tmp_path):
    """``--json /dev/stdout >> log``: the document is appended to the log the shell opened,
    which stays the same file (replacing it would lose what is written to it after)."""
    log = tmp_path / "log"
    log.write_text("before\n")
    inode = log.stat().st_ino
    env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"}
    with open(log, "ab") as out:
        res = subprocess.run([sys.executable, "-m", "spikecert", "certify", str(SPEC), "--json", "/dev/stdout"],
                             stdout=out, stderr=subprocess.PIPE, env=env, timeout=300, check=False)
    assert res.returncode == 0, res.stderr.decode()
    assert log.stat().st_ino == inode and os.listdir(tmp_path) == ["log"]
    first, rest = log.read_text().split("\n", 1)
    assert first == "before" and rest.startswith("{")
    assert json.loads(rest[:rest.index("\n}\n") + 3])["format"] == "spikecert.certificate"


# --------------------------------------------------------------------------- refused


@pytest.mark.parametrize("argv, words", [
    (["check", str(SPEC), "--junit", "-", "--json", "-"], "-: is given to both --junit and --json"),
    (["design", str(DESIGN_SPEC), "--out", "-", "--report", "-"], "-: is given to both --out and --report"),
    (["design", str(DESIGN_SPEC), "--out", "-", "--json", "-", "--report", "-"],
     "-: is given to --out, --json and --report"),
    (["certify", "-", "--attained", "-"], "-: is given to both SPEC and --attained"),
    (["simulate", "-", "--replay", "-"], "-: is given to both SPEC and --replay"),
    (["report", "-", "-o", "r.html", "--from-json", "-"], "-: is given to both SPEC and --from-json"),
    (["report", str(SPEC), "-o", "r.html", "--from-json", "-", "-"], "-: is given to --from-json more than once"),
    (["check", "-", "-"], "-: is given to SPEC_OR_DIR more than once"),
    (["check", str(SPEC), "--write-baseline", "-"], "--write-baseline: takes a directory"),
    (["check", str(SPEC), "--baseline", "-"], "--baseline: takes a directory"),
    (["check", "-", "--write-baseline", "b"],
     "--write-baseline: cannot key the baseline of a spec read from standard input"),
])
def test_two_dashes_in_one_direction_are_refused(cli, monkeypatch, argv, words):
    pipe(monkeypatch, SPEC.read_bytes())
    res = cli(*argv)
    assert res.code == 2 and words in res.err, res.err
    assert res.out == "" and "standard" in res.err
    assert not Path("b").exists() and not Path("r.html").exists()


@pytest.mark.parametrize("data, words", [
    (b"", "<stdin>: is empty"),
    (b"  \n\t\n", "<stdin>: is empty"),
    (b"version = 1\nname = [", "<stdin>: is not valid TOML"),
    (b' {"version": 1,', "<stdin>: is not valid JSON"),
    (b"\xff\xfe", "<stdin>: is not UTF-8 text"),
    (b'version = 1\nname = "x"\n', "<stdin>: "),  # valid TOML, not a spec: located in <stdin>
])
@pytest.mark.parametrize("command", [["certify", "-"], ["check", "-"], ["design", "-", "--out", "-"]])
def test_a_bad_spec_on_stdin_exits_2_naming_stdin(cli, monkeypatch, data, words, command):
    pipe(monkeypatch, data)
    res = cli(*command)
    if command[0] == "check":  # an ERROR line for the spec, on stdout with the summary
        assert res.code == 2 and "ERROR" in res.out and words in res.out, res.out
    else:
        assert res.code == 2 and words in res.err and res.out == "", res.err
