"""Every bundled example's certificate and simulation is the one stored before the link
redesign (issue 25): the comparison of tools/compare_certificates.py (its docstring
lists what is compared and the two fields that are not), one test per spec.

The goldens are the code's own output at the commit that stored them
(``compare_certificates.py --update``); a difference is a change of what spikecert
certifies, to be explained, never re-stored to make a test pass."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tools"))

import compare_certificates as golden  # noqa: E402  (tools/ is not a package)
from memo import certified  # noqa: E402

#: Specs whose certificate takes more than ~3 s (nonlinear LMI routes): the slow tier.
SLOW = {"examples/single_link_manipulator.toml", "examples/single_link_manipulator_actuator.toml",
        "examples/single_link_manipulator_design.toml", "examples/single_link_manipulator_refractory.toml",
        "examples/cart_pendulum.toml",
        "tests/certify/specs/high_gain_observer.toml",
        "examples/single_link_manipulator_leaky.toml"}
#: Specs whose simulation compiles a kernel of its own (the clamp pair's, tens of seconds cold).
SLOW |= {"examples/refractory_clamp_loop_t.toml"}


def _param(spec: str):
    return pytest.param(spec, id=spec, marks=[pytest.mark.slow] if spec in SLOW else [])


@pytest.mark.parametrize("spec", [_param(s) for s in golden.spec_paths()])
def test_the_certificate_is_the_golden_one(spec):
    path = golden.golden_path("certificates", spec)
    assert path.is_file(), f"{spec} has no golden certificate: run tools/compare_certificates.py --update"
    stored = json.loads(path.read_text(encoding="utf-8"))
    # the session's memo: the same spec certified by another test (by its absolute path) is not certified again
    diffs = list(golden.diff_documents(stored, golden.certificate_document(spec, certify=certified)))
    assert not diffs, f"{spec}: " + "; ".join(f"{p}: {d}" for p, d in diffs[:10])


@pytest.mark.parametrize("spec", [_param(s) for s in golden.spec_paths(golden.SIMULATED)])
def test_the_simulation_is_the_golden_one(spec):
    stored = json.loads(golden.golden_path("simulations", spec).read_text(encoding="utf-8"))
    diffs = golden.diff_simulations(stored, golden.simulation_document(spec))
    assert not diffs, f"{spec}: " + "; ".join(f"{p}: {d}" for p, d in diffs[:10])


def test_every_spec_of_the_patterns_has_its_golden_and_nothing_else_is_stored():
    specs = golden.spec_paths()
    assert len(specs) >= 40
    want = {golden.golden_path("certificates", s).name for s in specs}
    assert {p.name for p in (golden.GOLDEN / "certificates").glob("*.json")} == want
    sims = {golden.golden_path("simulations", s).name for s in golden.spec_paths(golden.SIMULATED)}
    assert {p.name for p in (golden.GOLDEN / "simulations").glob("*.json")} == sims


def test_the_comparison_finds_a_changed_number_a_changed_string_and_a_missing_key():
    doc = {"verdict": "certified", "bounds": [{"b": 2.0, "zero": 0.0, "n": 3}], "info": {"x": 1.0}}
    assert list(golden.diff_documents(doc, json.loads(json.dumps(doc)))) == []
    bumped = json.loads(json.dumps(doc))
    bumped["bounds"][0]["b"] = 2.0 * (1 + 1e-13)  # the last bits: within 1e-12
    assert list(golden.diff_documents(doc, bumped)) == []
    bumped["bounds"][0]["b"] = 2.0 * (1 + 3e-12)
    assert [p for p, _ in golden.diff_documents(doc, bumped)] == ["/bounds[0]/b"]
    assert [p for p, _ in golden.diff_documents(doc, dict(doc, verdict="not_certified"))] == ["/verdict"]
    tiny = json.loads(json.dumps(doc))
    tiny["bounds"][0]["zero"] = 1e-300  # a zero stays a zero
    assert [p for p, _ in golden.diff_documents(doc, tiny)] == ["/bounds[0]/zero"]
    assert [p for p, _ in golden.diff_documents(doc, {k: v for k, v in doc.items() if k != "info"})] == ["/"]
    counted = json.loads(json.dumps(doc))
    counted["bounds"][0]["n"] = 4
    assert [p for p, _ in golden.diff_documents(doc, counted)] == ["/bounds[0]/n"]


def test_a_version_3_certificate_is_compared_as_version_2_without_its_witnesses():
    """Issue 29: version 3 only adds the witnesses block; the goldens (version 2) pin the rest."""
    v3 = {"format": "spikecert.certificate", "version": 3, "checks": [], "witnesses": {"iss_lmi": {"P": [[1.0]]}}}
    assert golden.without_witnesses(v3) == {"format": "spikecert.certificate", "version": 2, "checks": []}
    v2 = {"format": "spikecert.certificate", "version": 2, "checks": []}
    assert golden.without_witnesses(v2) == v2
    assert list(golden.diff_documents(v2, golden.without_witnesses(v3))) == []
    changed = v3 | {"checks": [{"id": "x"}]}
    assert [p for p, _ in golden.diff_documents(v2, golden.without_witnesses(changed))] == ["/checks"]
