"""The suite's own machinery (issue 25; CONTRIBUTING.md, "Test tiers"): the tiers and their
skips, the hypothesis examples of the fast tier, the certificate memo, the kernels compiled
before the xdist workers start, the time limits nested in pytest-timeout's, and what the
fast tier is audited to cover (tests/README.md)."""

from __future__ import annotations

import importlib.util
import json
import signal
import sys
import threading
import time
from pathlib import Path

import memo
import pytest
import tiers

ROOT = Path(__file__).resolve().parent.parent

TIER_TESTS = """
import pytest

def test_plain():
    pass

@pytest.mark.slow
def test_slow():
    pass

@pytest.mark.campaign
def test_campaign():
    pass

@pytest.mark.e2e
def test_e2e():
    pass

@pytest.mark.parametrize("case", __import__("tiers").seeds(range(4), fast=(0, 2)))
def test_seeds(case):
    pass
"""

TIER_CONFTEST = """
import tiers

def pytest_configure(config):
    for name in tiers.TIERS:
        config.addinivalue_line("markers", name)

def pytest_collection_modifyitems(config, items):
    tiers.skip_outside_the_tier(items)
"""


# --------------------------------------------------------------------------- tiers


@pytest.fixture
def tier_run(pytester, monkeypatch):
    """``tier_run(everything)``: the outcomes of :data:`TIER_TESTS` in that tier."""
    pytester.makeconftest(TIER_CONFTEST)
    pytester.makepyfile(test_tier=TIER_TESTS)

    def run(everything: bool):
        monkeypatch.setenv(tiers.ALL_ENV, "1" if everything else "0")
        result = pytester.runpytest("-rs", "-p", "no:cacheprovider")
        return result, result.parseoutcomes()

    return run


def test_the_fast_tier_skips_each_tier_saying_why_and_how_to_run_it(tier_run):
    result, outcomes = tier_run(False)
    assert outcomes == {"passed": 3, "skipped": 5}  # test_plain, test_seeds[0], test_seeds[2]
    for name in ("slow", "campaign", "e2e"):
        result.stdout.fnmatch_lines([f"*{name} tier (*): runs with SPIKECERT_TEST_ALL=1 (make test-all)"])


def test_the_whole_suite_runs_every_tier(tier_run):
    _result, outcomes = tier_run(True)
    assert outcomes == {"passed": 8}


def test_seeds_keep_their_ids_and_mark_only_the_repetitions():
    params = tiers.seeds(range(3), fast=(1,))
    assert params[1] == 1
    assert [p.values for p in (params[0], params[2])] == [(0,), (2,)]
    assert all([m.name for m in p.marks] == ["campaign"] for p in (params[0], params[2]))


def test_hypothesis_runs_a_fifth_of_the_examples_in_the_fast_tier(monkeypatch):
    monkeypatch.setenv(tiers.ALL_ENV, "1")
    assert [tiers.examples(n) for n in (2000, 100, 8)] == [2000, 100, 8]
    monkeypatch.setenv(tiers.ALL_ENV, "")
    assert [tiers.examples(n) for n in (2000, 100, 40, 8)] == [400, 20, 10, 8]


# --------------------------------------------------------------------------- the certificate memo


def test_the_memo_certifies_once_and_hands_out_equal_copies(monkeypatch, tmp_path):
    import spikecert.certify

    monkeypatch.setenv(memo.MEMO_ENV, str(tmp_path))
    real, calls = spikecert.certify.certify, []

    def counting(*args, **kwargs):
        calls.append(args)
        time.sleep(0.3)  # long enough for the other thread to ask while this one certifies
        return real(*args, **kwargs)

    monkeypatch.setattr(spikecert.certify, "certify", counting)
    spec = ROOT / "tests" / "ci" / "data" / "first_order.toml"
    got = []
    threads = [threading.Thread(target=lambda: got.append(memo.certified(spec))) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    got.append(memo.certified(spec))
    assert len(calls) == 1 and len(got) == 3
    assert got[0] is not got[1] and got[0].to_dict() == got[1].to_dict() == got[2].to_dict()
    fresh = real(spec).to_dict()
    assert [got[0].to_dict()[k] for k in ("checks", "bounds")] == [fresh[k] for k in ("checks", "bounds")]
    memo.certified(spec, deltas=[0.02])  # another case is another certificate
    assert len(calls) == 2


def test_one_spec_named_relative_and_absolute_is_certified_once_each_with_its_own_path(monkeypatch, tmp_path):
    import spikecert.certify

    monkeypatch.setenv(memo.MEMO_ENV, str(tmp_path))
    real, calls = spikecert.certify.certify, []
    monkeypatch.setattr(spikecert.certify, "certify", lambda *a, **k: calls.append(a) or real(*a, **k))
    monkeypatch.chdir(ROOT)
    relative = "tests/ci/data/first_order.toml"
    absolute = memo.certified(str(ROOT / relative))
    named = memo.certified(relative)
    assert len(calls) == 1
    assert (absolute.spec_path, named.spec_path) == (str(ROOT / relative), relative)
    assert named.to_dict() == {**absolute.to_dict(), "spec_path": relative}


def test_memo_certify_certifies_what_a_command_asks_once_per_key(request, monkeypatch, tmp_path, cli):
    """tests/conftest.py, memo_certify: a command run twice on one spec certifies once; another
    case (--delta) is another key, certified again, and its certificate is not the first one."""
    import spikecert.certify

    monkeypatch.setenv(memo.MEMO_ENV, str(tmp_path))
    real, calls = spikecert.certify.certify, []

    def counting(*args, **kwargs):
        calls.append(args)
        return real(*args, **kwargs)

    monkeypatch.setattr(spikecert.certify, "certify", counting)
    request.getfixturevalue("memo_certify")  # after the counter: it certifies through it
    spec = ROOT / "tests" / "ci" / "data" / "first_order.toml"
    docs = []
    for argv in ([], [], ["--delta", "0.02"]):
        assert cli("certify", spec, *argv, "--no-cache", "--quiet", "--json", tmp_path / "c.json").code == 0
        docs.append(json.loads((tmp_path / "c.json").read_text(encoding="utf-8")))
    assert len(calls) == 2
    assert docs[0]["bounds"] == docs[1]["bounds"] != docs[2]["bounds"]


def test_memo_certify_stands_aside_for_a_patched_bound_lmi(failing_bound_lmi, request, small_pendulum, cli):
    """failing_bound_lmi patches what certify calls, which the memo's key does not know: with it,
    memo_certify leaves certify alone (the verdict is the patched solver's, not a memoized one)."""
    import spikecert.certify

    before = spikecert.certify.certify
    request.getfixturevalue("memo_certify")
    assert spikecert.certify.certify is before
    res = cli("certify", small_pendulum(thresholds="[0.1]"), "--no-cache")
    assert res.code == 1 and "STABLE, NO QUANTITATIVE BOUND" in res.out


# --------------------------------------------------------------------------- kernels and time limits


def test_an_xdist_worker_starts_with_the_kernels_compiled(request):
    """tests/conftest.py compiles the numba kernels in the controller, before the workers
    start: each finds them in the on-disk cache (a cold cache would compile in both)."""
    if not hasattr(request.config, "workerinput"):
        pytest.skip("checks the workers of pytest-xdist: runs under make test (pytest -n 2)")
    assert request.config.stash[tiers.WARM_AT_START]


@pytest.mark.parametrize("limit", ["conftest", "specfuzz"])
def test_a_time_limit_leaves_pytest_timeouts_alarm_armed(limit, time_limit):
    """pytest-timeout's alarm (SIGALRM) is re-armed after a test's own time limit, with
    the time it had left; it used to be cancelled for the rest of the test."""
    fired = []
    old = signal.signal(signal.SIGALRM, lambda *_: fired.append(True))
    before = signal.setitimer(signal.ITIMER_REAL, 30.0)
    try:
        with (time_limit if limit == "conftest" else _module("tests/fuzz/specfuzz.py").time_limit)(5.0):
            time.sleep(0.01)
        remaining, _ = signal.getitimer(signal.ITIMER_REAL)
    finally:
        signal.setitimer(signal.ITIMER_REAL, *before)
        signal.signal(signal.SIGALRM, old)
    assert 29.0 < remaining < 30.0 and not fired


# --------------------------------------------------------------------------- the audit of the fast tier


def _module(path: str):
    """The module of the file ``path`` (of the repository), imported under a name of its own."""
    name = f"_tiers_{Path(path).stem}"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, ROOT / path)
        sys.modules[name] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(sys.modules[name])
    return sys.modules[name]


def _fast_params(path: str, name: str) -> list:
    """The parameter values of the test ``name`` of ``path`` that the fast tier runs
    (none when the module or the test carries a tier's marker)."""
    module = _module(path)
    fn = getattr(module, name)
    marks = list(getattr(module, "pytestmark", [])) + list(getattr(fn, "pytestmark", []))
    if any(m.name in tiers.TIERS for m in marks):
        return []
    [param] = [m for m in marks if m.name == "parametrize"]
    values = []
    for v in param.args[1]:
        if isinstance(v, type(pytest.param(0))):
            if any(m.name in tiers.TIERS for m in v.marks):
                continue
            v = v.values[0]
        values.append(v)
    return values


def test_every_failing_example_is_certified_in_the_fast_tier(failing_specs):
    """tests/README.md: each examples/failing/*.toml fails its declared check (and only it)
    in a fast-tier test."""
    assert failing_specs
    fast = _fast_params("tests/cli/test_certify_cli.py", "test_failing_spec_fails_exactly_the_intended_checks")
    assert sorted(fast) == failing_specs
