"""``spikecert check``: discovery, lines, summary, exit codes and their precedence, JSON."""

from __future__ import annotations

import json
import re
import shutil

import pytest
from ci_support import BROKEN_TEXT, FAILING, PASSING, declared_failure, write_spec

from spikecert import __version__
from spikecert.ci.runner import check_spec, discover_specs, exit_code
from spikecert.errors import SpecError


def _line(out: str, status: str, stem: str) -> str:
    hits = [ln for ln in out.splitlines() if ln.startswith(status) and f"{stem}.toml)" in ln]
    assert len(hits) == 1, f"no single {status} line for {stem} in:\n{out}"
    return hits[0]


@pytest.fixture
def mixed(tmp_path):
    """A folder with a passing, a failing and a broken spec (nested, plus a hidden dir)."""
    root = tmp_path / "designs"
    write_spec(root / "good.toml")
    (root / "sub").mkdir(parents=True)
    shutil.copy(FAILING, root / "sub" / "bad.toml")
    (root / "broken.toml").write_text(BROKEN_TEXT, encoding="utf-8")
    (root / ".hidden").mkdir()
    (root / ".hidden" / "ignored.toml").write_text("not a spec at all", encoding="utf-8")
    (root / "notes.txt").write_text("not a spec", encoding="utf-8")
    return root


def test_discovery_recurses_sorted_skips_hidden_and_dedups(mixed):
    found = discover_specs([mixed, mixed / "good.toml"])
    assert [p.relative_to(mixed).as_posix() for p in found] == ["broken.toml", "good.toml", "sub/bad.toml"]


def test_discovery_errors(tmp_path):
    with pytest.raises(SpecError, match="does not exist"):
        discover_specs([tmp_path / "nope"])
    (tmp_path / "empty").mkdir()
    with pytest.raises(SpecError, match=r"no \*\.toml spec found"):
        discover_specs([tmp_path / "empty"])


@pytest.mark.slow
def test_mixed_folder_exit_2_reports_every_spec(cli, mixed):
    r = cli("check", mixed)
    assert r.code == 2
    good = _line(r.out, "PASS", "good")
    assert "first-order loop" in good and re.search(r"\d+\.\d\d s", good)
    bad = _line(r.out, "FAIL", "bad")
    assert "not certified: iss_lmi, small_gain" in bad
    broken = _line(r.out, "ERROR", "broken")
    assert "plant.B: is missing" in broken
    assert "ignored" not in r.out
    summary = r.out.strip().splitlines()[-1]
    assert summary == summary.strip()
    assert re.match(r"spikecert check: 3 specs: 1 passed, 1 failed, 1 error in [\d.]+ s \(exit 2\)$", summary)


@pytest.mark.slow
def test_exit_codes_pass_fail(cli, passing_spec, failing_spec):
    assert cli("check", passing_spec).code == 0
    r = cli("check", passing_spec, failing_spec)
    assert r.code == 1
    assert "1 passed, 1 failed, 0 errors" in r.out


def test_exit_code_fail_only_and_broken_wins(cli, failing_spec, broken_spec):
    assert cli("check", failing_spec).code == 1
    r = cli("check", failing_spec, broken_spec)
    assert r.code == 2  # broken input takes precedence over a failed certificate
    assert "0 passed, 1 failed, 1 error" in r.out


def test_bad_arguments_exit_2_before_certifying(cli, tmp_path, failing_spec):
    r = cli("check", tmp_path / "missing.toml")
    assert r.code == 2 and "does not exist" in r.err and r.out == ""
    r = cli("check", failing_spec, "--max-regression", "-0.5")
    assert r.code == 2 and "--max-regression" in r.err
    r = cli("check", failing_spec, "--baseline", tmp_path / "no-such-dir")
    assert r.code == 2 and "--baseline: is not a directory" in r.err
    r = cli("check", failing_spec, "--junit", tmp_path / "no-dir" / "j.xml")
    assert r.code == 2 and "--junit" in r.err
    assert cli("check").code == 2  # no spec at all: argparse usage error


def test_internal_error_is_reported_per_spec(cli, failing_spec, broken_spec, monkeypatch):
    import spikecert.ci.runner as runner

    def boom(*args, **kwargs):
        raise ZeroDivisionError("synthetic")

    monkeypatch.setattr(runner, "certify", boom)
    r = cli("check", failing_spec)
    assert r.code == 4  # a bug in spikecert has its own exit code, above bad input (2)
    line = _line(r.out, "ERROR", "unstable_poles")
    assert "internal error ZeroDivisionError: synthetic" in line and "bug in spikecert" in line


def test_quiet_prints_only_non_passing(cli, failing_spec):
    r = cli("check", failing_spec, "--quiet")
    assert r.code == 1
    assert r.out.splitlines()[0].startswith("FAIL")
    assert "spikecert check:" not in r.out  # no summary


def test_json_report(cli, tmp_path, failing_spec, broken_spec):
    target = tmp_path / "report.json"
    r = cli("check", failing_spec, broken_spec, "--json", target)
    assert r.code == 2
    doc = json.loads(target.read_text())
    assert doc["format"] == "spikecert-check" and doc["spikecert"] == __version__
    assert doc["summary"] == {**doc["summary"], "specs": 2, "passed": 0, "failed": 1, "errors": 1, "exit_code": 2}
    by_name = {s["spec"].rsplit("/", 1)[-1]: s for s in doc["specs"]}
    bad = by_name["unstable_poles.toml"]
    assert bad["status"] == "fail" and bad["failed_checks"] == ["iss_lmi", "small_gain"]
    assert bad["certificate"]["certified"] is False
    assert by_name["broken.toml"]["error"]["type"] == "SpecError"
    assert by_name["broken.toml"]["certificate"] is None


def test_json_to_stdout_moves_lines_to_stderr(cli, failing_spec):
    r = cli("check", failing_spec, "--json", "-")
    assert r.code == 1
    doc = json.loads(r.out)
    assert doc["specs"][0]["status"] == "fail"
    assert "FAIL" in r.err and "spikecert check: 1 spec" in r.err


def test_exit_code_precedence_function():
    class O:  # a stand-in with the two attributes exit_code reads
        def __init__(self, status, internal=False):
            self.status, self.internal = status, internal

    assert exit_code([O("pass"), O("pass")]) == 0
    assert exit_code([O("pass"), O("fail")]) == 1
    assert exit_code([O("fail"), O("error"), O("pass")]) == 2
    assert exit_code([O("error")]) == 2
    assert exit_code([O("error"), O("error", internal=True), O("fail")]) == 4


@pytest.mark.slow
def test_examples_failing_each_fails_its_declared_check(failing_specs):
    if not failing_specs:
        pytest.skip("examples/failing is empty")
    for path in failing_specs:
        intended = declared_failure(path)
        assert intended is not None, f"{path}: no '# fails: <check_id>' line"
        outcome = check_spec(path)
        assert outcome.status == "fail", (path, outcome.reasons)
        assert intended in outcome.failed_checks, (path, outcome.failed_checks)


def test_examples_broken_exit_2(cli, examples_dir):
    broken = examples_dir / "broken"
    if not any(broken.glob("*.toml")):
        pytest.skip("examples/broken is empty")
    r = cli("check", broken)
    assert r.code == 2
    assert r.out.splitlines()[0] == f"spikecert {__version__} check {broken}"
    assert all(ln.startswith("ERROR") for ln in r.out.splitlines()[1:-1])


def test_passing_data_spec_is_what_the_tests_assume():
    """The shipped test specs: one certified, one failing exactly iss_lmi and small_gain."""
    good = check_spec(PASSING)
    assert good.status == "pass", good.reasons
    bad = check_spec(FAILING)
    assert bad.status == "fail" and bad.failed_checks == ["iss_lmi", "small_gain"]
