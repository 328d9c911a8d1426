"""The tiers of the test suite (CONTRIBUTING.md, "Test tiers").

A plain ``pytest`` (``make test``) runs the fast tier: every check, bound route, link
configuration, command, exit code and output format at least once, in a few minutes.
``SPIKECERT_TEST_ALL=1 pytest`` (``make test-all``, what CI runs) runs everything: the
tests marked

- ``campaign``: randomized repetitions (soundness campaigns over random loops, fuzzing,
  hypothesis-heavy properties) beyond the one or two cases the fast tier keeps;
- ``e2e``: end-to-end runs (design on the bundled examples, the notebook, the browser,
  the wheel-install README test);
- ``slow``: any other test slower than about 10 s.

This is how scipy gates its ``xslow`` tests: an environment variable, and a skip that says
why and how to run the test.  The tests import the helpers below (``from tiers import
examples, seeds``; tests/ is on ``sys.path`` for its conftest).
"""

from __future__ import annotations

import os
from collections.abc import Iterable

import pytest

#: The environment variable that selects the whole suite.
ALL_ENV = "SPIKECERT_TEST_ALL"

#: The markers outside the fast tier: name -> what they mark (the text of the skip, and of
#: ``pytest --markers``).
TIERS = {
    "campaign": "randomized repetitions (random-loop soundness campaigns, fuzzing, hypothesis-heavy properties)",
    "e2e": "end-to-end run (design on a bundled example, the notebook, the browser, the installed wheel)",
    "slow": "slower than about 10 s",
}


#: In an xdist worker: whether the kernels' cache was warm when the worker started, before
#: any test ran (tests/conftest.py compiles them in the controller first; test_tiers.py checks).
WARM_AT_START = pytest.StashKey[bool]()


def everything() -> bool:
    """True when the whole suite runs (``SPIKECERT_TEST_ALL`` set to anything but '' or 0)."""
    return os.environ.get(ALL_ENV, "").strip() not in ("", "0")


def skip_reason(marker: str) -> str:
    """The reason a test of the tier ``marker`` gives for not running in the fast tier."""
    return f"{marker} tier ({TIERS[marker]}): runs with {ALL_ENV}=1 (make test-all)"


def skip_outside_the_tier(items: Iterable[pytest.Item]) -> None:
    """Outside the whole suite, add a skip saying why and how to run it to every test of
    ``items`` marked with a tier (the first of :data:`TIERS` it carries names it)."""
    if everything():
        return
    for item in items:
        tier = next((name for name in TIERS if item.get_closest_marker(name)), None)
        if tier is not None:
            item.add_marker(pytest.mark.skip(reason=skip_reason(tier)))


def examples(n: int) -> int:
    """The ``max_examples`` of a hypothesis test that asks for ``n`` in the whole suite:
    ``n`` there, a fifth of it (at least ``min(n, 10)``) in the fast tier.  The fast
    tier's profile (tests/conftest.py) does the same to hypothesis's default of 100."""
    return n if everything() else max(min(n, 10), n // 5)


def seeds(cases: Iterable, fast: Iterable = (0,)) -> list:
    """The parameters of a randomized campaign: every case of ``cases``, those not in
    ``fast`` marked ``campaign`` (the fast tier runs only the cases in ``fast``)."""
    keep = set(fast)
    return [case if case in keep else pytest.param(case, marks=pytest.mark.campaign) for case in cases]
