"""What a test run covered: ``pytest --audit`` (CONTRIBUTING.md, "Test tiers").

A pytest plugin that watches every :func:`spikecert.certify.certify` and every
:func:`spikecert.cli.main` called in the test processes (not in subprocesses) and prints
at the end of the run

- each check id of the registry that never passed, and each that never failed (or
  warned: bound_quality's failing side);
- the bound methods (routes and refinements) of the bound entries made;
- the link configurations certified (which links spike; the loop's route: LTI or not);
- each (command, exit code) of ``spikecert.cli.EXIT_CODES`` never returned;
- the output options used per command (``--json``, ``--mat``, ``--junit``, the
  suffixes of ``-o``/``--out`` files, ...).

It runs with pytest-xdist too (each worker sends what it saw to the controller).  It
changes nothing a test sees: the two functions are wrapped, not replaced in behaviour.
"""

from __future__ import annotations

import functools
import json
from collections import defaultdict
from pathlib import Path

import pytest

_SEEN: dict[str, set] = defaultdict(set)
_KEY = "spikecert_audit"


def _record_certificate(cert) -> None:
    for check in cert.checks:  # warn is bound_quality's failing side (sound but vacuous)
        if check.status != "skip":
            _SEEN["check"].add(f"{check.id} {'pass' if check.status == 'pass' else 'fail'}")
    for b in cert.bounds:
        if b.threshold is not None:
            _SEEN["method"].add(b.method or "(none)")
    links = [lk.get("name") for lk in (cert.info.get("links") or [{"name": "sensor"}])]
    # the loop's route: "LTI (E-box)" for an LTI loop, "ISS LMI (S-procedure)" for a nonlinear one
    _SEEN["links"].add(f"{'+'.join(links)}: {cert.info.get('route', '?')}")


def _record_command(argv, code) -> None:
    argv = [str(a) for a in argv or []]
    if not argv or argv[0].startswith("-"):
        return
    _SEEN["exit"].add(f"{argv[0]} {code}")
    for i, arg in enumerate(argv[1:], 1):
        if arg in ("-o", "--out", "--report", "--json", "--mat", "--junit", "--csv") and i + 1 < len(argv):
            value = argv[i + 1]
            suffix = "-" if value == "-" else Path(value).suffix or "(no suffix)"
            _SEEN["output"].add(f"{argv[0]} {arg} {suffix}")


def pytest_configure(config: pytest.Config) -> None:
    import spikecert.certify as package
    import spikecert.certify.core as core
    import spikecert.cli as cli

    real_certify, real_main = core.certify, cli.main

    @functools.wraps(real_certify)
    def certify(*args, **kwargs):
        cert = real_certify(*args, **kwargs)
        _record_certificate(cert)
        return cert

    @functools.wraps(real_main)
    def main(argv=None, *args, **kwargs):
        code = real_main(argv, *args, **kwargs)
        _record_command(argv, code)
        return code

    core.certify = package.certify = certify
    cli.main = main


def pytest_sessionfinish(session: pytest.Session) -> None:
    workeroutput = getattr(session.config, "workeroutput", None)
    if workeroutput is not None:
        workeroutput[_KEY] = json.dumps({k: sorted(v) for k, v in _SEEN.items()})


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node, error) -> None:
    for kind, values in json.loads(getattr(node, "workeroutput", {}).get(_KEY, "{}")).items():
        _SEEN[kind].update(values)


def pytest_terminal_summary(terminalreporter) -> None:
    if hasattr(terminalreporter.config, "workerinput"):
        return
    from spikecert.certify.registry import ALL_CHECK_IDS
    from spikecert.cli import EXIT_CODES

    write = terminalreporter.write_line
    write("audit: what this run covered (tests/audit.py)")
    ids = sorted(ALL_CHECK_IDS)  # those of the registry (a test may register one of its own)
    for status, words in (("pass", "passing"), ("fail", "failing (or warning)")):
        missing = [i for i in ids if f"{i} {status}" not in _SEEN["check"]]
        write(f"  checks of the registry never {words}: {missing or 'none'}")
    write(f"  bound methods: {sorted(_SEEN['method'])}")
    write(f"  link configurations: {sorted(_SEEN['links'])}")
    missing = [f"{cmd} {code}" for cmd, codes in EXIT_CODES.items() if cmd for code in codes
               if f"{cmd} {code}" not in _SEEN["exit"]]
    write(f"  (command, exit code) never returned in-process: {missing or 'none'}")
    write(f"  outputs: {sorted(_SEEN['output'])}")
