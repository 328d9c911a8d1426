"""``spikecert check --junit``: schema-valid, one testsuite per spec, one testcase per check."""

from __future__ import annotations

import contextlib
import io
import os
import shutil
import xml.etree.ElementTree as ET

import pytest
import xmlschema
from ci_support import BROKEN_TEXT, FAILING, XSD, write_spec

from spikecert.certify import CHECK_IDS
from spikecert.ci.junit import classname_for
from spikecert.cli import main


@pytest.fixture(scope="module")
def schema():
    return xmlschema.XMLSchema(str(XSD))


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """One run over a passing, a failing and a broken spec, with baseline and validation."""
    root = tmp_path_factory.mktemp("junit")
    designs = root / "designs"
    write_spec(designs / "good.spikecert.toml")
    shutil.copy(FAILING, designs / "bad.toml")
    (designs / "broken.toml").write_text(BROKEN_TEXT, encoding="utf-8")
    (root / "baseline").mkdir()
    cwd = os.getcwd()
    os.chdir(root)
    try:
        out = io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
            code = main(["check", "designs", "--baseline", "baseline", "--validate", "--junit", "junit.xml"])
    finally:
        os.chdir(cwd)
    path = root / "junit.xml"
    return code, path, ET.parse(path).getroot()


def _suite(root, file_suffix):
    hits = [s for s in root.findall("testsuite") if s.get("file").endswith(file_suffix)]
    assert len(hits) == 1
    return hits[0]


def _cases(suite):
    return {c.get("name"): c for c in suite.findall("testcase")}


@pytest.mark.slow
def test_report_validates_against_the_junit_schema(report, schema):
    code, path, _root = report
    assert code == 2
    schema.validate(str(path))  # raises XMLSchemaValidationError with the reason


def test_schema_is_not_vacuous(schema):
    assert schema.is_valid(io.StringIO('<testsuites><testsuite name="s" tests="0" failures="0" errors="0"/>'
                                       "</testsuites>"))
    for bad in ('<testsuites><testsuite name="s"/></testsuites>',  # required counts missing
                '<testsuites><testcase name="x"/></testsuites>',  # testcase outside a testsuite
                '<testsuites><testsuite name="s" tests="1" failures="0" errors="0" time="1.5 s"/></testsuites>',
                '<testsuites><testsuite name="s" tests="1" failures="0" errors="0">'
                "<testcase/></testsuite></testsuites>"):  # testcase without name
        assert not schema.is_valid(io.StringIO(bad)), bad


@pytest.mark.slow
def test_one_testsuite_per_spec_one_testcase_per_check(report):
    _code, _path, root = report
    assert len(root.findall("testsuite")) == 3
    good = _suite(root, "designs/good.spikecert.toml")
    assert good.get("name") == "first-order loop"
    cases = _cases(good)
    assert set(cases) == set(CHECK_IDS) | {"baseline", "simulation_envelope"}
    assert {c.get("classname") for c in cases.values()} == {"designs.good"}
    assert good.get("tests") == str(len(cases)) and good.get("failures") == "0" and good.get("errors") == "0"
    props = {p.get("name"): p.get("value") for p in good.find("properties")}
    assert props["certified"] == "true" and props["spec"] == "designs/good.spikecert.toml"
    assert len(props["spec_sha256"]) == 64


@pytest.mark.slow
def test_failures_carry_the_check_detail(report):
    _code, _path, root = report
    bad = _suite(root, "designs/bad.toml")
    cases = _cases(bad)
    failed = {name for name, c in cases.items() if c.find("failure") is not None}
    assert failed == {"iss_lmi", "small_gain"}
    assert bad.get("failures") == "2"
    failure = cases["iss_lmi"].find("failure")
    assert "not Hurwitz" in failure.get("message")
    assert "condition: THEORY 3.7" in failure.text and "margin: -4" in failure.text
    assert failure.get("type") == "spikecert.iss_lmi"


@pytest.mark.slow
def test_skip_and_warn_statuses(report):
    _code, _path, root = report
    good = _suite(root, "designs/good.spikecert.toml")
    cases = _cases(good)
    skipped = cases["nonlinearity_lipschitz"].find("skipped")
    assert skipped is not None and "no nonlinearity" in skipped.get("message")
    warn = cases["small_gain"]
    assert warn.find("failure") is None and warn.find("skipped") is None
    assert warn.find("system-out").text.startswith("WARNING: ")
    assert good.get("skipped") == str(sum(c.find("skipped") is not None for c in cases.values()))


@pytest.mark.slow
def test_baseline_and_validation_cases(report):
    _code, _path, root = report
    cases = _cases(_suite(root, "designs/good.spikecert.toml"))
    assert "no baseline" in cases["baseline"].find("system-out").text
    sim = cases["simulation_envelope"]
    assert sim.find("failure") is None
    assert "inside the envelope" in sim.find("system-out").text


@pytest.mark.slow
def test_broken_spec_is_one_error_testcase(report):
    _code, _path, root = report
    broken = _suite(root, "designs/broken.toml")
    assert broken.get("name") == "broken.toml"
    (case,) = broken.findall("testcase")
    assert case.get("name") == "load" and case.get("classname") == "designs.broken"
    error = case.find("error")
    assert error.get("type") == "SpecError" and "plant.B: is missing" in error.get("message")
    assert broken.get("errors") == "1"
    assert root.get("errors") == "1"
    assert int(root.get("tests")) == sum(int(s.get("tests")) for s in root.findall("testsuite"))


def test_classname():
    assert classname_for("examples/failing/iss_lmi.toml") == "examples.failing.iss_lmi"
    assert classname_for("designs/arm.spikecert.toml") == "designs.arm"
    assert classname_for("/abs/my design (v2).toml") == "abs.my_design_v2_"
