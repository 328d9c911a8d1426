"""The pytest plugin: ``*.spikecert.toml`` files as test files, one item per check."""

from __future__ import annotations

import importlib.metadata
import shutil
import subprocess
import sys

import pytest
from ci_support import BROKEN_TEXT, FAILING, write_spec

from spikecert.certify import CHECK_IDS

pytestmark = pytest.mark.filterwarnings("ignore::pytest.PytestAssertRewriteWarning")

# Counts certify() calls of the inner run (one per spec file is the contract).
COUNTING_CONFTEST = """
import spikecert.ci.runner as runner

CALLS = []
_real = runner.certify


def _counting(study, **kw):
    CALLS.append(study.name)
    return _real(study, **kw)


runner.certify = _counting


def pytest_unconfigure(config):
    runner.certify = _real
    (config.rootpath / "certify_calls.txt").write_text("\\n".join(CALLS))
"""


def test_entry_point_is_registered():
    eps = importlib.metadata.entry_points(group="pytest11")
    assert {ep.name: ep.value for ep in eps}.get("spikecert") == "spikecert.ci.pytest_plugin"


def test_plugin_import_is_light():
    """Every pytest run in the environment imports the plugin: no solver, no compiler."""
    code = ("import sys, spikecert.ci.pytest_plugin; "
            "print(sorted(m for m in ('numpy', 'scipy', 'cvxpy', 'numba') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_plugin_is_active_in_inner_runs(pytester):
    result = pytester.runpytest("--help")
    result.stdout.fnmatch_lines(["*--spikecert-baseline=DIR*", "*--spikecert-validate*"])


def test_collects_one_item_per_check_without_certifying(pytester):
    write_spec(pytester.path / "designs" / "loop.spikecert.toml")
    write_spec(pytester.path / "designs" / "ignored.toml")  # not *.spikecert.toml
    pytester.makeconftest(COUNTING_CONFTEST)
    result = pytester.runpytest("--collect-only", "-q", "designs")
    result.assert_outcomes()
    lines = [ln for ln in result.stdout.lines if "::" in ln]
    assert lines == [f"designs/loop.spikecert.toml::{cid}" for cid in CHECK_IDS]
    assert (pytester.path / "certify_calls.txt").read_text() == ""


@pytest.mark.slow
def test_passing_design(pytester):
    write_spec(pytester.path / "designs" / "loop.spikecert.toml")
    pytester.makeconftest(COUNTING_CONFTEST)
    result = pytester.runpytest("designs", "-rs")
    # 2 skips (no nonlinearity, hence no region to stay in), the rest pass (small_gain with a warning)
    result.assert_outcomes(passed=len(CHECK_IDS) - 2, skipped=2, warnings=1)
    result.stdout.fnmatch_lines([
        "*SpikecertCheckWarning: small_gain: inconclusive*",
        "*- spikecert -*",
        "PASS  first-order loop (designs/loop.spikecert.toml)*",
        "*SKIPPED*nonlinearity_lipschitz: the plant has no nonlinearity*",
    ])
    assert result.ret == 0
    # certified once for all of its items
    assert (pytester.path / "certify_calls.txt").read_text() == "first-order loop"


@pytest.mark.slow
def test_failing_design_fails_exactly_its_failing_checks(pytester):
    target = pytester.path / "designs" / "bad.spikecert.toml"
    target.parent.mkdir(parents=True)
    shutil.copy(FAILING, target)
    write_spec(pytester.path / "designs" / "good.spikecert.toml")
    result = pytester.runpytest("designs")
    assert result.ret == 1
    failed = sorted(r.nodeid for r in result.reprec.getreports("pytest_runtest_logreport")
                    if r.when == "call" and r.failed)
    assert failed == ["designs/bad.spikecert.toml::iss_lmi", "designs/bad.spikecert.toml::small_gain"]
    # the detail is the message; no traceback
    result.stdout.fnmatch_lines([
        "*bad.spikecert.toml::iss_lmi (first-order loop, unstable design)*",
        "iss_lmi failed (margin -4): *not Hurwitz*",
        "*FAILED designs/bad.spikecert.toml::iss_lmi - iss_lmi failed*",
    ])
    assert "Traceback" not in result.stdout.str() and "runtest" not in result.stdout.str()


def test_broken_design_is_a_collection_error(pytester):
    (pytester.path / "broken.spikecert.toml").write_text(BROKEN_TEXT, encoding="utf-8")
    result = pytester.runpytest()
    result.assert_outcomes(errors=1)
    result.stdout.fnmatch_lines(["*ERROR collecting broken.spikecert.toml*",
                                 "spikecert: *broken.spikecert.toml: plant.B: is missing*"])
    assert result.ret == 2


def test_warnings_can_be_made_errors(pytester):
    target = pytester.path / "bad.spikecert.toml"
    shutil.copy(FAILING, target)
    result = pytester.runpytest("-W", "error::spikecert.ci.pytest_plugin.SpikecertCheckWarning",
                                "-k", "zeno_dwell_time")
    result.assert_outcomes(failed=1, deselected=len(CHECK_IDS) - 1)


def test_marker_deselects(pytester):
    shutil.copy(FAILING, pytester.path / "bad.spikecert.toml")
    pytester.makepyfile(test_other="def test_x():\n    pass\n")
    result = pytester.runpytest("-m", "not spikecert")
    result.assert_outcomes(passed=1, deselected=len(CHECK_IDS))


@pytest.mark.slow
def test_baseline_and_validate_items(pytester, monkeypatch):
    monkeypatch.chdir(pytester.path)
    design = write_spec(pytester.path / "designs" / "loop.spikecert.toml")
    from spikecert.cli import main

    assert main(["check", "designs", "--write-baseline", "bl", "--quiet"]) == 0
    write_spec(design, noise_amp=0.05)  # worse bounds
    result = pytester.runpytest("designs", "--spikecert-baseline", "bl", "--spikecert-validate",
                                "-p", "no:cacheprovider")
    reports = {r.nodeid.split("::")[1]: r for r in result.reprec.getreports("pytest_runtest_logreport")
               if r.when == "call"}
    assert reports["baseline"].failed
    assert "REGRESSED  envelope_b (Delta = 0.01)" in reports["baseline"].longreprtext
    assert reports["simulation_envelope"].passed
    result.stdout.fnmatch_lines(["FAIL  first-order loop (designs/loop.spikecert.toml)*regressed*"])

    write_spec(design, noise_amp=0.002)  # better bounds: passes, and the summary says so
    result = pytester.runpytest("designs", "--spikecert-baseline", "bl", "-k", "baseline",
                                "-p", "no:cacheprovider")
    result.assert_outcomes(passed=1, deselected=len(CHECK_IDS))
    result.stdout.fnmatch_lines(["PASS  first-order loop*[[]baseline improved: *"])

    (pytester.path / "bl" / "designs" / "loop.spikecert.json").unlink()
    result = pytester.runpytest("designs", "--spikecert-baseline", "bl", "-k", "baseline", "-rs")
    result.assert_outcomes(skipped=1, deselected=len(CHECK_IDS))
    result.stdout.fnmatch_lines(["*SKIPPED*no baseline*"])


@pytest.mark.slow
def test_vacuous_bounds_fail_their_item_unless_allowed(pytester):
    """Issue 24, 7b: the high-gain observer loop is certified with vacuous bounds: its
    bound_quality item fails, and passes (with a warning) under --spikecert-allow-vacuous."""
    from pathlib import Path

    spec = Path(__file__).parents[1] / "certify" / "specs" / "high_gain_observer.toml"
    shutil.copy(spec, pytester.path / "observer.spikecert.toml")
    result = pytester.runpytest("-k", "bound_quality")
    result.assert_outcomes(failed=1, deselected=len(CHECK_IDS) - 1)
    result.stdout.fnmatch_lines(["*bound_quality: VACUOUS*", "*--spikecert-allow-vacuous accepts vacuous bounds*"])
    allowed = pytester.runpytest("-k", "bound_quality", "--spikecert-allow-vacuous")
    allowed.assert_outcomes(passed=1, deselected=len(CHECK_IDS) - 1, warnings=1)
