"""JUnit XML for CI viewers: one ``testsuite`` per spec, one ``testcase`` per check.

The layout follows the JUnit XML accepted by Jenkins (the ``junit-10.xsd`` schema),
GitLab, GitHub test-report actions and Azure Pipelines:

* ``testsuites`` (totals) > ``testsuite`` per spec (``name`` = the spec's name,
  ``file`` = its path, ``properties`` = path, sha256, certified) > ``testcase`` per check;
* ``testcase``: ``classname`` = the spec path as a dotted name (``designs/arm.spikecert.toml`` ->
  ``designs.arm``, so viewers group by folder), ``name`` = the check id;
* check status ``fail`` -> ``<failure>`` with the check's detail, ``skip`` ->
  ``<skipped>`` with the reason, ``warn`` -> a passing test case whose
  ``<system-out>`` carries the warning; every test case's ``<system-out>`` gives the
  condition, margin and detail;
* with a baseline, a ``baseline`` test case (failure on a regression, the diff in its
  text); with ``--validate``, a ``simulation_envelope`` test case; with ``--verify DIR``,
  a ``verify:<claim>`` test case per claim of the stored certificate, a failure unless the
  checker verified it;
* a spec that could not be checked -> a test suite with one ``load`` test case
  carrying an ``<error>``.
"""

from __future__ import annotations

import re
import socket
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from datetime import datetime, timezone
from pathlib import Path

from .baseline import format_comparison
from .runner import SpecOutcome

__all__ = ["junit_xml", "classname_for"]

_INVALID_XML = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ufffe\uffff]")
_MESSAGE_MAX = 400


def _clean(text: object) -> str:
    return _INVALID_XML.sub("?", str(text))


def _message(text: str) -> str:
    text = " ".join(_clean(text).split())
    return text if len(text) <= _MESSAGE_MAX else text[: _MESSAGE_MAX - 3] + "..."


def _time(seconds: float) -> str:
    return f"{max(0.0, float(seconds)):.3f}"


def classname_for(path: str | Path) -> str:
    """The dotted class name of a spec path: ``examples/failing/x.toml`` -> ``examples.failing.x``.

    ``designs/arm.spikecert.toml`` gives ``designs.arm``; other characters than letters,
    digits, ``_`` and ``-`` become ``_``.
    """
    p = Path(path)
    p = p.with_name(p.name[: -len(".spikecert.toml")]) if p.name.endswith(".spikecert.toml") else p.with_suffix("")
    parts = [part for part in p.parts if part not in ("/", "", ".", "..")]
    parts = [re.sub(r"[^\w-]+", "_", part) for part in parts]
    return ".".join(parts) or "spec"


def _text_el(parent: ET.Element, tag: str, text: str, **attrs: str) -> ET.Element:
    el = ET.SubElement(parent, tag, {k: _clean(v) for k, v in attrs.items()})
    el.text = _clean(text)
    return el


def _case(suite: ET.Element, classname: str, name: str, time: float = 0.0) -> ET.Element:
    return ET.SubElement(suite, "testcase", {"classname": classname, "name": _clean(name), "time": _time(time)})


def _suite(root: ET.Element, outcome: SpecOutcome, counts: dict, timestamp: str, hostname: str) -> ET.Element:
    attrs = {"name": _clean(outcome.name), "tests": str(counts["tests"]), "failures": str(counts["failures"]),
             "errors": str(counts["errors"]), "skipped": str(counts["skipped"]),
             "time": _time(outcome.wall_time_s), "timestamp": timestamp, "hostname": hostname,
             "file": _clean(outcome.path.as_posix())}
    return ET.SubElement(root, "testsuite", attrs)


def _spec_suite(root: ET.Element, outcome: SpecOutcome, timestamp: str, hostname: str) -> dict:
    classname = classname_for(outcome.path)
    if outcome.certificate is None:
        counts = {"tests": 1, "failures": 0, "errors": 1, "skipped": 0}
        suite = _suite(root, outcome, counts, timestamp, hostname)
        case = _case(suite, classname, "load", outcome.wall_time_s)
        _text_el(case, "error", outcome.error or "could not be checked", message=_message(outcome.error or ""),
                 type=outcome.error_type or "error")
        return counts
    cert = outcome.certificate
    counts = {"tests": 0, "failures": 0, "errors": 0, "skipped": 0}
    cases: list[tuple[str, str, str, str]] = []  # (name, kind, message, text)
    for c in cert.checks:
        margin = "-" if c.margin is None else f"{c.margin:.6g}"
        text = f"{c.title}\ncondition: {c.condition}\nmargin: {margin}\n{c.status}: {c.detail}"
        kind = {"fail": "failure", "skip": "skipped", "warn": "warn", "pass": "pass"}[c.status]
        if c.id == "bound_quality" and outcome.vacuous:  # the warning that failed the spec (no --allow-vacuous)
            kind = "failure"
        cases.append((c.id, kind, c.detail, text))
    if outcome.comparison is not None:
        comp = outcome.comparison
        text = "\n".join(format_comparison(comp))
        cases.append(("baseline", "failure" if comp.regressed else "pass", comp.summary(), text))
    if outcome.validation is not None:
        v = outcome.validation
        kind = {"fail": "failure", "skip": "skipped", "pass": "pass"}[v.status]
        cases.append(("simulation_envelope", kind, v.detail,
                      f"short simulation over {v.horizon:g} s\n" + "\n".join(
                          f"{e.delta}: {e.status}: {e.detail}" for e in v.entries)))
    if outcome.verification is not None:  # check --verify: one test case per claim, a failure unless verified
        for claim in outcome.verification.claims:
            kind = "pass" if claim.status == "verified" else "failure"
            text = f"rigorous re-check of {claim.claim}\n{claim.status}: {claim.detail}"
            cases.append((f"verify:{claim.claim}", kind, claim.detail, text))
    if outcome.status == "error":  # certified, then an error (baseline file, validation input)
        cases.append(("load", "error", outcome.error or "", outcome.error or ""))
    counts["tests"] = len(cases)
    counts["failures"] = sum(k == "failure" for _, k, _, _ in cases)
    counts["skipped"] = sum(k == "skipped" for _, k, _, _ in cases)
    counts["errors"] = sum(k == "error" for _, k, _, _ in cases)
    suite = _suite(root, outcome, counts, timestamp, hostname)
    props = ET.SubElement(suite, "properties")
    for key, value in (("spec", outcome.path.as_posix()), ("spec_sha256", cert.spec_sha256 or ""),
                       ("certified", str(cert.certified).lower()), ("status", outcome.status)):
        ET.SubElement(props, "property", {"name": key, "value": _clean(value)})
    for name, kind, message, text in cases:
        case = _case(suite, classname, name)
        if kind == "failure":
            _text_el(case, "failure", text, message=_message(message), type="spikecert." + name)
        elif kind == "skipped":
            _text_el(case, "skipped", text, message=_message(message))
        elif kind == "error":
            _text_el(case, "error", text, message=_message(message), type=outcome.error_type or "error")
        if kind == "warn":
            _text_el(case, "system-out", "WARNING: " + text)
        elif kind != "error":
            _text_el(case, "system-out", text)
    summary = "; ".join(outcome.reasons) or (
        "certified; every claim rigorously verified" if outcome.verification is not None else "certified")
    _text_el(suite, "system-out", f"{outcome.status.upper()} {outcome.name} ({outcome.path.as_posix()}): {summary}")
    return counts


def junit_xml(outcomes: Sequence[SpecOutcome], *, name: str = "spikecert check") -> str:
    """The JUnit XML document (a string with an XML declaration) for ``outcomes``."""
    timestamp = datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%S")
    hostname = socket.gethostname() or "localhost"
    root = ET.Element("testsuites", {"name": name})
    totals = {"tests": 0, "failures": 0, "errors": 0}
    for outcome in outcomes:
        counts = _spec_suite(root, outcome, timestamp, hostname)
        for key in totals:
            totals[key] += counts[key]
    for key, value in totals.items():
        root.set(key, str(value))
    root.set("time", _time(sum(o.wall_time_s for o in outcomes)))
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
